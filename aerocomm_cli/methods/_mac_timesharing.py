"""``mac``'s tied prices: nodes whose prices tie time-share their decoding orders.

Where prices tie, the optimum lies inside a face of the capacity regions. The split of a tied
group's data among its nodes is a point of the base polytope of a polymatroid whose vertices are
its decoding orders; Wolfe's minimum-norm-point algorithm writes the demands as a convex
combination of a few orders, or finds the nodes no time-sharing serves enough
(:func:`time_sharing`). Twins (nodes with the same gains, links and power limit) share their
powers in proportion to their data (:func:`shared_between_twins`). The method is described in
:mod:`aerocomm_cli.methods.mac`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerocomm_cli.methods._mac_intervals import Point

TOLERANCE = 1e-9
"""Largest shortfall (or excess) [-] of the data a group of prices delivers, relative to its demand, where the
search stops (and of a node's, within 10 times this, where the result is certified)."""


def shared_between_twins(power: np.ndarray, mu: np.ndarray, twins: list[np.ndarray], demand: np.ndarray,
                          max_power: np.ndarray) -> np.ndarray:
    """The powers (K x A x N) with each set of tied twins' powers shared in proportion to their data.

    Twins (the same gains, links and power limit: mirror-image tracks) with the same price enter
    every interval's problem through the sum of their powers alone; how they split it is left to
    rounding, and the split decides which time-sharing of their decoding orders can meet their
    demands. In proportion to the demands, it can wherever any split can (to first order in the
    SNR); where a share would exceed the power limit, the split is kept.
    """
    power = power.copy()
    for alike in twins:
        for price in np.unique(mu[alike]):
            tied = alike[mu[alike] == price]
            if len(tied) < 2:
                continue
            share = demand[tied] / demand[tied].sum()
            shared = power[:, :, tied].sum(axis=2, keepdims=True) * share
            fits = np.all(shared.sum(axis=1) <= max_power[tied] * (1 + 1e-12), axis=1)  # per interval
            power[np.ix_(fits, np.arange(power.shape[1]), tied)] = shared[fits]
    return power


def group_rates(members: np.ndarray, point: Point, snr_per_W: np.ndarray, beta: np.ndarray):
    """The rates of a group of tied nodes at each of its corners: a function of an order of the members
    (decoded last to first) that gives their rates [bit/s], K x A x len(members), in ``members``'
    order. The nodes priced above the group interfere with it, those below do not."""
    first = int(np.flatnonzero(point.order == members[0])[0])
    above = point.order[:first]
    interference = np.sum(snr_per_W[:, :, above] * point.power[:, :, above], axis=2)  # K x A
    received = snr_per_W[:, :, members] * point.power[:, :, members]
    column = {node: j for j, node in enumerate(members)}

    def rates(decoded_last_first: np.ndarray) -> np.ndarray:
        columns = np.array([column[node] for node in decoded_last_first])
        cumulative = interference[..., None] + np.cumsum(received[..., columns], axis=2)
        corner = beta[None, :, None] * np.diff(np.log1p(cumulative), axis=2,
                                               prepend=np.log1p(interference)[..., None])
        out = np.empty_like(corner)
        out[..., columns] = corner
        return out

    return rates


class _Sharing(NamedTuple):
    """How a group of tied nodes shares its decoding orders (:func:`time_sharing`).

    Attributes
    ----------
    met : bool
        True when the shares meet every member's demand (to ``TOLERANCE``).
    weights : np.ndarray
        The share of time of each order in every interval [-] (sum 1).
    orders : list of np.ndarray
        Those orders (the members, decoded last to first).
    short : np.ndarray
        What the shares deliver minus the demands, in shares of each demand [-] (negative: a node
        no time-sharing serves enough).
    """

    met: bool
    weights: np.ndarray
    orders: list
    short: np.ndarray


def time_sharing(members: np.ndarray, point: Point, snr_per_W: np.ndarray, beta: np.ndarray, dt: float,
                  demand: np.ndarray) -> _Sharing:
    """Wolfe's minimum-norm-point algorithm: the time-sharing of a tied group's decoding orders nearest
    its demands.

    What the group delivers over all its decoding orders is the base polytope of a polymatroid (the
    sum over intervals and APs of each region's), whose vertices are the orders (the greedy
    algorithm: sorting by a weight gives the vertex that maximizes it). Measured in shares of each
    node's demand [-], the point nearest the demands (scaled to what the group delivers in total)
    is found as a convex combination of a few vertices. A single group (one member) is its own
    vertex.
    """
    rates = group_rates(members, point, snr_per_W, beta)
    need = demand[members]
    target = float(point.bits[members].sum()) / float(need.sum())  # every member's share, the group's total met

    def vertex(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        order = members[np.argsort(-weights / need, kind="stable")]
        return rates(order).sum(axis=(0, 1)) * dt / need, order

    order = point.order[np.isin(point.order, members)]
    x = point.bits[members] / need  # the vertex of the order the point has
    points, orders, weights = [x], [order], np.ones(1)
    tolerance = 0.1 * TOLERANCE * target
    for _ in range(20 * len(members) + 50):
        if np.max(np.abs(x - target)) <= tolerance:
            break
        q, order = vertex(target - x)
        if (target - x) @ (q - x) <= 0.25 * tolerance**2:
            break  # x is the nearest point: the demands lie outside
        points.append(q)
        orders.append(order)
        weights = np.append(weights, 0.0)
        while True:  # the nearest point of the hull of ``points``: of their affine hull, or towards it
            differences = np.reshape(points[1:], (-1, len(members))) - points[0]
            coefficients = np.linalg.lstsq(differences.T, target - points[0], rcond=None)[0]
            affine = np.concatenate(([1 - coefficients.sum()], coefficients))
            if np.all(affine > 0):
                weights = affine
                break
            falling = (affine <= 0) & (weights > affine)
            theta = float(np.min(weights[falling] / (weights[falling] - affine[falling]))) if falling.any() else 0.0
            weights = (1 - theta) * weights + theta * affine
            keep = weights > 1e-15
            keep[np.flatnonzero(falling)[np.argmin(weights[falling])] if falling.any() else -1] = False
            points = [p for p, k in zip(points, keep, strict=True) if k]
            orders = [o for o, k in zip(orders, keep, strict=True) if k]
            weights = weights[keep] / weights[keep].sum()
        nearer = weights @ np.array(points)
        if np.linalg.norm(nearer - target) >= np.linalg.norm(x - target):
            break  # no nearer point in floating point
        x = nearer
    return _Sharing(bool(np.max(np.abs(x - target)) <= tolerance), weights, orders, x - target)
