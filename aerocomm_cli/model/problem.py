"""Scenario -> Problem: the optimal control problem in SI numbers.

A :class:`Problem` says *what* is to be solved (geometry, bounds, radio, loads);
the methods in :mod:`aerocomm_cli.methods` say *how*.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aerocomm_cli.core import geometry, physics
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.core.gain_map import GainMap, read_gain_map
from aerocomm_cli.model.channel import Channel, channel_of
from aerocomm_cli.model.node import NodeSpec, Rotor
from aerocomm_cli.scenario import (
    AUTO_INTERVALS,
    CRUISE,
    FIRST_AUTO_INTERVALS,
    CirclePath,
    DragPhysical,
    Node,
    Scenario,
    SegmentPath,
    WaypointsPath,
)
from aerocomm_cli.core.units import KMH_PER_MPS, distinct_decimals, distinct_significant_digits, format_data, format_speed

_PATH_TOLERANCE = 1e-9
_FIXED_SPEED_TOLERANCE = 1e-6
"""A fixed speed must fly its path in the horizon to this relative precision (a speed typed to 7
significant digits); the node then flies the exact cruise speed."""


@dataclass(frozen=True)
class Problem:
    """The paper's optimal control problem, every number in SI.

    Attributes
    ----------
    name : str
    horizon_s : float
        ``T`` [s].
    noise_power_W, bandwidth_Hz : float
        Radio: ``sigma^2`` [W] and ``B`` [Hz] of every receiver.
    channel : Channel
        The gain of every link as a function of where its ends are (:mod:`aerocomm_cli.model.channel`).
    access_points : tuple[tuple[str, Point], ...]
        Id and ``(x, y, z)`` [m] of every access point; data counts as delivered when it
        reaches any of them.
    nodes : tuple[NodeSpec, ...]
    links : tuple[tuple[str, str], ...]
        Every (source id, receiver id) pair that may carry data; a receiver is a node or an AP.
    method : str
        Requested method (``auto`` lets :func:`aerocomm_cli.pipeline.choose` decide).
    intervals : int
        The grid to solve on (with ``refine``, the first).
    max_iterations : int
    tolerance : float
        Largest verified discretization error (relative) a result may have.
    refine : bool
        ``solver.intervals: auto``: double ``intervals`` until the verified discretization error is below
        ``tolerance``, within the memory budget and ``time_limit_s``.
    time_limit_s : float
        ``solver.time_limit`` [s]: ``refine`` solves no grid that would end later than this after the first began.
    ipopt_tolerance : float
    multistart : int
    subset_constraints : str
        ``all``, ``lazy`` or ``auto``.
    memory_limit_bytes : float or None
        ``solver.memory_limit`` [byte]: the largest estimated peak memory a solve may need
        (:mod:`aerocomm_cli.methods.memory`); None: the machine's available memory.
    gain_maps : tuple[tuple[tuple[str, str], GainMap], ...]
        Links whose gain comes from a :class:`~aerocomm_cli.core.gain_map.GainMap` (a radio map, or
        a correction of the model), with the map; every other link has the model's gain.
    """

    name: str
    horizon_s: float
    noise_power_W: float
    bandwidth_Hz: float
    channel: Channel
    access_points: tuple[tuple[str, geometry.Point], ...]
    nodes: tuple[NodeSpec, ...]
    links: tuple[tuple[str, str], ...]
    method: str
    intervals: int
    max_iterations: int
    tolerance: float
    refine: bool = False
    time_limit_s: float = 60.0
    ipopt_tolerance: float = 1e-9
    multistart: int = 1
    subset_constraints: str = "auto"
    memory_limit_bytes: float | None = None
    gain_maps: tuple[tuple[tuple[str, str], GainMap], ...] = ()

    @property
    def access_point_ids(self) -> tuple[str, ...]:
        return tuple(ap_id for ap_id, _ in self.access_points)

    def is_access_point(self, receiver: str) -> bool:
        return receiver in self.access_point_ids

    @property
    def relaying(self) -> bool:
        """True if some link ends at a node (decode-and-forward relaying)."""
        return any(not self.is_access_point(receiver) for _, receiver in self.links)

    @property
    def receivers(self) -> tuple[str, ...]:
        """Ids of everything that receives on some link: access points first, then nodes, in order."""
        ends = {receiver for _, receiver in self.links}
        return tuple(r for r in self.access_point_ids if r in ends) + tuple(n.id for n in self.nodes if n.id in ends)

    def incoming(self, receiver: str) -> tuple[tuple[str, str], ...]:
        """The links into ``receiver``, in link order."""
        return tuple(link for link in self.links if link[1] == receiver)

    def outgoing(self, source: str) -> tuple[tuple[str, str], ...]:
        """The links out of ``source``, in link order."""
        return tuple(link for link in self.links if link[0] == source)

    def node(self, node_id: str) -> NodeSpec:
        return next(node for node in self.nodes if node.id == node_id)

    @property
    def moving_nodes(self) -> tuple[NodeSpec, ...]:
        return tuple(node for node in self.nodes if not node.static)

    def receiver_coordinates(self, receiver: str, distance_m: Any = 0.0) -> tuple[Any, Any, Any]:
        """``(x, y, z)`` [m] of an access point, or of node ``receiver`` after ``distance_m`` [m]."""
        for ap_id, point in self.access_points:
            if ap_id == receiver:
                return geometry.Static(point).coordinates(distance_m)
        return self.node(receiver).coordinates(distance_m)

    def link_gain(self, source: str, receiver: str, source_distance_m: Any, receiver_distance_m: Any = 0.0) -> Any:
        """Channel gain of link ``source -> receiver`` [-] with both at the given distances along their paths [m]:
        :meth:`Channel.gain <aerocomm_cli.model.channel.Channel.gain>` of the two ends' positions.

        ``receiver_distance_m`` is ignored for an access point (and a static node). A link with a
        gain map (:attr:`gain_maps`) has the map's gain, evaluated where its moving end is.
        """
        sender = self.node(source)
        source_xyz = sender.coordinates(source_distance_m)
        receiver_xyz = self.receiver_coordinates(receiver, receiver_distance_m)
        gain = self.channel.gain(source_xyz, receiver_xyz)
        gain_map = dict(self.gain_maps).get((source, receiver))
        if gain_map is None:
            return gain
        squared = geometry.squared_distance_m2(source_xyz, receiver_xyz)
        if sender.static and not self.is_access_point(receiver) and not self.node(receiver).static:
            along_m = geometry.base_distance_m(self.node(receiver).path, receiver_distance_m)
            return gain_map.gain(gain, squared, along_m + 0.0 * source_distance_m, receiver_xyz)
        along_m = geometry.base_distance_m(sender.path, source_distance_m)
        return gain_map.gain(gain, squared, along_m + 0.0 * receiver_distance_m, source_xyz)

    def access_gains(self, node: NodeSpec, distance_m: Any) -> np.ndarray:
        """Gains of ``node``'s links to access points [-], one row per such link, at ``distance_m`` [m]."""
        return np.array([np.broadcast_to(self.link_gain(node.id, receiver, distance_m), np.shape(distance_m))
                         for _, receiver in self.outgoing(node.id) if self.is_access_point(receiver)])

    def at_cruise_speeds(self) -> Problem:
        """The same problem with every flying node at the one constant speed that flies its path
        in the horizon (and so ending at it)."""
        return replace(self, nodes=tuple(node if node.static else _fly_cruise_speed(node, self.horizon_s)
                                         for node in self.nodes))

    def without_relaying(self) -> Problem | None:
        """The same problem with only the links to access points, or None if a node with data
        would then have no link to any access point."""
        direct = tuple(link for link in self.links if self.is_access_point(link[1]))
        if any(node.data_bits > 0 and not any(link[0] == node.id for link in direct) for node in self.nodes):
            return None
        return replace(self, links=direct)


