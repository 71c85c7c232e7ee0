"""``mac``'s per-interval power problem: at given prices of data, each interval's powers.

Per interval, over each node's capped simplex of powers (one power per link, summed at most its
``P_max``)::

    min_p  sum_{a,n} p_an - sum_a sum_j w_j beta_a ln(1 + X_aj)

with ``X_aj`` the SNR at access point ``a`` of the j dearest nodes, ``w_j`` the decrements of the
sorted prices [J/bit] and ``beta_a = B / ln 2`` [bit/s]: a two-metric projected Newton method
(Bertsekas), all intervals at once (:func:`interval_powers`); and the derivatives of what the
optimal powers deliver in the prices (:func:`price_jacobian`), for the Newton step on the prices
(:mod:`aerocomm_cli.methods._mac_prices`). The method is described in :mod:`aerocomm_cli.methods.mac`.

Arrays are K x A x N (intervals, access points, nodes), the nodes in price order (dearest first)
inside the iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_INNER = 100
"""The most projected Newton steps on the intervals' powers at one set of prices."""
_STATIONARY = 1e-10
"""An interval's powers are optimal when its projected gradient [-] (each node's step scaled by
its P_max, so unit-free) is below this; relative to 1 + its largest gradient where a node has
several links (the projection onto that node's simplex rounds in proportion)."""
_REGULARIZATION = 1e-9
"""Added to the Newton systems' diagonals [-], relative to their largest entry. The Hessian nearly
vanishes along the powers of tied nodes whose channels (nearly) agree, where rounding would
otherwise move the powers of one against the other by orders of magnitude more than it is."""


@dataclass(frozen=True)
class Point:
    """The intervals' optimal powers at one set of prices, and what they deliver.

    ``order`` lists the nodes dearest first (decoded last), ties in the order given; ``power``
    and ``rate`` are K x A x N (the rates at the corner of that order); ``bits`` is each node's
    data delivered [bit]; ``dual_J`` the dual function ``E - mu . (bits - D)`` [J].
    """

    mu: np.ndarray
    order: np.ndarray
    power: np.ndarray
    rate: np.ndarray
    bits: np.ndarray
    dual_J: float
    stationary: bool


def _project(y: np.ndarray, cap: np.ndarray, mask: np.ndarray, coupled: bool) -> np.ndarray:
    """Euclidean projection of powers (K x A x N) onto ``{p >= 0 on links, 0 off them, sum_a p_an <= cap_n}``.

    Without ``coupled`` (no node with two links) that is clipping to ``[0, cap]``.
    """
    if not coupled:
        clipped = np.clip(y, 0.0, cap)
        return clipped if mask.all() else np.where(mask, clipped, 0.0)
    y = np.where(mask, np.maximum(y, 0.0), 0.0)
    over = y.sum(axis=1) > cap  # K x N
    if not over.any():
        return y
    ranked = -np.sort(-y, axis=1)
    levels = (np.cumsum(ranked, axis=1) - cap) / np.arange(1, y.shape[1] + 1)[:, None]
    last = np.maximum(np.sum(ranked > levels, axis=1) - 1, 0)
    level = np.take_along_axis(levels, last[:, None, :], axis=1)
    return np.where(over[:, None, :], np.maximum(y - level, 0.0), y)


def _per_interval(x: np.ndarray) -> np.ndarray:
    """K x A x N as K x (A N), for reductions per interval."""
    return x.reshape(len(x), -1)


def _objective(x: np.ndarray, c: np.ndarray, bw: np.ndarray) -> np.ndarray:
    """Per interval: ``sum p - sum_a sum_j w_j beta_a ln(1 + X_aj)`` (x, c in price order)."""
    return _per_interval(x).sum(axis=1) - _per_interval(np.log1p(np.cumsum(c * x, axis=2))) @ bw.ravel()


def _backtrack(p, step, g, c, bw, base, slack, cap, links, coupled, tries) -> tuple[np.ndarray, np.ndarray]:
    """Armijo backtracking along the projection arc ``P(p + t step)``, t = 1, 1/2, ...: per interval the
    first point that decreases the objective enough (``p`` where none does), and the intervals where
    none did."""
    chosen = p.copy()
    rows = np.arange(len(p))
    t = 1.0
    for _ in range(tries):
        trial = _project(p[rows] + t * step[rows], cap, links, coupled)
        decrease = np.minimum(_per_interval(g[rows] * (trial - p[rows])).sum(axis=1), 0.0)
        accept = _objective(trial, c[rows], bw) <= base[rows] + 1e-4 * decrease + slack[rows]
        chosen[rows[accept]] = trial[accept]
        rows = rows[~accept]
        if not len(rows):
            break
        t /= 2
    return chosen, rows


