"""The plans the closed loop falls back on: the optimum where the rest can be delivered, else the most it can.

* :func:`plan_or_capacity`: the optimum of the rest by the method ``auto`` chooses, or where the
  loads exceed what the rest can carry, the plan that delivers the most it can;
* :func:`make_up_plan`: the last replan period, what is left at full power;
* :func:`capacity_scale`: the largest common scale of the loads a problem can deliver.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from aerocomm_cli import limits, pipeline
from aerocomm_cli.methods import METHODS, SPECS
from aerocomm_cli.core import physics
from aerocomm_cli.errors import AerocommError, SolverError
from aerocomm_cli.core.waterfill import band_powers_W
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution

_CAPACITY_MARGIN = 1e-3
"""A network's rest beyond its capacity is planned at this fraction below it (at the capacity itself
the data prices are infinite)."""
_TAIL_WARM_STARTS = ("dual", "mac")
"""Methods that start from a longer plan whose last cells are the rest (the others need the same grid)."""


def plan_or_capacity(problem: Problem, previous: Solution | None) -> tuple[Solution, bool]:
    """The optimal plan of ``problem``, or where its loads exceed the capacity the plan that delivers
    the most it can (:func:`capacity_plan`); and whether the loads were feasible.

    Near the capacity the data prices grow without bound and a price search may not converge:
    a structured method that fails gives way to its general twin (as ``auto`` does), and that
    to the full-power plan.
    """
    if all(node.data_bits <= 0 for node in problem.nodes) and all(node.fixed_speed for node in problem.nodes):
        return silent_plan(problem), True
    scale = capacity_scale(problem)
    if scale < 1.0:
        return capacity_plan(problem, scale), False
    return optimal_or_full_power(problem, previous), True


def optimal_or_full_power(problem: Problem, previous: Solution | None) -> Solution:
    """The optimum by the method ``auto`` chooses, its general twin where it fails, else full power."""
    method = pipeline.choose(problem)
    if previous is not None and method.NAME not in _TAIL_WARM_STARTS and not pipeline.same_shape(problem, previous):
        previous = None
    for candidate, warm_start in ((method.NAME, previous), (SPECS[method.NAME].fallback, None)):
        if candidate is None:
            continue
        try:
            return METHODS[candidate].solve(problem, warm_start=warm_start)
        except AerocommError:
            continue
    return capacity_plan(problem, 0.0)


def exact_capacity(problem: Problem) -> bool:
    """True where the capacity and the full-power plan are exact, without an NLP: one node, or fixed
    speeds without relaying. Only these plan a rest of one interval (the NLPs need two, as a scenario does)."""
    return len(problem.nodes) == 1 or (not problem.relaying and all(node.fixed_speed for node in problem.nodes))


def make_up_plan(problem: Problem) -> tuple[Solution, bool]:
    """The last replan period: what is left at full power where a full-power plan exists
    (:func:`exact_capacity`), else the optimum of the rest; and whether the rest was feasible."""
    scale = capacity_scale(problem)
    if exact_capacity(problem):
        return capacity_plan(problem, 0.0), scale >= 1.0
    return plan_or_capacity(problem, None)


def capacity_plan(problem: Problem, scale: float) -> Solution:
    """The plan that delivers the most data: for one node sending alone, full power with its
    speed range spent where the channel is best (exact); otherwise the loads scaled to ``scale``
    (the capacity) solved, or with ``scale`` 0 (or where that fails) every node at full power."""
    if len(problem.nodes) == 1:
        node = problem.nodes[0]
        _, cell_times_s = limits.max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
        gain = problem.access_gains(node, node.cell_midpoints_m(problem.intervals))
        power_W = band_powers_W(np.inf, problem.noise_power_W / gain, node.max_power_W)
        rate_bps = physics.shannon_rate_bps(power_W, gain, problem.noise_power_W, problem.bandwidth_Hz)
        cell_m = node.path_length_m / problem.intervals
        speeds = np.concatenate(([node.initial_speed_mps], cell_m / cell_times_s)) if not node.fixed_speed else \
            np.full(problem.intervals + 1, node.cruise_speed_mps(problem.horizon_s))
        return build_solution(
            problem, method="capacity", certified_global=True,
            time_s=np.concatenate(([0.0], np.cumsum(cell_times_s))), speeds_mps={node.id: speeds},
            link_power_W=dict(zip(problem.outgoing(node.id), power_W, strict=True)),
            link_rate_bps=dict(zip(problem.outgoing(node.id), rate_bps, strict=True)),
            stats=SolverStats("greedy", "capacity", 0, 0.0, 0.0, problem.intervals))
    if scale > 0:  # the loads scaled to the capacity: the most the network delivers in their proportions
        factor = min(scale, 1.0) * (1 - _CAPACITY_MARGIN)
        scaled = replace(problem, nodes=tuple(replace(node, data_bits=node.data_bits * factor)
                                              for node in problem.nodes))
        return optimal_or_full_power(scaled, None)
    if not problem.relaying and all(node.fixed_speed for node in problem.nodes):
        return full_power_plan(problem)
    raise SolverError(f"no plan for {problem.name}: the loads' method failed and a network with relaying or "
                      "free speeds has no full-power plan here")


def full_power_plan(problem: Problem) -> Solution:
    """Every node at full power (split over its access points' bands as if alone), each receiver
    decoding in the order of the loads, the largest last: the greatest sum rate, most of it to the
    node with the most to send."""
    K = problem.intervals
    power, gain = {}, {}
    for node in problem.nodes:
        links = [link for link in problem.outgoing(node.id) if problem.is_access_point(link[1])]
        if not links:
            continue
        node_gain = midpoint_gains(problem, links)
        for link, link_power, link_gain in zip(links, band_powers_W(np.inf, problem.noise_power_W / node_gain,
                                                                    node.max_power_W), node_gain, strict=True):
            power[link], gain[link] = link_power, link_gain
    rate = {link: np.zeros(K) for link in problem.links}
    for receiver in problem.receivers:
        incoming = sorted((link for link in problem.incoming(receiver) if link in power),
                          key=lambda link: problem.node(link[0]).data_bits)
        interference = np.zeros(K)
        for link in reversed(incoming):  # the largest load is decoded last, free of interference
            snr = power[link] * gain[link] / problem.noise_power_W
            rate[link] = problem.bandwidth_Hz * np.log2(1.0 + snr / (1.0 + interference))
            interference = interference + snr
    zeros = np.zeros(K)
    return build_solution(
        problem, method="capacity", certified_global=False, time_s=np.linspace(0.0, problem.horizon_s, K + 1),
        speeds_mps={node.id: np.full(K + 1, node.cruise_speed_mps(problem.horizon_s)) for node in problem.nodes},
        link_power_W={link: power.get(link, zeros) for link in problem.links}, link_rate_bps=rate,
        stats=SolverStats("greedy", "full power", 0, 0.0, 0.0, K))


def silent_plan(problem: Problem) -> Solution:
    """Fly the fixed trajectories, send nothing (no node holds data)."""
    K = problem.intervals
    zeros = np.zeros(K)
    return build_solution(
        problem, method="none", certified_global=True, time_s=np.linspace(0.0, problem.horizon_s, K + 1),
        speeds_mps={node.id: np.full(K + 1, node.cruise_speed_mps(problem.horizon_s)) for node in problem.nodes},
        link_power_W={link: zeros for link in problem.links}, link_rate_bps={link: zeros for link in problem.links},
        stats=SolverStats("none", "no data", 0, 0.0, 0.0, K))


def capacity_scale(problem: Problem) -> float:
    """The largest common scale of the loads the problem's grid can deliver (inf without data).

    Exact for one node sending alone (its full-power limit with the best use of its speed range)
    and for fixed speeds without relaying; otherwise by the network capacity (an NLP).
    """
    demand = sum(node.data_bits for node in problem.nodes)
    if demand <= 0:
        return math.inf
    if len(problem.nodes) == 1:
        node = problem.nodes[0]
        bits, _ = limits.max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
        return bits / node.data_bits
    fixed = limits.fixed_speed_load_scale(problem, mission=False)
    if fixed is not None and all(node.fixed_speed for node in problem.nodes):
        return fixed
    return pipeline.network_capacity(problem).variable_speed_scale
