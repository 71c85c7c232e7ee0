"""The baselines of ``make bench``, the paper's single node written the obvious way, with none of aerocomm:

- :func:`opti_single_node`: a CasADi Opti transcription (a Python loop over intervals, SI units,
  Ipopt defaults);
- :func:`cvxpy_single_node`: the conic model of the peer (CVXPY + Clarabel, the ``bench`` extra),
  as a user would script it, timed by ``make bench`` as a whole process beside ``aerocomm solve``.

Run as a script: ``python tests/bench_baseline.py [opti|cvxpy] INTERVALS`` prints the result as JSON.
"""

from __future__ import annotations

import json
import math
import time

HORIZON_S = 1200.0
BANDWIDTH_HZ = 1e5
NOISE_POWER_W = 1e-10
MAX_POWER_W = 100.0
PATH_LOSS_EXPONENT = 1.5
ALTITUDE_M = 1000.0
MASS_KG = 3.0
PARASITIC_DRAG = 9.26e-4
INDUCED_DRAG = 2250.0
SPEED_MIN_MPS = 30 / 3.6
SPEED_MAX_MPS = 100 / 3.6
INITIAL_SPEED_MPS = (SPEED_MIN_MPS + SPEED_MAX_MPS) / 2
DATA_BITS = 75 * 8e6
"""``scenarios/paper_single_node.yaml``: a straight path over the access point at 1000 m, flown in 20 min
(half of it on each side: ``HORIZON_S * INITIAL_SPEED_MPS / 2``), 75 MB to offload."""


def opti_single_node(intervals: int) -> dict[str, float]:
    """Build and solve; returns build and solve wall times [s], Ipopt's status and the total [J]."""
    import casadi as ca

    started = time.perf_counter()
    T, B, noise, P, alpha, a = HORIZON_S, BANDWIDTH_HZ, NOISE_POWER_W, MAX_POWER_W, PATH_LOSS_EXPONENT, ALTITUDE_M
    m, C1, C2 = MASS_KG, PARASITIC_DRAG, INDUCED_DRAG
    v_min, v_max = SPEED_MIN_MPS, SPEED_MAX_MPS
    v0 = INITIAL_SPEED_MPS
    half = T * v0 / 2
    D = DATA_BITS
    dt = T / intervals
    opti = ca.Opti()
    v = opti.variable(intervals + 1)
    q = opti.variable(intervals + 1)
    s = opti.variable(intervals + 1)
    p = opti.variable(intervals)
    r = opti.variable(intervals)
    opti.subject_to(v[0] == v0)
    opti.subject_to(q[0] == -half)
    opti.subject_to(q[intervals] == half)
    opti.subject_to(s[0] == D)
    opti.subject_to(s[intervals] == 0)
    energy = 0
    for k in range(intervals):
        opti.subject_to(q[k + 1] == q[k] + dt * v[k + 1])
        opti.subject_to(s[k + 1] == s[k] - dt * r[k])
        midpoint = (q[k] + q[k + 1]) / 2
        gain = 1 / (a**2 + midpoint**2) ** alpha
        opti.subject_to(r[k] <= B * ca.log(1 + gain * p[k] / noise) / math.log(2))
        opti.subject_to(opti.bounded(0, p[k], P))
        opti.subject_to(r[k] >= 0)
        opti.subject_to(opti.bounded(v_min, v[k + 1], v_max))
        energy += dt * (p[k] + C1 * v[k + 1] ** 3 + C2 / v[k + 1])
    energy += m / 2 * (v[intervals] ** 2 - v0**2)
    opti.minimize(energy)
    opti.set_initial(v, v0)
    opti.set_initial(q, [-half + 2 * half * k / intervals for k in range(intervals + 1)])
    opti.set_initial(s, [D * (1 - k / intervals) for k in range(intervals + 1)])
    opti.set_initial(p, P / 2)
    opti.set_initial(r, D / T)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    built = time.perf_counter()
    try:
        solution = opti.solve()
        status, total = "Solve_Succeeded", float(solution.value(energy))
    except RuntimeError:
        status, total = opti.stats()["return_status"], float("nan")
    solved = time.perf_counter()
    return {"build_s": built - started, "solve_s": solved - built, "status": status, "total_J": total,
            "iterations": int(opti.stats()["iter_count"])}


def cvxpy_single_node(intervals: int) -> dict[str, float]:
    """The position-domain conic model (cell times ``tau``, transmit energies; the bench's
    ``peer_single_node``, from the constants above instead of a Problem), solved by Clarabel.

    Returns build and solve wall times [s], CVXPY's status, Clarabel's iterations and the total [J].
    """
    import cvxpy as cp
    import numpy as np

    started = time.perf_counter()
    half_m = HORIZON_S * INITIAL_SPEED_MPS / 2
    cell_m = 2 * half_m / intervals
    along_m = -half_m + cell_m * (np.arange(intervals) + 0.5)  # cell midpoints, the access point below 0
    snr = 1 / (along_m**2 + ALTITUDE_M**2) ** PATH_LOSS_EXPONENT / NOISE_POWER_W
    tau = cp.Variable(intervals)
    energy_kJ = cp.Variable(intervals)
    mbit_per_s = BANDWIDTH_HZ / math.log(2) / 1e6
    bits_Mbit = mbit_per_s * -cp.rel_entr(tau, tau + cp.multiply(snr * 1e3, energy_kJ))
    drag_kJ = (PARASITIC_DRAG * cell_m**3 * cp.power(tau, -2) + INDUCED_DRAG / cell_m * cp.square(tau)) / 1e3
    kinetic_kJ = MASS_KG / 2 * cell_m**2 * cp.power(tau[intervals - 1], -2) / 1e3
    objective = cp.sum(energy_kJ) + cp.sum(drag_kJ) + kinetic_kJ
    constraints = [cp.sum(tau) == HORIZON_S, cp.sum(bits_Mbit) >= DATA_BITS / 1e6,
                   energy_kJ >= 0, energy_kJ <= MAX_POWER_W / 1e3 * tau,
                   tau >= cell_m / SPEED_MAX_MPS, tau <= cell_m / SPEED_MIN_MPS]
    conic = cp.Problem(cp.Minimize(objective), constraints)
    built = time.perf_counter()
    conic.solve(solver=cp.CLARABEL)
    solved = time.perf_counter()
    total_J = (float(conic.value) - MASS_KG / 2 * INITIAL_SPEED_MPS**2 / 1e3) * 1e3
    return {"build_s": built - started, "solve_s": solved - built, "status": conic.status, "total_J": total_J,
            "iterations": int(conic.solver_stats.num_iters or 0)}


BASELINES = {"opti": opti_single_node, "cvxpy": cvxpy_single_node}


if __name__ == "__main__":
    import sys

    arguments = sys.argv[1:]
    which = arguments.pop(0) if arguments and arguments[0] in BASELINES else "opti"
    print(json.dumps(BASELINES[which](int(arguments[0]) if arguments else 2000)))
