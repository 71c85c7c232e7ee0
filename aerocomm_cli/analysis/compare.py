"""The optimum against today's policies, on the optimum's own grid.

Every baseline is evaluated exactly on the solver's grid (K intervals of ``T/K`` at cruise
speed, the channel of each link at the interval's midpoint, as the methods use it), never
approximated by an optimizer:

``cruise-full-power``
    Every node flies its path at the one constant speed that covers it in the horizon and
    transmits at ``max_power`` from t = 0 until its data is delivered (a partial last interval
    counts the time it needs). Several nodes on one receiver are decoded by successive
    interference cancellation in the optimum's order (:func:`decoding_orders`); a node that
    stops no longer interferes, so the others' rates rise from that instant on. With relays,
    data counts as delivered when it reaches an access point: a relay transmits at full power
    from t = 0 until it has forwarded everything it holds and will receive (it stops once its
    buffer is empty and every node sending to it has stopped); it forwards what it holds, and
    what arrives when its buffer is empty (at most its full-power rate); a full buffer accepts
    no more than it forwards.
``cruise-constant-power``
    Cruise speed, and one constant power per node over the whole horizon: the least that
    delivers its data by T. With several nodes on a receiver, decoded in the optimum's order
    (SIC), the least powers are the limit of the monotone iteration "each node's least power
    given the others'" started from zero (bisection per node; the rates fall with the others'
    powers, so the iteration rises to the least powers that deliver). With relays, the least
    powers are not unique (a source can send harder so that its relay need not, or the other
    way round): every node that sends then transmits the same fraction of its ``max_power``, the
    least fraction that empties every buffer by T (relays forward what they hold, as above).
``cruise-waterfill``
    Cruise speed, optimal powers: the paper's fixed trajectory, solved by :func:`aerocomm_cli.pipeline.solve`
    on :meth:`Problem.at_cruise_speeds` (water-filling for one node, the MAC prices for several).
``orthogonal`` (two or more nodes, no relaying)
    Each access point's band split equally among the n nodes linked to it: a sub-band of B/n
    with noise sigma^2/n per node, no SIC. Each node then solves its own one-node problem on its
    sub-band(s), at the scenario's speeds (water-filling, or ``dual`` with a speed range: exact).
``no-relaying`` (scenarios that relay)
    The scenario with only the links to access points (:meth:`Problem.without_relaying`),
    solved as the scenario is. A node left without a link to an access point cannot deliver:
    the policy is infeasible, and what the others deliver is solved with its data removed.
``optimal``
    The scenario as given.

Where a node has several links: a node whose used links (those the optimum spends energy on)
all end at access points splits its power over all of its access-point bands by water-filling
in each interval (as :func:`aerocomm_cli.limits.full_power_rate_bps`, interference ignored);
any other node splits it over its used links in the shares of the optimum's energy on them.

A cruise policy's propulsion is the drag work at cruise speed plus the kinetic energy of going
from the initial speed to cruise, computed as every solution's is
(:func:`aerocomm_cli.model.solution.propulsion_J`); where the scenario fixes v(T), the change from
cruise to it at the end is counted too (m/2 (v(T)^2 - v_c^2)).

A baseline that cannot deliver the data is infeasible, reported with the most it delivers:
full-power and constant-power policies at ``max_power`` (what they deliver by T); the solved
policies at their limit (one node: full power everywhere, :func:`aerocomm_cli.limits.max_data_bits`;
a network: the largest common scale of the loads, :func:`aerocomm_cli.pipeline.network_capacity`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from aerocomm_cli import pipeline
from aerocomm_cli.methods import METHODS
from aerocomm_cli import limits
from aerocomm_cli.errors import InfeasibleError, ScenarioError, SolverError
from aerocomm_cli.core.waterfill import band_powers_W
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, decoding_orders, propulsion_J

POLICIES = ("optimal", "cruise-waterfill", "cruise-constant-power", "cruise-full-power", "orthogonal", "no-relaying")
"""Every policy, in the order of the table (those that do not apply are left out)."""

_DELIVERED_REL = 1e-9
"""A policy delivers the data when it is short by at most this fraction of it."""
_USED_SHARE = 1e-3
"""A link is used by the optimum when it carries this share of its source's transmit energy."""
_BISECTIONS = 200
_FIXED_POINT_SWEEPS = 200
_MAX_PIECES = 20
"""Pieces per node and interval the buffer simulation follows events for (each node empties, fills or
stops a few times at most); beyond, the rest of the interval is one piece."""


