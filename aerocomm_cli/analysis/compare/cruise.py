"""The cruise policies' network on the optimum's grid: the links it uses, their gains, power
splits and SIC orders, and the buffers followed event by event through each interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerocomm_cli.core.waterfill import band_powers_W
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution

_USED_SHARE = 1e-3
"""A link is used by the optimum when it carries this share of its source's transmit energy."""
_MAX_PIECES = 20
"""Pieces per node and interval the buffer simulation follows events for (each node empties, fills or
stops a few times at most); beyond, the rest of the interval is one piece."""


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
class CruiseNetwork:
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
    def of(cls, problem: Problem, optimum: Solution) -> CruiseNetwork:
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
        snr = midpoint_gains(problem, links) / problem.noise_power_W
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
