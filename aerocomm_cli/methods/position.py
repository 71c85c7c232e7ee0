"""``position``: one node, variable speed, no thrust bounds. Convex; certified global.

Change the independent variable from time to along-track position. The path is
cut into K cells of length ``dq``; in cell k the node spends ``tau_k = u_k dq``
seconds (``u`` the slowness) and ``e_k`` joules of transmit energy. Then

* data: ``sum_k tau_k B log2(1 + c_k e_k / tau_k) >= D`` is a sum of perspectives
  of a concave function (a convex set);
* time: ``sum_k tau_k = T`` is linear; power: ``e_k <= P_max tau_k`` is linear;
* drag work ``dq Omega(dq / tau_k) = C1 dq^3 / tau_k^2 + C2 tau_k^2 / dq`` is convex;
* the kinetic term ``m/2 (v_K^2 - v(0)^2)`` with ``v_K = dq / tau_K`` is convex.

Ipopt's KKT point is therefore the global optimum. Unknowns are scaled to O(1):
``tau / (T/K)`` and ``e / (P_max T/K)``; the objective is in kJ.
"""

from __future__ import annotations

import time

import casadi
import numpy as np

from aerocomm_cli import physics
from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods._ipopt import ScaledNlp
from aerocomm_cli.methods.waterfill import optimal_powers_W
from aerocomm_cli.problem import ACCESS_POINT, Problem
from aerocomm_cli.solution import Solution, SolverStats, build_solution

NAME = "position"
_ENERGY_SCALE_J = 1e3


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) != 1:
        return f"it solves one node, the scenario has {len(problem.nodes)}"
    if problem.nodes[0].thrust_bounded:
        return f"{problem.nodes[0].id} has thrust bounds (non-convex; use transcription)"
    return None


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Minimum total energy of a single node free to vary its speed.

    ``warm_start``: a solution on the same grid whose cell times and energies start Ipopt.
    """
    started = time.perf_counter()
    node = problem.nodes[0]
    cells = problem.intervals
    cell_m = node.path_length_m / cells
    midpoint_m = node.cell_midpoints_m(cells)
    gain = problem.gain_to_access_point(node, midpoint_m)
    time_scale_s = problem.horizon_s / cells
    energy_scale_J = node.max_power_W * time_scale_s
    shortest_s, longest_s = cell_m / node.speed_max_mps, cell_m / node.speed_min_mps
    if warm_start is not None:
        previous_tau_s = np.diff(warm_start.time_s)
        tau_guess_s = np.clip(previous_tau_s, shortest_s, longest_s)
        energy_guess_J = warm_start.nodes[0].power_W * previous_tau_s
    else:  # constant speed and the water-filling powers of that trajectory
        tau_guess_s = np.full(cells, time_scale_s)
        energy_guess_J = optimal_powers_W(problem, node, gain, time_scale_s)[0] * time_scale_s

    nlp = ScaledNlp()
    tau_s = nlp.variable("cell_time", cells, scale=time_scale_s, lower=shortest_s, upper=longest_s,
                         guess=tau_guess_s)
    energy_J = nlp.variable("energy", cells, scale=energy_scale_J, lower=0.0, upper=np.inf, guess=energy_guess_J)
    bits = physics.bits_in_interval(tau_s, energy_J, gain, problem.noise_power_W, problem.bandwidth_Hz)
    drag_J = cell_m * physics.drag_energy_per_metre_J(tau_s / cell_m, node.parasitic_drag, node.induced_drag)
    kinetic_J = physics.kinetic_energy_J(node.mass_kg, cell_m / tau_s[cells - 1]) - physics.kinetic_energy_J(
        node.mass_kg, node.initial_speed_mps
    )
    objective = (casadi.sum1(energy_J) + casadi.sum1(drag_J) + kinetic_J) / _ENERGY_SCALE_J
    nlp.constrain(casadi.sum1(tau_s), problem.horizon_s, problem.horizon_s, scale=problem.horizon_s)
    nlp.constrain(casadi.sum1(bits), node.data_bits, np.inf, scale=max(node.data_bits, 1.0))
    nlp.constrain(energy_J - node.max_power_W * tau_s, -np.inf, 0.0, scale=energy_scale_J)
    build_time_s = time.perf_counter() - started

    result = nlp.solve(objective, max_iterations=problem.max_iterations, tolerance=problem.ipopt_tolerance)
    if not result.converged:
        raise SolverError(
            f"{NAME}: Ipopt stopped with {result.return_status} after {result.iterations} iterations"
        )
    tau_opt_s = np.clip(nlp.value(result, "cell_time"), shortest_s, longest_s)
    energy_opt_J = np.clip(nlp.value(result, "energy"), 0.0, node.max_power_W * tau_opt_s)
    power_W = energy_opt_J / tau_opt_s
    rate_bps = problem.rate_to_access_point_bps(node, midpoint_m, power_W)
    time_s = np.concatenate(([0.0], np.cumsum(tau_opt_s)))
    speed_mps = np.concatenate(([node.initial_speed_mps], cell_m / tau_opt_s))
    return build_solution(
        problem, method=NAME, certified_global=result.status == "optimal", time_s=time_s, speeds_mps={node.id: speed_mps},
        link_power_W={(node.id, ACCESS_POINT): power_W}, link_rate_bps={(node.id, ACCESS_POINT): rate_bps},
        stats=SolverStats("ipopt", result.return_status, result.iterations, build_time_s, result.solve_time_s, cells),
    )
