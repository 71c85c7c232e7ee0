"""The baselines, each evaluated exactly on the optimum's grid (their definitions are in
:mod:`aerocomm_cli.analysis.compare`): the cruise policies follow the buffers with
:class:`~aerocomm_cli.analysis.compare.cruise.CruiseNetwork`, the others are solved by
:func:`aerocomm_cli.pipeline.solve`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from aerocomm_cli import limits, pipeline
from aerocomm_cli.methods import METHODS
from aerocomm_cli.analysis.compare.cruise import CruiseNetwork
from aerocomm_cli.analysis.compare.records import PolicyResult
from aerocomm_cli.errors import InfeasibleError, ScenarioError, SolverError
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, propulsion_J

_DELIVERED_REL = 1e-9
"""A policy delivers the data when it is short by at most this fraction of it."""
_BISECTIONS = 200
_FIXED_POINT_SWEEPS = 200


def optimal(problem: Problem, optimum: Solution) -> PolicyResult:
    """The optimum itself, as a policy."""
    return PolicyResult(
        "optimal", True, _data(problem), sum(node.delivered_bits for node in optimum.nodes),
        {node.id: node.transmit_J for node in optimum.nodes}, {node.id: node.propulsion_J for node in optimum.nodes},
        solution=optimum,
    )


def cruise_waterfill(problem: Problem, optimum: Solution | None = None) -> PolicyResult:
    """Cruise speed, optimal powers: the scenario solved with every node at cruise speed.

    Where every node already flies a fixed speed, that is the optimum itself (when given).
    """
    name = "cruise-waterfill"
    cruise = _solvable(problem.at_cruise_speeds())
    propulsion = cruise_propulsion_J(problem)
    if optimum is not None and all(node.fixed_speed for node in problem.nodes) and optimum.certified_global:
        solution = optimum
    else:
        try:
            solution = pipeline.solve(cruise)
        except (InfeasibleError, ScenarioError) as error:
            return _at_limit(name, cruise, propulsion, str(error))
        except SolverError as error:
            return _failed(name, problem, str(error))
    return PolicyResult(name, True, _data(problem), sum(node.delivered_bits for node in solution.nodes),
                        {node.id: node.transmit_J for node in solution.nodes}, propulsion, solution=solution)


def cruise_full_power(problem: Problem, optimum: Solution) -> PolicyResult:
    """Cruise speed; every node at ``max_power`` from t = 0 until its data is delivered (module docstring)."""
    name = "cruise-full-power"
    network = CruiseNetwork.of(problem, optimum)
    if network.cycle:
        return _failed(name, problem, f"the optimum's links form a cycle ({network.cycle}): no forwarding order")
    full = np.array([node.max_power_W for node in problem.nodes])
    cache: dict[tuple[bool, ...], list[list[float]]] = {}

    def rates(on: tuple[bool, ...]) -> list[list[float]]:
        if on not in cache:
            cache[on] = network.rates(network.powers(full * np.array(on, dtype=float))).tolist()
        return cache[on]

    delivered, on_time, left = network.simulate(rates, stops=True)
    transmit = {node.id: float(node.max_power_W * on_time[i]) for i, node in enumerate(problem.nodes)}
    return _cruise_result(name, problem, network, delivered, left, transmit)


def cruise_constant_power(problem: Problem, optimum: Solution) -> PolicyResult:
    """Cruise speed; one constant power per node over the whole horizon, the least that delivers (module docstring)."""
    name = "cruise-constant-power"
    network = CruiseNetwork.of(problem, optimum)
    if network.cycle:
        return _failed(name, problem, f"the optimum's links form a cycle ({network.cycle}): no forwarding order")
    cap = np.array([node.max_power_W for node in problem.nodes])
    senders = [i for i in network.order if network.out_links[i]]
    tolerance = 1e-11 * max(network.data.sum(), 1.0)
    if network.relaying:  # one fraction of max_power for every sender, the least that empties every buffer by T
        def delivers(fraction: float) -> bool:
            fixed = network.rates(network.powers(fraction * cap)).tolist()
            return bool(np.sum(network.simulate(lambda on: fixed, stops=False)[2]) <= tolerance)

        power = _least_power(delivers, 1.0, 1.0) * cap * np.array([bool(links) for links in network.out_links])
    else:  # each node's least power given the others', until none moves (from zero: a monotone iteration)
        power = np.zeros(len(problem.nodes))

        def shortfall(candidate: np.ndarray) -> np.ndarray:  # what each node does not deliver [bit]
            return network.data - network.dt * network.node_sum(network.rates(network.powers(candidate)))

        for _ in range(_FIXED_POINT_SWEEPS):
            moved = 0.0
            for i in senders:
                least = _root(lambda p: shortfall(_with(power, i, p))[i], cap[i], tolerance)
                moved = max(moved, abs(least - power[i]) / cap[i])
                power[i] = least
            if moved <= 1e-12:
                break
    rates = network.rates(network.powers(power))
    if network.relaying:
        delivered, _, left = network.simulate(lambda on: rates.tolist(), stops=False)
    else:
        sent = network.dt * network.node_sum(rates)
        delivered, left = np.minimum(sent, network.data), np.maximum(network.data - sent, 0.0)
    transmit = {node.id: float(power[i]) * problem.horizon_s for i, node in enumerate(problem.nodes)}
    return _cruise_result(name, problem, network, delivered, left, transmit)


def orthogonal(problem: Problem) -> PolicyResult:
    """Each access point's band split equally among its transmitters, B/n and sigma^2/n each, no SIC;
    each node alone on its sub-band(s), at the scenario's speeds."""
    name = "orthogonal"
    transmit: dict[str, float | None] = {}
    propulsion: dict[str, float | None] = {}
    delivered, notes, feasible = 0.0, [], True
    for node in problem.nodes:
        links = problem.outgoing(node.id)
        shares = {len(problem.incoming(receiver)) for _, receiver in links}
        if len(shares) > 1:
            return _failed(name, problem, f"{node.id}'s access points split their bands in different numbers "
                                          f"of sub-bands ({sorted(shares)}): one band width per node is supported")
        share = shares.pop() if shares else 1
        alone = _solvable(replace(problem, nodes=(node,), links=links, bandwidth_Hz=problem.bandwidth_Hz / share,
                                  noise_power_W=problem.noise_power_W / share))
        try:
            solution = pipeline.solve(alone)
        except (InfeasibleError, ScenarioError) as error:
            limit = _at_limit(name, alone, None, str(error))
            transmit[node.id] = limit.transmit_J[node.id]
            propulsion[node.id] = limit.propulsion_J[node.id]
            delivered += limit.delivered_bits or 0.0
            notes.append(f"{node.id}: {error}")
            feasible = False
            continue
        except SolverError as error:
            return _failed(name, problem, f"{node.id}: {error}")
        (own,) = solution.nodes
        transmit[node.id], propulsion[node.id] = own.transmit_J, own.propulsion_J
        delivered += own.delivered_bits
    return PolicyResult(name, feasible, _data(problem), delivered, transmit, propulsion, "; ".join(notes))


