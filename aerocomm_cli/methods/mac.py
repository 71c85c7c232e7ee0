"""``mac``: nodes at fixed speeds sending to one or several access points, no relaying. Exact.

Each access point (AP) receives on its own band of ``B`` Hz, with its own noise
``sigma_a^2``: a Gaussian multiple-access channel whose capacity region is the
polymatroid ``sum_{n in S} r_na <= B log2(1 + sum_{n in S} c_na p_na)`` for every
subset ``S`` of the nodes linked to it (``c_na = eta_na / sigma_a^2``, the SNR per
watt). A node may link to any subset of the APs; its powers over its links sum to
at most its ``P_max``, which couples the APs. Data counts as delivered at any AP.

With every trajectory fixed (fixed speeds, static nodes) the problem is convex in
powers and rates. Price each node's data with a multiplier mu_n [J/bit]; the
Lagrangian separates per interval into::

    min_p  sum_{n,a} p_na - sum_a max_{r_a in C_a(p_a)} sum_n mu_n r_na
    over   p_na >= 0,  sum_a p_na <= P_max,n

and over each polymatroid ``C_a`` the weighted sum rate is largest at the corner where
the nodes are decoded in increasing order of mu (the dearest data is decoded last,
interference-free): ``sum_j w_j B log2(1 + X_aj)``, with ``X_aj`` the SNR at AP ``a``
of the j dearest nodes and ``w_j = mu_(j) - mu_(j+1) >= 0``. Each interval is then a
small smooth convex problem in the powers over a product of capped simplices (one
per node), solved for all intervals at once by an active-set projected Newton
method: Newton steps within the face that the zero powers and the binding power
caps define (a KKT system with one multiplier per capped node), along the
projection arc with backtracking, and projected-gradient steps where Newton does
not descend. With one AP (or one link per node) the caps are bounds and this is
projected Newton over a box. An outer Newton iteration on mu (Jacobian by finite
differences, with backtracking) delivers every node's data. The point found meets
the KKT conditions of a convex problem: certified global. The decoding order it
implies is the one the paper reports (Section V-B).

The numerical core, :func:`offload`, works on plain arrays (gains, links, limits);
:func:`solve` feeds it a :class:`~aerocomm_cli.problem.Problem`.

Limitation: where the optimum lies inside a face of a capacity region (two nodes
with equal prices, a time-varying SIC priority strictly between 0 and 1), the dual
is not differentiable and this search does not converge; it then raises
:class:`SolverError`, and ``auto`` solves the problem by transcription.
Infeasible loads: :func:`aerocomm_cli.limits.check_demand` rejects them beforehand
where it can prove it (exactly with one access point); a load it lets through that no
powers deliver makes the prices grow without bound, also a :class:`SolverError`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods.waterfill import full_power_levels_W, horizon_price_J_per_s
from aerocomm_cli.problem import Problem
from aerocomm_cli.solution import Solution, SolverStats, build_solution, prices_summary
from aerocomm_cli.units import BITS_PER_MB

NAME = "mac"
_TOLERANCE = 1e-8
_MAX_OUTER = 40
_MAX_INNER = 100
_STATIONARY = 1e-10
"""An interval's powers are optimal when its projected gradient [-] (each node's step scaled by
its P_max, so unit-free) is below this; relative to 1 + its largest gradient where a node has
several links (the projection onto that node's simplex rounds in proportion)."""
_MAX_BISECTIONS = 200


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) < 2:
        return "it solves two or more nodes"
    if problem.relaying:
        return "it solves links to access points alone, the scenario has links between nodes (relaying)"
    free = [node.id for node in problem.nodes if not node.fixed_speed]
    if free:
        return f"it needs fixed speeds, {', '.join(free)} may vary speed"
    return None


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Least transmit energy for every node to deliver its data over the access points' bands."""
    started = time.perf_counter()
    K = problem.intervals
    nodes, aps = problem.nodes, problem.access_point_ids
    linked = np.array([[(node.id, ap) in problem.links for ap in aps] for node in nodes], dtype=bool)
    gain = np.zeros((K, len(nodes), len(aps)))
    for i, node in enumerate(nodes):
        midpoints_m = node.cell_midpoints_m(K)
        for a in np.flatnonzero(linked[i]):
            gain[:, i, a] = np.broadcast_to(problem.link_gain(node.id, aps[a], midpoints_m), (K,))
    result = offload(gain, linked, np.array([n.max_power_W for n in nodes]), np.array([n.data_bits for n in nodes]),
                     problem.horizon_s / K, problem.bandwidth_Hz, problem.noise_power_W,
                     start_price_J_per_bit=_start_prices(problem, warm_start))
    elapsed = time.perf_counter() - started
    row = {node.id: i for i, node in enumerate(nodes)}
    column = {ap: a for a, ap in enumerate(aps)}
    speeds = {n.id: np.full(K + 1, n.cruise_speed_mps(problem.horizon_s)) for n in nodes}
    return build_solution(
        problem, method=NAME, certified_global=True, time_s=np.linspace(0.0, problem.horizon_s, K + 1),
        speeds_mps=speeds,
        link_power_W={(s, r): result.power_W[:, row[s], column[r]] for s, r in problem.links},
        link_rate_bps={(s, r): result.rate_bps[:, row[s], column[r]] for s, r in problem.links},
        stats=SolverStats("newton-multipliers", "converged", result.outer_iterations, 0.0, elapsed, K,
                          inner_iterations=result.inner_iterations),
        prices=_prices(problem, result),
    )


