"""Running Ipopt through CasADi's ``nlpsol``, and mapping its return codes.

Shared by the NLP methods. Problems come in scaled units (unknowns near 1);
Ipopt's return code maps to a small status set (:data:`_STATUS`, the one map), and
``stats()['success']`` is checked because ``nlpsol`` does not raise on, e.g.,
``Invalid_Option``; :meth:`NlpResult.require_converged` turns a status that is not
converged into the package's error.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Any

import casadi
import numpy as np

from aerocomm_cli.core import verbosity
from aerocomm_cli.errors import LocalInfeasibilityError, SolverError

_CACHE_SIZE = 8
_SOLVERS: dict[Hashable, casadi.Function] = {}
"""Built Ipopt solvers by structure key, least recently used first (per process)."""

METIS = {"mumps_pivot_order": 5}
"""``ipopt_options`` that order MUMPS's factorizations with METIS instead of the default QAMD, for the
NLPs where it is faster (measured: docs/methods.md, position, Ipopt); QAMD stays the default."""

_STATUS = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "acceptable",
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
        ``optimal``, ``acceptable`` (converged to Ipopt's looser acceptable
        tolerance only), ``infeasible``, ``iteration_limit`` or ``failed``.
    return_status : str
        Ipopt's own code.
    iterations : int
    solve_time_s : float
    objective : float
        Objective value at ``x`` (scaled units).
    lam_g : numpy.ndarray
        Multipliers of the constraints (CasADi's sign: ``grad f + J^T lam_g = 0``, so the
        objective grows by ``-lam_g`` per unit the bound of an active constraint rises),
        in the scaled units of the objective and the constraints.
    """

    x: np.ndarray
    objective: float
    status: str
    return_status: str
    iterations: int
    solve_time_s: float
    lam_g: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def stopped(self) -> str:
        """How Ipopt stopped, for a message: ``"Insufficient_Memory after 12 iterations"`` (or, where its
        counter is unusable, without the count)."""
        count = f" after {self.iterations} iterations" if self.iterations >= 0 else " (iteration count unavailable)"
        return self.return_status + count

    @property
    def converged(self) -> bool:
        """A usable point: ``optimal``, or ``acceptable`` (never certified global)."""
        return self.status in ("optimal", "acceptable")

    def require_converged(self, what: str) -> None:
        """Raise unless :attr:`converged`; ``what`` opens the message (``"network: load scale"``).

        Raises
        ------
        LocalInfeasibilityError
            Where Ipopt found the problem locally infeasible.
        SolverError
            Where it stopped otherwise.
        """
        if not self.converged:
            error = LocalInfeasibilityError if self.status == "infeasible" else SolverError
            raise error(f"{what}: Ipopt stopped with {self.stopped}")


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
    cache_key: Hashable | None = None,
    ipopt_options: dict[str, Any] | None = None,
) -> NlpResult:
    """Solve ``min f(x) s.t. lbg <= g(x) <= ubg, lbx <= x <= ubx`` with Ipopt (MUMPS).

    Whole-vector MX expressions are passed as they are (no ``expand``); simple
    bounds go in ``lbx``/``ubx`` so Ipopt treats them as variable bounds. When
    :func:`aerocomm_cli.core.verbosity.verbose`, Ipopt's log (``print_level`` 5) goes to stderr.
    """
    verbose = verbosity.verbose()
    options = {
        "print_time": False,
        "error_on_fail": False,
        "show_eval_warnings": False,
        "ipopt": {
            "print_level": 0,
            "sb": "yes",
            "linear_solver": "mumps",
            "mumps_pivot_order": 6,
            "tol": tolerance,
            "max_iter": max_iterations,
            **(ipopt_options or {}),
            **({"print_level": 5} if verbose else {}),
        },
    }
    if cache_key is not None:
        cache_key = (cache_key, verbose)  # the print level is built into the solver
    solver = _SOLVERS.pop(cache_key, None) if cache_key is not None else None
    if solver is None:
        solver = casadi.nlpsol("aerocomm", "ipopt", {"x": x, "f": objective, "g": constraints}, options)
    if cache_key is not None:
        _SOLVERS[(cache_key)] = solver  # most recently used last
        while len(_SOLVERS) > _CACHE_SIZE:
            _SOLVERS.pop(next(iter(_SOLVERS)))
    started = time.perf_counter()
    # casadi writes Ipopt's log to Python's sys.stdout: stderr keeps stdout for the results
    with contextlib.redirect_stdout(sys.stderr) if verbose else contextlib.nullcontext():
        result = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    elapsed = time.perf_counter() - started
    stats = solver.stats()
    return_status = str(stats.get("return_status", "unknown"))
    status = _STATUS.get(return_status, "failed")
    if status in ("optimal", "acceptable") and not stats.get("success", False):
        status = "failed"
    x_opt = np.asarray(result["x"], dtype=float).ravel()
    if not np.all(np.isfinite(x_opt)):
        status = "failed"
    objective_value = float(result["f"])
    # After some failures (Insufficient_Memory) Ipopt's counter is garbage (-88138560 was seen): -1 says unknown.
    iterations = int(stats.get("iter_count", -1))
    if not 0 <= iterations <= max_iterations:
        iterations = -1
    return NlpResult(x_opt, objective_value, status, return_status, iterations, elapsed,
                     np.asarray(result["lam_g"], dtype=float).ravel())


