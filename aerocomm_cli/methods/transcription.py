"""``transcription``: direct transcription of the paper's problem in the time domain.

K intervals of ``dt = T/K``. Unknowns per interval k: speed ``v_{k+1}`` (the
interval is flown at it; ``v_0`` is the scenario's initial speed), transmit
power ``p_k``, rate ``r_k`` and the position ``q_{k+1}`` at its end. Constraints:

* ``q_{k+1} = q_k + zeta dt v_{k+1}`` with ``q_0``, ``q_K`` the path's ends;
* ``r_k <= B log2(1 + eta(q_k + zeta dt v_{k+1}/2) p_k / sigma^2)`` at the midpoint;
* ``sum_k r_k dt = D`` (the buffer empties; with one node ``0 <= s <= M`` follows);
* ``v_min <= v <= v_max``, ``0 <= p <= P_max``, ``r >= 0`` as variable bounds.

Objective: ``sum_k (p_k + v_{k+1} Omega(v_{k+1})) dt + m/2 (v_K^2 - v_0^2)`` (the
thrust-eliminated form of the paper). The rate constraint is not convex in the
position, so with variable speed the optimum is local; with a fixed speed the
positions are data and the problem is convex.

Scaling: ``v / v(0)``, ``p / P_max``, ``r / B``, ``q / |path|``; objective in kJ.
"""

from __future__ import annotations

import time

import casadi
import numpy as np

from aerocomm_cli import physics
from aerocomm_cli.capacity import cell_midpoints_m
from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods._ipopt import solve_nlp
from aerocomm_cli.methods.waterfill import optimal_powers_W
from aerocomm_cli.problem import Problem
from aerocomm_cli.solution import Solution, SolverStats, build_trajectory

NAME = "transcription"
_ENERGY_SCALE_J = 1e3


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) != 1:
        return f"networks of {len(problem.nodes)} nodes are not supported yet (one node only)"
    return None


def solve(problem: Problem) -> Solution:
    """Minimum total energy by direct transcription (local optimum if speeds vary)."""
    started = time.perf_counter()
    node = problem.nodes[0]
    K = problem.intervals
    dt_s = problem.horizon_s / K
    zeta = node.direction
    speed_scale = node.initial_speed_mps
    power_scale = node.max_power_W
    rate_scale = problem.bandwidth_Hz
    length_scale = max(node.path_length_m, 1.0)
    data_scale = max(node.data_bits, 1.0)

    x = casadi.MX.sym("x", 4 * K)
    speed = x[:K] * speed_scale
    power = x[K : 2 * K] * power_scale
    rate = x[2 * K : 3 * K] * rate_scale
    position_end = x[3 * K :] * length_scale
    position_start = casadi.vertcat(node.path_start_m, position_end[: K - 1])
    midpoint = position_start + zeta * dt_s * speed / 2
    capacity = problem.rate_to_access_point_bps(node, midpoint, power)
    kinetic_J = physics.kinetic_energy_J(node.mass_kg, speed[K - 1]) - physics.kinetic_energy_J(
        node.mass_kg, node.initial_speed_mps
    )
    objective = (dt_s * casadi.sum1(power + node.drag_power_W(speed)) + kinetic_J) / _ENERGY_SCALE_J
    constraints = casadi.vertcat(
        (position_end - position_start - zeta * dt_s * speed) / (speed_scale * dt_s),
        dt_s * casadi.sum1(rate) / data_scale,
        (capacity - rate) / rate_scale,
    )
    lbg = np.concatenate((np.zeros(K), [node.data_bits / data_scale], np.zeros(K)))
    ubg = np.concatenate((np.zeros(K), [node.data_bits / data_scale], np.full(K, np.inf)))
    inf = np.full(K, np.inf)
    position_lower, position_upper = -inf.copy(), inf.copy()
    position_lower[-1] = position_upper[-1] = node.path_end_m / length_scale
    lbx = np.concatenate((np.full(K, node.speed_min_mps / speed_scale), np.zeros(2 * K), position_lower))
    ubx = np.concatenate((np.full(K, node.speed_max_mps / speed_scale), np.ones(K), inf, position_upper))

    # Start from constant cruise speed and the water-filling powers of that trajectory.
    cruise_mps = node.path_length_m / problem.horizon_s
    cruise_midpoint_m = cell_midpoints_m(node, K)
    gain = problem.gain_to_access_point(node, cruise_midpoint_m)
    power0_W, _ = optimal_powers_W(problem, node, gain, dt_s)
    rate0_bps = physics.shannon_rate_bps(power0_W, gain, problem.noise_power_W, problem.bandwidth_Hz)
    position0_m = node.path_start_m + zeta * cruise_mps * dt_s * np.arange(1, K + 1)
    x0 = np.concatenate(
        (np.full(K, cruise_mps / speed_scale), power0_W / power_scale, rate0_bps / rate_scale, position0_m / length_scale)
    )
    build_time_s = time.perf_counter() - started

    result = solve_nlp(
        x, objective, constraints, x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg,
        max_iterations=problem.max_iterations, tolerance=problem.tolerance,
    )
    if result.status != "optimal":
        raise SolverError(
            f"{NAME}: Ipopt stopped with {result.return_status} after {result.iterations} iterations"
        )
    speed_mps = np.clip(result.x[:K] * speed_scale, node.speed_min_mps, node.speed_max_mps)
    power_W = np.clip(result.x[K : 2 * K] * power_scale, 0.0, node.max_power_W)
    rate_bps = np.maximum(result.x[2 * K : 3 * K] * rate_scale, 0.0)
    time_s = np.linspace(0.0, problem.horizon_s, K + 1)
    trajectory = build_trajectory(
        problem, node, time_s, np.concatenate(([node.initial_speed_mps], speed_mps)), power_W, rate_bps
    )
    stats = SolverStats("ipopt", result.return_status, result.iterations, build_time_s, result.solve_time_s, K)
    return Solution(problem.name, "optimal", NAME, node.fixed_speed, time_s, (trajectory,), stats)
