"""``dual``: the single-node variable-speed problem solved exactly by its two multipliers.

In the position domain (see :mod:`aerocomm_cli.methods.position`) only two
constraints couple the K cells: the total time ``sum u_k dq = T`` and the total
data ``sum u_k r_k dq = D``. With their multipliers lambda [W] (the price of
time) and mu [J/bit] (the price of data) the Lagrangian separates; per metre of
cell k it is::

    u p + C1/u^2 + C2 u^2 + lambda u - mu u r(p),   r(p) = B log2(1 + c_k p)

* the power is water-filling, independent of u:
  ``p_k = clip(mu B / ln 2 - 1/c_k, 0, P_max)``; with several access points the
  power of a cell splits over their bands at the same level, capped at P_max in all
  (:func:`~aerocomm_cli.core.waterfill.band_powers_W`), and r is the sum of the rates;
* the slowness solves a one-dimensional convex problem,
  ``min C1/u^2 + C2 u^2 + g_k u`` over ``[1/v_max, 1/v_min]`` with
  ``g_k = p_k + lambda - mu r_k``: the root of ``2 C2 u^4 + g u^3 - 2 C1``,
  found for all cells at once by safeguarded Newton steps;
* the kinetic term ``m/2 v_K^2`` adds ``m / (2 dq)`` to the last cell's C1 (with
  ``final_speed`` given, the last cell's slowness is fixed instead and the term is constant).

An outer Newton iteration (2 x 2, with backtracking) finds lambda and mu that
meet both coupling constraints. The problem is convex, so the point that meets
its KKT conditions is the global optimum: certified. It agrees with the Ipopt
``position`` method on the same cells.
"""

from __future__ import annotations

import math
import time

import numpy as np

from aerocomm_cli.core.waterfill import band_powers_W, full_power_levels_W, optimal_powers_W
from aerocomm_cli.model import prices
from aerocomm_cli.errors import SolverError
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution
from aerocomm_cli.core.units import BITS_PER_MB

NAME = "dual"
_TOLERANCE = 1e-11
_MAX_NEWTON = 100
_SLOWNESS_STEPS = 60
_USABLE_SNR_REL = 1e-12
"""A cell whose best SNR per watt is below this fraction of the best cell's has no usable channel."""
_LEVEL_CAP = 10.0
"""The starting water level is at most this multiple of the level that fills every usable cell."""
_WARM_ENOUGH = 1e-2
"""A warm start whose residuals (relative) are below this is used without trying the cold one."""
_HANDOVER = 1e-3
"""The bracketed search hands back to Newton once the data residual (relative) is this small."""


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) != 1:
        return f"it solves one node, the scenario has {len(problem.nodes)}"
    node = problem.nodes[0]
    if node.fixed_speed:
        return f"{node.id} flies at a fixed speed (water-filling is exact there)"
    if node.thrust_bounded:
        return f"{node.id} has thrust bounds (non-convex; use transcription)"
    if node.rotor is not None:
        return f"{node.id} is a rotary node: its power's hull is linear below its knot speed (use position)"
    if node.parasitic_drag == 0 and node.induced_drag == 0:
        return f"{node.id} has no drag: the slowness subproblem is linear (use position)"
    return None


