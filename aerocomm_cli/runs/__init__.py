"""What a command runs beyond one solve: sweeps, and the reproduction of the paper (solves, files and figures);
and the solution and simulation the API returns (:mod:`.solution`, :mod:`.simulation`), with their files and figures."""
