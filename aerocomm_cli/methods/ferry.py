"""``ferry``: the position-domain model, by a primal-dual interior point built for its structure.

The model is exactly :mod:`aerocomm_cli.methods.position`'s (one moving node, free to vary its
speed or at a fixed speed, any number of static nodes, explicit links, access points, relay
buffers); only the solver differs. Per cell k of the mover's path the unknowns are the cell
time, and per link the energy and the bits (the cell's "core"), and per relay the buffer after
the cell. Every inequality (power caps, capacity-region faces, bounds) involves one cell only;
the equalities are the buffer recursions (cells k and k-1) and a few rows over all cells (the
total time, each source's data).

Method
------
A Mehrotra predictor-corrector interior point on the slack form ``g(x) + w = 0``, ``w >= 0``
(the faces are nonlinear; their residual vanishes as the steps converge), from a starting point
that routes each node's data over its links in proportion to their capacities. Per iteration the
Newton equations are reduced cell by cell: each core's dense block (1 + 2L unknowns, Jacobi-scaled)
is factored by a Cholesky vectorized over the cells (the arrays keep the cells on their last,
contiguous axis: each step of the factorization is one numpy operation for all cells); what
remains, in the buffer steps and the buffer rows' multipliers, is a banded system (bandwidth R,
the relays: for one relay, tridiagonal) bordered by the few rows over all cells, solved by one
banded LU (LAPACK ``dgbtrf``/``dgbtrs`` through :mod:`scipy.linalg.lapack`: numpy has no banded
solver, and a Python loop over the cells would cost more than the whole iteration) and a small
dense Schur complement. Every step is O(K). The buffers stay in this augmented form rather than
being folded into the multipliers' normal equations: a buffer strictly inside ``[0, M]`` is a
nearly free unknown whose barrier curvature vanishes as the iterations converge, and those normal
equations would lose every digit. The slacks of the bounds are unknowns of their own (a cell time
at its bound, or a full buffer, would cancel in ``x - bound``); the barrier parameter is kept above
what the gap tolerance needs (below it the cells' blocks only become singular).

Large dot products are written as ``np.sum(a * b)``: OpenBLAS threads a long ``a @ b``, and on a
busy machine the spinning threads made a solve several times slower.

The model's scaled arrays are :class:`aerocomm_cli.methods._ferry_model.Model`; the interior point,
its start and the certificate below are :mod:`aerocomm_cli.methods._ferry_interior_point`.

Certificate
-----------
The problem is convex, so the point found is the global optimum. The duality gap is computed from
the final multipliers: with the box that the constraints imply on every unknown (cell times
within their bounds, energies within ``P_max tau``, bits within the link's full-power capacity,
buffers within ``[0, M]``), ``L(x, y, z) + min over the box of grad_x L . (x' - x)`` is a lower
bound on the optimum (``L`` is convex in x and every inequality multiplier is positive), and the
objective at the point is an upper bound up to its constraint violation, also reported.

Prices
------
The final multipliers are the marginal prices (``Solution.prices``, as ``position`` reports them).
An equality ``c(x) = rhs`` enters the Lagrangian as ``+ y (c(x) - rhs)``, so the energy grows by
``-y`` per unit of ``rhs``: in J per bit ``-y P0 h / (B h)`` for a source's data row (a row over
all cells) and a relay's first buffer row (its load ``D``), in J/s ``-y P0 h / h`` for the time
row. At a fixed speed there is no time row: a longer horizon stretches every cell alike
(``v = L/T``, as ``waterfill`` prices it), and by the envelope theorem the price is the mean over
the cells of the Lagrangian's derivative in the cell time, without the multipliers of the time
bounds (those bounds move with T), plus the change of the given kinetic energy: v(0), which a
scenario must keep within the speed range, is the fixed speed and follows it.

A relay with no data of its own whose buffer stays empty over the first cells has no unique
multiplier: its first buffer multiplier may lie anywhere between the one-sided derivatives of the
energy in its load (the one from below that of a negative load, which it would have to receive at
once), and the interior point returns one point of that range; a node with no data that receives
nothing has no row at all. Solves take milliseconds, so each such node is priced by a re-solve with
a small load, and every node with data is checked for a kink by re-solves just below and above its
load (:func:`aerocomm_cli.model.prices.completed`).
"""

from __future__ import annotations

import time

import numpy as np

