"""``network``: any network on fixed trajectories, relaying or not, exactly, without enumerating faces.

With every speed fixed the positions are data and the problem of :mod:`.transcription` is
convex, but each receiver's capacity region has ``2^n - 1`` faces, and with relaying every node
hears every other. This method uses what the regions are, polymatroids, three times.

**The decoding chain (exact where no power limit binds).** At receiver ``m`` in interval ``k``
write ``a_i = eta_i p_i / sigma^2`` for the received SNR of transmitter ``i`` and sort the
transmitters by channel gain, weakest first: ``sigma_1, ..., sigma_n``; ``T_j`` is the ``j``
weakest. For *any* rates ``r >= 0`` the least total power that carries them is found greedily
(a linear cost ``sum a_i / eta_i`` over the contra-polymatroid ``a(S) >= 2^{r(S)/B} - 1``,
the dearest first): ``a(T_j) = 2^{R_j/B} - 1`` with ``R_j = r(T_j)``, which is successive
decoding with the weakest decoded last and puts ``r`` on a vertex of the region of those powers.
The least power is then a smooth convex function of the rates,
``sum_j (c_j - c_{j+1}) sigma^2 (2^{R_j/B} - 1)`` with ``c_j = 1 / eta_{sigma_j}`` (decreasing),
and the problem without power limits has the rates alone as unknowns (the ``R_j`` are their
prefix sums along each chain) and linear buffers: no capacity constraint at all. Its
optimum is the optimum of the full problem whenever its least powers keep every node within
``P_max`` (it is a relaxation whose answer is feasible). The chains are known in advance: the
gains are data.

**Power limits, and the other faces by an exact oracle.** Where some node would need more than
``P_max``, the problem is solved again with the powers as unknowns, the cumulative SNR
``A_j = A_{j-1} + a_{sigma_j}`` beside ``R_j``, one scalar constraint ``R_j <= B log2(1 + A_j)``
per chain face, and the power limits. The chain is then a relaxation of the region (power of one
transmitter may appear to help another); :func:`aerocomm_cli.core.polymatroid.membership` finds,
exactly and in ``O(n^2)`` per region, the most violated face of every receiver and interval, each
violated face is added where it is violated (with its own cumulative SNR unknown), and the
problem is solved again until no face is violated by more than 1e-7 B.

**Links by their prices (column generation).** With relaying a network of ``N`` nodes has about
``N^2`` links, most of which carry nothing at the optimum. The first round takes each node's links
to access points, to its best neighbour closer to one, and along a route to one (:func:`_first_links`);
every node that holds or may receive data keeps its data rows in every round. The multipliers of the solution
price every link left out: the value of a bit moved from its source's buffer to its receiver's,
against the marginal energy of carrying it, that of the receiver's chain with the link inserted at
its place by gain (:func:`_link_prices`). Every left-out link whose marginal energy falls short of
its value somewhere is taken in and the problem solved again, until none is.

**Certificate.** Every unknown has finite bounds, so Ipopt's multipliers give a lower bound on the
optimum of the (relaxed, hence of the full) convex problem: the Lagrangian at the solution plus the
least its linearization can fall over the box, less the most the links left out could still save
at the solution's prices (a link's value less its own least power, :func:`_link_prices`); links
that could save at most 1e-6 of the energy all together are left out. ``stats.duality_gap_J`` is the distance of the transmit energy
from that bound, in J; ``certified_global`` needs Ipopt's ``Solve_Succeeded``, no violated face, no
improving link left out, and a gap within 1e-5 of the transmit energy. The transmit energy reported
is that of the least powers for the solution's rates (exact on the faces), with rates below 1e-7 B
taken as idle.

Unknowns (scaled to about 1): per link the rate ``r / B``; per relaying node its buffer over
``B T``; with powers also per link ``p / P_max`` and per receiver, interval and chain position
``R_j / B`` and ``A_j`` over its largest value (every chain member at full power). Ipopt orders its
KKT systems with METIS (:mod:`._ipopt`). Buffers and data are those of
:mod:`.transcription`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.model import prices
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.methods._ipopt import CERTIFICATE_GAP_REL, METIS, NlpResult, lagrangian_lower_bound, solve_nlp
from aerocomm_cli.methods._sparse import Layout, Rows, times, times_transpose
from aerocomm_cli.methods.guesses import cruise_guess, decisions_of
from aerocomm_cli.core.polymatroid import FACE_TOLERANCE_REL, membership
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution

NAME = "network"
_MAX_ROUNDS = 20
_IDLE_RATE = 1e-7
"""Rates below this fraction of B are idle (0) in the solution."""
_NEGLIGIBLE_SAVING_REL = 1e-6
"""Links that would save at most this fraction of the energy (all together) are left out: the
certificate counts what they could save."""
_PRICE_TOLERANCE_REL = 1e-7
"""A left-out link is taken in where its marginal energy falls short of its value by this fraction of
the energy of a unit of power over an interval."""
_TIGHTER_TOLERANCE = 1e-2
"""Ipopt runs to ``solver.ipopt_tolerance`` times this: its stopping test scales with the multipliers,
and at 1e-9 the duality gap of 32 relaying nodes was 1.2e-4 of the energy (1e-11: 1e-7 at 16 nodes)."""
_FIRST_NEIGHBOURS = 1
"""With relaying, each node starts with its links to access points and, at every interval, to this
many neighbours (:func:`_first_links`); the prices of the solution then call in any other link that
would save energy."""
_LN2 = np.log(2.0)


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    free = [node.id for node in problem.nodes if not node.fixed_speed]
    if free:
        return (f"it solves fixed trajectories only, and {', '.join(free)} "
                f"{'has' if len(free) == 1 else 'have'} a speed range")
    return None


# --------------------------------------------------------------------------- the data of the NLP


@dataclass
class _Receiver:
    """One receiver's links and decoding chain."""

    id: str
    links: list[int]
    """Indices into ``problem.links`` of its incoming links."""
    chain: np.ndarray
    """(n, K): per interval the links (positions in ``links``) from weakest to strongest gain."""
    full_snr: np.ndarray
    """(n, K): ``A_j`` at full power of every chain member up to ``j`` (the scale of ``A_j``)."""