CERTIFICATE_GAP_REL = 1e-5
"""A convex NLP's solution is certified global where its duality gap is within this fraction of its
objective (of 1 J, if that is larger)."""


def lagrangian_lower_bound(z: np.ndarray, lam_g: np.ndarray, *, lbx: np.ndarray, ubx: np.ndarray,
                           lbg: np.ndarray, ubg: np.ndarray, evaluate) -> float:
    """A lower bound on the optimum of a convex NLP from Ipopt's constraint multipliers [objective units].

    ``L(z) = f(z) + sum_i lam_i (g_i(z) - b_i)``, ``b_i`` the bound a multiplier's sign says is active
    (a multiplier of the wrong sign for a one-sided row is dropped). For multipliers of those signs
    ``L`` is convex and at most ``f`` on the feasible set, so its least value over the box
    ``lbx <= z <= ubx`` is a lower bound, and convexity gives
    ``min_box L >= L(z*) + sum_j min(grad_j (lbx_j - z_j), grad_j (ubx_j - z_j))``.
    Valid only where ``f`` and every ``g_i`` bounded above are convex, every ``g_i`` bounded below is
    concave and every equality is affine; ``-inf`` where the box is unbounded in a direction the
    gradient falls.

    Parameters
    ----------
    z, lam_g : numpy.ndarray
        Ipopt's solution and constraint multipliers (CasADi's sign convention, :class:`NlpResult`).
    lbx, ubx, lbg, ubg : numpy.ndarray
        The bounds of the unknowns (those implied by the constraints may be tighter) and the rows.
    evaluate : callable
        ``evaluate(z, lam) -> (f, g, grad_f + J^T lam)``: the objective, the constraints and the
        gradient of the Lagrangian's sum at ``z``.
    """
    z = np.clip(z, lbx, ubx)  # Ipopt relaxes the bounds by 1e-8
    lam = np.array(lam_g, dtype=float)
    lam[(lam > 0) & ~np.isfinite(ubg)] = 0.0
    lam[(lam < 0) & ~np.isfinite(lbg)] = 0.0
    bound = np.where(lam > 0, ubg, lbg)
    bound = np.where(lam == 0, 0.0, bound)
    objective, values, gradient = evaluate(z, lam)
    lagrangian = float(objective) + float(lam @ (np.asarray(values) - bound))
    with np.errstate(invalid="ignore"):
        drop = np.minimum(gradient * (lbx - z), gradient * (ubx - z))
    drop = np.where(gradient == 0, 0.0, drop)
    return lagrangian + float(np.sum(drop))


