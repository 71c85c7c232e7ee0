"""``network``'s data: the fixed trajectories' gains and decoding chains, and the links of the first round.

:class:`Network` holds every link's gain per interval and, for the links a round takes in, each
receiver's decoding chain (:class:`Receiver`); :class:`Face` is a face imposed beyond a chain;
:func:`first_links` picks the links the first round starts with. The method is described in
:mod:`aerocomm_cli.methods.network`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem

FIRST_NEIGHBOURS = 1
"""With relaying, each node starts with its links to access points and, at every interval, to this
many neighbours (:func:`first_links`); the prices of the solution then call in any other link that
would save energy."""


@dataclass
class Receiver:
    """One receiver's links and decoding chain."""

    id: str
    links: list[int]
    """Indices into ``problem.links`` of its incoming links."""
    chain: np.ndarray
    """(n, K): per interval the links (positions in ``links``) from weakest to strongest gain."""
    full_snr: np.ndarray
    """(n, K): ``A_j`` at full power of every chain member up to ``j`` (the scale of ``A_j``)."""


@dataclass
class Face:
    """A face imposed beyond the chain: receiver (index into ``problem.receivers``), members (link
    indices), intervals."""

    receiver: int
    members: tuple[int, ...]
    intervals: np.ndarray


class Network:
    """The fixed-trajectory data of a problem: gains, chains, scales."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        K = problem.intervals
        self.K = K
        self.dt_s = problem.horizon_s / K
        self.links = list(problem.links)
        self.index = {link: i for i, link in enumerate(self.links)}
        self.max_power_W = np.array([problem.node(source).max_power_W for source, _ in self.links])
        self.gain = midpoint_gains(problem, self.links)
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
            self.receivers.append(Receiver(receiver, links, chain, np.where(full > 0, full, 1.0)))


def first_links(network: Network) -> np.ndarray:
    """The links of the first round (bool per link): all of them where there are few, else each node's
    links to access points and, at every interval, to its :data:`FIRST_NEIGHBOURS` best neighbours
    (by gain) among those that hear an access point better than it does: the links a route towards
    the access points would take."""
    problem = network.problem
    if len(network.links) <= (FIRST_NEIGHBOURS + 1) * len(problem.nodes):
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
        ranked = np.argsort(-np.where(closer, network.gain[to_nodes], -np.inf), axis=0)[:FIRST_NEIGHBOURS]
        chosen = np.take_along_axis(closer, ranked, axis=0)
        active[to_nodes[np.unique(ranked[chosen])]] = True
    return active | _route_links(network)


def _route_links(network: Network) -> np.ndarray:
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
