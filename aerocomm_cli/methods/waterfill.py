"""``waterfill``: one node at a fixed speed. Exact water-filling, no NLP.

With the trajectory fixed the gains ``eta_k`` are data, and minimizing
``sum p_k dt`` subject to ``sum dt B log2(1 + eta_k p_k / sigma^2) >= D``,
``0 <= p_k <= P_max`` is solved by ``p_k = clip(w - sigma^2/eta_k, 0, P_max)``
with one water level ``w`` [W], found by bisection: the delivered data grows
monotonically with ``w``. With several access points (each its own band) the
power of each interval splits over the bands by the same water level, capped so
that the node's powers sum to at most ``P_max`` (the kernel: :mod:`aerocomm_cli.core.waterfill`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.core.waterfill import full_power_levels_W, optimal_powers_W
from aerocomm_cli.model import prices
from aerocomm_cli.model.problem import NodeSpec, Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution

NAME = "waterfill"
_AT_BOUND_REL = 1e-9
"""A band's power within this share of the water level of 0 or of full power sits at that bound [-]."""


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) != 1:
        return f"it solves one node, the scenario has {len(problem.nodes)}"
    node = problem.nodes[0]
    if not node.fixed_speed:
        return f"it needs a fixed speed, {node.id} has a speed range"
    return None


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Energy-optimal powers for a single node on its fixed trajectory (exact; no warm start needed)."""
    started = time.perf_counter()
    node = problem.nodes[0]
    intervals = problem.intervals
    dt_s = problem.horizon_s / intervals
    gain = problem.access_gains(node, node.cell_midpoints_m(intervals))
    power_W, level_W, bisections = optimal_powers_W(gain, dt_s, data_bits=node.data_bits, max_power_W=node.max_power_W,
                                                    noise_power_W=problem.noise_power_W,
                                                    bandwidth_Hz=problem.bandwidth_Hz)
    rate_bps = physics.shannon_rate_bps(power_W, gain, problem.noise_power_W, problem.bandwidth_Hz)
    time_s = np.linspace(0.0, problem.horizon_s, intervals + 1)
    speed_mps = np.full(intervals + 1, node.cruise_speed_mps(problem.horizon_s))
    links = problem.outgoing(node.id)
    price = data_price(problem, node, level_W, gain)
    horizon_J_per_s = horizon_price_J_per_s(problem, {node.id: price.J_per_bit or 0.0}, np.atleast_2d(power_W)[None],
                                            np.atleast_2d(rate_bps)[None])
    elapsed = time.perf_counter() - started
    return build_solution(
        problem, method=NAME, certified_global=True, time_s=time_s, speeds_mps={node.id: speed_mps},
        link_power_W=dict(zip(links, power_W, strict=True)), link_rate_bps=dict(zip(links, rate_bps, strict=True)),
        stats=SolverStats("bisection", "converged", bisections, 0.0, elapsed, intervals),
        prices=prices.summary(problem, {node.id: price}, horizon_J_per_s, "multipliers"),
    )


def data_price(problem: Problem, node: NodeSpec, level_W: float, gain: np.ndarray) -> prices.DataPrice:
    """dE/dD of water-filling [J/bit], exact, and what kind of derivative it is (:mod:`aerocomm_cli.model.prices`).

    The data constraint's multiplier is ``mu = w ln 2 / B``: stationarity of
    ``p - mu B log2(1 + eta p / sigma^2)`` at ``p = w - sigma^2/eta`` gives
    ``1 = mu B / (ln 2 (sigma^2/eta + p)) = mu B / (w ln 2)``. The data delivered grows with the level
    wherever a band's power lies strictly between 0 and full power, and then ``mu`` is the derivative.
    Where every power sits at a bound, a range of levels delivers the same data: a kink, from the
    highest full-power level below ``w`` (where a full band would start to drop) to the lowest
    ``sigma^2/eta`` above it (where an idle band would start to send). Without data it is the
    derivative from above, the price of the first bit, sent where the channel is best: ``w`` the
    lowest ``sigma^2/eta``.

    Parameters
    ----------
    level_W
        The water level ``w`` of the optimum [W] (0 without data).
    gain
        ``eta`` of each of the node's bands (row) in each interval (column) [-].
    """
    per_W = math.log(2) / problem.bandwidth_Hz  # J/bit per watt of water level
    floors_W = problem.noise_power_W / np.atleast_2d(gain)
    if not floors_W.size:
        return prices.DataPrice(None, None)
    if node.data_bits <= 0:
        return prices.DataPrice(float(np.min(floors_W)) * per_W, prices.RIGHT_DERIVATIVE)
    full_W = np.broadcast_to(full_power_levels_W(floors_W, node.max_power_W), floors_W.shape)
    used = floors_W < full_W  # a band whose floor lies above its cell's full-power level never sends
    low, high = level_W * (1 - _AT_BOUND_REL), level_W * (1 + _AT_BOUND_REL)
    if np.any(used & (floors_W < low) & (level_W < full_W * (1 - _AT_BOUND_REL))):
        return prices.DataPrice(level_W * per_W, prices.DERIVATIVE)
    dropping = full_W[used & (full_W <= high)]
    starting = floors_W[used & (floors_W >= low)]
    left_W = float(np.max(dropping)) if dropping.size else 0.0
    right_W = float(np.min(starting)) if starting.size else None
    return prices.one_sided(level_W * per_W, left_W * per_W, None if right_W is None else right_W * per_W)


def horizon_price_J_per_s(problem: Problem, price_J_per_bit: dict[str, float], power_W: np.ndarray,
                          rate_bps: np.ndarray) -> float:
    """dE/dT [J/s] of a fixed-trajectory optimum, every path fixed and each fixed speed following it
    (``v = L/T``): by the envelope theorem, with the cells fixed in position and ``dt = T/K``,
    ``(1/K) sum_k (sum p_k - sum_n mu_n r_nk) + sum_n d(L_n Omega_n(L_n/T))/dT``, the last term
    ``d(T P(L/T))/dT = P(v) - v P'(v)`` per moving node (``-v^2 Omega'(v)`` for the drag power ``v Omega(v)``).

    Parameters
    ----------
    price_J_per_bit
        ``mu_n`` per node id, in ``problem.nodes`` order.
    power_W, rate_bps
        N x A x K powers and rates of each node over its links (0 where none).
    """
    mu = np.array([price_J_per_bit.get(node.id, 0.0) for node in problem.nodes])
    per_cell_W = np.sum(power_W, axis=(0, 1)) - np.einsum("n,nak->k", mu, rate_bps)
    propulsion_W = 0.0
    for node in problem.moving_nodes:
        v = node.cruise_speed_mps(problem.horizon_s)
        propulsion_W += float(node.propulsion_power_W(v)) - v * node.propulsion_slope_W_per_mps(v)
    return float(np.mean(per_cell_W)) + propulsion_W