@dataclass
class _Face:
    """A face imposed beyond the chain: receiver (index into ``problem.receivers``), members (link
    indices), intervals."""

    receiver: int
    members: tuple[int, ...]
    intervals: np.ndarray


class _Network:
    """The fixed-trajectory data of a problem: gains, chains, scales."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        K = problem.intervals
        self.K = K
        self.dt_s = problem.horizon_s / K
        along = {node.id: node.cell_midpoints_m(K) for node in problem.nodes}
        self.links = list(problem.links)
        self.index = {link: i for i, link in enumerate(self.links)}
        self.max_power_W = np.array([problem.node(source).max_power_W for source, _ in self.links])
        self.gain = np.array([problem.link_gain(source, receiver, along[source], along.get(receiver, 0.0))
                              + np.zeros(K) for source, receiver in self.links]).reshape(len(self.links), K)
        # received SNR per unit of scaled power p / P_max
        self.snr_per_power = self.gain * self.max_power_W[:, None] / problem.noise_power_W
        self.energy_scale_J = 1.0
        """The unit of the NLP's objective [J], set by :func:`solve` from its first guess."""
        self.largest_rate = np.maximum(physics.capacity_bps(self.snr_per_power, 1.0), 0.0)
        """(L, K): each link's rate at full power and no interference [B]."""

    def restrict(self, active: np.ndarray) -> None:
        """Take only the ``active`` links (bool, per link) into the NLP."""
        problem = self.problem
        self.active = active
        self.outgoing = {node.id: np.array([self.index[link] for link in problem.outgoing(node.id)
                                            if active[self.index[link]]], dtype=int) for node in problem.nodes}
        self.incoming = {node.id: np.array([self.index[link] for link in problem.incoming(node.id)
                                            if active[self.index[link]]], dtype=int) for node in problem.nodes}
        self.receivers = []
        for receiver in problem.receivers:
            links = np.array([self.index[link] for link in problem.incoming(receiver) if active[self.index[link]]],
                             dtype=int)
            chain = np.argsort(self.gain[links], axis=0, kind="stable").reshape(len(links), self.K)
            full = np.cumsum(np.take_along_axis(self.snr_per_power[links], chain, axis=0), axis=0)
            self.receivers.append(_Receiver(receiver, links, chain, np.where(full > 0, full, 1.0)))