def build_problem(scenario: Scenario) -> Problem:
    """Resolve defaults, paths and links, and check that every path can be flown.

    Raises
    ------
    ScenarioError
        If a node's path cannot be flown in the horizon within its speed limits (or a
        fixed speed does not fly it in the horizon), a fixed speed's drag lies outside
        the node's thrust bounds, a node with data has no route to an access point, or
        a node comes to zero distance of one of its link partners (infinite gain).
    """
    access_points = tuple((ap.id, tuple(ap.position)) for ap in scenario.access_point_list())
    nodes = tuple(_node_spec(node, scenario.horizon, access_points[0][1]) for node in scenario.nodes)
    for node in nodes:
        _check_path(node, scenario.horizon)
    # A fixed speed is the cruise speed exactly (they agree to 1e-9 by the check above),
    # so every method flies the path to its end.
    nodes = tuple(_fly_cruise_speed(node, scenario.horizon) if node.fixed_speed and not node.static else node
                  for node in nodes)
    for node in nodes:
        _check_thrust(node)
    links = _links(scenario, nodes, tuple(ap_id for ap_id, _ in access_points))
    auto = scenario.solver.intervals == AUTO_INTERVALS
    problem = Problem(
        name=scenario.name,
        horizon_s=scenario.horizon,
        noise_power_W=scenario.radio.noise_power,
        bandwidth_Hz=scenario.radio.bandwidth,
        channel=channel_of(scenario.radio),
        access_points=access_points,
        nodes=nodes,
        links=links,
        method=scenario.solver.method,
        intervals=FIRST_AUTO_INTERVALS if auto else scenario.solver.intervals,
        max_iterations=scenario.solver.max_iterations,
        tolerance=scenario.solver.tolerance,
        refine=auto,
        time_limit_s=scenario.solver.time_limit,
        ipopt_tolerance=scenario.solver.ipopt_tolerance,
        multistart=scenario.solver.multistart,
        subset_constraints=scenario.solver.subset_constraints,
        memory_limit_bytes=scenario.solver.memory_limit,
    )
    _check_routes(problem, explicit=scenario.links is not None)
    _check_separation(problem)
    if scenario.radio.gain_map is not None:
        problem = replace(problem, gain_maps=_gain_maps(scenario.radio.gain_map, problem.links))
    return problem


