"""Independent re-checks of a solution, and how far its optimum is from the grid limit."""
