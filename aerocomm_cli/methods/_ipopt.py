"""Running Ipopt through CasADi's ``nlpsol``, and mapping its return codes.

Shared by the NLP methods. Problems come in scaled units (unknowns near 1);
Ipopt's return code maps to a small status set, and ``stats()['success']`` is
checked because ``nlpsol`` does not raise on, e.g., ``Invalid_Option``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi
import numpy as np

_STATUS = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "optimal",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "iteration_limit",
    "Maximum_WallTime_Exceeded": "iteration_limit",
}


@dataclass(frozen=True)
class NlpResult:
    """What Ipopt returned.

    Attributes
    ----------
    x : numpy.ndarray
        Primal solution, in the scaled units the problem was built in.
    status : str
        ``optimal``, ``infeasible``, ``iteration_limit`` or ``failed``.
    return_status : str
        Ipopt's own code.
    iterations : int
    solve_time_s : float
    """

    x: np.ndarray
    status: str
    return_status: str
    iterations: int
    solve_time_s: float


def solve_nlp(
    x: casadi.MX,
    objective: casadi.MX,
    constraints: casadi.MX,
    *,
    x0: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbg: np.ndarray,
    ubg: np.ndarray,
    max_iterations: int,
    tolerance: float,
) -> NlpResult:
    """Solve ``min f(x) s.t. lbg <= g(x) <= ubg, lbx <= x <= ubx`` with Ipopt (MUMPS).

    Whole-vector MX expressions are passed as they are (no ``expand``); simple
    bounds go in ``lbx``/``ubx`` so Ipopt treats them as variable bounds.
    """
    options = {
        "print_time": False,
        "error_on_fail": False,
        "ipopt": {
            "print_level": 0,
            "sb": "yes",
            "linear_solver": "mumps",
            "mumps_pivot_order": 6,
            "tol": tolerance,
            "max_iter": max_iterations,
        },
    }
    solver = casadi.nlpsol("aerocomm", "ipopt", {"x": x, "f": objective, "g": constraints}, options)
    started = time.perf_counter()
    result = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    elapsed = time.perf_counter() - started
    stats = solver.stats()
    return_status = str(stats.get("return_status", "unknown"))
    status = _STATUS.get(return_status, "failed")
    if status == "optimal" and not stats.get("success", False):
        status = "failed"
    x_opt = np.asarray(result["x"], dtype=float).ravel()
    if status == "optimal" and not np.all(np.isfinite(x_opt)):
        status = "failed"
    return NlpResult(x_opt, status, return_status, int(stats.get("iter_count", -1)), elapsed)