def no_relaying(problem: Problem) -> PolicyResult:
    """The scenario with its links to access points only (a node left without one is infeasible)."""
    name = "no-relaying"
    direct = problem.without_relaying()
    note = ""
    if direct is None:
        direct_links = tuple(link for link in problem.links if problem.is_access_point(link[1]))
        stranded = [node.id for node in problem.nodes
                    if node.data_bits > 0 and not any(link[0] == node.id for link in direct_links)]
        direct = replace(problem, links=direct_links, nodes=tuple(
            replace(node, data_bits=0.0) if node.id in stranded else node for node in problem.nodes))
        note = f"{', '.join(stranded)} cannot reach an access point without relaying; solved without their data"
    direct = _solvable(direct)
    try:
        solution = pipeline.solve(direct)
    except (InfeasibleError, ScenarioError) as error:
        result = _at_limit(name, direct, None, str(error))
        return replace(result, data_bits=_data(problem), note="; ".join(filter(None, (note, result.note))))
    except SolverError as error:
        return _failed(name, problem, str(error))
    return PolicyResult(name, not note, _data(problem), sum(node.delivered_bits for node in solution.nodes),
                        {node.id: node.transmit_J for node in solution.nodes},
                        {node.id: node.propulsion_J for node in solution.nodes}, note, solution=solution)



def cruise_propulsion_J(problem: Problem) -> dict[str, float]:
    """Per node, the propulsion of flying the path at cruise speed after the initial speed [J] (module docstring)."""
    K = problem.intervals
    durations_s = np.full(K, problem.horizon_s / K)
    cruising = problem.at_cruise_speeds()  # flown at that one speed throughout (a rotor time-shares nothing)
    energy = {}
    for node in problem.nodes:
        if node.static:
            energy[node.id] = 0.0
            continue
        cruise = node.cruise_speed_mps(problem.horizon_s)
        energy[node.id] = propulsion_J(cruising.node(node.id), durations_s,
                                       np.concatenate(([node.initial_speed_mps], np.full(K, cruise))))
        if node.final_speed_mps is not None:
            energy[node.id] += 0.5 * node.mass_kg * (node.final_speed_mps**2 - cruise**2)
    return energy


