"""``mac``: nodes at fixed speeds sharing the access point's band, without relaying. Exact.

With every trajectory fixed the problem is convex in powers and rates. Price each
node's data with a multiplier mu_n [J/bit]; the Lagrangian separates per
interval into::

    min_p  sum_n p_n - max_{r in C(p)} sum_n mu_n r_n

and over the polymatroid C(p) the weighted sum rate is largest at the corner where
the nodes are decoded in increasing order of mu (the dearest data is decoded last,
interference-free): ``sum_j w_j B log2(1 + X_j)``, with ``X_j`` the received SNR of
the j dearest nodes and ``w_j = mu_(j) - mu_(j+1) >= 0``. Each interval is then a
small smooth convex problem in the powers within [0, P_max], solved for all
intervals at once by projected Newton steps. An outer Newton iteration on mu
(Jacobian by finite differences, with backtracking) delivers every node's data.
The point found meets the KKT conditions of a convex problem: certified global.
The decoding order it implies is the one the paper reports (Section V-B).

Limitation: where the optimum lies inside a face of the capacity region (two
nodes with equal prices, a time-varying SIC priority strictly between 0 and 1),
the dual is not differentiable and this search does not converge; it then
raises :class:`SolverError`, and ``auto`` solves the problem by transcription.
Infeasible loads never reach it: :func:`aerocomm_cli.limits.check_demand` decides
feasibility exactly beforehand.
"""

from __future__ import annotations

import math
import time

import numpy as np

from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods.waterfill import optimal_powers_W
from aerocomm_cli.problem import ACCESS_POINT, Problem
from aerocomm_cli.solution import Solution, SolverStats, build_solution