def _gain_maps(path: str, links: tuple[tuple[str, str], ...]) -> tuple[tuple[tuple[str, str], GainMap], ...]:
    """The maps of ``radio.gain_map`` by link: a map without a link name applies to every link."""
    maps = read_gain_map(path)
    names = {f"{source}->{receiver}": (source, receiver) for source, receiver in links}
    unknown = [name for name in maps if name is not None and name not in names]
    if unknown:
        raise ScenarioError("radio.gain_map", f"the gain map's link {unknown[0]!r} is not a link of the scenario "
                            f"(links: {', '.join(names)})")
    every = maps.get(None)
    chosen = ((link, maps.get(name, every)) for name, link in names.items())
    return tuple((link, gain_map) for link, gain_map in chosen if gain_map is not None)


def _node_spec(node: Node, horizon_s: float, default_center: geometry.Point) -> NodeSpec:
    if node.position is not None:
        return NodeSpec(id=node.id, path=geometry.Static(tuple(node.position)), speed_min_mps=0.0, speed_max_mps=0.0,
                        initial_speed_mps=0.0, data_bits=node.data, buffer_bits=node.buffer, mass_kg=0.0,
                        max_power_W=node.max_power, parasitic_drag=0.0, induced_drag=0.0)
    cruise = node.speed == CRUISE
    if cruise and node.path is None and node.initial_speed is None:
        raise ScenarioError(f"nodes.{node.id}.speed", "speed cruise is the speed that flies the path in the horizon: "
                            "give the node a path (or an initial_speed, which sets the default path's length)")
    initial_speed = node.start_speed
    path = _path(node, horizon_s, initial_speed, default_center)
    speed_min_mps, speed_max_mps = (path.length_m / horizon_s,) * 2 if cruise else (node.speed.min, node.speed.max)
    if cruise and initial_speed is not None and not abs(initial_speed - speed_min_mps) <= (
            _FIXED_SPEED_TOLERANCE * speed_min_mps):
        raise ScenarioError(f"nodes.{node.id}.initial_speed",
                            f"{format_speed(initial_speed)} differs from the cruise speed "
                            f"{format_speed(speed_min_mps)} ({speed_min_mps:.10g} m/s)")
    initial_speed = speed_min_mps if cruise else initial_speed
    rotor = None
    if node.rotor is not None:  # no drag coefficients, and no kinetic term: its weight is in its induced power
        parasitic = induced = 0.0
        rotor = Rotor(node.rotor.profile_power, node.rotor.induced_power, node.rotor.tip_speed,
                      node.rotor.induced_velocity, node.rotor.fuselage_drag_ratio, node.rotor.air_density,
                      node.rotor.solidity, node.rotor.disc_area)
    elif isinstance(node.drag, DragPhysical):
        drag = node.drag
        parasitic = physics.parasitic_drag_coefficient(drag.air_density, drag.zero_lift_drag, drag.wing_area)
        induced = physics.induced_drag_coefficient(
            node.mass, drag.air_density, drag.wing_area, drag.oswald_efficiency, drag.aspect_ratio
        )
    else:
        parasitic, induced = node.drag.parasitic, node.drag.induced
    final = {"free": None, "initial": initial_speed}.get(node.final_speed, node.final_speed)  # type: ignore[arg-type]
    return NodeSpec(
        id=node.id,
        path=path,
        speed_min_mps=speed_min_mps,
        speed_max_mps=speed_max_mps,
        initial_speed_mps=initial_speed,
        final_speed_mps=final,
        data_bits=node.data,
        buffer_bits=node.buffer,
        mass_kg=0.0 if rotor is not None else node.mass,
        max_power_W=node.max_power,
        parasitic_drag=parasitic,
        induced_drag=induced,
        thrust_min_N=node.thrust.min if node.thrust else -np.inf,
        thrust_max_N=node.thrust.max if node.thrust else np.inf,
        rotor=rotor,
    )