# --------------------------------------------------------------------------- solve


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """The minimum-energy offload on fixed trajectories, certified global (module docstring).

    ``warm_start``: a solution of the same shape, the first initial guess.

    Raises
    ------
    ScenarioError
        If a node has a speed range.
    LocalInfeasibilityError
        If Ipopt finds the data cannot be delivered.
    SolverError
        If Ipopt fails.
    """
    reason = unsuitable(problem)
    if reason is not None:
        raise ScenarioError("nodes", f"{NAME} cannot solve this scenario: {reason}")
    started = time.perf_counter()
    network = _Network(problem)
    if warm_start is not None:
        guess = decisions_of(problem, warm_start)
    else:
        guess = cruise_guess(problem)
    power = np.array([guess.power_W[link] for link in network.links]) / network.max_power_W[:, None]
    rate = np.array([guess.rate_bps[link] for link in network.links]) / problem.bandwidth_Hz
    # the objective in units of the first guess's energy, so that Ipopt's tolerance is relative to it
    network.energy_scale_J = max(float(np.sum(power * network.max_power_W[:, None])) * network.dt_s, 1.0)
    faces: list[_Face] = []
    network.restrict(_first_links(network))
    iterations, build_time_s = 0, 0.0
    new, improving, saving = [], np.zeros(len(network.links), dtype=bool), np.zeros_like(power)
    with_powers = False  # first without power limits: where none binds, that is the optimum
    for rounds in range(1, _MAX_ROUNDS + 1):
        begin = time.perf_counter()
        nlp = _Nlp(network, faces, power, rate, with_powers)
        build_time_s += time.perf_counter() - begin
        result = nlp.solve()
        iterations += max(result.iterations, 0)
        if not result.converged and not network.active.all() and result.status == "infeasible":
            network.restrict(np.ones(len(network.links), dtype=bool))  # the left-out links were needed
            continue
        result.require_converged(NAME)
        solved_power, rate = nlp.link_values(result)
        # An interior point leaves every idle rate a hair above 0, where the weak links it sits on
        # would cost power to carry it: below 1e-7 B a rate is taken as 0.
        rate = np.where(rate < _IDLE_RATE, 0.0, rate)
        power, over = _least_powers(network, rate)
        if over.any() and not with_powers:
            with_powers = True  # some node would need more than P_max: solve with the limits
            continue
        power[:, over] = solved_power[:, over]
        new = _violated_faces(network, power, rate, faces)
        faces += new
        reduced, saving = _link_prices(network, nlp, result, rate)
        weight = nlp.unit_weight[:, None]
        improving = ~network.active & np.any(reduced < -_PRICE_TOLERANCE_REL * weight, axis=1)
        if saving[improving].sum() <= _NEGLIGIBLE_SAVING_REL * nlp.objective_value(result.x):
            improving[:] = False  # what they could save is within the certificate's tolerance
        if not new and not improving.any():
            break
        if improving.any():
            network.restrict(network.active | improving)
    transmit_J = float(np.sum(power * network.max_power_W[:, None]) * network.dt_s)
    left_out = ~network.active
    # what the links left out could still save, to first order, at the prices of the solution
    left_out_J = -float(np.sum(saving[left_out])) * network.energy_scale_J
    # |energy - dual bound|: the idle rates set to 0 leave the data short by ~1e-8, so the energy may
    # fall a hair below the bound
    gap_J = abs(transmit_J - nlp.lower_bound_J(result) - left_out_J)
    converged = not new and not improving.any() and result.status == "optimal"
    certified = converged and gap_J <= CERTIFICATE_GAP_REL * max(transmit_J, 1.0)
    stats = SolverStats(
        "ipopt", result.return_status, iterations, build_time_s, time.perf_counter() - started - build_time_s,
        problem.intervals, rounds=rounds, face_constraints=nlp.face_constraints, duality_gap_J=gap_J,
    )
    K = problem.intervals
    speeds = {node.id: np.full(K + 1, node.cruise_speed_mps(problem.horizon_s)) for node in problem.nodes}
    for node in problem.nodes:
        speeds[node.id][0] = node.initial_speed_mps
    solution = build_solution(
        problem, method=NAME, certified_global=certified, time_s=np.linspace(0.0, problem.horizon_s, K + 1),
        speeds_mps=speeds,
        link_power_W={link: np.clip(power[i] * network.max_power_W[i], 0.0, network.max_power_W[i])
                      for i, link in enumerate(network.links)},
        link_rate_bps={link: np.maximum(rate[i], 0.0) * problem.bandwidth_Hz for i, link in enumerate(network.links)},
        stats=stats, prices=prices.summary(problem, prices.multipliers(problem, nlp.data_prices_J_per_bit(result)),
                                           None, "multipliers"),
    )
    # a node without data: its buffer's multiplier is degenerate; priced by a re-solve with a small load
    return prices.completed(problem, solution, prices.warm_then_cold(solve, solution),
                            step_share=prices.IPOPT_LOAD_STEP_SHARE)


def _first_links(network: _Network) -> np.ndarray:
    """The links of the first round (bool per link): all of them where there are few, else each node's
    links to access points and, at every interval, to its :data:`_FIRST_NEIGHBOURS` best neighbours
    (by gain) among those that hear an access point better than it does: the links a route towards
    the access points would take."""
    problem = network.problem
    if len(network.links) <= (_FIRST_NEIGHBOURS + 1) * len(problem.nodes):
        return np.ones(len(network.links), dtype=bool)
    to_access_point = np.array([problem.is_access_point(receiver) for _, receiver in network.links])
    reach = {node.id: np.zeros(network.K) for node in problem.nodes}  # the best gain to an access point
    for i in np.flatnonzero(to_access_point):
        source = network.links[i][0]
        reach[source] = np.maximum(reach[source], network.gain[i])
    active = to_access_point.copy()
    for node in problem.nodes:
        to_nodes = np.array([network.index[link] for link in problem.outgoing(node.id)
                             if not problem.is_access_point(link[1])], dtype=int)
        if not len(to_nodes):
            continue
        closer = np.array([reach[network.links[i][1]] for i in to_nodes]) > reach[node.id]  # (m, K)
        ranked = np.argsort(-np.where(closer, network.gain[to_nodes], -np.inf), axis=0)[:_FIRST_NEIGHBOURS]
        chosen = np.take_along_axis(closer, ranked, axis=0)
        active[to_nodes[np.unique(ranked[chosen])]] = True
    return active | _route_links(network)


