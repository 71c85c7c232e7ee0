"""How far a solution's optimal energy is from its limit as the grid is refined: ``grid_error_rel``.

:func:`grid_error_rel` bounds it from the same method's optima on neighbouring grids, with the end
speeds of the limit (:func:`end_speed_limit`); :func:`with_grid_error` adds it to a verification,
with a warning where it exceeds the tolerance.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from aerocomm_cli.errors import AerocommError
from aerocomm_cli.methods import METHODS, SPECS
from aerocomm_cli.model import prices
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution
from aerocomm_cli.verification.verify import Verification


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


def grid_error_rel(problem: Problem, solution: Solution) -> float:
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
    the step is the last alone; NaN where two cannot be solved, and for the methods whose spec has no ``grid_error`` (Ipopt).
    """
    if solution.method not in SPECS or not SPECS[solution.method].grid_error:
        return float("nan")
    method, intervals = METHODS[solution.method], problem.intervals
    start = solution if SPECS[solution.method].warm_start_any_grid else None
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
                    energies_J[cells] = method.solve(replace(limit_problem, intervals=cells),
                                                     warm_start=start).total_J + kinetic_J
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


def with_grid_error(problem: Problem, result: Solution, verification: Verification,
                    tolerance: float | None = None, coarser: Solution | None = None) -> Verification:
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