def _start_prices(problem: Problem, warm_start: Solution | None) -> np.ndarray | None:
    """The data prices [J/bit] of an earlier solution of the same nodes (a neighbouring sweep point, or
    the plan a replan revises), or None."""
    if warm_start is None or tuple(node.id for node in warm_start.nodes) != tuple(n.id for n in problem.nodes):
        return None
    prices = (warm_start.prices or {}).get("data_J_per_MB") or {}
    return np.array([prices.get(node.id) or 0.0 for node in problem.nodes]) / BITS_PER_MB


def _prices(problem: Problem, result: Offload) -> dict:
    """dE/dD_n = mu_n (the Lagrangian is E - sum_n mu_n (delivered_n - D_n)); a node without data has
    no price here (its first bit would interfere with the others: None); dE/dT by the envelope theorem
    (:func:`aerocomm_cli.methods.waterfill.horizon_price_J_per_s`)."""
    mu = result.price_J_per_bit
    prices = {node.id: float(mu[i]) for i, node in enumerate(problem.nodes)}
    horizon = horizon_price_J_per_s(problem, prices, result.power_W.transpose(1, 2, 0),
                                    result.rate_bps.transpose(1, 2, 0))
    return prices_summary(problem, {node_id: price for node_id, price in prices.items()
                                    if problem.node(node_id).data_bits > 0}, horizon, "multipliers")


@dataclass(frozen=True)
class Offload:
    """What :func:`offload` found.

    Attributes
    ----------
    power_W, rate_bps : np.ndarray
        K x N x A: power [W] and rate [bit/s] of node n to access point a in interval k
        (0 where they are not linked).
    price_J_per_bit : np.ndarray
        The price of each node's data, mu_n [J/bit] (0 for a node without data).
    outer_iterations, inner_iterations : int
        Newton steps on the prices; projected Newton steps on the intervals' powers, summed.
    duration_s : float
        Length of every interval [s].
    """

    power_W: np.ndarray
    rate_bps: np.ndarray
    price_J_per_bit: np.ndarray
    outer_iterations: int
    inner_iterations: int
    duration_s: float

    @property
    def energy_J(self) -> float:
        """Total transmit energy [J]."""
        return float(np.sum(self.power_W)) * self.duration_s


