"""Feasibility limits for the ``capacity`` command: how much data a mission can offload.

One node: the exact limits of :mod:`aerocomm_cli.limits` (greedy in the position
domain), with the scenario's speed range and at cruise speed; with thrust bounds the
variable-speed limit is a local maximum of the transcription. Networks: the largest
factor by which every load can be scaled (:func:`network_capacity`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from aerocomm_cli.errors import InfeasibleError, LocalInfeasibilityError, ScenarioError
from aerocomm_cli.limits import NetworkCapacity, mission_max_data_bits
from aerocomm_cli.methods import METHODS
from aerocomm_cli.model.problem import NodeSpec, Problem
from aerocomm_cli.pipeline import network_capacity

__all__ = ["NetworkCapacity", "NodeCapacity", "capacity_summary", "network_capacity", "network_capacity_summary",
           "node_capacity", "single_node_capacity"]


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


def node_capacity(problem: Problem, node: NodeSpec) -> NodeCapacity:
    """Both limits of one node (variable speed and fixed cruise speed).

    Without thrust bounds both are exact, for the mission (the grid is refined until
    they converge). Thrust bounds limit the speeds a node can hold and how fast it
    changes speed, which the greedy fill does not see: the variable-speed limit then
    comes from maximizing the load with the transcription (a local optimum).

    Raises
    ------
    InfeasibleError
        With thrust bounds, if no trajectory within them was found (not a proof).
    """
    variable_bits = mission_max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
    cruise_mps = node.cruise_speed_mps(problem.horizon_s)
    fixed_bits = mission_max_data_bits(problem, node, cruise_mps, cruise_mps)
    full_power_J = node.max_power_W * problem.horizon_s
    certified = True
    if node.thrust_bounded and not node.fixed_speed:
        reference = replace(problem, nodes=(replace(node, data_bits=fixed_bits),))
        try:
            transcription = METHODS["transcription"]  # casadi: imported only here
            variable_bits, certified = transcription.free_speed_load_scale(reference) * fixed_bits, False
        except LocalInfeasibilityError:
            raise InfeasibleError(
                f"{node.id}: no trajectory within thrust {node.thrust_min_N:g}..{node.thrust_max_N:g} N was found "
                "that flies the path in the horizon (Ipopt: locally infeasible, not a proof)"
            ) from None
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
    """The ``capacity --json`` mapping of one node."""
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


def network_capacity_summary(limits: NetworkCapacity) -> dict[str, object]:
    """The ``capacity --json`` mapping of a network."""
    return {
        "network": {
            "variable_speed_scale": limits.variable_speed_scale,
            "fixed_speed_scale": limits.fixed_speed_scale,
            "variable_speed_certified_global": limits.variable_speed_certified_global,
            "fixed_speed_certified_global": True,
        }
    }