def _route_links(network: _Network) -> np.ndarray:
    """Links (bool per link) that give every node a route to an access point where the scenario's links
    allow one: access points first, then in rounds every node not yet routed takes its link of the best
    mean gain to a node already routed (a tree of fewest hops)."""
    problem = network.problem
    chosen = np.zeros(len(network.links), dtype=bool)
    routed = set(problem.access_point_ids)
    mean_gain = network.gain.mean(axis=1)
    waiting = [node.id for node in problem.nodes]
    while waiting:
        found = {}
        for node_id in waiting:
            onward = [network.index[link] for link in problem.outgoing(node_id) if link[1] in routed]
            if onward:
                found[node_id] = max(onward, key=lambda i: mean_gain[i])
        if not found:
            break  # the rest have no route at all: the scenario check refuses such data
        chosen[list(found.values())] = True
        routed.update(found)
        waiting = [node_id for node_id in waiting if node_id not in found]
    return chosen


def _least_powers(network: _Network, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least powers (scaled, (L, K)) that carry ``rate`` by decoding each receiver's chain, weakest last:
    ``a(T_j) = 2^{R_j / B} - 1`` (module docstring), which puts the rates on a vertex of their region;
    and (K,) where they take some node over ``P_max``.

    Transmitters of equal gain cost the same in either order: a run of them shares its SNR in
    proportion to its rates (time-sharing their orders), which keeps the rates inside the face
    rather than on its corner, where a finer grid would find the singletons violated first.
    """
    least = np.zeros_like(rate)
    for receiver in network.receivers:
        links = np.asarray(receiver.links)
        ordered_rate = np.take_along_axis(np.maximum(rate[links], 0.0), receiver.chain, axis=0)
        cumulative_snr = np.expm1(_LN2 * np.cumsum(ordered_rate, axis=0))
        snr = np.diff(cumulative_snr, axis=0, prepend=0.0)
        ordered_gain = np.take_along_axis(network.gain[links], receiver.chain, axis=0)
        tied = np.isclose(ordered_gain[1:], ordered_gain[:-1], rtol=1e-9, atol=0.0)
        for k in np.flatnonzero(tied.any(axis=0)):
            starts = np.flatnonzero(np.concatenate(([True], ~tied[:, k])))
            for start, end in zip(starts, np.append(starts[1:], len(links)), strict=True):
                group_rate = ordered_rate[start:end, k].sum()
                if end - start > 1 and group_rate > 0:
                    snr[start:end, k] = snr[start:end, k].sum() * ordered_rate[start:end, k] / group_rate
        per_power = np.take_along_axis(network.snr_per_power[links], receiver.chain, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            scaled = np.where(per_power > 0, snr / per_power, 0.0)
        rows = links[receiver.chain]  # (n, K) link index per chain position
        least[rows, np.broadcast_to(np.arange(network.K), rows.shape)] = scaled
    over = np.zeros(network.K, dtype=bool)
    for outgoing in network.outgoing.values():
        over |= least[outgoing].sum(axis=0) > 1.0 + 1e-9
    return least, over


def _chain_slope(cumulative: np.ndarray) -> np.ndarray:
    """h'(R) = ln 2 * 2^R: the least power's slope in a decoding chain's sum rate R [units of B]."""
    return _LN2 * np.exp2(cumulative)


def _link_prices(network: _Network, nlp: _Nlp, result: NlpResult, rate: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per link and interval (L, K): the marginal energy of a bit/s on it less its value at the solution,
    in objective units per unit ``r / B`` (about 0 on links that carry data, at least 0 on idle links
    that should stay idle, negative on a link left out that would save energy); and at most how much
    the link could save there, in objective units.

    The value is the difference of the buffer prices (multipliers) of its ends; the marginal energy is
    that of the decoding chain with the link inserted at its place by gain, every transmitter's power
    priced at the objective plus its node's power-limit multiplier:
    ``c_l h'(R_{j-1}) + sum_{i >= j} c_i (h'(R_i) - h'(R_{i-1}))``, ``h(R) = 2^R - 1``, ``c`` the price
    of a unit of received SNR.

    The saving of a rate ``r`` on the link is at most its value less its own least power: the other
    transmitters' powers only grow (their faces hold whatever the link does), and the link's own SNR is
    at least ``2^r - 1`` (its singleton face). So it is at most ``max_r (v r - c_l (2^r - 1))`` over
    ``0 <= r <= r_max``, and at most ``-(marginal energy - value) r_max`` (the energy is convex in ``r``).
    """
    problem = network.problem
    K = network.K
    lam = result.lam_g
    buffer_price = np.zeros((len(problem.nodes) + len(problem.access_points), K))
    row_of = {}
    for number, node in enumerate(problem.nodes):
        row_of[node.id] = number
        rows = nlp._data_rows.get(node.id)
        if rows is not None:
            buffer_price[number] = lam[rows] if len(rows) == K else lam[rows[0]]
    budget = np.zeros((len(network.links), K))
    for node_id, rows in nlp._budget_rows.items():
        budget[network.outgoing[node_id]] = np.maximum(lam[rows], 0.0)
    weight = nlp.unit_weight[:, None] + budget
    with np.errstate(divide="ignore"):
        snr_price = np.where(network.snr_per_power > 0, weight / network.snr_per_power, np.inf)
    source = np.array([row_of[s] for s, _ in network.links])
    receiving = np.array([row_of.get(r, -1) for _, r in network.links])
    value = -(buffer_price[source] - np.where(receiving[:, None] >= 0, buffer_price[receiving], 0.0)) / K
    cost = np.zeros((len(network.links), K))
    for number, receiver_id in enumerate(problem.receivers):
        receiver = network.receivers[number]
        candidates = np.array([network.index[link] for link in problem.incoming(receiver_id)])
        links = np.asarray(receiver.links, dtype=int)
        n = len(links)
        if n:
            ordered_gain = np.take_along_axis(network.gain[links], receiver.chain, axis=0)
            ordered_rate = np.take_along_axis(np.maximum(rate[links], 0.0), receiver.chain, axis=0)
            cumulative = np.vstack((np.zeros((1, K)), np.cumsum(ordered_rate, axis=0)))  # R_0..R_n
            ordered_price = np.take_along_axis(snr_price[links], receiver.chain, axis=0)
            step = ordered_price * (_chain_slope(cumulative[1:]) - _chain_slope(cumulative[:-1]))
            suffix = np.vstack((np.cumsum(step[::-1], axis=0)[::-1], np.zeros((1, K))))  # sum_{i >= j}, j = 1..n+1
        for link in candidates:
            if n:
                place = np.sum(ordered_gain < network.gain[link], axis=0)  # j - 1: members weaker than the link
                columns = np.arange(K)
                cost[link] = snr_price[link] * _chain_slope(cumulative[place, columns]) + suffix[place, columns]
            else:
                cost[link] = snr_price[link] * _LN2
    reduced = cost - value
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        best_rate = np.clip(np.log2(value / (snr_price * _LN2)), 0.0, network.largest_rate)
        own = np.where(value > snr_price * _LN2, value * best_rate - snr_price * np.expm1(_LN2 * best_rate), 0.0)
    saving = np.minimum(np.maximum(-reduced, 0.0) * network.largest_rate, np.nan_to_num(own, nan=0.0, posinf=0.0))
    return reduced, np.maximum(saving, 0.0)


def _violated_faces(network: _Network, power: np.ndarray, rate: np.ndarray, faces: list[_Face]) -> list[_Face]:
    """The most violated face of every receiver and interval where it exceeds its bound (exact oracle),
    grouped by face; a face already imposed at an interval is not added there again."""
    problem = network.problem
    imposed = {}
    for face in faces:
        imposed.setdefault((face.receiver, face.members), np.zeros(network.K, dtype=bool))[face.intervals] = True
    new = []
    for number, receiver in enumerate(network.receivers):
        if len(receiver.links) < 2:
            continue
        snr = power[receiver.links] * network.snr_per_power[receiver.links]
        found = membership(rate[receiver.links] * problem.bandwidth_Hz, snr, problem.bandwidth_Hz)
        violated = found.excess_bps > FACE_TOLERANCE_REL * problem.bandwidth_Hz
        groups: dict[tuple[int, ...], list[int]] = {}
        for k in np.flatnonzero(violated):
            members = tuple(int(receiver.links[i]) for i in np.flatnonzero(found.members[:, k]))
            if imposed.get((number, members), np.zeros(network.K, dtype=bool))[k]:
                continue
            groups.setdefault(members, []).append(int(k))
        new += [_Face(number, members, np.array(where)) for members, where in groups.items()]
    return new


class _Nlp:
    """The NLP of one round: the decoding chains, buffers and, with powers, extra faces and power limits.

    Without powers (``with_powers=False``) the unknowns are the rates alone and the objective is the
    least power that carries them, ``sum_j (c_j - c_{j+1}) (2^{R_j} - 1)`` per receiver and interval
    (``c_j`` the price of a unit of received SNR of the ``j``-th weakest, ``R`` in units of B): the
    problem without power limits, smooth, convex, with linear constraints only.
    """

    def __init__(self, network: _Network, faces: list[_Face], power: np.ndarray, rate: np.ndarray,
                 with_powers: bool = True) -> None:
        K, L = network.K, len(network.links)
        self.network, self.with_powers = network, with_powers
        self.layout, self.rows, self.face_rows, self.prefix_rows = Layout(), Rows(), Rows(), Rows()
        self.active = active = np.flatnonzero(network.active)
        self.unit_weight = network.max_power_W * network.dt_s / network.energy_scale_J  # objective per p / P_max
        self.power = np.full((L, K), -1)
        self.rate = np.full((L, K), -1)
        if with_powers:
            self.power[active] = self.layout.add(len(active) * K, 0.0, 1.0, np.clip(power[active], 0.0, 1.0).ravel()
                                                 ).reshape(len(active), K)
        upper = network.largest_rate[active]
        self.rate[active] = self.layout.add(len(active) * K, 0.0, upper.ravel(),
                                            np.clip(rate[active], 0.0, upper).ravel()).reshape(len(active), K)
        self.chain_rates, self.chain_snr, self.chain_scale = [], [], []
        self.least_power_weights = []
        for receiver in network.receivers:
            if len(receiver.links):
                self._add_chain(receiver, power, rate)
        self.face_snr, self.face_scale = [], []
        for face in faces if with_powers else ():
            self._add_face(face, power)
        self.face_constraints = sum(len(face.intervals) for face in faces) * with_powers + sum(
            len(receiver.links) * K for receiver in network.receivers)
        # per node and interval: the powers of its links within P_max (scaled: sum p / P_max <= 1)
        self._budget_rows = {}
        for node in network.problem.nodes:
            outgoing = network.outgoing[node.id]
            if len(outgoing) > 1 and with_powers:
                self._budget_rows[node.id] = self.rows.add(K, [(self.power[outgoing].T, 1.0)], -np.inf, 1.0)
        # Every node that holds data or may receive some keeps its data rows, whatever links this round
        # takes in: without them a node left with no outgoing link would drop its data.
        self._data_rows = {}
        for node in network.problem.nodes:
            if node.data_bits > 0 or len(network.outgoing[node.id]) or len(network.incoming[node.id]):
                self._add_buffer(node, rate)
        self._assemble()

    def _add_chain(self, receiver: _Receiver, power: np.ndarray, rate: np.ndarray) -> None:
        """``R_j = R_{j-1} + r_{sigma_j}`` along the receiver's chain; with powers also ``A_j`` and
        ``R_j <= B log2(1 + A_j)``, without them the least power of the ``R_j`` as the objective."""
        network, layout, rows = self.network, self.layout, self.rows
        K, n = network.K, len(receiver.links)
        chain_links = np.asarray(receiver.links)[receiver.chain]  # (n, K): link index per position
        intervals = np.broadcast_to(np.arange(K), (n, K))
        per_power = np.take_along_axis(network.snr_per_power[receiver.links], receiver.chain, axis=0)
        cumulative_rate = np.cumsum(np.take_along_axis(np.maximum(rate[receiver.links], 0), receiver.chain, axis=0),
                                    axis=0)
        if not self.with_powers:
            # the least power of the prefix sums R_j = sum_{i <= j} r_{sigma_i}, as an objective
            with np.errstate(divide="ignore"):
                price = np.where(per_power > 0, self.unit_weight[chain_links] / per_power, np.inf)
            following = np.vstack((price[1:], np.zeros((1, K))))
            # zero-gain links sort first and carry nothing: their R_j is 0
            self.least_power_weights.append(np.where(np.isfinite(price), price - following, 0.0).ravel())
            members = np.broadcast_to(self.rate[chain_links, intervals].T[None], (n, K, n))  # (j, k, i)
            prefix = np.broadcast_to((np.arange(n)[None, :] <= np.arange(n)[:, None])[:, None, :], (n, K, n))
            self.prefix_rows.add(n * K, [(members.reshape(n * K, n), prefix.reshape(n * K, n))], -np.inf, np.inf)
            return
        rate_upper = physics.capacity_bps(receiver.full_snr, 1.0)
        rate_columns = layout.add(n * K, 0.0, rate_upper.ravel(),
                                  np.minimum(cumulative_rate, rate_upper).ravel()).reshape(n, K)
        previous_rate = np.vstack((rate_columns[:1], rate_columns[:-1]))
        first = np.vstack((np.zeros((1, K)), np.ones((n - 1, K))))
        rows.add(n * K, [(rate_columns, 1.0), (previous_rate, -first),
                         (self.rate[chain_links, intervals], -1.0)], 0.0, 0.0)
        cumulative_snr = np.cumsum(per_power * np.take_along_axis(np.clip(power[receiver.links], 0, 1),
                                                                  receiver.chain, axis=0), axis=0)
        snr_columns = layout.add(n * K, 0.0, 1.0, np.clip(cumulative_snr / receiver.full_snr, 0, 1).ravel())
        snr_columns = snr_columns.reshape(n, K)
        previous_scale = np.vstack((np.zeros((1, K)), receiver.full_snr[:-1])) / receiver.full_snr
        previous_snr = np.vstack((snr_columns[:1], snr_columns[:-1]))
        # A_j - A_{j-1} - a_{sigma_j} = 0, divided by the scale of A_j
        rows.add(n * K, [(snr_columns, 1.0), (previous_snr, -previous_scale),
                         (self.power[chain_links, intervals], -per_power / receiver.full_snr)], 0.0, 0.0)
        self.chain_rates.append(rate_columns.ravel())
        self.chain_snr.append(snr_columns.ravel())
        self.chain_scale.append(receiver.full_snr.ravel())

    def _add_face(self, face: _Face, power: np.ndarray) -> None:
        """A face beyond the chain: its rates sum to at most ``B log2(1 + y)``, ``y`` their SNR over the
        full set's scale."""
        network = self.network
        receiver = network.receivers[face.receiver]
        members = np.asarray(face.members)
        scale = receiver.full_snr[-1, face.intervals]
        per_power = network.snr_per_power[members][:, face.intervals]
        snr_now = np.sum(np.clip(power[members][:, face.intervals], 0, 1) * per_power, axis=0)
        y = self.layout.add(len(face.intervals), 0.0, 1.0, np.clip(snr_now / scale, 0.0, 1.0))
        self.rows.add(len(y), [(y, 1.0), (self.power[members][:, face.intervals].T, -(per_power / scale).T)], 0.0, 0.0)
        self.face_rows.add(len(y), [(self.rate[members][:, face.intervals].T, 1.0)], -np.inf, np.inf)
        self.face_snr.append(y)
        self.face_scale.append(scale)

    def _add_buffer(self, node, rate: np.ndarray) -> None:
        """The node's data, as in :mod:`.transcription` (in units of ``B T``): a source that receives
        nothing sends its load; a relay's buffer ``s`` balances what it receives and sends,
        ``0 <= s <= M``, empty at the end."""
        network, K = self.network, self.network.K
        outgoing, incoming = network.outgoing[node.id], network.incoming[node.id]
        data_scale_bits = network.problem.bandwidth_Hz * network.problem.horizon_s
        load = node.data_bits / data_scale_bits
        if not len(incoming):
            self._data_rows[node.id] = self.rows.add(1, [(self.rate[outgoing].ravel(), 1.0 / K)], load, load)
            return
        upper = np.full(K, node.buffer_bits / data_scale_bits)
        upper[-1] = 0.0
        sent = np.sum(np.maximum(rate[outgoing], 0), axis=0)
        received = np.sum(np.maximum(rate[incoming], 0), axis=0)
        buffer = self.layout.add(K, 0.0, upper, np.clip(load + np.cumsum(received - sent) / K, 0.0, upper))
        previous = np.concatenate(([buffer[0]], buffer[:-1]))
        first = np.concatenate(([0.0], np.ones(K - 1)))
        initial = np.zeros(K)
        initial[0] = load
        self._data_rows[node.id] = self.rows.add(K, [
            (buffer, 1.0), (previous, -first),
            (self.rate[incoming].T, -1.0 / K), (self.rate[outgoing].T, 1.0 / K)], initial, initial)

    def _assemble(self) -> None:
        """The casadi expressions of the objective and the constraints, and their bounds."""
        import casadi

        def joined(parts: list, dtype=float) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

        size = self.layout.size
        z = self.z = casadi.MX.sym("z", size)
        self.linear_matrix = self.rows.matrix(size)
        self.chain_rates, self.chain_snr = joined(self.chain_rates, int), joined(self.chain_snr, int)
        self.chain_scale = joined(self.chain_scale)
        self.face_matrix = self.face_rows.matrix(size) if self.face_rows.count else None
        self.face_snr, self.face_scale = joined(self.face_snr, int), joined(self.face_scale)
        parts = [casadi.mtimes(self.linear_matrix, z)]
        if len(self.chain_rates):
            parts.append(z[self.chain_rates.tolist()]
                         - casadi.log1p(casadi.DM(self.chain_scale) * z[self.chain_snr.tolist()]) / _LN2)
        if self.face_matrix is not None:
            parts.append(casadi.mtimes(self.face_matrix, z)
                         - casadi.log1p(casadi.DM(self.face_scale) * z[self.face_snr.tolist()]) / _LN2)
        self.g = casadi.vertcat(*parts)
        nonlinear_rows = len(self.chain_rates) + len(self.face_snr)
        self.lbg = np.concatenate(self.rows.lower + [np.full(nonlinear_rows, -np.inf)])
        self.ubg = np.concatenate(self.rows.upper + [np.zeros(nonlinear_rows)])
        self.objective_weights = np.zeros(size)
        if self.with_powers:
            self.objective_weights[self.power[self.active].ravel()] = np.repeat(self.unit_weight[self.active],
                                                                                self.network.K)
            self.objective = casadi.dot(casadi.DM(self.objective_weights), z)
        else:
            self.prefix_matrix = self.prefix_rows.matrix(size)
            self.least_power_weights = joined(self.least_power_weights)
            self.objective = casadi.dot(casadi.DM(self.least_power_weights),
                                        casadi.expm1(_LN2 * casadi.mtimes(self.prefix_matrix, z)))

    def objective_value(self, z: np.ndarray) -> float:
        """The objective at ``z`` [energy units of the NLP]."""
        if self.with_powers:
            return float(self.objective_weights @ z)
        return float(self.least_power_weights @ np.expm1(_LN2 * times(self.prefix_matrix, z)))

    def objective_gradient(self, z: np.ndarray) -> np.ndarray:
        if self.with_powers:
            return self.objective_weights
        slope = self.least_power_weights * _LN2 * np.exp2(times(self.prefix_matrix, z))
        return times_transpose(self.prefix_matrix, slope, len(z))

    def solve(self) -> NlpResult:
        problem = self.network.problem
        return solve_nlp(self.z, self.objective, self.g, x0=np.concatenate(self.layout.guess),
                         lbx=np.concatenate(self.layout.lower), ubx=np.concatenate(self.layout.upper),
                         lbg=self.lbg, ubg=self.ubg, max_iterations=problem.max_iterations,
                         tolerance=problem.ipopt_tolerance * _TIGHTER_TOLERANCE, ipopt_options=METIS)

    def link_values(self, result: NlpResult) -> tuple[np.ndarray, np.ndarray]:
        """Scaled powers and rates per link (L, K) of a solution (0 on links not taken in)."""
        power, rate = np.zeros(self.power.shape), np.zeros(self.rate.shape)
        power[self.active], rate[self.active] = result.x[self.power[self.active]], result.x[self.rate[self.active]]
        return power, rate

    def lower_bound_J(self, result: NlpResult) -> float:
        """A lower bound on the optimum of this round's convex problem (its transmit energy), from Ipopt's
        multipliers [J] (:func:`._ipopt.lagrangian_lower_bound`)."""
        def evaluate(z: np.ndarray, lam: np.ndarray):
            return (self.objective_value(z), self._constraints(z),
                    self.objective_gradient(z) + self._jacobian_transpose(z, lam))

        bound = lagrangian_lower_bound(result.x, result.lam_g, lbx=np.concatenate(self.layout.lower),
                                       ubx=np.concatenate(self.layout.upper), lbg=self.lbg, ubg=self.ubg,
                                       evaluate=evaluate)
        return bound * self.network.energy_scale_J

    def _constraints(self, z: np.ndarray) -> np.ndarray:
        linear = times(self.linear_matrix, z)
        chain = z[self.chain_rates] - np.log1p(self.chain_scale * z[self.chain_snr]) / _LN2
        parts = [linear, chain]
        if self.face_matrix is not None:
            parts.append(times(self.face_matrix, z) - np.log1p(self.face_scale * z[self.face_snr]) / _LN2)
        return np.concatenate(parts)

    def _jacobian_transpose(self, z: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """``J(z)^T lam`` of :meth:`_constraints`."""
        count = self.rows.count
        result = times_transpose(self.linear_matrix, lam[:count], len(z))
        chain_lam = lam[count:count + len(self.chain_rates)]
        np.add.at(result, self.chain_rates, chain_lam)
        np.add.at(result, self.chain_snr,
                  -chain_lam * self.chain_scale / ((1.0 + self.chain_scale * z[self.chain_snr]) * _LN2))
        if self.face_matrix is not None:
            face_lam = lam[count + len(self.chain_rates):]
            result += times_transpose(self.face_matrix, face_lam, len(z))
            np.add.at(result, self.face_snr,
                      -face_lam * self.face_scale / ((1.0 + self.face_scale * z[self.face_snr]) * _LN2))
        return result

    def data_prices_J_per_bit(self, result: NlpResult) -> dict[str, float]:
        """dE/dD per node from the first row of its data (or buffer) constraint [J/bit]."""
        data_scale_bits = self.network.problem.bandwidth_Hz * self.network.problem.horizon_s
        return {node: -self.network.energy_scale_J * float(result.lam_g[rows[0]]) / data_scale_bits
                for node, rows in self._data_rows.items()}
