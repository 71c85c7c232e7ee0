"""``waterfill``: one node at a fixed speed. Exact water-filling, no NLP.

With the trajectory fixed the gains ``eta_k`` are data, and minimizing
``sum p_k dt`` subject to ``sum dt B log2(1 + eta_k p_k / sigma^2) >= D``,
``0 <= p_k <= P_max`` is solved by ``p_k = clip(w - sigma^2/eta_k, 0, P_max)``
with one water level ``w`` [W], found by bisection: the delivered data grows
monotonically with ``w``.
"""

from __future__ import annotations

import time

import numpy as np

from aerocomm_cli import physics
from aerocomm_cli.problem import ACCESS_POINT, NodeSpec, Problem
from aerocomm_cli.solution import Solution, SolverStats, build_solution

NAME = "waterfill"
_RELATIVE_TOLERANCE = 1e-12
_MAX_BISECTIONS = 200


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) != 1:
        return f"it solves one node, the scenario has {len(problem.nodes)}"
    node = problem.nodes[0]
    if not node.fixed_speed:
        return f"it needs a fixed speed, {node.id} has a speed range"
    return None


def optimal_powers_W(problem: Problem, node: NodeSpec, gain: np.ndarray,
                     duration_s: float) -> tuple[np.ndarray, float, int]:
    """Water-filling: the least-energy powers that deliver the node's data.

    Parameters
    ----------
    problem, node
        Radio and the node's power limit and data.
    gain
        Channel gain ``eta_k`` in each interval [-].
    duration_s
        Length of each interval [s].

    Returns
    -------
    powers_W, level_W, bisections
        Powers per interval [W], the water level ``w`` [W] and the number of
        bisection steps. If even full power cannot deliver the data, full power
        everywhere (and the lowest level that gives it).
    """
    noise_over_gain_W = problem.noise_power_W / gain

    def bits_of(power_W: np.ndarray) -> float:
        rate_bps = physics.shannon_rate_bps(power_W, gain, problem.noise_power_W, problem.bandwidth_Hz)
        return float(np.sum(rate_bps) * duration_s)

    full_level_W = node.max_power_W + float(np.max(noise_over_gain_W))
    if node.data_bits <= 0:
        return np.zeros_like(gain), 0.0, 0
    if bits_of(np.full_like(gain, node.max_power_W)) <= node.data_bits:
        return np.full_like(gain, node.max_power_W), full_level_W, 0
    low_W, high_W = 0.0, full_level_W
    for bisections in range(1, _MAX_BISECTIONS + 1):
        level_W = 0.5 * (low_W + high_W)
        if bits_of(np.clip(level_W - noise_over_gain_W, 0.0, node.max_power_W)) < node.data_bits:
            low_W = level_W
        else:
            high_W = level_W
        if high_W - low_W <= _RELATIVE_TOLERANCE * high_W:
            break
    return np.clip(high_W - noise_over_gain_W, 0.0, node.max_power_W), high_W, bisections


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Energy-optimal powers for a single node on its fixed trajectory (exact; no warm start needed)."""
    started = time.perf_counter()
    node = problem.nodes[0]
    intervals = problem.intervals
    dt_s = problem.horizon_s / intervals
    midpoint_m = node.cell_midpoints_m(intervals)
    gain = problem.gain_to_access_point(node, midpoint_m)
    power_W, _, bisections = optimal_powers_W(problem, node, gain, dt_s)
    rate_bps = physics.shannon_rate_bps(power_W, gain, problem.noise_power_W, problem.bandwidth_Hz)
    time_s = np.linspace(0.0, problem.horizon_s, intervals + 1)
    speed_mps = np.full(intervals + 1, node.cruise_speed_mps(problem.horizon_s))
    elapsed = time.perf_counter() - started
    return build_solution(
        problem, method=NAME, certified_global=True, time_s=time_s, speeds_mps={node.id: speed_mps},
        link_power_W={(node.id, ACCESS_POINT): power_W}, link_rate_bps={(node.id, ACCESS_POINT): rate_bps},
        stats=SolverStats("bisection", "converged", bisections, 0.0, elapsed, intervals),
    )
