"""Solution methods behind one small interface, and the automatic choice.

Each method is a module with ``NAME``, ``unsuitable(problem) -> str | None``
(why it cannot solve a problem) and ``solve(problem, warm_start=None) -> Solution``;
``warm_start`` is an earlier solution of a problem of the same shape (a neighbouring
sweep point), used as the initial guess where the method has one.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from dataclasses import replace
from importlib import import_module
from types import ModuleType

import numpy as np

from aerocomm_cli import limits
from aerocomm_cli.methods import memory
from aerocomm_cli.model import prices, solution
from aerocomm_cli.core import verbosity
from aerocomm_cli.verification import verify
from aerocomm_cli.errors import AerocommError, InfeasibleError, LocalInfeasibilityError, ScenarioError, SolverError
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.core.units import format_data, format_duration


class _Methods(Mapping[str, ModuleType]):
    """Method modules by name, each imported on first use: ``position``, ``transcription`` and
    ``ferry`` need casadi or scipy, which a command that never runs them should not load."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self._names = names

    def __getitem__(self, name: str) -> ModuleType:
        if name not in self._names:
            raise KeyError(name)
        return import_module(f"{__name__}.{name}")

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        return f"METHODS{self._names}"


METHODS: Mapping[str, ModuleType] = _Methods(
    ("waterfill", "dual", "mac", "ferry", "network", "position", "transcription"))
"""Every method, by name, in the order ``auto`` prefers them (modules imported on first use)."""

MAX_REFINED_INTERVALS = 25_600
"""``solver.intervals: auto`` doubles the grid no further than this many intervals."""

NEXT_GRID_TIME_FACTOR = 2.0
"""How much longer than the last grid ``auto`` expects the next, twice as fine, to take (at least:
every method's cost grows at least linearly in the intervals)."""


FALLBACKS = {"mac": "transcription", "network": "transcription", "ferry": "position"}
"""Where ``auto`` chose a structured method that fails, the general method that solves the same
problem: a safety net for ``mac``'s price search and ``network``'s Ipopt (neither is known to fail
where the other succeeds), and ``ferry`` cannot prove infeasibility (``position``'s Ipopt reports it)."""


def _solve_with_fallback(method: ModuleType, problem: Problem, warm_start) -> solution.Solution:
    """``method.solve``, or with ``auto`` its general twin where it fails (:data:`FALLBACKS`); each
    refused before it builds anything if it would need more memory than the budget (:mod:`aerocomm_cli.methods.memory`)."""
    memory.check(problem, method)
    if method.NAME in FALLBACKS and problem.method == "auto":
        try:
            return method.solve(problem, warm_start=warm_start)
        except SolverError as error:
            fallback = METHODS[FALLBACKS[method.NAME]]
            if fallback.unsuitable(problem) is not None:  # e.g. too many transmitters for transcription
                raise
            verbosity.say(f"{method.NAME} failed ({error}); solving by {fallback.NAME}")
            memory.check(problem, fallback)
            return fallback.solve(problem, warm_start=warm_start)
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


def solve(problem: Problem, warm_start: solution.Solution | None = None) -> solution.Solution:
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
    coarser: solution.Solution | None = None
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
        verification = with_grid_error(problem, result, verify.verify(problem, result, tolerance=problem.tolerance),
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
                     decoding=solution.decoding_orders(problem, result))
    return verify.verified(result, verification)


def _budget_stop(finer: Problem, method: ModuleType, elapsed_s: float, last_grid_s: float) -> str | None:
    """Why ``auto`` solves no ``finer`` grid (the most intervals, memory, time), or None if it may."""
    if finer.intervals > MAX_REFINED_INTERVALS:
        return f"{finer.intervals} intervals are more than auto uses ({MAX_REFINED_INTERVALS})"
    estimated = memory.estimate(finer, method)
    allowed, _ = memory.budget(finer)
    if estimated is not None and allowed is not None and estimated[0] > allowed:
        return (f"{finer.intervals} intervals would need an estimated {memory.format_bytes(estimated[0])}, more "
                f"than the memory budget of {memory.format_bytes(allowed)}")
    expected_s = elapsed_s + NEXT_GRID_TIME_FACTOR * last_grid_s
    if expected_s > finer.time_limit_s:
        return (f"{finer.intervals} intervals would end after about {expected_s:.3g} s, beyond solver.time_limit "
                f"({finer.time_limit_s:g} s)")
    return None


