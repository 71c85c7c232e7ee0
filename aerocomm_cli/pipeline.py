"""Solving a problem: choose the method, check the memory and the feasibility, solve (with ``auto``'s
fallback where it fails), verify the result independently and, with ``solver.intervals: auto``, refine
the grid until the verified errors meet ``solver.tolerance``.

The methods are :mod:`aerocomm_cli.methods` (their registry); :func:`solve` is what ``aerocomm solve``,
sweeps, comparisons and simulations call.
"""

from __future__ import annotations

import time
from dataclasses import replace
from types import ModuleType

import numpy as np

from aerocomm_cli import limits
from aerocomm_cli.core import verbosity
from aerocomm_cli.core.units import format_data, format_duration
from aerocomm_cli.errors import AerocommError, InfeasibleError, LocalInfeasibilityError, ScenarioError, SolverError
from aerocomm_cli.methods import METHODS, SPECS, memory
from aerocomm_cli.model.problem import Problem, build_problem
from aerocomm_cli.model.solution import Solution, decoding_orders
from aerocomm_cli.scenario import Scenario
from aerocomm_cli.scenario.sources import scenario_yaml, with_solver_options
from aerocomm_cli.verification.grid_error import with_grid_error
from aerocomm_cli.verification.verify import verified, verify

MAX_REFINED_INTERVALS = 25_600
"""``solver.intervals: auto`` doubles the grid no further than this many intervals."""

NEXT_GRID_TIME_FACTOR = 2.0
"""How much longer than the last grid ``auto`` expects the next, twice as fine, to take (at least:
every method's cost grows at least linearly in the intervals)."""


def _solve_with_fallback(method: ModuleType, problem: Problem, warm_start) -> Solution:
    """``method.solve``, or with ``auto`` its general twin where it fails (its spec's ``fallback``); each
    refused before it builds anything if it would need more memory than the budget (:mod:`aerocomm_cli.methods.memory`)."""
    spec = SPECS[method.NAME]
    memory.check(problem, spec)
    if spec.fallback is not None and problem.method == "auto":
        try:
            return method.solve(problem, warm_start=warm_start)
        except SolverError as error:
            fallback = METHODS[spec.fallback]
            if fallback.unsuitable(problem) is not None:  # e.g. too many transmitters for transcription
                raise
            verbosity.say(f"{method.NAME} failed ({error}); solving by {fallback.NAME}")
            memory.check(problem, SPECS[spec.fallback])
            return fallback.solve(problem, warm_start=warm_start)
    return method.solve(problem, warm_start=warm_start)


def shape(problem: Problem) -> tuple:
    """What a warm start must share with ``problem``: the grid, the nodes and the links."""
    return problem.intervals, tuple(node.id for node in problem.nodes), problem.links


