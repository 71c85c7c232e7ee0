"""Exact feasibility limits, in closed form: no NLP, so every method can use them.

**One node.** At its limit a node transmits at full power all the time, so the
question is only how to spend the horizon along the path. In the position domain
(cells of equal length ``dq``, slowness per cell) the data is ``sum_k tau_k R_k``
with ``R_k`` the full-power rate in cell k and ``tau_k`` the time spent there: a
linear program in the cell times with one coupling constraint ``sum_k tau_k = T``
and bounds ``dq/v_max <= tau_k <= dq/v_min``. Its exact solution is greedy (a
fractional knapsack): fly everywhere at ``v_max``, then spend the time left
slowing down in the cells with the best channel.

**Nodes at fixed speeds on the access point's band.** With the trajectories fixed
and no relaying, what a set S of nodes can deliver together is bounded by the face
of the capacity region for S at full power, summed over the intervals::

    sum_{n in S} D_n  <=  f(S) = sum_k dt B log2(1 + sum_{n in S} eta_nk P_max,n / sigma^2)

The full-power regions of the intervals are polymatroids and so is their sum, so
these 2^N - 1 inequalities (with the buffers, ``D_n <= M_n``) are not only
necessary but sufficient: they decide feasibility exactly, and the largest common
scale of the loads is ``min_S f(S) / D(S)``. They are enumerated, for at most
:data:`MAX_JOINT_NODES` nodes; above, each node is checked alone and the method's
solve tells the rest.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.core.polymatroid import subset_masks
from aerocomm_cli.core.waterfill import band_powers_W
from aerocomm_cli.errors import InfeasibleError, ScenarioError
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import NodeSpec, Problem
from aerocomm_cli.core.units import distinct_digits, format_data, format_duration, format_speed

_CELLS_PER_CHUNK = 2**21
"""Subsets times intervals evaluated at once: bounds the memory of :data:`MAX_JOINT_NODES` fixed-speed nodes."""
_JOINT_CELL_BUDGET = 2**27
"""Subsets times intervals a mission's joint limit may be refined to (about a second)."""
_MISSION_CONVERGED_REL = 1e-6
_MISSION_MAX_CELLS = 2**21
"""The mission's own limit: the grid is doubled until the limit changes by less than this, or up to so many cells."""
_RELATIVE_SLACK = 1e-12
"""Demand may exceed a limit by this fraction (rounding) and still count as feasible."""
MAX_JOINT_NODES = 16
"""The most nodes whose joint limits are computed: every subset is enumerated, ``2^N - 1`` of
them at every interval (1.3 s for 16 nodes at 400 intervals, doubling with every node)."""


@dataclass(frozen=True)
class NetworkCapacity:
    """A network's feasibility limit: the largest factor by which every data load can be scaled.

    Attributes
    ----------
    variable_speed_scale : float
        With the scenario's speed ranges [-] (a local optimum if any speed is free).
    fixed_speed_scale : float
        With every node at its cruise speed [-].
    variable_speed_certified_global : bool
        Whether the first is a proven limit (the second always is: fixed speeds make
        the problem convex).
    """

    variable_speed_scale: float
    fixed_speed_scale: float
    variable_speed_certified_global: bool


def full_power_rate_bps(problem: Problem, node: NodeSpec, distance_m: np.ndarray) -> np.ndarray:
    """What ``node`` sends at full power to the access points it links to [bit/s], at ``distance_m`` [m]
    along its path: with several, its power splits over their bands by water-filling."""
    gain = problem.access_gains(node, distance_m)
    if len(gain) == 0:
        return np.zeros(np.shape(distance_m))
    power_W = band_powers_W(np.inf, problem.noise_power_W / gain, node.max_power_W)
    return np.sum(physics.shannon_rate_bps(power_W, gain, problem.noise_power_W, problem.bandwidth_Hz), axis=0)


