"""Exact capacity-region membership without enumerating the region's ``2^n - 1`` faces.

The capacity region of a receiver hearing ``n`` transmitters in one interval is the polymatroid

    C = {r >= 0 : r(S) <= f(S) for every non-empty S},    f(S) = B log2(1 + a(S)),

``a_i = eta_i p_i / sigma^2`` the received SNR of transmitter ``i`` and ``r(S)``, ``a(S)`` sums over
``S``. The functions here find, per interval, the face ``S`` with the largest excess
``r(S) - f(S)`` and, per transmitter, the tightest face it belongs to, from ``n (n + 1)``
candidate faces instead of ``2^n - 1``: 4160 for 64 transmitters.

**Why the candidates suffice (exact).** ``phi(x) = B log2(1 + x)`` is concave and increasing, so
it is the least of its tangents, ``phi(x) = min_{l > 0} (l x + c(l))``, the minimum attained at
``l = phi'(x)``. Let ``S*`` maximize ``r(S) - f(S)`` and ``l* = phi'(a(S*)) > 0``. Then for every ``S``

    r(S) - f(S)  >=  r(S) - l* a(S) - c(l*) = sum_{i in S} (r_i - l* a_i) - c(l*),

with equality at ``S*``. The right side is modular: ``S*`` maximizes it, and so does every set
that holds each ``i`` with ``r_i > l* a_i`` and none with ``r_i < l* a_i``, in particular a
*prefix* ``P_j`` (the first ``j``) of the transmitters sorted by ``r_i / a_i``, largest first:
the SIC order, the most rate per unit of SNR decoded last (:func:`sic_order`). Such a prefix has
``r(P_j) - f(P_j) >=`` its modular bound ``=`` that of ``S*`` ``= r(S*) - f(S*)``: it is a
maximizer too. Among the faces that hold a given transmitter ``i`` the same argument applies to
``f(S + i)``, a concave function of ``a(S)`` shifted by ``a_i``: the best is ``i`` added to a
prefix of the others, which is ``P_j + i`` for some ``j`` in ``0..n``. The candidates
``P_j + i`` (``i`` in ``1..n``, ``j`` in ``0..n``) are non-empty, so they hold the most violated
non-empty face, also where every face is slack (the largest excess is then negative). The
tightest face of ``i``, ``min f(S) / r(S)`` over ``S`` holding ``i`` with ``r(S) > 0``, is the
same problem with the rates weighted by that minimum ``t``: ``t r(S) - f(S) <= 0`` for every
such ``S``, with equality at the tightest face; among the maximizing candidates the largest
(every tie included) carries at least its rate, so it has ``r > 0`` and the ratio ``t``.

Transmitters with no SNR (``a_i = 0``) sort first when they have a rate (their faces are
violated by it) and last otherwise; a negative SNR (a negative power, which the bounds check
rejects) is sorted as if it were none, where the argument does not hold.

**Tolerance.** In exact arithmetic the results are those of enumerating every face. In floating
point they differ by round-off alone: the sums are accumulated in another order and the ratios
that sort the transmitters are rounded (two transmitters whose ratios agree to the last bit may
be taken in either order, which changes a face's excess by round-off). The tests compare with
enumeration up to 12 transmitters to 1e-9 of the largest sum rate.

Every function takes arrays of shape (n, m): ``n`` transmitters, ``m`` intervals or instants,
each with its own region; a 1-D array is one region. Memory is a few ``n (n + 1) m`` arrays:
split long ``m`` into chunks.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aerocomm_cli.core.physics import capacity_bps

FACE_TOLERANCE_REL = 1e-7
"""A face counts as violated when its sum rate exceeds its bound by this fraction of ``B`` [-]."""


def sic_order(rates_bps: np.ndarray, snr: np.ndarray) -> np.ndarray:
    """The transmitters by rate per unit of received SNR, largest first: the order whose prefixes
    hold the most violated face of each region (module docstring).

    Parameters
    ----------
    rates_bps : ndarray, (n, m)
        Rates [bit/s].
    snr : ndarray, (n, m)
        Received SNR ``eta p / sigma^2`` [-].

    Returns
    -------
    ndarray of int, (n, m)
        Per column, the transmitter indices: the first is decoded last (interference-free).
    """
    rates_bps, snr = np.asarray(rates_bps, dtype=float), np.asarray(snr, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        key = np.where(snr > 0, rates_bps / snr, np.where(rates_bps > 0, np.inf, -np.inf))
    return np.argsort(-key, axis=0, kind="stable")


class Membership(NamedTuple):
    """Where each region's rates stand against its faces (:func:`membership`)."""

    excess_bps: np.ndarray
    """(m,): ``r(S) - B log2(1 + a(S))`` of the most violated non-empty face [bit/s]; positive where
    the rates are outside the region, at most 0 inside it."""
    members: np.ndarray
    """(n, m) bool: that face, the transmitters it holds."""
    tightest: np.ndarray
    """(n, m): per transmitter, ``min f(S) / r(S)`` over the faces ``S`` that hold it with ``r(S) > 0``
    [-], infinite where there is none: the factor by which its rate fits its tightest face. Scaling
    every rate by its transmitter's factor gives a point of the region (each face then carries at
    most its bound)."""


