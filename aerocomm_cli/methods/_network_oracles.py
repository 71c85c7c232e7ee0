"""``network``'s checks of a round's solution: its least powers, the faces it violates, the links it prices in.

:func:`least_powers` decodes each receiver's chain weakest last; :func:`violated_faces` asks the exact
oracle (:func:`aerocomm_cli.core.polymatroid.membership`) for the most violated face of every receiver
and interval; :func:`link_prices` prices the links left out by the multipliers of the solution. The
method is described in :mod:`aerocomm_cli.methods.network`.
"""

from __future__ import annotations

import numpy as np

from aerocomm_cli.core.polymatroid import membership
from aerocomm_cli.methods._ipopt import NlpResult
from aerocomm_cli.methods._network_data import Face, Network
from aerocomm_cli.methods._network_nlp import Nlp
from aerocomm_cli.core.polymatroid import FACE_TOLERANCE_REL

_LN2 = np.log(2.0)


def least_powers(network: Network, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def link_prices(network: Network, nlp: Nlp, result: NlpResult, rate: np.ndarray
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


def violated_faces(network: Network, power: np.ndarray, rate: np.ndarray, faces: list[Face]) -> list[Face]:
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
        new += [Face(number, members, np.array(where)) for members, where in groups.items()]
    return new