def same_shape(problem: Problem, candidate: Solution) -> bool:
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
    for several nodes at fixed speeds without relaying, ``network`` (convex, certified by a
    duality gap) for any other network at fixed speeds; ``position`` (convex, Ipopt) is the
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


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Check feasibility, solve with the chosen method, and verify the result independently.

    The returned solution carries the verification (``check``, ``failures``, ``warnings``); its status
    is ``failed`` when verification fails. With ``solver.intervals: auto`` (``problem.refine``) the grid
    is doubled while a verified discretization error exceeds ``solver.tolerance``, and once where the
    method bounds no grid error (the Ipopt methods: ``grid_change_rel`` is then the energy's change from
    the coarser grid), within :data:`MAX_REFINED_INTERVALS`, the memory budget and ``solver.time_limit``.
    A grid error above the tolerance is a warning, never a failure.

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
    if problem.refine:  # start on a grid that can hold the data (a long mission needs more than the default)
        problem = replace(problem, intervals=limits.intervals_to_hold(problem, MAX_REFINED_INTERVALS)
                          or problem.intervals)
    limits.check_demand(problem)
    started_s = time.perf_counter()
    grids: list[int] = []
    coarser: Solution | None = None
    while True:
        grids.append(problem.intervals)
        usable = warm_start if warm_start is not None and same_shape(problem, warm_start) else None
        verbosity.say(f"method {method.NAME}: {problem.intervals} intervals"
                      + (f" (grid {len(grids)})" if len(grids) > 1 else ""))
        grid_started_s = time.perf_counter()
        try:
            result = _solve_with_fallback(method, problem, usable)
        except LocalInfeasibilityError as error:
            raise _explain_infeasibility(problem, error) from None
        verbosity.say(f"method {result.method}: {result.stats.return_status}, {result.stats.iterations} iterations, "
                      f"{result.stats.solve_time_s:.3f} s; verifying on a grid 10 times finer")
        verification = with_grid_error(problem, result, verify(problem, result, tolerance=problem.tolerance),
                                       coarser=coarser)
        grid_s = time.perf_counter() - grid_started_s
        metrics = verification.metrics
        error_rel = max(metrics["data_error_rel"], metrics["energy_error_rel"],
                        np.nan_to_num(metrics["grid_error_rel"]))
        verbosity.say(f"verification: {'passed' if verification.passed else 'failed'}, data_error_rel "
                      f"{metrics['data_error_rel']:.2g}, energy_error_rel {metrics['energy_error_rel']:.2g}, "
                      f"grid_error_rel {metrics['grid_error_rel']:.2g} (tolerance {problem.tolerance:g})")
        unbounded_once = np.isnan(metrics["grid_error_rel"]) and coarser is None
        if not problem.refine or (error_rel <= problem.tolerance and not unbounded_once):
            break
        finer = replace(problem, intervals=2 * problem.intervals)
        stop = _budget_stop(finer, method, time.perf_counter() - started_s, grid_s)
        if stop is not None:
            why = (f"with a discretization error of {error_rel:.3g} > tolerance {problem.tolerance:g}"
                   if error_rel > problem.tolerance else f"without a second grid ({result.method} bounds no grid error)")
            verification = replace(verification, warnings=verification.warnings + (
                f"solver.intervals: auto stopped at {problem.intervals} intervals {why}: {stop}",))
            break
        problem, coarser = finer, result
    result = replace(result, stats=replace(result.stats, grids=tuple(grids)),
                     decoding=decoding_orders(problem, result))
    return verified(result, verification)


def _budget_stop(finer: Problem, method: ModuleType, elapsed_s: float, last_grid_s: float) -> str | None:
    """Why ``auto`` solves no ``finer`` grid (the most intervals, memory, time), or None if it may."""
    if finer.intervals > MAX_REFINED_INTERVALS:
        return f"{finer.intervals} intervals are more than auto uses ({MAX_REFINED_INTERVALS})"
    estimate = SPECS[method.NAME].memory
    estimated = None if estimate is None else estimate(finer)
    allowed, _ = memory.budget(finer)
    if estimated is not None and allowed is not None and estimated[0] > allowed:
        return (f"{finer.intervals} intervals would need an estimated {memory.format_bytes(estimated[0])}, more "
                f"than the memory budget of {memory.format_bytes(allowed)}")
    expected_s = elapsed_s + NEXT_GRID_TIME_FACTOR * last_grid_s
    if expected_s > finer.time_limit_s:
        return (f"{finer.intervals} intervals would end after about {expected_s:.3g} s, beyond solver.time_limit "
                f"({finer.time_limit_s:g} s)")
    return None