def membership(rates_bps: np.ndarray, snr: np.ndarray, bandwidth_Hz: float) -> Membership:
    """Each region's most violated face and each transmitter's tightest face, exactly.

    As enumerating every face (module docstring), from ``n (n + 1)`` candidates per region.

    Parameters
    ----------
    rates_bps : ndarray, (n, m) or (n,)
        Rates [bit/s] of ``n >= 1`` transmitters.
    snr : ndarray, (n, m) or (n,)
        Received SNR ``eta p / sigma^2`` [-], at least 0.
    bandwidth_Hz : float
        The receiver's band ``B`` [Hz].

    Returns
    -------
    Membership
        Of shapes (m,) and (n, m), or () and (n,) for one region.
    """
    rates_bps, snr = np.asarray(rates_bps, dtype=float), np.asarray(snr, dtype=float)
    if rates_bps.shape != snr.shape or rates_bps.ndim not in (1, 2) or not len(rates_bps):
        raise ValueError(f"rates and SNR must have one shape (n,) or (n, m), n >= 1, got {rates_bps.shape} and "
                         f"{snr.shape}")
    if rates_bps.ndim == 1:
        return Membership(*(value[..., 0] for value in membership(rates_bps[:, None], snr[:, None], bandwidth_Hz)))
    n, m = rates_bps.shape
    order = sic_order(rates_bps, snr)
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(n)[:, None], axis=0)
    # The candidates P_j + i, indexed (column, i, j) (contiguous in the candidates): i is in P_j,
    # the first j of the order, iff rank_i < j.
    outside = rank.T[:, :, None] >= np.arange(n + 1)
    sums_bps = outside * rates_bps.T[:, :, None]
    sums_bps += _prefix_sums(rates_bps, order)[:, None, :]
    bounds_bps = outside * snr.T[:, :, None]
    bounds_bps += _prefix_sums(snr, order)[:, None, :]
    bounds_bps = capacity_bps(bounds_bps, bandwidth_Hz)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = bounds_bps / sums_bps
    ratio[~(sums_bps > 0)] = np.inf
    tightest = np.min(ratio, axis=2).T
    sums_bps -= bounds_bps  # now the excess
    excess = sums_bps.reshape(m, n * (n + 1))
    best = np.argmax(excess, axis=1)
    holder, prefix = np.divmod(best, n + 1)
    members = (rank < prefix) | (np.arange(n)[:, None] == holder)
    return Membership(excess[np.arange(m), best], members, tightest)


