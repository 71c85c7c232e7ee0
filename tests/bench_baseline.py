"""The baseline of ``make bench``: the paper's single node as a CasADi Opti transcription
written the obvious way (a Python loop over intervals, SI units, Ipopt defaults)."""

from __future__ import annotations

import math
import time

import casadi as ca


def opti_single_node(intervals: int) -> dict[str, float]:
    """Build and solve; returns build and solve wall times [s], Ipopt's status and the total [J]."""
    started = time.perf_counter()
    T, B, noise, P, alpha, a = 1200.0, 1e5, 1e-10, 100.0, 1.5, 1000.0
    m, C1, C2 = 3.0, 9.26e-4, 2250.0
    v_min, v_max = 30 / 3.6, 100 / 3.6
    v0 = (v_min + v_max) / 2
    half = T * v0 / 2
    D = 75 * 8e6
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


if __name__ == "__main__":
    import sys

    print(opti_single_node(int(sys.argv[1])))
