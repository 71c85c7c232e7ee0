"""Solver messages that make sense: Ipopt's counter after a memory failure."""

from __future__ import annotations

from aerocomm_cli.methods._ipopt import NlpResult


def test_an_ipopt_counter_that_makes_no_sense_is_not_reported():
    """Insufficient_Memory "after -88138560 iterations" is no message: an unusable count is left out."""
    garbage = NlpResult(x=None, objective=0.0, status="failed", return_status="Insufficient_Memory", iterations=-1,
                        solve_time_s=0.0)
    assert garbage.stopped == "Insufficient_Memory (iteration count unavailable)"
    counted = NlpResult(x=None, objective=0.0, status="failed", return_status="Maximum_Iterations_Exceeded",
                        iterations=3, solve_time_s=0.0)
    assert counted.stopped == "Maximum_Iterations_Exceeded after 3 iterations"