@dataclass(frozen=True)
class PolicyResult:
    """One policy's outcome on the scenario.

    Attributes
    ----------
    name : str
    feasible : bool or None
        Whether it delivers every node's data to the access points (None: it could not be
        evaluated, ``note`` says why).
    data_bits, delivered_bits : float
        What is to be delivered and what the policy delivers to access points, in all [bit].
    transmit_J, propulsion_J : dict
        Per node id [J]; None where the policy does not define it (a network at its limit).
    note : str
    solution : Solution or None
        For the policies that are solved (optimal, cruise-waterfill, orthogonal per node, no-relaying).
    """

    name: str
    feasible: bool | None
    data_bits: float
    delivered_bits: float | None
    transmit_J: dict[str, float | None]
    propulsion_J: dict[str, float | None]
    note: str = ""
    solution: Solution | None = field(default=None, repr=False, compare=False)

    @property
    def transmit_total_J(self) -> float | None:
        return _sum_or_none(self.transmit_J.values())

    @property
    def propulsion_total_J(self) -> float | None:
        return _sum_or_none(self.propulsion_J.values())

    @property
    def total_J(self) -> float | None:
        return _sum_or_none((self.transmit_total_J, self.propulsion_total_J))

    def node_total_J(self, node_id: str) -> float | None:
        return _sum_or_none((self.transmit_J[node_id], self.propulsion_J[node_id]))


@dataclass(frozen=True)
class Comparison:
    """The optimum and every baseline that applies (:data:`POLICIES` order)."""

    scenario: str
    optimum: Solution
    policies: tuple[PolicyResult, ...]
    elapsed_s: float = 0.0

    def policy(self, name: str) -> PolicyResult:
        return next(policy for policy in self.policies if policy.name == name)

    def __repr__(self) -> str:
        from aerocomm_cli.core.notebook import comparison_text

        return comparison_text(self)

    def _repr_html_(self) -> str:
        from aerocomm_cli.core.notebook import comparison_html

        return comparison_html(self)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(policy.name for policy in self.policies)

    def savings(self, policy: PolicyResult) -> dict[str, float | None]:
        """What the optimum saves against ``policy``, as fractions of the policy's energy (None unless it
        is feasible)."""
        best = self.policy("optimal")
        if not policy.feasible:
            return {"transmit": None, "total": None}
        return {"transmit": _saving(best.transmit_total_J, policy.transmit_total_J),
                "total": _saving(best.total_J, policy.total_J)}

    @property
    def optimum_above(self) -> tuple[str, ...]:
        """Feasible baselines the optimum spends more than (a local optimum; empty for a global one)."""
        best = self.policy("optimal").total_J
        return tuple(policy.name for policy in self.policies if policy.name != "optimal" and policy.feasible
                     and policy.total_J is not None and best > policy.total_J * (1 + 1e-9))

    def summary(self) -> dict[str, Any]:
        """The ``comparison.json`` mapping."""
        return {
            "scenario": self.scenario,
            "data_bits": self.policy("optimal").data_bits,
            "policies": {
                policy.name: {
                    "feasible": policy.feasible,
                    "delivered_bits": policy.delivered_bits,
                    "energy_J": {"total": policy.total_J, "transmit": policy.transmit_total_J,
                                 "propulsion": policy.propulsion_total_J},
                    "nodes": {node_id: {"transmit_J": policy.transmit_J[node_id],
                                        "propulsion_J": policy.propulsion_J[node_id]}
                              for node_id in policy.transmit_J},
                    "savings": self.savings(policy),
                }
                for policy in self.policies
            },
            "notes": {policy.name: policy.note for policy in self.policies if policy.note},
            "prices": self.optimum.summary()["prices"],
            "optimum": {"method": self.optimum.method, "certified_global": self.optimum.certified_global,
                        "duality_gap_J": self.optimum.stats.duality_gap_J, "intervals": len(self.optimum.time_s) - 1,
                        "above_baselines": list(self.optimum_above)},
        }


def compare(problem: Problem, optimum: Solution | None = None) -> Comparison:
    """Solve ``problem`` (unless its ``optimum`` is given) and evaluate every baseline that applies.

    Raises
    ------
    InfeasibleError, SolverError
        If the optimum itself is infeasible or fails (a baseline never raises these: it is
        reported as infeasible, with the most it delivers).
    """
    started = time.perf_counter()
    if optimum is None:
        optimum = pipeline.solve(problem)
    intervals = len(optimum.time_s) - 1  # with solver.intervals: auto, the grid the optimum ended on
    grid = replace(problem, intervals=intervals, refine=False)
    if not optimum.decoding:
        optimum = replace(optimum, decoding=decoding_orders(grid, optimum))
    policies = [_optimal(grid, optimum), cruise_waterfill(grid, optimum), cruise_constant_power(grid, optimum),
                cruise_full_power(grid, optimum)]
    if len(problem.nodes) >= 2 and not problem.relaying:
        policies.append(orthogonal(grid))
    if problem.relaying:
        policies.append(no_relaying(grid))
    return Comparison(problem.name, optimum, tuple(policies), time.perf_counter() - started)