class ScaledNlp:
    """Collects scaled variables and constraints of one NLP, then solves it with Ipopt.

    Variables are declared in physical units with a scale; the NLP sees
    ``value / scale`` so that unknowns are near 1. Constraints are likewise
    divided by their scale.
    """

    def __init__(self) -> None:
        self._symbols: list[casadi.MX] = []
        self._blocks: dict[str, tuple[slice, float]] = {}
        self._lower: list[np.ndarray] = []
        self._upper: list[np.ndarray] = []
        self._guess: list[np.ndarray] = []
        self._implied_upper: list[np.ndarray] = []
        self._size = 0
        self._constraints: list[casadi.MX] = []
        self._constraint_lower: list[np.ndarray] = []
        self._constraint_upper: list[np.ndarray] = []
        self._constraint_blocks: dict[str, tuple[slice, float]] = {}
        self._constraint_size = 0

    def variable(self, name: str, size: int, *, scale: float, lower, upper, guess, implied_upper=None) -> casadi.MX:
        """Declare ``size`` unknowns [physical units]; returns their expression in physical units.

        ``implied_upper``: an upper bound the constraints imply where ``upper`` is infinite, not given to
        Ipopt but used by :meth:`lower_bound` (whose box must be bounded where the Lagrangian falls)."""
        symbol = casadi.MX.sym(name, size)
        self._symbols.append(symbol)
        self._blocks[name] = (slice(self._size, self._size + size), scale)
        self._size += size
        self._lower.append(np.broadcast_to(np.asarray(lower, dtype=float) / scale, (size,)))
        self._upper.append(np.broadcast_to(np.asarray(upper, dtype=float) / scale, (size,)))
        self._guess.append(np.broadcast_to(np.asarray(guess, dtype=float) / scale, (size,)))
        implied = upper if implied_upper is None else np.minimum(upper, implied_upper)
        self._implied_upper.append(np.broadcast_to(np.asarray(implied, dtype=float) / scale, (size,)))
        return symbol * scale

    def constrain(self, expression, lower, upper, *, scale: float, name: str | None = None) -> None:
        """Require ``lower <= expression <= upper`` (all in physical units); ``name`` it to read its
        multipliers back (:meth:`multiplier`)."""
        expression = casadi.MX(expression) if not isinstance(expression, casadi.MX) else expression
        size = expression.numel()
        if name is not None:
            self._constraint_blocks[name] = (slice(self._constraint_size, self._constraint_size + size), scale)
        self._constraint_size += size
        self._constraints.append(expression / scale)
        self._constraint_lower.append(np.broadcast_to(np.asarray(lower, dtype=float) / scale, (size,)))
        self._constraint_upper.append(np.broadcast_to(np.asarray(upper, dtype=float) / scale, (size,)))

    @property
    def x(self) -> casadi.MX:
        """All unknowns, scaled, as one vector."""
        return casadi.vertcat(*self._symbols)

    def value(self, result: NlpResult, name: str) -> np.ndarray:
        """Variable ``name`` of a solution, in physical units."""
        block, scale = self._blocks[name]
        return result.x[block] * scale

    def multiplier(self, result: NlpResult, name: str) -> np.ndarray:
        """The multipliers of constraint ``name`` per physical unit of it, in (scaled) objective units:
        the objective changes by ``-multiplier`` per unit the constraint's bound rises (the scaling
        of the constraint undone, not the objective's)."""
        block, scale = self._constraint_blocks[name]
        return result.lam_g[block] / scale

    def lower_bound(self, objective, result: NlpResult) -> float:
        """A lower bound on the optimum from ``result``'s multipliers [scaled objective units], valid where
        the NLP is convex (:func:`lagrangian_lower_bound`)."""
        x = self.x
        constraints = casadi.vertcat(*self._constraints) if self._constraints else casadi.MX(0, 1)
        lam = casadi.MX.sym("lam", constraints.numel())
        gradient = casadi.gradient(objective, x) + casadi.jtimes(constraints, x, lam, True)
        function = casadi.Function("lagrangian", [x, lam], [objective, constraints, gradient])

        def evaluate(z: np.ndarray, multipliers: np.ndarray):
            value, rows, slope = function(z, multipliers)
            return float(value), np.asarray(rows, dtype=float).ravel(), np.asarray(slope, dtype=float).ravel()

        empty = np.zeros(0)
        return lagrangian_lower_bound(
            result.x, result.lam_g, lbx=np.concatenate(self._lower), ubx=np.concatenate(self._implied_upper),
            lbg=np.concatenate(self._constraint_lower) if self._constraints else empty,
            ubg=np.concatenate(self._constraint_upper) if self._constraints else empty, evaluate=evaluate)

    def solve(self, objective, *, max_iterations: int, tolerance: float,
              cache_key: Hashable | None = None, ipopt_options: dict[str, Any] | None = None) -> NlpResult:
        """Solve with Ipopt; ``cache_key`` names the NLP's structure (everything but the bounds and
        the initial guess), so a later NLP with the same key reuses the built solver;
        ``ipopt_options`` are added to (or replace) the defaults."""
        return solve_nlp(
            self.x,
            objective,
            casadi.vertcat(*self._constraints) if self._constraints else casadi.MX(0, 1),
            x0=np.concatenate(self._guess),
            lbx=np.concatenate(self._lower),
            ubx=np.concatenate(self._upper),
            lbg=np.concatenate(self._constraint_lower) if self._constraints else np.zeros(0),
            ubg=np.concatenate(self._constraint_upper) if self._constraints else np.zeros(0),
            max_iterations=max_iterations,
            tolerance=tolerance,
            cache_key=None if cache_key is None else (cache_key, max_iterations, tolerance,
                                                      tuple(sorted((ipopt_options or {}).items()))),
            ipopt_options=ipopt_options,
        )