from aerocomm_cli.model import prices
from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods import position
from aerocomm_cli.methods._ferry_interior_point import Result, interior_point
from aerocomm_cli.methods._ferry_model import Model
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution

NAME = "ferry"


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can: the same problems as ``position``,
    with a fixed-wing mover (its barrier is built on the drag's two terms)."""
    rotary = [node.id for node in problem.moving_nodes if node.rotor is not None]
    if rotary:
        return f"{rotary[0]} is a rotary node (use position)"
    return position.unsuitable(problem)


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Minimum total energy with one node moving and every other node static (``warm_start`` is ignored)."""
    started = time.perf_counter()
    model = Model(problem)
    built = time.perf_counter()
    try:
        with np.errstate(all="ignore"):  # a breakdown shows as non-finite numbers, checked each iteration
            result = interior_point(model)
    except np.linalg.LinAlgError as error:
        raise SolverError(f"{NAME}: the Newton equations became singular ({error}); the loads may exceed "
                          "what the network can carry") from None
    solved = time.perf_counter()
    x = result.x
    tau_s = model.time_scale_s * x[0]
    time_s = np.concatenate(([0.0], np.cumsum(tau_s)))
    mover = model.mover
    speeds = {node.id: (np.concatenate(([node.initial_speed_mps], model.cell_m / tau_s)) if node is mover
                        else np.zeros(problem.intervals + 1)) for node in problem.nodes}
    power_W, rate_bps = {}, {}
    for link in problem.links:
        j = model.index.get(link)
        if j is None:  # it can carry no data: silent
            power_W[link] = rate_bps[link] = np.zeros(problem.intervals)
            continue
        power_W[link] = model.link_power_W[j] * np.maximum(x[1 + j], 0.0) / x[0]
        rate_bps[link] = problem.bandwidth_Hz * np.maximum(x[1 + model.L + j], 0.0) / x[0]
    energy_J = result.objective * model.energy_scale_J + model.constant_J
    gap_J = result.gap * model.energy_scale_J
    status = (f"optimal: duality gap {gap_J:.2e} J ({gap_J / max(abs(energy_J), 1e-300):.1e} of the energy), "
              f"largest violation {result.infeasibility:.1e}")
    solution = build_solution(
        problem, method=NAME, certified_global=True, time_s=time_s, speeds_mps=speeds,
        link_power_W=power_W, link_rate_bps=rate_bps,
        stats=SolverStats("interior-point", status, result.iterations, built - started, solved - built,
                          problem.intervals, face_constraints=model.F * model.K, duality_gap_J=gap_J),
        prices=_prices(model, result),
    )
    return prices.completed(problem, solution, solve, two_sided=True)  # re-solves of milliseconds (Prices)


def _prices(model: Model, result: Result) -> dict:
    """dE/dD [J/bit] per node that sends (its data or what it relays) and dE/dT [J/s] from the final
    multipliers, scaling undone (module docstring, Prices). A node with no data that receives
    nothing has no row here (its links carry nothing): None."""
    problem = model.problem
    per_bit = model.energy_scale_J / (problem.bandwidth_Hz * model.time_scale_s)  # J per scaled bit, per unit y
    per_second = model.energy_scale_J / model.time_scale_s
    data = {relay: -per_bit * float(result.y_b[i, 0]) for i, relay in enumerate(model.relays)}
    first_source_row = 0 if model.t_fixed.all() else 1  # the time row comes first, where there is one
    data.update({source: -per_bit * float(result.y_g[first_source_row + i]) for i, source in enumerate(model.sources)})
    mover = model.mover
    horizon: float | None
    if not model.t_fixed.all():
        horizon = -per_second * float(result.y_g[0])
    elif mover.fixed_speed:  # no time row: every cell stretches by 1/K of a second per second of horizon
        horizon = per_second * float(np.mean(result.time_slope))
        # v(0) (and a given final speed) is the fixed speed: it follows v = L/T too, d(-m v^2 / 2)/dT = m v^2 / T
        kinetic_mps2 = mover.initial_speed_mps**2 - (mover.final_speed_mps or 0.0) ** 2
        horizon += mover.mass_kg * kinetic_mps2 / problem.horizon_s
    else:  # every cell time fixed by the final speed alone (one cell): no other horizon is feasible
        horizon = None
    return prices.summary(problem, prices.multipliers(problem, data), horizon, "multipliers")