def offload(gain: np.ndarray, linked: np.ndarray, max_power_W: np.ndarray, demand_bits: np.ndarray,
            duration_s: float, bandwidth_Hz: float, noise_power_W: float | np.ndarray,
            start_price_J_per_bit: np.ndarray | None = None) -> Offload:
    """The least-energy powers and rates that deliver every node's data to the access points.

    Parameters
    ----------
    gain
        Channel gain ``eta`` of node n to access point a in interval k [-], K x N x A.
    linked
        N x A, True where node n may send to access point a (entries of ``gain`` elsewhere
        are ignored).
    max_power_W
        Each node's power limit, summed over its links [W] (N values).
    demand_bits
        Each node's data ``D_n`` [bit] (N values, 0 for a node without data).
    duration_s
        Length of every interval [s].
    bandwidth_Hz
        ``B`` of every access point's band [Hz].
    noise_power_W
        ``sigma^2`` [W], one for all access points or one each (A values).
    start_price_J_per_bit
        Prices to start the search from (an earlier, neighbouring solution's), N values; by
        default each node's own water level as if alone.

    Raises
    ------
    SolverError
        If the price search does not converge (an optimum inside a face of a capacity
        region), or a node with data has no link.
    """
    gain = np.asarray(gain, dtype=float)
    K, N, A = gain.shape
    linked = np.broadcast_to(np.asarray(linked, dtype=bool), (N, A))
    noise = np.broadcast_to(np.asarray(noise_power_W, dtype=float), (A,))
    snr_per_W = np.where(linked, gain / noise, 0.0).transpose(0, 2, 1).copy()  # K x A x N
    mask = linked.T.copy()  # A x N
    max_power = np.asarray(max_power_W, dtype=float)
    demand = np.asarray(demand_bits, dtype=float)
    scalar_beta = bandwidth_Hz / math.log(2)
    beta = np.full(A, scalar_beta)
    sending = demand > 0
    if np.any(sending & ~mask.any(0)):
        raise SolverError(f"{NAME}: a node with data has no link to an access point")
    scale = np.maximum(demand, 1.0)
    dt = float(duration_s)

    def deliver(mu: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        power, steps = _interval_powers(mu, snr_per_W, mask, max_power, beta, start)
        return power, _rates(mu, power, snr_per_W, beta), steps

    def shortfall(rate: np.ndarray) -> np.ndarray:
        return np.where(sending, (delivered(rate) - demand) / scale, 0.0)

    def delivered(rate: np.ndarray) -> np.ndarray:
        return rate.sum(axis=(0, 1)) * dt

    # Start: each node's own water level, as if alone on its bands.
    mu = np.zeros(N)
    power = np.zeros((K, A, N))
    for i in np.flatnonzero(sending):
        rows = np.flatnonzero(mask[:, i])
        alone, level_W = _alone(1.0 / snr_per_W[:, rows, i].T, max_power[i], demand[i], scalar_beta, dt)
        power[:, rows, i] = alone.T
        mu[i] = level_W / scalar_beta
    if start_price_J_per_bit is not None and np.all(np.asarray(start_price_J_per_bit)[sending] > 0):
        mu = np.where(sending, np.asarray(start_price_J_per_bit, dtype=float), 0.0)
    power, rate, inner = deliver(mu, power)
    gap = shortfall(rate)
    outer = 0
    ceiling = mu.max() * 1e9 if sending.any() else 1.0  # beyond this price no power is left to buy data
    while np.max(np.abs(gap), initial=0.0) > _TOLERANCE:
        if outer == _MAX_OUTER:
            raise SolverError(f"{NAME}: no prices of data met every demand in {_MAX_OUTER} steps "
                              f"(largest shortfall {np.max(np.abs(gap)):.2e})")
        if np.any(mu > ceiling):
            raise SolverError(f"{NAME}: the prices of data grow without bound")
        outer += 1
        starved = sending & (delivered(rate) < 1e-3 * demand)
        if starved.any():  # decoded first against strong interference: raise its price until it sends
            mu = np.where(starved, mu * 4, mu)
            power, rate, steps = deliver(mu, power)
            inner += steps
            gap = shortfall(rate)
            continue
        jacobian = np.eye(N)
        for m in np.flatnonzero(sending):
            step = 1e-7 * mu[m]
            bumped = mu.copy()
            bumped[m] += step
            _, rate_m, steps = deliver(bumped, power)
            inner += steps
            jacobian[:, m] = np.where(sending, (delivered(rate_m) - delivered(rate)) / scale / step, 0.0)
        try:
            direction = np.linalg.solve(jacobian, -gap)
        except np.linalg.LinAlgError:
            direction = np.zeros_like(mu)
        merit = np.linalg.norm(gap)
        t, moved = 1.0, False
        for _ in range(30):
            trial_mu = np.where(sending, np.clip(mu + t * direction, mu / 10, mu * 10), 0.0)
            trial_power, trial_rate, steps = deliver(trial_mu, power)
            inner += steps
            trial_gap = shortfall(trial_rate)
            if np.linalg.norm(trial_gap) < merit * (1 - 1e-4 * t):
                moved = True
                break
            t /= 2
        if not moved:  # no Newton progress: adjust each price by its own shortfall
            ratio = np.where(sending, demand / np.maximum(delivered(rate), 1.0), 1.0)
            trial_mu = mu * np.clip(ratio, 0.5, 2.0)
            trial_power, trial_rate, steps = deliver(trial_mu, power)
            inner += steps
            trial_gap = shortfall(trial_rate)
        mu, power, rate, gap = trial_mu, trial_power, trial_rate, trial_gap
    return Offload(power.transpose(0, 2, 1), rate.transpose(0, 2, 1), mu, outer, inner, dt)


def _alone(noise_over_gain_W: np.ndarray, max_power_W: float, data_bits: float, beta: float,
           duration_s: float) -> tuple[np.ndarray, float]:
    """Water-filling of one node alone on its bands (A_n x K): powers and water level [W] that deliver
    ``data_bits``, or full power and the level that gives it."""
    full_W = full_power_levels_W(noise_over_gain_W, max_power_W)

    def powers(level_W: float) -> np.ndarray:  # waterfill.band_powers_W, its full-power levels computed once
        return np.maximum(np.minimum(level_W, full_W) - noise_over_gain_W, 0.0)

    def bits_of(level_W: float) -> float:
        return duration_s * beta * float(np.sum(np.log1p(powers(level_W) / noise_over_gain_W)))

    high_W = float(np.max(full_W))
    if bits_of(np.inf) <= data_bits:
        return powers(np.inf), high_W
    low_W = 0.0
    for _ in range(_MAX_BISECTIONS):
        level_W = 0.5 * (low_W + high_W)
        if bits_of(level_W) < data_bits:
            low_W = level_W
        else:
            high_W = level_W
        if high_W - low_W <= 1e-12 * high_W:
            break
    return powers(high_W), high_W


def _order(mu: np.ndarray) -> np.ndarray:
    """Node indices, dearest data first (decoded last)."""
    return np.argsort(-mu, kind="stable")


def _rates(mu: np.ndarray, power: np.ndarray, snr_per_W: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Rates at the corner of each AP's capacity region that the order of ``mu`` selects [bit/s], K x A x N."""
    order = _order(mu)
    cumulative = np.cumsum(snr_per_W[:, :, order] * power[:, :, order], axis=2)
    corner = beta[:, None] * np.diff(np.log1p(cumulative), axis=2, prepend=0.0)
    rate = np.empty_like(power)
    rate[:, :, order] = corner
    return rate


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


def _interval_powers(mu, snr_per_W, mask, max_power, beta, start) -> tuple[np.ndarray, int]:
    """Per interval: min sum p - sum_a sum_j w_j beta_a ln(1 + X_aj) over each node's capped simplex.

    Active-set projected Newton: the working set holds the powers at zero that the gradient
    (shifted by the node's cap multiplier) pushes out, and the caps that bind with a positive
    multiplier estimate; the Newton step minimizes the quadratic model in that face (a KKT
    system with one row per capped node), and the step follows the projection arc with
    backtracking; where that finds no descent, a projected-gradient step with backtracking.
    Arrays are K x A x N; only intervals not yet stationary are iterated. Returns the
    powers and the iterations.
    """
    order = _order(mu)
    c_all = snr_per_W[:, :, order]
    links = mask[:, order]
    cap = max_power[order]
    scale_W = np.where(cap > 0, cap, 1.0)
    weight = mu[order] - np.append(mu[order][1:], 0.0)
    bw = beta[:, None] * weight  # A x N
    coupled = bool(np.any(links.sum(axis=0) > 1))
    _, A, N = c_all.shape
    size = A * N
    p_all = _project(start[:, :, order], cap, links, coupled)
    index = np.maximum.outer(np.arange(N), np.arange(N))
    eye = np.eye(N)
    block = np.eye(A)[None, :, None, :, None]
    todo = np.arange(len(p_all))
    steps = 0
    for steps in range(1, _MAX_INNER + 1):
        c, p = c_all[todo], p_all[todo]
        cumulative = np.cumsum(c * p, axis=2)
        g = 1 - c * np.cumsum((bw / (1 + cumulative))[..., ::-1], axis=2)[..., ::-1]
        moved = _per_interval(np.abs(_project(p - g * scale_W, cap, links, coupled) - p) / scale_W).max(axis=1)
        if coupled:  # the projection onto a simplex rounds in proportion to the gradient
            moved /= 1 + _per_interval(np.abs(np.where(links, g, 0.0))).max(axis=1)
        stationary = moved <= _STATIONARY
        if stationary.all():
            break
        keep = ~stationary
        todo, c, p, g, cumulative = todo[keep], c[keep], p[keep], g[keep], cumulative[keep]
        count = len(todo)
        if coupled:
            positive = p > 0
            used = positive.sum(axis=1)
            price = -np.sum(np.where(positive, g, 0.0), axis=1) / np.maximum(used, 1)  # of the cap, estimated
            capped = (p.sum(axis=1) >= cap * (1 - 1e-12)) & (used > 0) & (price > 0)
            fixed = ~links | ((p <= 0) & (g + np.where(capped, price, 0.0)[:, None, :] > 0))
            capped &= np.any(~fixed, axis=1)
        else:
            fixed = ~links | ((p <= 0) & (g > 0)) | ((p >= cap) & (g < 0))
        tail = np.cumsum((bw / (1 + cumulative) ** 2)[..., ::-1], axis=2)[..., ::-1]
        hessian = tail[:, :, index] * c[:, :, :, None] * c[:, :, None, :]  # K x A x N x N, one block per AP
        hessian += eye * (1e-12 * np.max(np.abs(hessian), axis=(2, 3), keepdims=True) + 1e-300)
        free = ~fixed
        hessian = np.where(free[..., :, None] & free[..., None, :], hessian, eye)
        rhs = np.where(free, -g, 0.0)
        if coupled:
            kkt = np.zeros((count, size + N, size + N))
            kkt[:, :size, :size] = (hessian[:, :, :, None, :] * block).reshape(count, size, size)
            cap_rows = (np.where(capped[:, None, :] & free, 1.0, 0.0)[..., None] * eye).reshape(count, size, N)
            kkt[:, :size, size:] = cap_rows
            kkt[:, size:, :size] = cap_rows.transpose(0, 2, 1)
            kkt[:, size:, size:] = np.where(capped, 0.0, 1.0)[:, :, None] * eye
            right = np.concatenate((rhs.reshape(count, size), np.zeros((count, N))), axis=1)
            direction = np.linalg.solve(kkt, right[..., None])[:, :size, 0].reshape(count, A, N)
        else:
            direction = np.linalg.solve(hessian, rhs[..., None])[..., 0]
        direction = np.where(free, direction, 0.0)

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
    return power, steps