def network_capacity(problem: Problem) -> limits.NetworkCapacity:
    """The largest common scale of all data loads that stays feasible.

    At fixed speeds without relaying and thrust bounds it is exact in closed form
    (:func:`aerocomm_cli.limits.fixed_speed_load_scale`). With one moving node among static
    ones the position-domain form maximizes it, globally with free speeds too; otherwise the
    transcription maximizes it, globally at fixed speeds and locally with free speeds.

    Raises
    ------
    ScenarioError
        If no node has data to scale.
    SolverError
        If Ipopt fails on a maximization.
    """
    position, transcription = METHODS["position"], METHODS["transcription"]
    if not any(node.data_bits > 0 for node in problem.nodes):
        raise ScenarioError("nodes", "no node has data, so there is no load to scale")
    fixed_scale, guess = limits.fixed_speed_load_scale(problem), None
    one_mover = position.unsuitable(problem) is None
    if fixed_scale is None and one_mover:
        fixed_scale = position.load_scale(problem.at_cruise_speeds())
    if fixed_scale is None:
        fixed_scale, guess = transcription.fixed_speed_load_scale(problem)
    if all(node.fixed_speed for node in problem.nodes):
        return limits.NetworkCapacity(fixed_scale, fixed_scale, True)
    if one_mover:
        return limits.NetworkCapacity(max(position.load_scale(problem), fixed_scale), fixed_scale, True)
    free_scale = transcription.free_speed_load_scale(problem, guess)
    return limits.NetworkCapacity(max(free_scale, fixed_scale), fixed_scale, False)


def _explain_infeasibility(problem: Problem, error: LocalInfeasibilityError) -> AerocommError:
    """A locally infeasible solve, explained by the network's capacity (demand against limit).

    Where the limit is only a local optimum (free speeds, thrust bounds) the message says
    it is not a proof.
    """
    try:
        capacity = network_capacity(problem)
    except (LocalInfeasibilityError, ScenarioError):
        return InfeasibleError(
            "no feasible trajectory was found even for smaller loads (Ipopt: locally infeasible, not a proof): "
            "the speed and thrust bounds may not allow flying the paths in the horizon"
        )
    free = any(not node.fixed_speed for node in problem.nodes)
    scale = capacity.variable_speed_scale if free else capacity.fixed_speed_scale
    if scale >= 1.0:
        return SolverError(f"{error} although the loads are within the network's capacity ({scale:.4g} times them)")
    how = "with the scenario's speed ranges" if free else "at the scenario's fixed speeds"
    if any(node.thrust_bounded for node in problem.nodes):
        how += " and thrust bounds"
    proof = " (a local optimum of a non-convex problem: not a proof)" if free else ""
    horizon = format_duration(problem.horizon_s)
    if len(problem.nodes) == 1:
        node = problem.nodes[0]
        return InfeasibleError(
            f"{node.id} must offload {format_data(node.data_bits)} but {how} at most "
            f"{format_data(scale * node.data_bits)} can be offloaded in {horizon}{proof}"
        )
    loads = ", ".join(
        f"{node.id} {format_data(node.data_bits)} -> {format_data(scale * node.data_bits)}" for node in problem.nodes
    )
    return InfeasibleError(
        f"the network must offload more than it can: {how} at most {scale:.4g} times the given loads can be "
        f"offloaded in {horizon} ({loads}){proof}"
    )


def solve_scenario(scenario: Scenario, *, method: str | None = None, intervals: int | None = None,
                   warm_start: Solution | None = None) -> Solution:
    """Solve ``scenario`` and verify the result independently of the solver (:func:`solve`).

    Parameters
    ----------
    scenario
        From :func:`aerocomm_cli.scenario.sources.load`.
    method, intervals
        Override ``solver.method`` and ``solver.intervals`` (in the stored scenario text too).
    warm_start
        A solution of a scenario of the same shape (nodes, links, intervals) to start from.

    Returns
    -------
    Solution
        The plain record, with ``problem`` and ``scenario_yaml`` set.

    Raises
    ------
    ScenarioError, InfeasibleError, SolverError
        As :func:`aerocomm_cli.solve` documents them.
    """
    changes = {key: value for key, value in (("method", method), ("intervals", intervals)) if value is not None}
    if changes:
        scenario = with_solver_options(scenario, changes)
    problem = build_problem(scenario)
    solution = solve(problem, warm_start=warm_start)
    return replace(solution, problem=problem, scenario_yaml=scenario_yaml(scenario))
