"""The fly-hover-communicate baseline of Zeng, Xu and Zhang ("Energy minimization for wireless
communication with rotary-wing UAV", IEEE TWC 2019) on the optimum's grid (its definition is in
:mod:`aerocomm_cli.analysis.compare`): one rotary node Q flies its path at its maximum-range speed
and spends the rest of the horizon hovering at one stop per link that carries data, where the
transmitter of that link sends.

:func:`fly_hover_node` says whether the policy applies, :func:`fly_hover_plan` lays out its flight
and stops (:class:`FlyHoverPlan`, :class:`Stop`), and :func:`fly_hover_communicate` is its record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerocomm_cli.analysis.compare.records import PolicyResult
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.node import NodeSpec
from aerocomm_cli.model.problem import Problem

NAME = "fly-hover-communicate"


@dataclass(frozen=True)
class Stop:
    """Where Q hovers while one link carries its data.

    Attributes
    ----------
    transmitter, receiver : str
        The link: a static node and Q (a collection stop), or Q and an access point (the delivery stop).
    cell : int
        The grid cell of Q's path whose midpoint the stop is at (0 to K-1).
    distance_m : float
        That midpoint, along Q's path [m].
    data_bits : float
        ``D_i``: what the transmitter sends there [bit] (for the delivery stop, Q's own data and all it collects).
    gain : float
        ``eta_i``: the link's channel gain at the stop [-].
    rate_bps : float
        ``r_i = B log2(1 + eta_i P_max / sigma^2)``, the rate at ``max_power`` [bit/s].
    full_power_s : float
        ``t_i = D_i / r_i``, the time the stop needs at ``max_power`` [s].
    hover_s : float
        ``h_i = H t_i / sum t``, Q's hover there [s].
    power_W : float
        ``p_i``: the constant power that sends ``D_i`` in ``h_i`` [W], ``max_power`` where it cannot.
    delivered_bits : float
        What the transmitter sends there: ``D_i``, or ``D_i H / sum t`` where the stops need more than ``H`` [bit].
    """

    transmitter: str
    receiver: str
    cell: int
    distance_m: float
    data_bits: float
    gain: float
    rate_bps: float
    full_power_s: float
    hover_s: float
    power_W: float
    delivered_bits: float

    @property
    def transmit_J(self) -> float:
        """``p_i h_i`` [J]."""
        return self.power_W * self.hover_s


@dataclass(frozen=True)
class FlyHoverPlan:
    """Q's flight and stops under the policy.

    Attributes
    ----------
    node : str
        Q's id.
    speed_mps : float
        ``V_mr``, Q's maximum-range speed [m/s] (:meth:`aerocomm_cli.model.node.Rotor.max_range_speed_mps`).
    flight_s : float
        ``L / V_mr`` [s].
    hover_s : float
        ``H = T - L / V_mr`` [s] (negative where the path cannot be flown at ``V_mr`` in the horizon).
    stops : tuple[Stop, ...]
        In the order Q reaches them (by cell; the delivery stop last).
    propulsion_J : float
        ``L / V_mr P(V_mr) + H P(0)`` [J]; where ``H < 0``, ``T P(V_mr)``: what Q spends flying the horizon.
    """

    node: str
    speed_mps: float
    flight_s: float
    hover_s: float
    stops: tuple[Stop, ...]
    propulsion_J: float

    @property
    def flies_in_time(self) -> bool:
        return self.hover_s >= 0

    @property
    def full_power_s(self) -> float:
        """``sum t``: the hover every stop needs at ``max_power`` [s]."""
        return float(sum(stop.full_power_s for stop in self.stops))

    @property
    def feasible(self) -> bool:
        return self.flies_in_time and self.full_power_s <= self.hover_s


def fly_hover_node(problem: Problem) -> NodeSpec | None:
    """Q, where the policy applies: the one moving node, rotary, free to vary its speed from 0 (it may
    hover), every link from a static node to Q or from Q to an access point (and one of the latter);
    None otherwise."""
    moving = problem.moving_nodes
    if len(moving) != 1:
        return None
    (node,) = moving
    if node.rotor is None or node.fixed_speed or node.speed_min_mps != 0:
        return None
    for source, receiver in problem.links:
        collects = receiver == node.id and problem.node(source).static
        delivers = source == node.id and problem.is_access_point(receiver)
        if not (collects or delivers):
            return None
    if not any(source == node.id for source, _ in problem.links):
        return None
    return node


def fly_hover_plan(problem: Problem) -> FlyHoverPlan:
    """The policy's flight and stops on ``problem``'s grid (K cells of Q's path, gains at their
    midpoints as the methods take them); ``problem`` must be one it applies to (:func:`fly_hover_node`).

    Raises
    ------
    ValueError
        If it does not apply.
    """
    node = fly_hover_node(problem)
    if node is None:
        raise ValueError(f"{NAME} does not apply to {problem.name}")
    rotor = node.rotor
    assert rotor is not None
    speed_mps = rotor.max_range_speed_mps(node.speed_min_mps, node.speed_max_mps)
    flight_s = node.path_length_m / speed_mps
    hover_s = problem.horizon_s - flight_s
    if hover_s >= 0:
        propulsion_J = flight_s * float(rotor.power_W(speed_mps)) + hover_s * rotor.hover_power_W
    else:  # it flies the whole horizon at V_mr and does not reach the path's end
        propulsion_J = problem.horizon_s * float(rotor.power_W(speed_mps))
    midpoints_m = node.cell_midpoints_m(problem.intervals)

    # (link, cell, gain there, data) of every stop: one per sensor with data (where its gain to Q is
    # largest; the first such cell on a tie), then Q's delivery stop (where its best gain to an access
    # point is largest, at or after the last collection), on that link
    planned: list[tuple[tuple[str, str], int, float, float]] = []
    collections = [link for link in problem.links if link[1] == node.id and problem.node(link[0]).data_bits > 0]
    if collections:
        gains = midpoint_gains(problem, collections)
        for row, link in enumerate(collections):
            cell = int(np.argmax(gains[row]))
            planned.append((link, cell, float(gains[row, cell]), problem.node(link[0]).data_bits))
    delivered_bits = node.data_bits + sum(data for *_, data in planned)
    if delivered_bits > 0:
        first = max((cell for _, cell, *_ in planned), default=0)
        to_aps = [link for link in problem.outgoing(node.id) if problem.is_access_point(link[1])]
        gains = midpoint_gains(problem, to_aps)
        cell = first + int(np.argmax(gains[:, first:].max(axis=0)))
        row = int(np.argmax(gains[:, cell]))
        planned.append((to_aps[row], cell, float(gains[row, cell]), delivered_bits))
    planned.sort(key=lambda stop: stop[1])  # (stable: the delivery stop stays last in its cell)

    bandwidth_Hz, noise_W = problem.bandwidth_Hz, problem.noise_power_W
    rates_bps = [bandwidth_Hz * math.log2(1 + gain * problem.node(link[0]).max_power_W / noise_W)
                 for link, _, gain, _ in planned]
    full_power_s = sum(data / rate for (*_, data), rate in zip(planned, rates_bps, strict=True))
    stops = []
    for ((transmitter, receiver), cell, gain, data), rate_bps in zip(planned, rates_bps, strict=True):
        t = data / rate_bps
        max_power_W = problem.node(transmitter).max_power_W
        hover = max(hover_s, 0.0) * t / full_power_s
        if hover_s >= full_power_s:  # the constant power that sends D_i in h_i: at most max_power
            power_W = min(math.expm1(data / (bandwidth_Hz * hover) * math.log(2)) * noise_W / gain, max_power_W)
            sent = data
        else:  # at max_power over h_i: the fraction H / sum t of D_i (nothing where H <= 0)
            power_W, sent = (max_power_W, data * hover_s / full_power_s) if hover > 0 else (0.0, 0.0)
        stops.append(Stop(transmitter, receiver, cell, float(midpoints_m[cell]), float(data), gain, rate_bps, t,
                          hover, power_W, float(sent)))
    return FlyHoverPlan(node.id, speed_mps, flight_s, hover_s, tuple(stops), propulsion_J)


def fly_hover_communicate(problem: Problem) -> PolicyResult:
    """The policy's record: every node's transmit energy at its stop, Q's propulsion (module docstring)."""
    plan = fly_hover_plan(problem)
    data = float(sum(node.data_bits for node in problem.nodes))
    transmit = {node.id: 0.0 for node in problem.nodes}
    for stop in plan.stops:
        transmit[stop.transmitter] += stop.transmit_J
    propulsion = {node.id: plan.propulsion_J if node.id == plan.node else 0.0 for node in problem.nodes}
    delivered = sum(stop.delivered_bits for stop in plan.stops if problem.is_access_point(stop.receiver))
    note = ""
    if not plan.flies_in_time:
        node = problem.node(plan.node)
        note = (f"{plan.node} cannot fly its path ({node.path_length_m / 1e3:.3f} km) at its maximum-range speed "
                f"{plan.speed_mps:.2f} m/s in the horizon: that takes {plan.flight_s:.1f} s of {problem.horizon_s:.1f} s")
    elif not plan.feasible:
        note = (f"at max_power its stops need {plan.full_power_s:.1f} s of hover, {plan.hover_s:.1f} s are left after "
                f"flying the path at {plan.speed_mps:.2f} m/s: it delivers {plan.hover_s / plan.full_power_s:.1%} of "
                f"each stop's data ({delivered / 8e6:.3f} MB of {data / 8e6:.3f} MB)")
    return PolicyResult(NAME, plan.feasible, data, float(delivered), transmit, propulsion, note)
