"""Solution methods behind one small interface, and the automatic choice.

Each method is a module with ``NAME``, ``unsuitable(problem) -> str | None``
(why it cannot solve a problem) and ``solve(problem, warm_start=None) -> Solution``;
``warm_start`` is an earlier solution of a problem of the same shape (a neighbouring
sweep point), used as the initial guess where the method has one.
"""

from __future__ import annotations

from dataclasses import replace
from types import ModuleType

from aerocomm_cli import capacity, solution, verify
from aerocomm_cli.errors import ScenarioError, SolverError
from aerocomm_cli.methods import dual, mac, position, transcription, waterfill
from aerocomm_cli.problem import Problem

METHODS: dict[str, ModuleType] = {module.NAME: module for module in (waterfill, dual, mac, position, transcription)}
"""Every method, by name, in the order ``auto`` prefers them."""

MAX_REFINED_INTERVALS = 25_600
"""``solver.refine`` stops doubling the grid beyond this many intervals."""


def _solve_with_fallback(method: ModuleType, problem: Problem, warm_start) -> solution.Solution:
    """``method.solve``; where ``auto`` chose ``mac`` and its price search fails (an optimum
    inside a face of the capacity region), the transcription solves the problem instead."""
    if method is mac and problem.method == "auto":
        try:
            return mac.solve(problem, warm_start=warm_start)
        except SolverError:
            return transcription.solve(problem, warm_start=warm_start)
    return method.solve(problem, warm_start=warm_start)


def shape(problem: Problem) -> tuple:
    """What a warm start must share with ``problem``: the grid, the nodes and the links."""
    return problem.intervals, tuple(node.id for node in problem.nodes), problem.links


def same_shape(problem: Problem, candidate: solution.Solution) -> bool:
    """Can ``candidate`` serve as the initial guess for ``problem`` (same nodes, links, grid)?"""
    return shape(problem) == (
        len(candidate.time_s) - 1,
        tuple(node.id for node in candidate.nodes),
        tuple((link.source, link.receiver) for link in candidate.links),
    )


def choose(problem: Problem) -> ModuleType:
    """The method the scenario asks for, or with ``auto`` the first that applies.

    ``waterfill`` (exact) for one node at a fixed speed, ``dual`` (exact, by its two
    multipliers) for one node with a speed range, ``mac`` (exact, by the prices of data)
    for several nodes at fixed speeds without relaying; ``position`` (convex, Ipopt) is the
    general-purpose twin of ``dual``, ``transcription`` solves everything else.

    Raises
    ------
    ScenarioError
        If the requested method cannot solve this problem.
    """
    if problem.method != "auto":
        method = METHODS[problem.method]
        reason = method.unsuitable(problem)
        if reason is not None:
            raise ScenarioError("solver.method", f"{problem.method!r} cannot solve this scenario: {reason}")
        return method
    reasons = []
    for method in METHODS.values():
        reason = method.unsuitable(problem)
        if reason is None:
            return method
        reasons.append(f"{method.NAME}: {reason}")
    raise ScenarioError("solver.method", "no method can solve this scenario (" + "; ".join(reasons) + ")")


def solve(problem: Problem, warm_start: solution.Solution | None = None) -> solution.Solution:
    """Check feasibility, solve with the chosen method, and verify the result independently.

    The returned solution carries the verification (``check``, ``failures``); its status
    is ``failed`` when verification fails. With ``solver.refine`` the grid is doubled
    until the verified discretization errors are below ``solver.tolerance``.

    Parameters
    ----------
    warm_start
        A solution of a problem with the same nodes, links and intervals, to start
        from; ignored when the shapes differ or the method is exact.

    Raises
    ------
    InfeasibleError
        If the data exceeds what can be offloaded (with the limit in the message).
    SolverError
        If the method fails.
    """
    method = choose(problem)
    capacity.check_demand(problem)
    grids: list[int] = []
    while True:
        grids.append(problem.intervals)
        usable = warm_start if warm_start is not None and same_shape(problem, warm_start) else None
        try:
            result = _solve_with_fallback(method, problem, usable)
        except transcription.Infeasible as error:
            raise capacity.network_infeasibility(problem, error) from None
        verification = verify.verify(problem, result, tolerance=problem.tolerance)
        errors = max(verification.metrics["data_error_rel"], verification.metrics["energy_error_rel"])
        finer = problem.intervals * 2
        if not problem.refine or errors <= problem.tolerance or finer > MAX_REFINED_INTERVALS:
            break
        problem = replace(problem, intervals=finer)
    result = replace(result, stats=replace(result.stats, grids=tuple(grids)),
                     decoding=solution.decoding_orders(problem, result))
    return verify.verified(result, verification)
