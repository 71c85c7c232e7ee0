"""The problem a scenario states and the records of its solution."""