# --------------------------------------------------------------------------- the policies


def _optimal(problem: Problem, optimum: Solution) -> PolicyResult:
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
    network = _Network.of(problem, optimum)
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
    network = _Network.of(problem, optimum)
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


# --------------------------------------------------------------------------- helpers


def cruise_propulsion_J(problem: Problem) -> dict[str, float]:
    """Per node, the propulsion of flying the path at cruise speed after the initial speed [J] (module docstring)."""
    K = problem.intervals
    durations_s = np.full(K, problem.horizon_s / K)
    energy = {}
    for node in problem.nodes:
        if node.static:
            energy[node.id] = 0.0
            continue
        cruise = node.cruise_speed_mps(problem.horizon_s)
        energy[node.id] = propulsion_J(node, durations_s, np.concatenate(([node.initial_speed_mps], np.full(K, cruise))))
        if node.final_speed_mps is not None:
            energy[node.id] += 0.5 * node.mass_kg * (node.final_speed_mps**2 - cruise**2)
    return energy


def _data(problem: Problem) -> float:
    return float(sum(node.data_bits for node in problem.nodes))


def _sum_or_none(values) -> float | None:
    values = list(values)
    return None if any(value is None for value in values) else float(sum(values))


def _saving(optimal_J: float | None, baseline_J: float | None) -> float | None:
    if optimal_J is None or baseline_J is None or baseline_J <= 0:
        return None
    return (baseline_J - optimal_J) / baseline_J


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


def _cruise_result(name: str, problem: Problem, network: _Network, delivered: np.ndarray, left: np.ndarray,
                   transmit: dict[str, float]) -> PolicyResult:
    total = network.data.sum()
    short = total - float(np.sum(delivered))
    feasible = bool(short <= _DELIVERED_REL * max(total, 1.0)
                    and np.all(left <= _DELIVERED_REL * np.maximum(network.data, 1.0) + _DELIVERED_REL * total))
    note = "" if feasible else (f"delivers {float(np.sum(delivered)) / 8e6:.3f} MB of {total / 8e6:.3f} MB at max_power "
                                f"in the horizon")
    return PolicyResult(name, feasible, float(total), float(np.sum(delivered)), transmit, cruise_propulsion_J(problem),
                        note)


def decoding_orders_per_interval(optimum: Solution, receiver: str, sources: list[str], intervals: int) -> np.ndarray:
    """The SIC order of ``sources`` at ``receiver`` in each interval: K x n positions into ``sources``,
    decoded first in column 0.

    The optimum's order where it ranks every one of them (all send); elsewhere its prevailing order:
    by the mean over the intervals with two or more senders of each one's rank, 0 (decoded first) to
    1 (last); one never sending alongside another counts as 1/2; ties by the sources' order.
    """
    count = len(sources)
    if count < 2:
        return np.zeros((intervals, count), dtype=int)
    order = next((o for o in optimum.decoding if o.receiver == receiver), None)
    if order is None:
        return np.tile(np.arange(count), (intervals, 1))
    rank = np.full((intervals, count), np.nan)
    for j, source in enumerate(sources):
        if source in order.transmitters:
            rank[:, j] = order.rank[:, order.transmitters.index(source)]
    senders = np.sum(np.isfinite(order.rank), axis=1)
    several = senders >= 2
    normalized = np.where(several[:, None], rank / np.maximum(senders - 1, 1)[:, None], np.nan)
    with np.errstate(invalid="ignore"):
        mean = np.array([np.nanmean(column) if np.isfinite(column).any() else 0.5 for column in normalized.T])
    prevailing = np.argsort(mean, kind="stable")
    per_interval = np.tile(prevailing, (intervals, 1))
    known = np.all(np.isfinite(rank), axis=1)
    per_interval[known] = np.argsort(rank[known], axis=1, kind="stable")
    return per_interval