NAME = "mac"
_TOLERANCE = 1e-8
_MAX_OUTER = 40
_MAX_INNER = 100


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) < 2:
        return "it solves two or more nodes"
    if problem.relaying:
        return "it solves the access point's band alone, the scenario allows relaying"
    free = [node.id for node in problem.nodes if not node.fixed_speed]
    if free:
        return f"it needs fixed speeds, {', '.join(free)} may vary speed"
    return None


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Least transmit energy for every node to deliver its data over the shared band."""
    started = time.perf_counter()
    K = problem.intervals
    dt = problem.horizon_s / K
    beta = problem.bandwidth_Hz / math.log(2)
    nodes = problem.nodes
    snr_per_W = np.array([problem.gain_to_access_point(n, n.cell_midpoints_m(K)) for n in nodes]).T / (
        problem.noise_power_W)  # K x N
    max_power = np.array([n.max_power_W for n in nodes])
    demand = np.array([n.data_bits for n in nodes])
    sending = demand > 0
    scale = np.maximum(demand, 1.0)

    def deliver(mu: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        power, steps = _interval_powers(mu, snr_per_W, max_power, beta, start)
        return power, _rates(mu, power, snr_per_W, beta), steps

    # Start: each node's own water level, as if alone on the band.
    mu = np.zeros(len(nodes))
    power = np.zeros((K, len(nodes)))
    for i, node in enumerate(nodes):
        if sending[i]:
            power[:, i], level_W, _ = optimal_powers_W(problem, node, snr_per_W[:, i] * problem.noise_power_W, dt)
            mu[i] = level_W / beta
    power, rate, inner = deliver(mu, power)
    gap = np.where(sending, (rate.sum(0) * dt - demand) / scale, 0.0)
    outer = 0
    ceiling = mu.max() * 1e9 if sending.any() else 1.0  # beyond this price no power is left to buy data
    while np.max(np.abs(gap)) > _TOLERANCE:
        if outer == _MAX_OUTER:
            raise SolverError(f"{NAME}: no prices of data met every demand in {_MAX_OUTER} steps "
                              f"(largest shortfall {np.max(np.abs(gap)):.2e})")
        if np.any(mu > ceiling):
            raise SolverError(f"{NAME}: the prices of data grow without bound")
        outer += 1
        starved = sending & (rate.sum(0) * dt < 1e-3 * demand)
        if starved.any():  # decoded first against strong interference: raise its price until it sends
            mu = np.where(starved, mu * 4, mu)
            power, rate, steps = deliver(mu, power)
            inner += steps
            gap = np.where(sending, (rate.sum(0) * dt - demand) / scale, 0.0)
            continue
        jacobian = np.eye(len(nodes))
        for m in np.flatnonzero(sending):
            step = 1e-7 * mu[m]
            bumped = mu.copy()
            bumped[m] += step
            _, rate_m, steps = deliver(bumped, power)
            inner += steps
            jacobian[:, m] = np.where(sending, (rate_m.sum(0) - rate.sum(0)) * dt / scale / step, 0.0)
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
            trial_gap = np.where(sending, (trial_rate.sum(0) * dt - demand) / scale, 0.0)
            if np.linalg.norm(trial_gap) < merit * (1 - 1e-4 * t):
                moved = True
                break
            t /= 2
        if not moved:  # no Newton progress: adjust each price by its own shortfall
            ratio = np.where(sending, demand / np.maximum(rate.sum(0) * dt, 1.0), 1.0)
            trial_mu = mu * np.clip(ratio, 0.5, 2.0)
            trial_power, trial_rate, steps = deliver(trial_mu, power)
            inner += steps
            trial_gap = np.where(sending, (trial_rate.sum(0) * dt - demand) / scale, 0.0)
        mu, power, rate, gap = trial_mu, trial_power, trial_rate, trial_gap
    elapsed = time.perf_counter() - started
    speeds = {n.id: np.full(K + 1, n.cruise_speed_mps(problem.horizon_s)) for n in nodes}
    return build_solution(
        problem, method=NAME, certified_global=True, time_s=np.linspace(0.0, problem.horizon_s, K + 1),
        speeds_mps=speeds, link_power_W={(n.id, ACCESS_POINT): power[:, i] for i, n in enumerate(nodes)},
        link_rate_bps={(n.id, ACCESS_POINT): rate[:, i] for i, n in enumerate(nodes)},
        stats=SolverStats("newton-multipliers", "converged", outer, 0.0, elapsed, K, inner_iterations=inner),
    )


def _order(mu: np.ndarray) -> np.ndarray:
    """Node indices, dearest data first (decoded last)."""
    return np.argsort(-mu, kind="stable")


def _rates(mu: np.ndarray, power: np.ndarray, snr_per_W: np.ndarray, beta: float) -> np.ndarray:
    """Rates at the corner of the capacity region that the order of ``mu`` selects [bit/s], K x N."""
    order = _order(mu)
    cumulative = np.cumsum(snr_per_W[:, order] * power[:, order], axis=1)
    corner = beta * np.diff(np.log1p(cumulative), axis=1, prepend=0.0)
    rate = np.empty_like(power)
    rate[:, order] = corner
    return rate


def _interval_powers(mu, snr_per_W, max_power, beta, start) -> tuple[np.ndarray, int]:
    """Per interval: min sum p - sum_j w_j beta ln(1 + X_j) over the power box, by projected Newton.

    Only intervals not yet stationary are iterated; returns the powers and the iterations.
    """
    order = _order(mu)
    c_all = snr_per_W[:, order]
    upper_all = np.broadcast_to(max_power[order], c_all.shape)
    weight = mu[order] - np.append(mu[order][1:], 0.0)
    p_all = np.clip(start[:, order], 0.0, upper_all)
    count = c_all.shape[1]
    index = np.maximum.outer(np.arange(count), np.arange(count))
    todo = np.arange(len(p_all))
    steps = 0
    for steps in range(1, _MAX_INNER + 1):
        c, upper, p = c_all[todo], upper_all[todo], p_all[todo]
        cumulative = np.cumsum(c * p, axis=1)
        share = beta * weight / (1 + cumulative)
        g = 1 - c * np.cumsum(share[:, ::-1], axis=1)[:, ::-1]
        stationary = np.max(np.abs(np.clip(p - g, 0.0, upper) - p) / upper, axis=1) <= 1e-10
        if stationary.all():
            break
        keep = ~stationary
        todo, c, upper, p, g, cumulative = todo[keep], c[keep], upper[keep], p[keep], g[keep], cumulative[keep]
        active = ((p <= 0) & (g > 0)) | ((p >= upper) & (g < 0))
        tail = np.cumsum((beta * weight / (1 + cumulative) ** 2)[:, ::-1], axis=1)[:, ::-1]
        hessian = tail[:, index] * c[:, :, None] * c[:, None, :]
        hessian += np.eye(count) * (1e-12 * np.max(np.abs(hessian), axis=(1, 2), keepdims=True) + 1e-300)
        free = ~active
        hessian = np.where(free[:, :, None] & free[:, None, :], hessian, np.eye(count))
        direction = np.where(free, -np.linalg.solve(hessian, np.where(free, g, 0.0)[..., None])[..., 0], 0.0)

        def objective(x):
            return x.sum(1) - beta * np.log1p(np.cumsum(c * x, axis=1)) @ weight

        base = objective(p)
        t = np.ones(len(p))
        pending = np.ones(len(p), dtype=bool)
        chosen = p.copy()
        for _ in range(30):
            trial = np.clip(p + t[:, None] * direction, 0.0, upper)
            accept = objective(trial) <= base + 1e-4 * np.sum(g * (trial - p), axis=1) + 1e-15 * np.abs(base)
            newly = pending & accept
            chosen[newly] = trial[newly]
            pending &= ~accept
            if not pending.any():
                break
            t = np.where(pending, t / 2, t)
        # Where Newton found no descent, a small projected gradient step.
        chosen[pending] = np.clip(p[pending] - 1e-3 * g[pending] * upper[pending], 0.0, upper[pending])
        p_all[todo] = chosen
    power = np.empty_like(p_all)
    power[:, order] = p_all
    return power, steps