def _path(node: Node, horizon_s: float, initial_speed_mps: float, center: geometry.Point) -> geometry.Path:
    """The node's path; the along-track forms run parallel to x at y = lateral, z = altitude."""
    spec = node.path
    if isinstance(spec, CirclePath):
        circle = spec.circle
        return geometry.Circle(tuple(circle.center), circle.radius, circle.altitude, circle.start_angle,
                               circle.turns, 1 if circle.direction == "ccw" else -1)
    if isinstance(spec, SegmentPath):
        return geometry.Polyline((tuple(spec.from_), tuple(spec.to)))
    if isinstance(spec, WaypointsPath):
        return geometry.Polyline(tuple(tuple(point) for point in spec.waypoints))
    if spec is None:  # symmetric about the (first) AP, horizon * initial speed long
        half_length = 0.5 * horizon_s * initial_speed_mps
        start, end = center[0] - half_length, center[0] + half_length
    else:
        start, end = spec.start, spec.end
    lateral = node.lateral or 0.0
    return geometry.Polyline(((start, lateral, node.altitude), (end, lateral, node.altitude)))


def _links(scenario: Scenario, nodes: tuple[NodeSpec, ...], access_point_ids: tuple[str, ...]
           ) -> tuple[tuple[str, str], ...]:
    """The links in one canonical order: by source node, then receiver (APs first, then nodes)."""
    receivers = access_point_ids + tuple(node.id for node in nodes)
    if scenario.links is not None:
        chosen = {tuple(link) for link in scenario.links}
    elif scenario.relaying:
        chosen = {(node.id, receiver) for node in nodes for receiver in receivers if receiver != node.id}
    else:
        chosen = {(node.id, ap_id) for node in nodes for ap_id in access_point_ids}
    return tuple((node.id, receiver) for node in nodes for receiver in receivers if (node.id, receiver) in chosen)


def _check_routes(problem: Problem, explicit: bool) -> None:
    """Every node with data must reach an access point over the links."""
    reaches = set(problem.access_point_ids)
    grew = True
    while grew:
        grew = False
        for source, receiver in problem.links:
            if receiver in reaches and source not in reaches:
                reaches.add(source)
                grew = True
    for node in problem.nodes:
        if node.data_bits > 0 and node.id not in reaches:
            raise ScenarioError(
                "links" if explicit else f"nodes.{node.id}",
                f"node {node.id!r} has {format_data(node.data_bits)} of data but no route to an access point",
            )


_SEPARATION_TOLERANCE_M = 1e-6
"""Two link partners closer than this [m] have an infinite channel gain."""