def max_data_bits(problem: Problem, node: NodeSpec, speed_min_mps: float, speed_max_mps: float) -> tuple[float, np.ndarray]:
    """The most data [bit] ``node`` can offload within the horizon, alone on the access points' bands.

    Parameters
    ----------
    problem, node
        Radio, horizon and the node's path, power and final speed.
    speed_min_mps, speed_max_mps
        Speed range to plan with [m/s]; equal values mean a fixed speed (ignored for a static node).

    Returns
    -------
    bits, cell_times_s
        The limit [bit], and the optimal time spent in each of the problem's
        ``intervals`` cells [s].
    """
    cells = problem.intervals
    full_power_bps = full_power_rate_bps(problem, node, node.cell_midpoints_m(cells))
    if node.static or speed_min_mps == speed_max_mps:  # the trajectory is given: equal times
        times_s = np.full(cells, problem.horizon_s / cells)
        return float(np.sum(times_s * full_power_bps)), times_s
    cell_length_m = node.path_length_m / cells
    shortest_s = np.full(cells, cell_length_m / speed_max_mps)
    longest_s = np.full(cells, min(cell_length_m / speed_min_mps if speed_min_mps > 0 else np.inf, problem.horizon_s))
    if node.final_speed_mps is not None:  # the last cell is flown at the final speed
        shortest_s[-1] = longest_s[-1] = cell_length_m / node.final_speed_mps
    times_s = shortest_s.copy()
    spare_s = problem.horizon_s - float(np.sum(shortest_s))
    best_first = np.argsort(-full_power_bps, kind="stable")
    room_s = (longest_s - shortest_s)[best_first]
    taken_before_s = np.concatenate(([0.0], np.cumsum(room_s)[:-1]))
    times_s[best_first] += np.clip(spare_s - taken_before_s, 0.0, room_s)
    return float(np.sum(times_s * full_power_bps)), times_s


def _refined(problem: Problem, compute: Callable[[Problem], Any], largest_cells: int = _MISSION_MAX_CELLS) -> Any:
    """``compute`` on the problem's grid doubled until its result converges (to 1e-6), or up
    to ``largest_cells`` intervals: a limit of the mission itself, not of the grid.

    On a coarse grid (a long mission) the cells average the channel's peak away.
    """
    cells = problem.intervals
    value = np.asarray(compute(problem), dtype=float)
    while 2 * cells <= largest_cells:
        cells *= 2
        finer = np.asarray(compute(replace(problem, intervals=cells)), dtype=float)
        converged = np.all(np.abs(finer - value) <= _MISSION_CONVERGED_REL * np.abs(finer))
        value = finer
        if converged:
            break
    return value


def mission_max_data_bits(problem: Problem, node: NodeSpec, speed_min_mps: float, speed_max_mps: float) -> float:
    """The limit of :func:`max_data_bits` [bit] for the mission, not the problem's grid (:func:`_refined`)."""
    return float(_refined(problem, lambda on: max_data_bits(on, node, speed_min_mps, speed_max_mps)[0]))


