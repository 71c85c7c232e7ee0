"""Feasibility limits: the most data a node can offload within the horizon.

At the limit a node transmits at full power all the time, so the question is
only how to spend the horizon along the path. In the position domain (cells of
equal length ``dq``, slowness per cell) the data is ``sum_k tau_k R_k`` with
``R_k`` the full-power rate in cell k and ``tau_k`` the time spent there:
a linear program in the cell times with one coupling constraint
``sum_k tau_k = T`` and bounds ``dq/v_max <= tau_k <= dq/v_min``. Its exact
solution is greedy (a fractional knapsack): fly everywhere at ``v_max``, then
spend the time left slowing down in the cells with the best channel.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from aerocomm_cli.errors import AerocommError, InfeasibleError, ScenarioError, SolverError
from aerocomm_cli.problem import NodeSpec, Problem
from aerocomm_cli.units import format_data, format_duration, format_speed


@dataclass(frozen=True)
class NodeCapacity:
    """A node's feasibility limits.

    Attributes
    ----------
    node_id : str
    variable_speed_bits : float
        Most data [bit] with the scenario's speed range.
    fixed_speed_bits : float
        Most data [bit] at the one constant speed that flies the path in the
        horizon (the initial speed, for the default symmetric path).
    variable_speed_transmit_J, fixed_speed_transmit_J : float
        Transmit energy each limit uses [J].
    fixed_speed_mps : float
        That constant speed [m/s].
    variable_speed_certified_global : bool
        False with thrust bounds: that limit is then a local optimum of the transcription.
    """

    node_id: str
    variable_speed_bits: float
    fixed_speed_bits: float
    variable_speed_transmit_J: float
    fixed_speed_transmit_J: float
    fixed_speed_mps: float
    variable_speed_certified_global: bool = True

    @property
    def gain_percent(self) -> float:
        """How much more data a free speed profile allows [%]."""
        return 100.0 * (self.variable_speed_bits / self.fixed_speed_bits - 1.0)


def max_data_bits(problem: Problem, node: NodeSpec, speed_min_mps: float, speed_max_mps: float) -> tuple[float, np.ndarray]:
    """The most data [bit] ``node`` can offload within the horizon, alone on the AP's band.

    Parameters
    ----------
    problem, node
        Radio, horizon and the node's path and power.
    speed_min_mps, speed_max_mps
        Speed range to plan with [m/s]; equal values mean a fixed speed.

    Returns
    -------
    bits, cell_times_s
        The limit [bit], and the optimal time spent in each of the problem's
        ``intervals`` cells [s].
    """
    cells = problem.intervals
    cell_length_m = node.path_length_m / cells
    full_power_bps = problem.rate_to_access_point_bps(node, node.cell_midpoints_m(cells), node.max_power_W)
    shortest_s = cell_length_m / speed_max_mps
    longest_s = cell_length_m / speed_min_mps
    times_s = np.full(cells, shortest_s)
    spare_s = problem.horizon_s - cells * shortest_s
    best_first = np.argsort(-full_power_bps, kind="stable")
    room_s = np.full(cells, longest_s - shortest_s)
    taken_before_s = np.concatenate(([0.0], np.cumsum(room_s)[:-1]))
    times_s[best_first] += np.clip(spare_s - taken_before_s, 0.0, room_s)
    return float(np.sum(times_s * full_power_bps)), times_s


def node_capacity(problem: Problem, node: NodeSpec) -> NodeCapacity:
    """Both limits of one node (variable speed and fixed cruise speed).

    Without thrust bounds both are exact. Thrust bounds limit the speeds a node can hold
    and how fast it changes speed, which the greedy fill does not see: the variable-speed
    limit then comes from maximizing the load with the transcription (a local optimum).
    """
    variable_bits, _ = max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
    cruise_mps = node.path_length_m / problem.horizon_s
    fixed_bits, _ = max_data_bits(problem, node, cruise_mps, cruise_mps)
    full_power_J = node.max_power_W * problem.horizon_s
    certified = True
    if node.thrust_bounded and not node.fixed_speed:
        from aerocomm_cli.methods import transcription

        reference = replace(problem, nodes=(replace(node, data_bits=fixed_bits),))
        outcome = transcription.optimize(reference, free_speed=True, guess=transcription.cruise_guess(reference),
                                         maximize_load_scale=True)
        _require_optimal(outcome, "thrust-bounded capacity")
        variable_bits, certified = outcome.decisions.load_scale * fixed_bits, False
    return NodeCapacity(node.id, variable_bits, fixed_bits, full_power_J, full_power_J, cruise_mps, certified)


def single_node_capacity(problem: Problem) -> NodeCapacity:
    """The limits of a one-node scenario.

    Raises
    ------
    ScenarioError
        For networks: their limit is a scale factor of all loads, not a node's own.
    """
    if len(problem.nodes) != 1:
        raise ScenarioError(
            "nodes", f"capacity is computed for one-node scenarios; this one has {len(problem.nodes)} nodes"
        )
    return node_capacity(problem, problem.nodes[0])


def capacity_summary(limits: NodeCapacity) -> dict[str, object]:
    """The ``capacity --json`` mapping (DESIGN section 4)."""
    return {
        "nodes": {
            limits.node_id: {
                "variable_speed_bits": limits.variable_speed_bits,
                "fixed_speed_bits": limits.fixed_speed_bits,
                "variable_speed_transmit_J": limits.variable_speed_transmit_J,
                "fixed_speed_transmit_J": limits.fixed_speed_transmit_J,
                "fixed_speed_mps": limits.fixed_speed_mps,
                "gain_percent": limits.gain_percent,
                "certified_global": limits.variable_speed_certified_global,
            }
        }
    }


@dataclass(frozen=True)
class NetworkCapacity:
    """A network's feasibility limit: the largest factor by which every data load can be scaled.

    Attributes
    ----------
    variable_speed_scale : float
        With the scenario's speed ranges (a local optimum if any speed is free).
    fixed_speed_scale : float
        With every node at its cruise speed (convex: certified global).
    variable_speed_certified_global : bool
    """

    variable_speed_scale: float
    fixed_speed_scale: float
    variable_speed_certified_global: bool


def network_capacity(problem: Problem) -> NetworkCapacity:
    """The largest common scale of all data loads that stays feasible, by transcription.

    Raises
    ------
    ScenarioError
        If no node has data to scale.
    SolverError
        If Ipopt fails on the maximization.
    """
    from aerocomm_cli.methods import transcription

    if not any(node.data_bits > 0 for node in problem.nodes):
        raise ScenarioError("nodes", "no node has data, so there is no load to scale")
    fixed = transcription.optimize(
        problem, free_speed=False, guess=transcription.cruise_guess(problem), maximize_load_scale=True
    )
    _require_optimal(fixed, "fixed-speed")
    fixed_scale = fixed.decisions.load_scale
    if all(node.fixed_speed for node in problem.nodes):
        return NetworkCapacity(fixed_scale, fixed_scale, True)
    free = transcription.optimize(problem, free_speed=True, guess=fixed.decisions, maximize_load_scale=True)
    _require_optimal(free, "variable-speed")
    return NetworkCapacity(max(free.decisions.load_scale, fixed_scale), fixed_scale, False)


def network_capacity_summary(limits: NetworkCapacity) -> dict[str, object]:
    """The ``capacity --json`` mapping of a network (DESIGN section 4)."""
    return {
        "network": {
            "variable_speed_scale": limits.variable_speed_scale,
            "fixed_speed_scale": limits.fixed_speed_scale,
            "variable_speed_certified_global": limits.variable_speed_certified_global,
            "fixed_speed_certified_global": True,
        }
    }


def _require_optimal(outcome, what: str) -> None:
    if outcome.result.status != "optimal":
        raise SolverError(
            f"{what} network capacity: Ipopt stopped with {outcome.result.return_status} "
            f"after {outcome.result.iterations} iterations"
        )


def network_infeasibility(problem: Problem, error: AerocommError) -> AerocommError:
    """Explain a locally infeasible network solve: demand against the network's capacity."""
    try:
        limits = network_capacity(problem)
    except (SolverError, ScenarioError):
        return InfeasibleError(
            "no feasible trajectory was found even for smaller loads (Ipopt: locally infeasible): the speed and "
            "thrust bounds may not allow flying the paths in the horizon"
        )
    free = any(not node.fixed_speed for node in problem.nodes)
    scale = limits.variable_speed_scale if free else limits.fixed_speed_scale
    if scale >= 1.0:
        return SolverError(f"{error} although the loads are within the network's capacity ({scale:.4g} times them)")
    how = "with the scenario's speed ranges" if free else "at the scenario's fixed speeds"
    if any(node.thrust_bounded for node in problem.nodes):
        how += " and thrust bounds"
    if len(problem.nodes) == 1:
        node = problem.nodes[0]
        return InfeasibleError(
            f"{node.id} must offload {format_data(node.data_bits)} but {how} at most "
            f"{format_data(scale * node.data_bits)} can be offloaded in {format_duration(problem.horizon_s)}"
        )
    loads = ", ".join(
        f"{node.id} {format_data(node.data_bits)} -> {format_data(scale * node.data_bits)}" for node in problem.nodes
    )
    return InfeasibleError(
        f"the network must offload more than it can: {how} at most {scale:.4g} times the given loads can be "
        f"offloaded in {format_duration(problem.horizon_s)} ({loads})"
    )


def check_demand(problem: Problem) -> None:
    """Raise :class:`InfeasibleError` if a node must offload more than it can, alone.

    The message gives the demand and the limit for the node's actual speed range.
    Without relaying each node's solo limit bounds what it can offload in any
    network; with relaying another node may carry its data, so nothing is checked.
    """
    if problem.relaying:
        return
    for node in problem.nodes:
        limit_bits, _ = max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
        if node.data_bits > limit_bits * (1 + 1e-12):
            if node.fixed_speed:
                how = f"at a fixed {format_speed(node.speed_min_mps)}"
            else:
                how = f"with speeds {format_speed(node.speed_min_mps)}..{format_speed(node.speed_max_mps)}"
            raise InfeasibleError(
                f"{node.id} must offload {format_data(node.data_bits)} but {how} at most "
                f"{format_data(limit_bits)} can be offloaded in {format_duration(problem.horizon_s)} "
                f"(short by {format_data(node.data_bits - limit_bits)})"
            )