GRID_ERROR_METHODS = ("waterfill", "dual", "mac", "ferry")
"""Methods cheap enough that every solve is repeated on other grids to bound its grid error
(``transcription`` and ``position`` run Ipopt: skipped, and ``grid_error_rel`` is NaN)."""


def end_speed_limit(problem: Problem) -> tuple[Problem, float] | None:
    """The same cells with each end speed a decision of its own, as in the grid's limit; None where
    no node has a speed range (the grid then takes the end speeds as the limit does).

    Without thrust bounds a speed change costs only its kinetic energy, so in the continuous problem
    the speed may jump at ``T``: to the slowest speed of the range with ``final_speed: free`` (the
    whole credit ``m/2 (v(0)^2 - v_min^2)``), to the given speed otherwise, whatever speed the path
    ends at. On the grid ``v(T)`` is the last cell's speed, so the last cell is flown at the given
    end speed, or with ``free`` pays for the credit in its time and drag. In the problem returned each
    such node is massless and every cell is free: its kinetic steps telescope to ``m/2 (v_K^2 - v(0)^2)``,
    and without thrust bounds the mass enters nothing else; the kinetic term at the end speed of the
    limit is the constant returned with it.

    Returns
    -------
    (Problem, float) or None
        The problem, and the energy [J] to add to its optimum: over the nodes made massless, the sum of
        ``m/2 (v_end^2 - v(0)^2)``.
    """
    nodes, kinetic_J, changed = [], 0.0, False
    for node in problem.nodes:
        if node.fixed_speed or node.thrust_bounded:
            nodes.append(node)
            continue
        end_mps = node.speed_min_mps if node.final_speed_mps is None else node.final_speed_mps
        kinetic_J += 0.5 * node.mass_kg * (end_mps**2 - node.initial_speed_mps**2)
        nodes.append(replace(node, mass_kg=0.0, final_speed_mps=None))
        changed = True
    return (replace(problem, nodes=tuple(nodes)), kinetic_J) if changed else None


BOUND_FLOOR_REL = 1e-6
"""The least relative grid error :func:`grid_error_rel` claims: the precision of the solves it compares
(``ferry`` stops at a duality gap of 1e-8 of the energy, the loosest of the exact methods)."""


