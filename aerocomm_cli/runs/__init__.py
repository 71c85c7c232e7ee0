"""What a command runs beyond one solve: sweeps, and the reproduction of the paper (solves, files and figures)."""
