"""Scenario -> Problem: the optimal control problem in SI numbers.

A :class:`Problem` says *what* is to be solved (geometry, bounds, radio, loads);
the methods in :mod:`aerocomm_cli.methods` say *how*.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aerocomm_cli import physics
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario import ACCESS_POINT, DragPhysical, Node, Scenario
from aerocomm_cli.units import KMH_PER_MPS

_PATH_TOLERANCE = 1e-9


@dataclass(frozen=True)
class NodeSpec:
    """One UAV in SI units.

    Attributes
    ----------
    id : str
    altitude_m, lateral_m : float
        Fixed altitude ``a_n`` and lateral offset ``delta_n`` [m].
    path_start_m, path_end_m : float
        Along-track positions at t = 0 and t = T [m].
    speed_min_mps, speed_max_mps, initial_speed_mps : float
        Speed bounds and the fixed initial speed ``v(0)`` [m/s].
    data_bits, buffer_bits : float
        Initial load ``D_n`` and buffer capacity ``M`` [bit].
    mass_kg : float
    max_power_W : float
    parasitic_drag : float
        ``C1`` [kg/m].
    induced_drag : float
        ``C2`` [kg m^3/s^4].
    thrust_min_N, thrust_max_N : float
        Bounds on the propulsion force [N]; infinite when the scenario sets none.
    """

    id: str
    altitude_m: float
    lateral_m: float
    path_start_m: float
    path_end_m: float
    speed_min_mps: float
    speed_max_mps: float
    initial_speed_mps: float
    data_bits: float
    buffer_bits: float
    mass_kg: float
    max_power_W: float
    parasitic_drag: float
    induced_drag: float
    thrust_min_N: float = -np.inf
    thrust_max_N: float = np.inf

    @property
    def thrust_bounded(self) -> bool:
        return bool(np.isfinite(self.thrust_min_N) or np.isfinite(self.thrust_max_N))

    @property
    def fixed_speed(self) -> bool:
        return self.speed_min_mps == self.speed_max_mps

    @property
    def path_length_m(self) -> float:
        return abs(self.path_end_m - self.path_start_m)

    @property
    def direction(self) -> float:
        """``zeta``: +1 if the node flies towards increasing along-track position, else -1."""
        return 1.0 if self.path_end_m >= self.path_start_m else -1.0

    def cell_midpoints_m(self, cells: int) -> np.ndarray:
        """Along-track midpoints of ``cells`` equal cells of the path [m]."""
        fractions = (np.arange(cells) + 0.5) / cells
        return self.path_start_m + (self.path_end_m - self.path_start_m) * fractions

    def drag_power_W(self, speed_mps: Any) -> Any:
        """``v Omega(v)`` [W] at speed ``speed_mps`` [m/s] (:func:`physics.drag_power_W`)."""
        return physics.drag_power_W(speed_mps, self.parasitic_drag, self.induced_drag)

    def thrust_N(self, speed_mps: Any, previous_speed_mps: Any, duration_s: Any) -> Any:
        """The force balance over an interval [N] (:func:`physics.thrust_N`)."""
        return physics.thrust_N(speed_mps, previous_speed_mps, duration_s, self.mass_kg, self.parasitic_drag,
                                self.induced_drag)

    def cruise_speed_mps(self, horizon_s: float) -> float:
        """The one constant speed that flies the path in ``horizon_s`` [s] [m/s]; a fixed speed is this one."""
        return self.path_length_m / horizon_s

    def cruise_propulsion_J(self, horizon_s: float) -> float:
        """Propulsion energy of flying the whole path at cruise speed [J]."""
        return horizon_s * float(self.drag_power_W(self.cruise_speed_mps(horizon_s)))


@dataclass(frozen=True)
class Problem:
    """The paper's optimal control problem, every number in SI.

    Attributes
    ----------
    name : str
    horizon_s : float
        ``T`` [s].
    noise_power_W, bandwidth_Hz, antenna_gain, path_loss_exponent : float
        Radio: ``sigma^2`` [W], ``B`` [Hz], ``G`` [-], ``alpha`` [-].
    access_point_m : tuple[float, float, float]
        AP position (along-track, lateral, altitude) [m].
    nodes : tuple[NodeSpec, ...]
    relaying : bool
    method : str
        Requested method (``auto`` lets :func:`aerocomm_cli.methods.choose` decide).
    intervals : int
    max_iterations : int
    tolerance : float
        Largest verified discretization error (relative) a result may have.
    refine : bool
        Double ``intervals`` until the verified discretization error is below ``tolerance``.
    ipopt_tolerance : float
    multistart : int
    subset_constraints : str
        ``all``, ``lazy`` or ``auto``.
    """

    name: str
    horizon_s: float
    noise_power_W: float
    bandwidth_Hz: float
    antenna_gain: float
    path_loss_exponent: float
    access_point_m: tuple[float, float, float]
    nodes: tuple[NodeSpec, ...]
    relaying: bool
    method: str
    intervals: int
    max_iterations: int
    tolerance: float
    refine: bool = False
    ipopt_tolerance: float = 1e-9
    multistart: int = 1
    subset_constraints: str = "auto"

    @property
    def receivers(self) -> tuple[str, ...]:
        """Receiver ids: the access point (``AP``), then every node if relaying is allowed."""
        return (ACCESS_POINT,) + (tuple(node.id for node in self.nodes) if self.relaying else ())

    @property
    def links(self) -> tuple[tuple[str, str], ...]:
        """Every (source id, receiver id) pair that may carry data."""
        return tuple(
            (node.id, receiver) for node in self.nodes for receiver in self.receivers if receiver != node.id
        )

    def node(self, node_id: str) -> NodeSpec:
        return next(node for node in self.nodes if node.id == node_id)

    def link_gain(self, source: NodeSpec, receiver: str, source_along_m: Any, receiver_along_m: Any = 0.0) -> Any:
        """Channel gain of link ``source -> receiver`` [-] at the given along-track positions [m].

        ``receiver`` is :data:`ACCESS_POINT` (then ``receiver_along_m`` is ignored) or a node id.
        """
        if receiver == ACCESS_POINT:
            return self.gain_to_access_point(source, source_along_m)
        other = self.node(receiver)
        squared = physics.squared_distance_m2(
            source_along_m - receiver_along_m, source.lateral_m - other.lateral_m, source.altitude_m - other.altitude_m
        )
        return physics.channel_gain(squared, self.antenna_gain, self.path_loss_exponent)

    def gain_to_access_point(self, node: NodeSpec, along_m: Any) -> Any:
        """Channel gain from ``node`` at along-track position ``along_m`` [m] to the AP [-]."""
        ap_along, ap_lateral, ap_altitude = self.access_point_m
        squared = physics.squared_distance_m2(along_m - ap_along, node.lateral_m - ap_lateral, node.altitude_m - ap_altitude)
        return physics.channel_gain(squared, self.antenna_gain, self.path_loss_exponent)

    def rate_to_access_point_bps(self, node: NodeSpec, along_m: Any, power_W: Any) -> Any:
        """Single-link capacity from ``node`` at ``along_m`` [m] with ``power_W`` [W] [bit/s]."""
        gain = self.gain_to_access_point(node, along_m)
        return physics.shannon_rate_bps(power_W, gain, self.noise_power_W, self.bandwidth_Hz)


def build_problem(scenario: Scenario) -> Problem:
    """Resolve defaults and derived quantities, and check that every path can be flown.

    Raises
    ------
    ScenarioError
        If a node's path cannot be flown in the horizon within its speed limits, or
        a fixed speed's drag lies outside the node's thrust bounds.
    """
    ap_along_m = scenario.access_point.position[0]
    nodes = tuple(_node_spec(node, scenario.horizon, ap_along_m) for node in scenario.nodes)
    for node in nodes:
        _check_path(node, scenario.horizon)
    # A fixed speed is the cruise speed exactly (they agree to 1e-6 by the check above),
    # so every method flies the path to its end.
    nodes = tuple(_fly_cruise_speed(node, scenario.horizon) if node.fixed_speed else node for node in nodes)
    for node in nodes:
        _check_thrust(node)
    return Problem(
        name=scenario.name,
        horizon_s=scenario.horizon,
        noise_power_W=scenario.radio.noise_power,
        bandwidth_Hz=scenario.radio.bandwidth,
        antenna_gain=scenario.radio.antenna_gain,
        path_loss_exponent=scenario.radio.path_loss_exponent,
        access_point_m=tuple(scenario.access_point.position),
        nodes=nodes,
        relaying=scenario.relaying,
        method=scenario.solver.method,
        intervals=scenario.solver.intervals,
        max_iterations=scenario.solver.max_iterations,
        tolerance=scenario.solver.tolerance,
        refine=scenario.solver.refine,
        ipopt_tolerance=scenario.solver.ipopt_tolerance,
        multistart=scenario.solver.multistart,
        subset_constraints=scenario.solver.subset_constraints,
    )


def _node_spec(node: Node, horizon_s: float, ap_along_m: float) -> NodeSpec:
    initial_speed = node.start_speed
    if node.path is None:  # symmetric about the AP, horizon * initial speed long
        half_length = 0.5 * horizon_s * initial_speed
        start, end = ap_along_m - half_length, ap_along_m + half_length
    else:
        start, end = node.path.start, node.path.end
    if isinstance(node.drag, DragPhysical):
        drag = node.drag
        parasitic = physics.parasitic_drag_coefficient(drag.air_density, drag.zero_lift_drag, drag.wing_area)
        induced = physics.induced_drag_coefficient(
            node.mass, drag.air_density, drag.wing_area, drag.oswald_efficiency, drag.aspect_ratio
        )
    else:
        parasitic, induced = node.drag.parasitic, node.drag.induced
    return NodeSpec(
        id=node.id,
        altitude_m=node.altitude,
        lateral_m=node.lateral,
        path_start_m=start,
        path_end_m=end,
        speed_min_mps=node.speed.min,
        speed_max_mps=node.speed.max,
        initial_speed_mps=initial_speed,
        data_bits=node.data,
        buffer_bits=node.buffer,
        mass_kg=node.mass,
        max_power_W=node.max_power,
        parasitic_drag=parasitic,
        induced_drag=induced,
        thrust_min_N=node.thrust.min if node.thrust else -np.inf,
        thrust_max_N=node.thrust.max if node.thrust else np.inf,
    )


def _fly_cruise_speed(node: NodeSpec, horizon_s: float) -> NodeSpec:
    cruise_mps = node.cruise_speed_mps(horizon_s)
    return replace(node, speed_min_mps=cruise_mps, speed_max_mps=cruise_mps, initial_speed_mps=cruise_mps)


def _check_thrust(node: NodeSpec) -> None:
    """At a fixed speed the thrust is the drag, so it must lie within the bounds."""
    if not (node.fixed_speed and node.thrust_bounded):
        return
    drag_N = float(physics.drag_force_N(node.speed_min_mps, node.parasitic_drag, node.induced_drag))
    if not node.thrust_min_N <= drag_N <= node.thrust_max_N:
        raise ScenarioError(
            f"nodes.{node.id}.thrust",
            f"at a fixed {node.speed_min_mps * KMH_PER_MPS:g} km/h the drag is {drag_N:.3f} N, "
            f"outside thrust {node.thrust_min_N:g}..{node.thrust_max_N:g} N"
        )


def _check_path(node: NodeSpec, horizon_s: float) -> None:
    length_km = node.path_length_m / 1e3
    minutes = horizon_s / 60
    shortest_s = node.path_length_m / node.speed_max_mps
    longest_s = node.path_length_m / node.speed_min_mps
    if node.fixed_speed and not np.isclose(shortest_s, horizon_s, rtol=1e-6, atol=0):
        raise ScenarioError(
            f"nodes.{node.id}.path",
            f"the path is {length_km:.3f} km but at a fixed {node.speed_min_mps * KMH_PER_MPS:g} km/h "
            f"the node flies {node.speed_min_mps * horizon_s / 1e3:.3f} km in {minutes:g} min"
        )
    if shortest_s > horizon_s * (1 + _PATH_TOLERANCE):
        raise ScenarioError(
            f"nodes.{node.id}.path",
            f"the {length_km:.3f} km path takes at least {shortest_s / 60:.2f} min at "
            f"{node.speed_max_mps * KMH_PER_MPS:g} km/h, longer than the {minutes:g} min horizon"
        )
    if longest_s < horizon_s * (1 - _PATH_TOLERANCE):
        raise ScenarioError(
            f"nodes.{node.id}.path",
            f"the {length_km:.3f} km path takes at most {longest_s / 60:.2f} min at "
            f"{node.speed_min_mps * KMH_PER_MPS:g} km/h, shorter than the {minutes:g} min horizon "
            "(fixed-wing nodes cannot hover)"
        )