_SEPARATION_SAMPLES = 20_001
"""Instants at which fixed trajectories are compared (and every path's vertices)."""
_SEPARATION_PAIRS_AT_ONCE = 64
"""Pairs of given trajectories compared at once by the separation check (arrays pairs x samples x 3)."""


def _check_separation(problem: Problem) -> None:
    """No link's ends may come to zero distance: the gain would be infinite.

    Two given trajectories (static or at fixed speeds) are compared instant by instant;
    where a node may vary its speed, anywhere on its path can be reached at some instant,
    so its whole path is compared with the other's.
    """
    flown: dict[str, np.ndarray] = {}  # positions on the time grid of a given trajectory, per node or AP
    closest: dict[frozenset, float] = {}  # per pair of ends: both directions of a link are one check

    def positions(end: str) -> np.ndarray:
        if end not in flown:
            if problem.is_access_point(end):
                flown[end] = geometry.points(geometry.Static(dict(problem.access_points)[end]), 0.0 * times_s)
            else:
                node = problem.node(end)
                flown[end] = geometry.points(node.path, node.cruise_speed_mps(problem.horizon_s) * times_s)
        return flown[end]

    def given(end: str) -> bool:
        return problem.is_access_point(end) or problem.node(end).fixed_speed

    pairs = list(dict.fromkeys(frozenset(link) for link in problem.links if all(map(given, link))))
    times_s = _separation_times(problem) if pairs else None
    for begin in range(0, len(pairs), _SEPARATION_PAIRS_AT_ONCE):
        chunk = [tuple(pair) for pair in pairs[begin:begin + _SEPARATION_PAIRS_AT_ONCE]]
        distances = geometry.closest_approach_in_time_m(np.stack([positions(a) for a, _ in chunk]),
                                                        np.stack([positions(b) for _, b in chunk]))
        closest.update(zip(map(frozenset, chunk), np.atleast_1d(distances), strict=True))
    for source, receiver in problem.links:
        first = problem.node(source)
        other = None if problem.is_access_point(receiver) else problem.node(receiver)
        partner = geometry.Static(dict(problem.access_points)[receiver]) if other is None else other.path
        if first.fixed_speed and (other is None or other.fixed_speed):
            distance = closest[frozenset((source, receiver))]
            when = "at some instant"
        else:
            distance = geometry.closest_approach_m(first.path.polyline(), partner.polyline())
            when = "where their paths meet (free to vary its speed, it may be there at any instant)"
        if distance < _SEPARATION_TOLERANCE_M:
            key = f"nodes.{source}.position" if first.static else f"nodes.{source}.path"
            raise ScenarioError(key, f"node {source!r} comes to zero distance of {receiver!r} {when}, "
                                     f"so the gain of link {source}->{receiver} would be infinite")


def _separation_times(problem: Problem) -> np.ndarray:
    """A fine time grid that contains every instant a fixed-speed node passes a vertex of its path [s]."""
    times = [np.linspace(0.0, problem.horizon_s, _SEPARATION_SAMPLES)]
    for node in problem.nodes:
        if isinstance(node.path, geometry.Polyline) and node.fixed_speed:
            vertex_m = np.concatenate(([0.0], np.cumsum(node.path.segment_lengths_m)))
            times.append(vertex_m / node.cruise_speed_mps(problem.horizon_s))
    times_s = np.sort(np.clip(np.concatenate(times), 0.0, problem.horizon_s))
    # np.unique would do, but loads numpy.ma (15 ms of a start-up that loads it for nothing else)
    return times_s[np.concatenate(([True], np.diff(times_s) > 0))]


def _fly_cruise_speed(node: NodeSpec, horizon_s: float) -> NodeSpec:
    cruise_mps = node.cruise_speed_mps(horizon_s)
    final = None if node.final_speed_mps is None else cruise_mps
    return replace(node, speed_min_mps=cruise_mps, speed_max_mps=cruise_mps, initial_speed_mps=cruise_mps,
                   final_speed_mps=final)


def _check_thrust(node: NodeSpec) -> None:
    """At a fixed speed the thrust is the drag, so it must lie within the bounds."""
    if not (node.fixed_speed and node.thrust_bounded) or node.static:
        return
    drag_N = float(physics.drag_force_N(node.speed_min_mps, node.parasitic_drag, node.induced_drag))
    if not node.thrust_min_N <= drag_N <= node.thrust_max_N:
        raise ScenarioError(
            f"nodes.{node.id}.thrust",
            f"at a fixed {node.speed_min_mps * KMH_PER_MPS:g} km/h the drag is {drag_N:.3f} N, "
            f"outside thrust {node.thrust_min_N:g}..{node.thrust_max_N:g} N"
        )