def _warm_start(warm_start: Solution | None, node_id: str, cells: int) -> tuple[float, np.ndarray] | None:
    """The data price [J/bit] and the slowness of the last ``cells`` cells [s/m] of an earlier solution
    (a plan on the same cells, or a longer one whose tail is this problem: a replan), or None."""
    if warm_start is None or len(warm_start.time_s) - 1 < cells:
        return None
    price_J_per_MB = (warm_start.prices.get("data_J_per_MB") or {}).get(node_id)
    speed_mps = warm_start.nodes[0].speed_mps[-cells:]
    if price_J_per_MB is None or not np.all(speed_mps > 0):
        return None
    return price_J_per_MB / BITS_PER_MB, 1 / speed_mps


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Exact minimum total energy of a single node free to vary its speed (no NLP).

    ``warm_start`` (an earlier solution on the same cells, or a longer one whose last cells
    are this problem's) gives the starting prices and slowness; the optimum does not depend on it.
    """
    started = time.perf_counter()
    node = problem.nodes[0]
    cells = problem.intervals
    cell_m = node.path_length_m / cells
    gain = problem.access_gains(node, node.cell_midpoints_m(cells))  # A x K: one row per access point
    snr_per_W = gain / problem.noise_power_W
    bits_per_s = problem.bandwidth_Hz / math.log(2)
    full_level_W = full_power_levels_W(1 / snr_per_W, node.max_power_W)
    parasitic = np.full(cells, node.parasitic_drag)
    induced = node.induced_drag
    slow_min, slow_max = np.full(cells, 1 / node.speed_max_mps), np.full(cells, 1 / node.speed_min_mps)
    if node.final_speed_mps is None:
        parasitic[-1] += node.mass_kg / (2 * cell_m)  # m/2 v_K^2 = dq * (m / (2 dq)) / u_K^2
    else:  # v(T) given: the last cell is flown at it, and the kinetic term is a constant
        slow_min[-1] = slow_max[-1] = 1 / node.final_speed_mps
    horizon, demand = problem.horizon_s, node.data_bits

    def band_powers(mu: float) -> np.ndarray:
        return band_powers_W(mu * bits_per_s, 1 / snr_per_W, node.max_power_W)

    def powers(mu: float) -> np.ndarray:
        return np.sum(band_powers(mu), axis=0)

    def rates(mu: float) -> np.ndarray:
        return bits_per_s * np.sum(np.log1p(snr_per_W * band_powers(mu)), axis=0)

    def slowness(g: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Root of phi'(u) = -2 C1/u^3 + 2 C2 u + g on [u_min, u_max], clamped (phi' increases):
        cells whose root lies beyond a bound take it at once; the others by safeguarded Newton."""
        at_min = -2 * parasitic / slow_min**3 + 2 * induced * slow_min + g >= 0
        at_max = -2 * parasitic / slow_max**3 + 2 * induced * slow_max + g <= 0
        inside = ~(at_min | at_max)
        u = np.where(at_min, slow_min, np.where(at_max, slow_max, np.clip(start, slow_min, slow_max)))
        if not inside.any():
            return u
        low, high, v = slow_min[inside], slow_max[inside], u[inside]
        c1, gi = parasitic[inside], g[inside]
        for _ in range(_SLOWNESS_STEPS):
            slope = -2 * c1 / v**3 + 2 * induced * v + gi
            low = np.where(slope < 0, v, low)
            high = np.where(slope > 0, v, high)
            step = v - slope / (6 * c1 / v**4 + 2 * induced)
            outside = (step <= low) | (step >= high)
            nxt = np.where(outside, 0.5 * (low + high), step)
            done = np.max(np.abs(nxt - v)) <= 1e-13 * slow_min[0]
            v = nxt
            if done:
                break
        u[inside] = v
        return u

    def evaluate(lam: float, mu: float, start: np.ndarray):
        p, r = powers(mu), rates(mu)
        u = slowness(p + lam - mu * r, start)
        residual = np.array([(np.sum(u) * cell_m - horizon) / horizon,
                             (np.sum(u * r) * cell_m - demand) / max(demand, 1.0)])
        return p, r, u, residual

    def time_price(mu: float, start: np.ndarray) -> tuple[float, np.ndarray]:
        """lambda(mu) meeting the time constraint: time falls as lambda rises (bisection + secant)."""
        base = powers(mu) - mu * rates(mu)
        drag_slope_min = -2 * parasitic / slow_min**3 + 2 * induced * slow_min
        drag_slope_max = -2 * parasitic / slow_max**3 + 2 * induced * slow_max
        low = float(np.min(-drag_slope_max - base)) - 1.0  # every cell at u_max: the most time
        high = float(np.max(-drag_slope_min - base)) + 1.0  # every cell at u_min: the least time
        u = start
        # the middle of the cells' own time prices (np.median would load numpy.ma, 10 ms of a start-up)
        own = -base - (-2 * parasitic / start**3 + 2 * induced * start)
        lam = float(np.clip(np.partition(own, own.size // 2)[own.size // 2], low, high))
        for _ in range(200):
            u = slowness(base + lam, u)
            excess = np.sum(u) * cell_m - horizon
            if abs(excess) <= _TOLERANCE * horizon or high - low <= 1e-15 * max(abs(lam), 1.0):
                break
            low, high = (lam, high) if excess > 0 else (low, lam)
            free = (u > slow_min) & (u < slow_max)
            slope = np.sum(np.where(free, -1 / (6 * parasitic / u**4 + 2 * induced), 0.0)) * cell_m
            newton = lam - excess / slope if slope < 0 else np.nan
            lam = newton if low < newton < high else 0.5 * (low + high)
        return lam, u

    def data_residual(mu: float, start: np.ndarray):
        lam, u = time_price(mu, start)
        p, r = powers(mu), rates(mu)
        return lam, p, r, u, (np.sum(u * r) * cell_m - demand) / max(demand, 1.0)

    # Start: the warm start's data price and slowness, or the cruise trajectory's water level,
    # with the time price that fits the horizon.
    _, level_W, _ = optimal_powers_W(gain, horizon / cells, data_bits=node.data_bits, max_power_W=node.max_power_W,
                                     noise_power_W=problem.noise_power_W, bandwidth_Hz=problem.bandwidth_Hz)
    # Beyond the level that puts every cell with a usable channel at full power, the cruise level
    # tells nothing (cells without one, as a replan's reserved period, drive it to absurd values).
    usable = np.max(snr_per_W, axis=0) >= _USABLE_SNR_REL * np.max(snr_per_W)
    level_W = min(level_W, _LEVEL_CAP * float(np.max(full_level_W[usable])))
    cold = (level_W / bits_per_s, np.full(cells, horizon / node.path_length_m))
    warm = _warm_start(warm_start, node.id, cells)
    best = None
    for mu, start_u in ((warm, cold) if warm is not None else (cold,)):
        lam, u = time_price(mu, start_u)
        candidate = (lam, mu, *evaluate(lam, mu, u))
        if best is None or np.linalg.norm(candidate[-1]) < np.linalg.norm(best[-1]):
            best = candidate
        if np.max(np.abs(best[-1])) <= _WARM_ENOUGH:  # a replan's tail may be the worse start: then try cold
            break
    lam, mu, p, r, u, residual = best
    def newton(lam: float, mu: float, p, r, u, residual, budget: int):
        """Newton steps (2 x 2, backtracking) on both multipliers; stops when converged, or where the
        Jacobian is singular (every cell at a speed bound and at full power) or no step helps."""
        steps = 0
        for steps in range(1, budget + 1):
            if np.max(np.abs(residual)) <= _TOLERANCE:
                break
            free_u = (u > slow_min) & (u < slow_max)
            du_dg = np.where(free_u, -1 / (6 * parasitic / u**4 + 2 * induced), 0.0)
            split = band_powers(mu)
            free_p = (split > 0) & (mu * bits_per_s < full_level_W)  # below the cap, each band follows the level
            dr_dmu = bits_per_s**2 * np.sum(np.where(free_p, snr_per_W / (1 + snr_per_W * split), 0.0), axis=0)
            jacobian = np.array([
                [np.sum(du_dg) * cell_m / horizon, np.sum(-r * du_dg) * cell_m / horizon],
                [np.sum(r * du_dg) * cell_m / max(demand, 1.0),
                 np.sum(-r * r * du_dg + u * dr_dmu) * cell_m / max(demand, 1.0)],
            ])
            if demand <= 0:  # no data: only the time price matters
                jacobian[1] = [0.0, 1.0]
                residual[1] = 0.0
            try:
                step = np.linalg.solve(jacobian, -residual)
            except np.linalg.LinAlgError:
                break
            merit = np.linalg.norm(residual)
            scale, accepted = 1.0, None
            for _ in range(30):
                trial = evaluate(lam + scale * step[0], max(mu + scale * step[1], 0.0), u)
                if np.linalg.norm(trial[3]) < merit * (1 - 1e-4 * scale):
                    accepted = trial
                    break
                scale /= 2
            if accepted is None:
                break
            lam, mu = lam + scale * step[0], max(mu + scale * step[1], 0.0)
            p, r, u, residual = accepted
        return lam, mu, p, r, u, residual, steps, bool(np.max(np.abs(residual)) <= _TOLERANCE)

    lam, mu, p, r, u, residual, iterations, converged = newton(lam, mu, p, r, u, residual, _MAX_NEWTON)
    if not converged and demand > 0:
        # Safeguarded fallback: a bracketed root of the data residual in mu (data grows with it),
        # lambda re-solved inside; regula falsi with the Illinois modification, bisecting where
        # its step leaves the bracket. Near the root Newton is tried again (it stalls where every
        # cell is at a bound, which is where a start near the capacity lies).
        low, high = 0.0, max(mu, 1e-30)
        gap_low = -1.0
        lam, p, r, u, gap_high = data_residual(high, u)
        while gap_high < 0:
            low, gap_low, high = high, gap_high, high * 2
            if high > 1e30:
                raise SolverError(f"{NAME}: no data price delivers {demand / BITS_PER_MB:.6g} MB")
            lam, p, r, u, gap_high = data_residual(high, u)
        side, handover = 0, _HANDOVER
        for bisections in range(200):
            mu = (low * gap_high - high * gap_low) / (gap_high - gap_low)
            if not low < mu < high:
                mu = 0.5 * (low + high)
            lam, p, r, u, gap = data_residual(mu, u)
            if abs(gap) <= _TOLERANCE or high - low <= 1e-15 * high:
                break
            if abs(gap) <= handover:
                handover /= 100  # tried once at this closeness
                state = newton(lam, mu, *evaluate(lam, mu, u), _MAX_NEWTON)
                iterations += state[6]
                if state[7]:
                    lam, mu, p, r, u, residual, _, converged = state
                    break
            if gap < 0:
                low, gap_low = mu, gap
                gap_high = gap_high / 2 if side == -1 else gap_high
                side = -1
            else:
                high, gap_high = mu, gap
                gap_low = gap_low / 2 if side == 1 else gap_low
                side = 1
        iterations += bisections + 1
        if not converged:
            p, r, u, residual = evaluate(lam, mu, u)
    if np.max(np.abs(residual)) > 1e-8:
        raise SolverError(f"{NAME}: the multiplier search did not converge "
                          f"(residuals {residual[0]:.2e} in time, {residual[1]:.2e} in data)")

    tau_s = u * cell_m
    time_s = np.concatenate(([0.0], np.cumsum(tau_s)))
    speed_mps = np.concatenate(([node.initial_speed_mps], 1 / u))
    links = problem.outgoing(node.id)
    split = band_powers(mu)
    # The Lagrangian is E + lambda (sum tau - T) - mu (sum bits - D): dE/dD = mu, dE/dT = -lambda.
    if demand <= 0:  # the first bit, where the channel is best (the slowness does not matter to first order)
        price = prices.DataPrice(1 / (float(np.max(snr_per_W)) * bits_per_s), prices.RIGHT_DERIVATIVE)
    else:
        free_u = (u > slow_min) & (u < slow_max)
        free_p = (split > 0) & (mu * bits_per_s < full_level_W)
        curvature = _data_curvature(r, u, np.where(free_u, 1 / (6 * parasitic / u**4 + 2 * induced), 0.0),
                                    bits_per_s**2 * np.sum(np.where(free_p, snr_per_W / (1 + snr_per_W * split), 0.0),
                                                           axis=0))
        price = prices.DataPrice(mu, prices.DERIVATIVE if curvature else prices.MULTIPLIER)
    elapsed = time.perf_counter() - started
    solution = build_solution(
        problem, method=NAME, certified_global=True, time_s=time_s, speeds_mps={node.id: speed_mps},
        link_power_W=dict(zip(links, split, strict=True)),
        link_rate_bps=dict(zip(links, bits_per_s * np.log1p(snr_per_W * split), strict=True)),
        stats=SolverStats("newton-multipliers", "converged", iterations, 0.0, elapsed, cells),
        prices=prices.summary(problem, {node.id: price}, -lam, "multipliers"),
    )
    # without curvature a range of data prices may deliver the same data (a kink): re-solves just below and above tell
    return prices.completed(problem, solution, prices.warm_then_cold(solve, solution), two_sided=True)


def _data_curvature(rate: np.ndarray, slowness: np.ndarray, slowness_slope: np.ndarray,
                    rate_slope: np.ndarray) -> bool:
    """Does the data delivered grow with its price, the time price following to keep the horizon?

    Per cell, ``rate`` r [bit/s], ``slowness`` u [s/m], ``slowness_slope`` ``-du/dg`` (0 at a speed
    bound) and ``rate_slope`` ``dr/dmu``. Along the horizon, ``d bits/d mu`` is proportional to
    ``sum (r^2 w + u dr/dmu) - (sum r w)^2 / sum w`` (``w = -du/dg``), at least ``sum u dr/dmu``
    (Cauchy-Schwarz): 0 only where every power sits at a bound and the free cells share one rate.
    Then the data price need not be unique: a kink.
    """
    total = float(np.sum(rate**2 * slowness_slope + slowness * rate_slope))
    weight = float(np.sum(slowness_slope))
    along = total - (float(np.sum(rate * slowness_slope)) ** 2 / weight if weight > 0 else 0.0)
    return along > 1e-9 * max(total, 1e-300)