def _data(problem: Problem) -> float:
    return float(sum(node.data_bits for node in problem.nodes))



def _with(values: np.ndarray, index: int, value: float) -> np.ndarray:
    changed = values.copy()
    changed[index] = value
    return changed


def _least_power(delivers, cap: float, start: float) -> float:
    """The least power in ``[start, cap]`` for which ``delivers`` holds (it is monotone), ``cap`` if none."""
    if delivers(start):  # the others may have eased (buffers): search below
        if start == 0.0 or delivers(0.0):
            return 0.0
        low, high = 0.0, start
    elif not delivers(cap):
        return cap
    else:
        low, high = start, cap
    for _ in range(_BISECTIONS):
        middle = 0.5 * (low + high)
        if delivers(middle):
            high = middle
        else:
            low = middle
        if high - low <= 1e-13 * cap:
            break
    return high


def _root(shortfall, cap: float, tolerance: float) -> float:
    """The power in ``[0, cap]`` at which the decreasing ``shortfall`` [bit] reaches zero (to ``tolerance``):
    0 if it is not positive there, ``cap`` if it is still positive at ``cap``. Regula falsi (Illinois),
    with bisection where it stalls."""
    low, high = 0.0, cap
    f_low, f_high = shortfall(low), shortfall(high)
    if f_low <= tolerance:
        return 0.0
    if f_high > tolerance:
        return cap
    side = 0
    for _ in range(_BISECTIONS):
        middle = (low * f_high - high * f_low) / (f_high - f_low)
        if not low < middle < high:
            middle = 0.5 * (low + high)
        f_middle = shortfall(middle)
        if f_middle > tolerance:
            low, f_low = middle, f_middle
            if side == -1:
                f_high *= 0.5
            side = -1
        else:
            high, f_high = middle, f_middle
            if f_middle >= -tolerance:
                break
            if side == 1:
                f_low *= 0.5
            side = 1
        if high - low <= 1e-13 * cap:
            break
    return high


def _solvable(problem: Problem) -> Problem:
    """``problem`` with its requested method, or ``auto`` where that method cannot solve it."""
    if problem.method != "auto" and METHODS[problem.method].unsuitable(problem) is not None:
        return replace(problem, method="auto")
    return problem


def _failed(name: str, problem: Problem, why: str) -> PolicyResult:
    return PolicyResult(name, None, _data(problem), None, {node.id: None for node in problem.nodes},
                        {node.id: None for node in problem.nodes}, why)


def _at_limit(name: str, problem: Problem, cruise_propulsion: dict[str, float] | None, why: str) -> PolicyResult:
    """An infeasible solved policy at the most it can deliver: one node at full power everywhere (its
    energies known), a network at the largest common scale of its loads (transmit energy not computed)."""
    if len(problem.nodes) == 1:
        (node,) = problem.nodes
        bits, times_s = limits.max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
        if cruise_propulsion is not None:
            propulsion = cruise_propulsion[node.id]
        elif node.static:
            propulsion = 0.0
        else:
            cell_m = node.path_length_m / problem.intervals
            propulsion = propulsion_J(node, times_s, np.concatenate(([node.initial_speed_mps], cell_m / times_s)))
        return PolicyResult(name, False, node.data_bits, min(bits, node.data_bits), {node.id: node.max_power_W
                            * problem.horizon_s}, {node.id: propulsion}, why)
    try:
        capacity = pipeline.network_capacity(problem)
        free = any(not node.fixed_speed for node in problem.nodes)
        scale = capacity.variable_speed_scale if free else capacity.fixed_speed_scale
        delivered: float | None = min(scale, 1.0) * _data(problem)
    except (ScenarioError, SolverError, InfeasibleError):
        delivered = None
    propulsion = cruise_propulsion or {node.id: None for node in problem.nodes}
    return PolicyResult(name, False, _data(problem), delivered, {node.id: None for node in problem.nodes},
                        dict(propulsion), why)


def _cruise_result(name: str, problem: Problem, network: CruiseNetwork, delivered: np.ndarray, left: np.ndarray,
                   transmit: dict[str, float]) -> PolicyResult:
    total = network.data.sum()
    short = total - float(np.sum(delivered))
    feasible = bool(short <= _DELIVERED_REL * max(total, 1.0)
                    and np.all(left <= _DELIVERED_REL * np.maximum(network.data, 1.0) + _DELIVERED_REL * total))
    note = "" if feasible else (f"delivers {float(np.sum(delivered)) / 8e6:.3f} MB of {total / 8e6:.3f} MB at max_power "
                                f"in the horizon")
    return PolicyResult(name, feasible, float(total), float(np.sum(delivered)), transmit, cruise_propulsion_J(problem),
                        note)