def _prefix_sums(values: np.ndarray, order: np.ndarray) -> np.ndarray:
    """(m, n + 1): the sums of ``values`` (n, m) over the first j of ``order``, j = 0..n."""
    sorted_values = np.take_along_axis(values, order, axis=0).T
    return np.concatenate((np.zeros((len(sorted_values), 1)), np.cumsum(sorted_values, axis=1)), axis=1)


def subset_masks(count: int) -> np.ndarray:
    """Every non-empty subset of ``count`` items as rows of a boolean matrix ((2^count - 1) x count):
    the faces of a region of ``count`` transmitters, enumerated."""
    codes = np.arange(1, 2**count)
    return ((codes[:, None] >> np.arange(count)) & 1).astype(bool)


def decoding_ranks(rates_bps: np.ndarray, snr: np.ndarray, sending: np.ndarray, bandwidth_Hz: float) -> np.ndarray:
    """The SIC decoding order of rates on the boundary of their regions: per transmitter its rank.

    The tight faces of a region form a chain ``S_1 ⊂ S_2 ⊂ ...``; a transmitter in a smaller tight
    set is decoded later (it sees less interference). The chain is found greedily among the sending
    transmitters: grow ``S`` by the transmitter whose face ``S + {i}`` has the least slack
    ``B log2(1 + a(S + i)) - r(S + i)``.

    Parameters
    ----------
    rates_bps : ndarray, (n, m)
        Rates [bit/s].
    snr : ndarray, (n, m)
        Received SNR ``eta p / sigma^2`` [-].
    sending : ndarray of bool, (n, m)
        Which transmitters send in each region.
    bandwidth_Hz : float
        The receiver's band ``B`` [Hz].

    Returns
    -------
    ndarray, (n, m)
        0 for the transmitter decoded first (against the most interference), up to one less than
        the senders for the one decoded last (interference-free); NaN where it sends nothing.
    """
    count, intervals = rates_bps.shape
    chosen = np.zeros((count, intervals), dtype=bool)
    rank = np.full((count, intervals), np.nan)
    columns = np.arange(intervals)
    for step in range(count):
        slack = np.full((count, intervals), np.inf)
        for n in range(count):
            members = chosen.copy()
            members[n] = True
            bound = capacity_bps(np.sum(snr * members, axis=0), bandwidth_Hz)
            candidate = sending[n] & ~chosen[n]
            slack[n, candidate] = (bound - np.sum(rates_bps * members, axis=0))[candidate]
        pick = np.argmin(slack, axis=0)
        valid = np.isfinite(slack[pick, columns])
        chosen[pick[valid], columns[valid]] = True
        rank[pick[valid], columns[valid]] = step  # picked first = decoded last
    return (sending.sum(axis=0) - 1) - rank


def two_user_priority(rates_bps: np.ndarray, snr: np.ndarray, sending: np.ndarray, bandwidth_Hz: float) -> np.ndarray:
    """The priority ``rho`` in [0, 1] of two transmitters' rates (paper, Section V-B), per region.

    ``r_1 = rho R_1(1) + (1 - rho) R_1(2)``: ``R_1(1) = B log2(1 + a_1)`` with transmitter 1 decoded
    last, ``R_1(2) = B log2(1 + a_1 / (1 + a_2))`` decoded first.

    Parameters
    ----------
    rates_bps, snr, sending : ndarray, (2, m)
        As in :func:`decoding_ranks` [bit/s], [-], bool.
    bandwidth_Hz : float
        ``B`` [Hz].

    Returns
    -------
    ndarray, (m,)
        ``rho`` [-]; NaN where not both send.
    """
    first_last = capacity_bps(snr[0], bandwidth_Hz)
    first_first = capacity_bps(snr[0] / (1 + snr[1]), bandwidth_Hz)
    both = sending[0] & sending[1]
    rho = np.full(rates_bps.shape[1], np.nan)
    spread = first_last - first_first
    rho[both] = np.clip((rates_bps[0, both] - first_first[both]) / spread[both], 0.0, 1.0)
    return rho