def mission_joint_limits_bits(problem: Problem, nodes: Sequence[NodeSpec]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`joint_limits_bits` for the mission, not the problem's grid (refined as far as memory allows)."""
    largest = max(problem.intervals, min(_MISSION_MAX_CELLS, _JOINT_CELL_BUDGET // (2 ** len(nodes))))
    return subset_masks(len(nodes)), _refined(problem, lambda on: joint_limits_bits(on, nodes)[1], largest)


def _sends_only_to_access_points(problem: Problem, node: NodeSpec) -> bool:
    """True if every link out of ``node`` ends at an access point: then what it can send alone
    bounds its data, whatever the other nodes do."""
    return all(problem.is_access_point(receiver) for _, receiver in problem.outgoing(node.id))


def _jointly_bounded(problem: Problem) -> list[NodeSpec]:
    """The fixed-speed nodes that share the one access point's band and send nowhere else:
    their capacity-region faces at full power bound what they deliver together; none
    when they are more than :data:`MAX_JOINT_NODES` (their subsets are not enumerated)."""
    if len(problem.access_points) != 1:
        return []
    nodes = [node for node in problem.nodes if node.fixed_speed and _sends_only_to_access_points(problem, node)]
    return nodes if len(nodes) <= MAX_JOINT_NODES else []


def _holds(problem: Problem) -> bool:
    """Do the loads fit the problem's grid: each node alone, and the fixed-speed nodes together?"""
    for node in problem.nodes:
        if not _sends_only_to_access_points(problem, node):
            continue
        if node.data_bits > max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)[0] * (
                1 + _RELATIVE_SLACK):
            return False
    fixed = _jointly_bounded(problem)
    if len(fixed) < 2:
        return True
    masks, limit_bits = joint_limits_bits(problem, fixed)
    return bool(np.all(masks @ np.array([node.data_bits for node in fixed]) <= limit_bits * (1 + _RELATIVE_SLACK)))


def intervals_to_hold(problem: Problem, largest: int = _MISSION_MAX_CELLS) -> int | None:
    """The fewest intervals (``problem.intervals`` doubled, at most ``largest``) on which the loads fit
    (:func:`_holds`); None if even ``largest`` is not enough."""
    cells = problem.intervals
    while not _holds(replace(problem, intervals=cells)):
        if 2 * cells > largest:
            return None
        cells *= 2
    return cells


def joint_limits_bits(problem: Problem, nodes: Sequence[NodeSpec]) -> tuple[np.ndarray, np.ndarray]:
    """What every subset of ``nodes`` can deliver together at cruise speed on the AP's band.

    Parameters
    ----------
    problem
        Radio, horizon and grid (one interval per cell of each path).
    nodes
        Nodes flying their paths at constant speed.

    Returns
    -------
    masks : ndarray of bool, (2^N - 1) x N
        The subsets, as in :func:`aerocomm_cli.core.polymatroid.subset_masks`.
    bits : ndarray, 2^N - 1
        ``f(S)``: the most data [bit] the subset can deliver together (module docstring).
    """
    K = problem.intervals
    dt_s = problem.horizon_s / K
    (access_point,) = problem.access_point_ids
    max_power_W = np.array([[node.max_power_W] for node in nodes])
    full_power_snr = (midpoint_gains(problem, [(node.id, access_point) for node in nodes]) * max_power_W
                      / problem.noise_power_W)  # N x K
    masks = subset_masks(len(nodes))
    weights = masks.astype(float)
    step = max(1, _CELLS_PER_CHUNK // len(masks))  # (subsets x intervals) arrays stay small
    bits = np.zeros(len(masks))
    for first in range(0, K, step):
        bits += dt_s * physics.capacity_bps(weights @ full_power_snr[:, first:first + step],
                                            problem.bandwidth_Hz).sum(axis=1)
    return masks, bits


def fixed_speed_load_scale(problem: Problem, *, mission: bool = True) -> float | None:
    """The largest factor by which every load can be scaled with every node at cruise speed [-].

    Exact (module docstring) with one access point, without relaying and thrust bounds, for at most
    :data:`MAX_JOINT_NODES` nodes; None otherwise, where only an NLP can tell. Infinite if no node has
    data. ``mission``: of the mission (the grid refined until it converges), else of the problem's grid.
    """
    if (problem.relaying or len(problem.access_points) != 1 or any(node.thrust_bounded for node in problem.nodes)
            or len(problem.nodes) > MAX_JOINT_NODES):
        return None
    demand_bits = np.array([node.data_bits for node in problem.nodes])
    masks, limit_bits = (mission_joint_limits_bits if mission else joint_limits_bits)(problem, problem.nodes)
    subset_demand_bits = masks @ demand_bits
    loaded = subset_demand_bits > 0
    buffers = np.array([node.buffer_bits for node in problem.nodes])
    return float(min(np.min(limit_bits[loaded] / subset_demand_bits[loaded], initial=np.inf),
                     np.min(buffers[demand_bits > 0] / demand_bits[demand_bits > 0], initial=np.inf)))


def check_demand(problem: Problem) -> None:
    """Raise :class:`InfeasibleError` if the loads exceed what the mission can offload, provably.

    A node that sends only to access points can offload at most its solo limit with its
    own speed range, in any network; with one access point, every set of such nodes at
    fixed speeds is bounded by its face of the capacity region (exact when every node
    flies a fixed speed without relaying; for at most :data:`MAX_JOINT_NODES` such nodes,
    above only each node alone). A node that may send to another node can hand
    its data on, so it is not checked. The message
    gives the demand and the limit, both of the mission (the grid refined until they
    converge).

    Raises
    ------
    InfeasibleError
        If the mission cannot hold the loads.
    ScenarioError
        At ``solver.intervals``, if the mission holds them but the problem's grid does not.
    """
    horizon = format_duration(problem.horizon_s)
    for node in problem.nodes:
        if not _sends_only_to_access_points(problem, node):
            continue
        grid_bits, _ = max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
        if node.data_bits <= grid_bits * (1 + _RELATIVE_SLACK):
            continue
        mission_bits = mission_max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
        digits = distinct_digits(node.data_bits, max(mission_bits, grid_bits))
        if node.data_bits <= mission_bits * (1 + _RELATIVE_SLACK):
            raise _grid_too_coarse(problem, f"{node.id}'s {format_data(node.data_bits, digits)}",
                                   format_data(mission_bits, digits), format_data(grid_bits, digits))
        if node.static:
            how = "from where it stands"
        elif node.fixed_speed:
            how = f"at a fixed {format_speed(node.speed_min_mps)}"
        else:
            how = f"with speeds {format_speed(node.speed_min_mps)}..{format_speed(node.speed_max_mps)}"
        raise InfeasibleError(
            f"{node.id} must offload {format_data(node.data_bits, digits)} but {how} at most "
            f"{format_data(mission_bits, digits)} can be offloaded in {horizon} "
            f"(short by {format_data(node.data_bits - mission_bits, digits)})",
            demand_bits=node.data_bits, limit_bits=mission_bits,
        )
    fixed = _jointly_bounded(problem)
    if len(fixed) < 2:
        return
    masks, grid_bits = joint_limits_bits(problem, fixed)
    demand_bits = masks @ np.array([node.data_bits for node in fixed])
    if np.all(demand_bits <= grid_bits * (1 + _RELATIVE_SLACK)):
        return
    _, mission_bits = mission_joint_limits_bits(problem, fixed)
    excess = (demand_bits - mission_bits * (1 + _RELATIVE_SLACK)) / np.maximum(demand_bits, 1.0)
    worst = int(np.argmax(excess))
    fits_mission = excess[worst] <= 0
    if fits_mission:  # name the subset the grid fails worst
        worst = int(np.argmax(demand_bits - grid_bits))
    ids = " and ".join(node.id for node, chosen in zip(fixed, masks[worst], strict=True) if chosen)
    if fits_mission:
        raise _grid_too_coarse(problem, f"the {format_data(demand_bits[worst])} of {ids}",
                               format_data(mission_bits[worst]), format_data(grid_bits[worst]))
    raise InfeasibleError(
        f"{ids} must offload {format_data(demand_bits[worst])} together but at their fixed speeds on the "
        f"access point's band at most {format_data(mission_bits[worst])} can be offloaded in {horizon} "
        f"(short by {format_data(demand_bits[worst] - mission_bits[worst])})",
        demand_bits=float(demand_bits[worst]), limit_bits=float(mission_bits[worst]),
    )


def _grid_too_coarse(problem: Problem, demand: str, mission: str, grid: str) -> ScenarioError:
    needed = intervals_to_hold(problem)
    advice = f"use at least {needed} intervals" if needed else f"more than {_MISSION_MAX_CELLS} intervals would be needed"
    return ScenarioError(
        "solver.intervals",
        f"{demand} fit in the mission (at most {mission}) but not on {problem.intervals} intervals (at most "
        f"{grid}): {advice}, or solver.intervals: auto",
    )