def _sorted(mu: np.ndarray, order: np.ndarray, snr_per_W, mask, max_power, beta):
    """The intervals' problem in ``order`` (dearest first): SNR per watt, links, caps, and the
    weights ``beta_a w_j`` [W s/bit * bit/s] of ``ln(1 + X_aj)``."""
    weight = mu[order] - np.append(mu[order][1:], 0.0)
    return snr_per_W[:, :, order], mask[:, order], max_power[order], beta[:, None] * weight


def _gradient(c: np.ndarray, p: np.ndarray, bw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cumulative SNRs ``X`` and the objective's gradient in the powers (in price order), K x A x N."""
    cumulative = np.cumsum(c * p, axis=2)
    return cumulative, 1 - c * np.cumsum((bw / (1 + cumulative))[..., ::-1], axis=2)[..., ::-1]


def _face(p, g, links, cap, coupled, margin_W=0.0) -> tuple[np.ndarray, np.ndarray]:
    """The working set: the powers held at a bound (``fixed``, K x A x N: within ``margin_W`` [W] of 0,
    or of the cap without several links, with the gradient pushing out) and the nodes whose cap binds
    with a positive multiplier estimate (``capped``, K x N, only where a node has several links)."""
    if not coupled:
        return (~links | ((p <= margin_W) & (g > 0)) | ((p >= cap - margin_W) & (g < 0)),
                np.zeros((len(p), p.shape[2]), dtype=bool))
    positive = p > 0
    used = positive.sum(axis=1)
    price = -np.sum(np.where(positive, g, 0.0), axis=1) / np.maximum(used, 1)  # of the cap, estimated
    capped = (p.sum(axis=1) >= cap * (1 - 1e-12)) & (used > 0) & (price > 0)
    fixed = ~links | ((p <= margin_W) & (g + np.where(capped, price, 0.0)[:, None, :] > 0))
    return fixed, capped & np.any(~fixed, axis=1)


def _face_solve(c, cumulative, bw, fixed, capped, coupled, right) -> np.ndarray:
    """Solve the Newton (KKT) system of each interval on its face for ``right`` (K x A x N x m):
    the Hessian of the objective on the free powers, one equality per capped node; 0 on fixed powers.

    ``H_ij = c_i c_j tail_max(i,j)`` per AP, ``tail_j = sum_{l >= j} beta w_l / (1 + X_l)^2``, and
    ``tail`` does not increase along the price order, so ``tail_max(i,j) = min(tail_i, tail_j)``.
    Regularized by ``_REGULARIZATION`` of its largest diagonal entry.
    """
    count, A, N = c.shape
    tail = np.cumsum((bw / (1 + cumulative) ** 2)[..., ::-1], axis=2)[..., ::-1]
    free = ~fixed & (c > 0)
    if not coupled:
        return _box_face_solve(c, tail, free, right)
    c_free = np.where(free, c, 0.0)
    hessian = np.minimum(tail[..., :, None], tail[..., None, :]) * c_free[..., :, None] * c_free[..., None, :]
    diagonal = np.arange(N)
    curvature = hessian[..., diagonal, diagonal]
    regularized = curvature + _REGULARIZATION * curvature.max(axis=-1, keepdims=True) + 1e-300
    hessian[..., diagonal, diagonal] = np.where(free, regularized, 1.0)  # identity rows for fixed powers
    size, columns, eye = A * N, right.shape[-1], np.eye(N)
    kkt = np.zeros((count, size + N, size + N))
    kkt[:, :size, :size] = (hessian[:, :, :, None, :] * np.eye(A)[None, :, None, :, None]).reshape(count, size, size)
    cap_rows = (np.where(capped[:, None, :] & free, 1.0, 0.0)[..., None] * eye).reshape(count, size, N)
    kkt[:, :size, size:] = cap_rows
    kkt[:, size:, :size] = cap_rows.transpose(0, 2, 1)
    kkt[:, size:, size:] = np.where(capped, 0.0, 1.0)[:, :, None] * eye
    stacked = np.concatenate((np.where(free[..., None], right, 0.0).reshape(count, size, columns),
                              np.zeros((count, N, columns))), axis=1)
    solution = np.linalg.solve(kkt, stacked)[:, :size].reshape(count, A, N, columns)
    return np.where(free[..., None], solution, 0.0)


def _box_face_solve(c: np.ndarray, tail: np.ndarray, free: np.ndarray, right: np.ndarray) -> np.ndarray:
    """:func:`_face_solve` where no node has two links (the faces are boxes): O(N) per interval and AP.

    On the free powers (in price order) ``H = D_c (T + Delta) D_c``, ``T_ab = tail_max(a,b)`` and
    ``Delta`` the regularization. With ``U`` the upper triangle of ones, ``T = U S U^T``, ``S`` the
    (non-negative) decrements of ``tail`` from one free power to the next; so ``y = c x`` solves
    ``(T + Delta) y = right / c`` where ``w = U^T y`` (prefix sums of y) solves the tridiagonal
    ``(S + U^-1 Delta U^-T) w = U^-1 right / c``: the Thomas algorithm, positive definite, no pivoting.
    """
    count, A, N = c.shape
    columns = right.shape[-1]
    ahead = np.argsort(~free, axis=2, kind="stable")  # the free powers first, in price order
    valid = np.arange(N) < free.sum(axis=2)[..., None]
    c_free = np.where(valid, np.take_along_axis(c, ahead, axis=2), 1.0)
    tail_free = np.where(valid, np.take_along_axis(tail, ahead, axis=2), 0.0)
    after = np.zeros((count, A, 1))
    decrement = tail_free - np.concatenate((tail_free[..., 1:], after), axis=2)
    curvature = np.where(valid, c_free**2 * tail_free, 0.0)  # the diagonal of H
    delta = np.where(valid, (_REGULARIZATION * curvature.max(axis=2, keepdims=True) + 1e-300) / c_free**2, 0.0)
    coupling = np.concatenate((delta[..., 1:], after), axis=2)  # -M_l,l+1 = -M_l+1,l
    diagonal = np.where(valid, decrement + delta + coupling, 1.0)
    scaled = np.where(valid[..., None], np.take_along_axis(right, ahead[..., None], axis=2) / c_free[..., None], 0.0)
    rhs = scaled - np.concatenate((scaled[:, :, 1:], np.zeros((count, A, 1, columns))), axis=2)
    # Thomas, the position axis first for contiguous rows.
    diagonal, coupling = np.moveaxis(diagonal, 2, 0).copy(), np.moveaxis(coupling, 2, 0).copy()
    prefix = np.moveaxis(rhs, 2, 0).copy()  # N x K x A x columns, becomes w
    ratio = np.empty_like(diagonal)
    ratio[0] = -coupling[0] / diagonal[0]
    prefix[0] /= diagonal[0][..., None]
    for position in range(1, N):
        pivot = diagonal[position] + coupling[position - 1] * ratio[position - 1]
        ratio[position] = -coupling[position] / pivot
        prefix[position] += coupling[position - 1][..., None] * prefix[position - 1]
        prefix[position] /= pivot[..., None]
    for position in range(N - 2, -1, -1):
        prefix[position] -= ratio[position][..., None] * prefix[position + 1]
    prefix = np.moveaxis(prefix, 0, 2)
    y = prefix - np.concatenate((np.zeros((count, A, 1, columns)), prefix[:, :, :-1]), axis=2)
    x_free = np.where(valid[..., None], y / c_free[..., None], 0.0)
    solution = np.zeros_like(x_free)
    np.put_along_axis(solution, ahead[..., None], x_free, axis=2)
    return solution


def interval_powers(mu, order, snr_per_W, mask, max_power, beta, start, most_steps=MAX_INNER
                     ) -> tuple[np.ndarray, int, bool]:
    """Per interval: min sum p - sum_a sum_j w_j beta_a ln(1 + X_aj) over each node's capped simplex.

    Two-metric projected Newton: the working set holds the powers within a margin of a bound
    (the projected gradient's size, at most 1 % of the cap) that the gradient, shifted by the
    node's cap multiplier, pushes out, and the caps that bind with a positive multiplier
    estimate; those powers take a gradient step, the others the Newton step of the quadratic
    model in that face (a KKT system with one row per capped node, :func:`_face_solve`), and the
    step follows the projection arc with backtracking; where that finds no descent, a
    projected-gradient step with backtracking. Arrays are K x A x N, the nodes in ``order``
    (dearest first); only intervals not yet stationary are iterated, for at most ``most_steps``.
    Returns the powers, the iterations and whether every interval became stationary.
    """
    c_all, links, cap, bw = _sorted(mu, order, snr_per_W, mask, max_power, beta)
    scale_W = np.where(cap > 0, cap, 1.0)
    coupled = bool(np.any(links.sum(axis=0) > 1))
    p_all = _project(start[:, :, order], cap, links, coupled)
    todo = np.arange(len(p_all))
    steps, stationary = 0, False
    for steps in range(1, most_steps + 1):
        c, p = c_all[todo], p_all[todo]
        cumulative, g = _gradient(c, p, bw)
        moved = _per_interval(np.abs(_project(p - g * scale_W, cap, links, coupled) - p) / scale_W).max(axis=1)
        if coupled:  # the projection onto a simplex rounds in proportion to the gradient
            moved /= 1 + _per_interval(np.abs(np.where(links, g, 0.0))).max(axis=1)
        done = moved <= _STATIONARY
        if done.all():
            stationary = True
            break
        keep = ~done
        todo, c, p, g, cumulative = todo[keep], c[keep], p[keep], g[keep], cumulative[keep]
        # Bertsekas' two-metric projection: the powers within a margin of a bound that the gradient pushes
        # out take a gradient step (to the bound), the others a Newton step in their face.
        margin_W = np.minimum(1e-2, moved[keep])[:, None, None] * scale_W
        fixed, capped = _face(p, g, links, cap, coupled, margin_W)
        direction = _face_solve(c, cumulative, bw, fixed, capped, coupled, -g[..., None])[..., 0]
        # No step longer than the caps: the Hessian nearly vanishes along the powers of tied nodes whose
        # channels nearly agree, where the Newton step would run far out of the box.
        direction /= np.maximum(_per_interval(np.abs(direction) / scale_W).max(axis=1), 1.0)[:, None, None]
        outward = (g > 0) if coupled else True  # (a zero power under a binding cap may have g < 0: it stays)
        direction = np.where(fixed & links & outward, -g * scale_W, direction)
        base = _objective(p, c, bw)
        total = _per_interval(p).sum(axis=1)
        slack = 1e-14 * (total + np.abs(total - base))  # the rounding of its two terms, which nearly cancel
        chosen, stuck = _backtrack(p, direction, g, c, bw, base, slack, cap, links, coupled, 30)
        if len(stuck):  # no Newton descent: a projected-gradient step, also by backtracking
            chosen[stuck] = _backtrack(p[stuck], -g[stuck] * scale_W, g[stuck], c[stuck], bw, base[stuck],
                                       slack[stuck], cap, links, coupled, 60)[0]
        p_all[todo] = chosen
    power = np.empty_like(p_all)
    power[:, :, order] = p_all
    return power, steps, stationary


def price_jacobian(point: Point, snr_per_W, mask, max_power, beta, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``d bits_n / d mu_m`` [bit per J/bit], N x N, symmetric positive semidefinite: minus the Hessian
    of the dual function, ``dt sum_k R_k dp_k/dmu`` with ``R_k = d r_k / d p_k`` (the corner rates'
    derivatives) and ``dp_k/dmu`` from the interval's KKT system on its face (the envelope theorem:
    the powers' stationarity ``1 - R_k^T mu = 0`` moves with mu by ``R_k^T``). One-sided where prices
    tie: the ties broken as in ``point.order``. Also ``dp_kan / dmu_m`` [W per J/bit], K x A x N x N, to
    predict the powers at other prices."""
    order = point.order
    c, links, cap, bw = _sorted(point.mu, order, snr_per_W, mask, max_power, beta)
    p = point.power[:, :, order]
    coupled = bool(np.any(links.sum(axis=0) > 1))
    cumulative, g = _gradient(c, p, bw)
    fixed, capped = _face(p, g, links, cap, coupled)
    K, A, N = c.shape
    inverse = 1 / (1 + cumulative)
    previous = np.concatenate((np.ones((K, A, 1)), inverse[..., :-1]), axis=2)
    # rate_j = sum_a beta_a (ln(1 + X_aj) - ln(1 + X_a,j-1)); d rate_j / d p_ai, K x A x N(i) x N(j)
    below = np.triu(np.ones((N, N)), 1)  # [i, j] = 1 where i < j (i dearer, decoded later)
    derivative = beta[None, :, None, None] * c[..., :, None] * (
        np.eye(N) * inverse[..., None, :] + below * (inverse - previous)[..., None, :])
    sensitivity = _face_solve(c, cumulative, bw, fixed, capped, coupled, derivative)  # dp_ai / dmu_j
    sorted_jacobian = dt * np.matmul(derivative.swapaxes(-1, -2), sensitivity).sum(axis=(0, 1))
    jacobian = np.empty((N, N))
    jacobian[np.ix_(order, order)] = sorted_jacobian
    power_per_price = np.empty_like(sensitivity)
    power_per_price[:, :, order[:, None], order[None, :]] = sensitivity
    return jacobian, power_per_price