@dataclass
class _Network:
    """A cruise policy's network on the grid: the links it uses, their gains, power splits and SIC orders."""

    problem: Problem
    dt: float
    links: list[tuple[str, str]]
    snr_per_W: np.ndarray  # L x K
    source: np.ndarray  # L: node index
    target: np.ndarray  # L: node index, or -1 for an access point
    out_links: list[list[int]]
    in_links: list[list[int]]
    ap_mode: list[bool]  # per node: water-filling over its AP bands, else fixed shares
    shares: np.ndarray  # L: share of the source's power (where not ap_mode)
    receivers: list[tuple[np.ndarray, np.ndarray]]  # per receiver: its links, K x n SIC order
    order: list[int]  # nodes, every sender before its receivers
    cycle: str
    data: np.ndarray
    buffer: np.ndarray

    @property
    def relaying(self) -> bool:
        return bool(np.any(self.target >= 0))

    @classmethod
    def of(cls, problem: Problem, optimum: Solution) -> _Network:
        K = problem.intervals
        index = {node.id: i for i, node in enumerate(problem.nodes)}
        energy = {(link.source, link.receiver): float(np.sum(link.power_W * np.diff(optimum.time_s)))
                  for link in optimum.links}
        links: list[tuple[str, str]] = []
        ap_mode = []
        shares = []
        for node in problem.nodes:
            own = problem.outgoing(node.id)
            total = sum(energy.get(link, 0.0) for link in own)
            used = [link for link in own if total > 0 and energy.get(link, 0.0) > _USED_SHARE * total]
            if not used and node.data_bits > 0:  # (it has data, so some link) the ones to APs
                used = [link for link in own if problem.is_access_point(link[1])] or list(own)
            only_aps = all(problem.is_access_point(receiver) for _, receiver in used)
            ap_mode.append(only_aps)
            if only_aps:
                used = [link for link in own if problem.is_access_point(link[1])] if used else []
                shares += [0.0] * len(used)
            else:
                weight = sum(energy[link] for link in used)
                shares += [energy[link] / weight for link in used]
            links += used
        along = {node.id: node.cell_midpoints_m(K) for node in problem.nodes}
        snr = np.array([np.broadcast_to(problem.link_gain(s, r, along[s], along.get(r, 0.0)), (K,))
                        / problem.noise_power_W for s, r in links]).reshape(len(links), K)
        source = np.array([index[s] for s, _ in links], dtype=int)
        target = np.array([index.get(r, -1) for _, r in links], dtype=int)
        count = len(problem.nodes)
        out_links = [[l for l in range(len(links)) if source[l] == i] for i in range(count)]
        in_links = [[l for l in range(len(links)) if target[l] == i] for i in range(count)]
        receivers = []
        for receiver in dict.fromkeys(r for _, r in links):
            into = np.array([l for l, (_, r) in enumerate(links) if r == receiver], dtype=int)
            receivers.append((into, decoding_orders_per_interval(optimum, receiver, [links[l][0] for l in into], K)))
        order, cycle = _topological(count, [(int(source[l]), int(target[l])) for l in range(len(links))
                                            if target[l] >= 0], [node.id for node in problem.nodes])
        return cls(problem, problem.horizon_s / K, links, snr, source, target, out_links, in_links, ap_mode,
                   np.array(shares), receivers, order, cycle,
                   np.array([node.data_bits for node in problem.nodes]),
                   np.array([node.buffer_bits for node in problem.nodes]))

    def powers(self, total_W: np.ndarray) -> np.ndarray:
        """Per link and interval [W] when each node transmits ``total_W`` in all (L x K)."""
        K = self.snr_per_W.shape[1]
        power = np.zeros((len(self.links), K))
        for i, links in enumerate(self.out_links):
            if not links or total_W[i] <= 0:
                continue
            if self.ap_mode[i] and len(links) > 1:
                power[links] = band_powers_W(np.inf, 1.0 / self.snr_per_W[links], float(total_W[i]))
            elif self.ap_mode[i]:
                power[links] = total_W[i]
            else:
                power[links] = self.shares[links][:, None] * total_W[i]
        return power

    def rates(self, power_W: np.ndarray) -> np.ndarray:
        """Rates per link and interval [bit/s] at each receiver's SIC corner in its order (L x K)."""
        snr = self.snr_per_W * power_W
        rates = np.zeros_like(snr)
        beta = self.problem.bandwidth_Hz / math.log(2)
        for into, order in self.receivers:
            if len(into) == 1:
                rates[into] = beta * np.log1p(snr[into])
                continue
            received = np.take_along_axis(snr[into].T, order, axis=1)  # K x n, decoded first in column 0
            tail = np.cumsum(received[:, ::-1], axis=1)[:, ::-1]  # what is still undecoded, itself included
            after = np.concatenate((tail[:, 1:], np.zeros((len(tail), 1))), axis=1)
            corner = np.empty_like(received)
            np.put_along_axis(corner, order, beta * (np.log1p(tail) - np.log1p(after)), axis=1)
            rates[into] = corner.T
        return rates

    def node_sum(self, per_link: np.ndarray) -> np.ndarray:
        """Per node, the sum over its links and intervals."""
        totals = np.zeros(len(self.problem.nodes))
        np.add.at(totals, self.source, per_link.sum(axis=1))
        return totals

    def simulate(self, rates_of, *, stops: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Buffers through the horizon, exactly, piece by piece within each interval.

        ``rates_of(on)`` gives the L x K rates (as lists) with the nodes ``on`` transmitting. A node
        sends at its links' rates while it holds data, and forwards what arrives (at most those rates)
        when its buffer is empty; a full buffer accepts no more than it forwards. With ``stops`` a node
        stops transmitting once its buffer is empty and every node sending to it has stopped.

        Returns
        -------
        delivered_bits (to access points, per node), on_time_s (per node), left_bits (per node at T).
        """
        N, L = len(self.problem.nodes), len(self.links)
        K = self.snr_per_W.shape[1]
        dt = self.dt
        held = [float(x) for x in self.data]
        room = [float(x) for x in self.buffer]
        eps = 1e-12 * max(float(self.data.sum()), 1.0)
        out_links, in_links = self.out_links, self.in_links
        target = [int(t) for t in self.target]
        upstream = [sorted({int(self.source[l]) for l in in_links[i]}) for i in range(N)]
        stopped = [False] * N

        def update() -> bool:
            changed = False
            for i in self.order:
                now = not out_links[i] or (stops and held[i] <= eps and all(stopped[u] for u in upstream[i]))
                if now != stopped[i]:
                    stopped[i], changed = now, True
            return changed

        update()
        rates = rates_of(tuple(not s for s in stopped))
        delivered = [0.0] * N
        on_time = [0.0] * N
        for k in range(K):
            t = 0.0
            pieces = 0
            while dt - t > 1e-12 * dt:
                pieces += 1
                flow = [0.0] * L
                inflow = [0.0] * N
                for i in self.order:
                    if stopped[i]:
                        continue
                    mine = out_links[i]
                    if held[i] > eps:
                        for l in mine:
                            flow[l] = rates[l][k]
                    else:
                        capacity = sum(rates[l][k] for l in mine)
                        carried = min(capacity, inflow[i])
                        for l in mine:
                            flow[l] = rates[l][k] * carried / capacity if capacity > 0 else 0.0
                    for l in mine:
                        if target[l] >= 0:
                            inflow[target[l]] += flow[l]
                for i in reversed(self.order):  # a full buffer takes no more than it forwards
                    if held[i] >= room[i] - eps and in_links[i]:
                        sent = sum(flow[l] for l in out_links[i])
                        received = sum(flow[l] for l in in_links[i])
                        if received > sent:
                            for l in in_links[i]:
                                flow[l] *= sent / received
                change = [sum(flow[l] for l in in_links[i]) - sum(flow[l] for l in out_links[i]) for i in range(N)]
                step = dt - t
                for i in range(N if pieces <= _MAX_PIECES * (N + 1) else 0):  # (then the rest of the interval)
                    if change[i] < 0 and held[i] > eps:
                        step = min(step, held[i] / -change[i])
                    elif change[i] > 0 and held[i] < room[i] - eps:
                        step = min(step, (room[i] - held[i]) / change[i])
                for i in range(N):
                    held[i] = min(max(held[i] + change[i] * step, 0.0), room[i])
                    if held[i] <= eps:
                        held[i] = 0.0
                    if not stopped[i]:
                        on_time[i] += step
                for l in range(L):
                    if target[l] < 0:
                        delivered[int(self.source[l])] += flow[l] * step
                t += step
                if update():
                    rates = rates_of(tuple(not s for s in stopped))
        return np.array(delivered), np.array(on_time), np.array(held)


def _topological(count: int, edges: list[tuple[int, int]], names: list[str]) -> tuple[list[int], str]:
    """Nodes ordered so that every sender comes before its receivers, and a cycle ("" if none)."""
    incoming = [0] * count
    for _, b in edges:
        incoming[b] += 1
    ready = [i for i in range(count) if incoming[i] == 0]
    order = []
    while ready:
        i = ready.pop(0)
        order.append(i)
        for a, b in edges:
            if a == i:
                incoming[b] -= 1
                if incoming[b] == 0:
                    ready.append(b)
    if len(order) < count:
        rest = [names[i] for i in range(count) if i not in order]
        return order + [i for i in range(count) if i not in order], " -> ".join(rest)
    return order, ""