def _trimmed(value: float, decimals: int) -> str:
    """``value`` to ``decimals`` decimals without trailing zeros: ``20.00`` -> ``20``."""
    return f"{value:.{decimals}f}".rstrip("0").rstrip(".")


def _check_path(node: NodeSpec, horizon_s: float) -> None:
    if node.static:
        return
    length_km = node.path_length_m / 1e3
    minutes = horizon_s / 60
    if node.fixed_speed:
        if node.speed_min_mps == 0:
            raise ScenarioError(f"nodes.{node.id}.speed", "a fixed speed of 0 never flies the path: give a rotary "
                                "node that hovers a speed range {min: 0 m/s, max: ...}")
        flown_s, cruise_mps = node.path_length_m / node.speed_min_mps, node.path_length_m / horizon_s
        if not abs(flown_s - horizon_s) <= _FIXED_SPEED_TOLERANCE * horizon_s:
            time_digits = distinct_significant_digits(flown_s / 60, minutes, least=6)
            given_kmh, cruise_kmh = node.speed_min_mps * KMH_PER_MPS, cruise_mps * KMH_PER_MPS
            speed_digits = distinct_significant_digits(given_kmh, cruise_kmh)
            raise ScenarioError(
                f"nodes.{node.id}.speed",
                f"at a fixed {given_kmh:.{speed_digits}g} km/h the {length_km:.6g} km path takes "
                f"{flown_s / 60:.{time_digits}g} min, not the {minutes:.{time_digits}g} min horizon: the speed "
                f"that flies it in the horizon is {cruise_kmh:.{speed_digits}g} km/h ({cruise_mps:.10g} m/s; "
                "speed: cruise names it)"
            )
        if node.final_speed_mps is not None and node.final_speed_mps != node.speed_min_mps:
            raise ScenarioError(f"nodes.{node.id}.final_speed",
                                f"{format_speed(node.final_speed_mps)} differs from the fixed speed "
                                f"{format_speed(node.speed_min_mps)}")
        return
    if node.final_speed_mps == 0:  # final_speed: initial after initial_speed 0
        raise ScenarioError(f"nodes.{node.id}.final_speed", "the last interval is flown at the final speed, which "
                            "is 0 m/s here (initial_speed 0): expected a positive speed, or free")
    if node.final_speed_mps is not None and not (
            node.speed_min_mps * (1 - 1e-12) <= node.final_speed_mps <= node.speed_max_mps * (1 + 1e-12)):
        raise ScenarioError(f"nodes.{node.id}.final_speed",
                            f"{format_speed(node.final_speed_mps)} is outside speed "
                            f"{format_speed(node.speed_min_mps)}..{format_speed(node.speed_max_mps)}")
    shortest_s = node.path_length_m / node.speed_max_mps
    longest_s = node.longest_time_s(node.path_length_m)  # inf for a rotor that may hover
    if shortest_s > horizon_s * (1 + _PATH_TOLERANCE):
        decimals = distinct_decimals(shortest_s / 60, minutes)
        raise ScenarioError(
            f"nodes.{node.id}.path",
            f"the {length_km:.3f} km path takes at least {shortest_s / 60:.{decimals}f} min at "
            f"{node.speed_max_mps * KMH_PER_MPS:g} km/h, longer than the {_trimmed(minutes, decimals)} min horizon"
        )
    if longest_s < horizon_s * (1 - _PATH_TOLERANCE):
        decimals = distinct_decimals(longest_s / 60, minutes)
        raise ScenarioError(
            f"nodes.{node.id}.path",
            f"the {length_km:.3f} km path takes at most {longest_s / 60:.{decimals}f} min at "
            f"{node.speed_min_mps * KMH_PER_MPS:g} km/h, shorter than the {_trimmed(minutes, decimals)} min horizon"
            + (" (fixed-wing nodes cannot hover)" if node.rotor is None else "")
        )