def grid_error_rel(problem: Problem, solution: solution.Solution) -> float:
    """A bound on how far the optimal energy is from its limit as the grid is refined, relative (NaN: not
    estimated).

    ``E(K)`` is the optimal energy [J] on the problem's ``K`` intervals, ``E*`` its limit, and ``F(k)``
    the optimal energy of the same method on ``k`` intervals with the end speeds of the limit
    (:func:`end_speed_limit`; ``F = E`` where every node flies a fixed speed)::

        step = max(|F(K) - F(2K)|, |F(K/2) - F(K)| / 4)
        grid_error_rel = (|E(K) - F(2K)| + 2 step) / |E(K)| + BOUND_FLOOR_REL

    The first term is computed, not estimated: ``E(K) - F(K)`` is what the last cell pays for the end
    speed, and ``F(2K)`` is ``F(K)`` a step nearer the limit. What the last cell pays falls as ``1/K``
    for a given end speed; with ``free`` as ``K^(-1/2)`` (its speed balances the kinetic credit against
    the drag of a cell of length ``dq``, ``v^4 ~ 2 C2 dq / m``) until that speed reaches the slowest
    of the range, then as ``1/K``: the difference ``E(K/2) - E(K)`` can be a small part of it (a third
    for the paper's node on 400 intervals, 1/400 at 78 MB). The second term bounds ``|F(2K) - E*|``.
    ``F`` has no end cell to pay for and converges at second order (the channel at the cells'
    midpoints): its last step is then three times the distance of ``F(2K)`` (once at first order), and
    a quarter of the step before predicts it. Where the grids barely resolve the channel ``F`` still
    oscillates, and two grids can agree by chance: the larger of the two, doubled, covers that (and
    the grids are the solution's and a finer one, since coarser ones agree by chance more often). By
    the triangle inequality the sum bounds ``|E(K) - E*|`` on grids that resolve the channel; on
    cells much longer than a path's closest approach to a receiver all three can agree by chance, and
    the data error of :func:`aerocomm_cli.verification.verify.verify` (on a grid ten times finer) fails the result.
    Where ``2K`` cannot be solved the grids are ``K/4, K/2, K``; without a solution on the coarsest,
    the step is the last alone; NaN where two cannot be solved, and for the Ipopt methods.
    """
    if solution.method not in GRID_ERROR_METHODS:
        return float("nan")
    method, intervals = METHODS[solution.method], problem.intervals
    limit = end_speed_limit(problem)
    limit_problem, kinetic_J = limit if limit is not None else (problem, 0.0)
    energies_J: dict[int, float | None] = {intervals: solution.total_J} if limit is None else {}

    def limit_energy_J(cells: int) -> float | None:
        """``F(cells)`` [J], or None where that grid cannot be solved."""
        if cells < 1:
            return None
        if cells not in energies_J:
            try:
                with prices.multipliers_only():  # only its energy is used
                    energies_J[cells] = method.solve(replace(limit_problem, intervals=cells)).total_J + kinetic_J
            except AerocommError:
                energies_J[cells] = None
        return energies_J[cells]

    energy_J = solution.total_J
    for finest in (2 * intervals, intervals):
        finest_J, middle_J = limit_energy_J(finest), limit_energy_J(finest // 2)
        if finest_J is None or middle_J is None:
            continue
        coarse_J = limit_energy_J(finest // 4)
        step_J = abs(middle_J - finest_J)
        if coarse_J is not None:
            step_J = max(step_J, abs(coarse_J - middle_J) / 4)
        bound_J = abs(energy_J - finest_J) + 2 * step_J + BOUND_FLOOR_REL * abs(energy_J)
        return bound_J / max(abs(energy_J), 1e-300)
    return float("nan")


def with_grid_error(problem: Problem, result: solution.Solution, verification: verify.Verification,
                    tolerance: float | None = None, coarser: solution.Solution | None = None) -> verify.Verification:
    """``verification`` with ``grid_error_rel`` (:func:`grid_error_rel`) among its metrics, and a warning
    where it exceeds ``tolerance`` (default: the problem's): a result on too coarse a grid is not wrong,
    only less accurate than asked. Where the method bounds no grid error and a solution on a coarser grid
    is given, ``grid_change_rel`` is the relative change of the optimal energy from it, warned the same way."""
    tolerance = problem.tolerance if tolerance is None else tolerance
    error = grid_error_rel(problem, result)
    metrics = {**verification.metrics, "grid_error_rel": error}
    warnings = verification.warnings
    if not np.isnan(error) and error > tolerance:
        warnings += (f"the optimum moves with the grid: grid_error_rel = {error:.3g} > tolerance "
                     f"{tolerance:g} (a bound from this grid and its neighbours, with the end speeds of the limit); "
                     "a finer grid (solver.intervals: auto, or more intervals) makes it smaller",)
    if np.isnan(error) and coarser is not None:
        change = abs(result.total_J - coarser.total_J) / max(abs(result.total_J), 1e-300)
        metrics["grid_change_rel"] = change
        if change > tolerance:
            warnings += (f"the optimum moved with the grid: {change:.3g} relative from {len(coarser.time_s) - 1} "
                         f"to {problem.intervals} intervals, > tolerance {tolerance:g} ({result.method} bounds "
                         "no grid error)",)
    return replace(verification, metrics=metrics, warnings=warnings)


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

