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

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from aerocomm_cli.model import prices
from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods import position
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.core.polymatroid import subset_masks
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution

NAME = "ferry"
_MAX_ITERATIONS = 150
_GAP_TOLERANCE = 1e-8
"""Stop when the certified duality gap is below this fraction of the energy (transmit, drag and
final kinetic: the objective without the given initial kinetic energy)..."""
_FEASIBILITY_TOLERANCE = 1e-8
"""...and no constraint is violated by more than this (scaled units: bits per ``B T/K``, the
time per ``T/K``; the equalities relative to their largest right-hand side)."""
_BARRIER_FLOOR = 1e-3
"""The barrier parameter stays above this fraction of the gap tolerance (per complementarity
pair): a smaller one only makes the Newton equations singular."""
_REGULARIZATION = 1e-13
"""Added to the unit diagonal of each Jacobi-scaled core block (they become nearly singular)."""
_BOUNDARY_FRACTION = 0.99
_START_SLACK = 0.1
"""The smallest starting slack of a cell inequality (scaled units)."""
_START_BARRIER = 0.1
"""Slack times multiplier of every pair at the start."""
_LN2 = math.log(2)


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can: the same problems as ``position``."""
    return position.unsuitable(problem)


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Minimum total energy with one node moving and every other node static (``warm_start`` is ignored)."""
    started = time.perf_counter()
    model = _Model(problem)
    built = time.perf_counter()
    try:
        with np.errstate(all="ignore"):  # a breakdown shows as non-finite numbers, checked each iteration
            result = _interior_point(model)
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


def _prices(model: _Model, result: _Result) -> dict:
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


def _active_links(problem: Problem) -> tuple[tuple[str, str], ...]:
    """The links that can carry data: from a node that has data or receives some, to an access
    point or a node that reaches one. The others carry nothing at the optimum (and would leave
    the interior of the feasible set empty)."""
    flowing = {node.id for node in problem.nodes if node.data_bits > 0}
    useful = set(problem.access_point_ids)
    grew = True
    while grew:
        grew = False
        for source, receiver in problem.links:
            if source in flowing and receiver not in flowing and not problem.is_access_point(receiver):
                flowing.add(receiver)
                grew = True
            if receiver in useful and source not in useful:
                useful.add(source)
                grew = True
    return tuple(link for link in problem.links if link[0] in flowing and link[1] in useful)


class _Model:
    """The position-domain problem in scaled per-cell arrays, cells last (one row per unknown).

    Units: cell time ``t = tau / h`` (``h = T/K``), link energy ``e / (P_max,source h)``, bits and
    buffers ``/ (B h)``, objective ``/ (P0 h)``. A cell's core unknowns, in order: t, the L
    energies, the L bits (x: nc x K); its buffers (one per relay, after the cell) are kept apart
    (s: R x K).

    Complementarity pairs are kept flat, in this order: the cell inequalities (m x K: power caps,
    then faces), the cores' lower bounds, the free cell times' upper bounds, the free buffers'
    lower bounds, their upper bounds.
    """

    def __init__(self, problem: Problem):
        (mover,) = problem.moving_nodes
        self.problem, self.mover = problem, mover
        K = self.K = problem.intervals
        h = self.time_scale_s = problem.horizon_s / K
        dq = self.cell_m = mover.path_length_m / K
        bits_scale = problem.bandwidth_Hz * h
        links = self.links = _active_links(problem)
        L = self.L = len(links)
        self.index = {link: j for j, link in enumerate(links)}
        nodes = {node.id: node for node in problem.nodes}
        self.link_power_W = np.array([nodes[s].max_power_W for s, _ in links])
        distance = {node.id: (mover.cell_midpoints_m(K) if node is mover else np.zeros(K)) for node in problem.nodes}
        snr = np.empty((L, K))  # at the source's full power
        for j, (s, r) in enumerate(links):
            gain = problem.link_gain(s, r, distance[s], distance.get(r, 0.0))
            snr[j] = np.broadcast_to(gain, (K,)) * nodes[s].max_power_W / problem.noise_power_W
        self.snr = snr
        self.snr_outer = snr[:, None, :] * snr[None, :, :]
        transmitters = [n.id for n in problem.nodes if any(link[0] == n.id for link in links)]
        relays = [n.id for n in problem.nodes if any(link[1] == n.id for link in links)]
        sources = [n for n in transmitters if n not in relays]
        self.relays, self.sources = relays, sources
        R = self.R = len(relays)
        nc = self.nc = 1 + 2 * L
        self.e = slice(1, 1 + L)
        self.b = slice(1 + L, nc)

        # Objective per cell: sum_l pi_l e_l + a1 / t^2 + a2 t^2 (a1 with the kinetic term in the last).
        power_ref_W = max((nodes[s].max_power_W for s in transmitters), default=1.0)
        self.energy_scale_J = energy_J = power_ref_W * h
        self.price = self.link_power_W / power_ref_W
        self.a1 = np.full(K, mover.parasitic_drag * dq**3 / h**2 / energy_J)
        self.a2 = mover.induced_drag * h**2 / dq / energy_J
        shortest, longest = np.full(K, dq / mover.speed_max_mps / h), np.full(K, dq / mover.speed_min_mps / h)
        self.constant_J = -0.5 * mover.mass_kg * mover.initial_speed_mps**2  # v(0) is given
        if mover.final_speed_mps is None:
            self.a1[-1] += mover.mass_kg * dq**2 / (2 * h**2) / energy_J
        else:
            shortest[-1] = longest[-1] = dq / mover.final_speed_mps / h
            self.constant_J += 0.5 * mover.mass_kg * mover.final_speed_mps**2
        self.constant = self.constant_J / energy_J

        # Bounds. Cores: t within [shortest, longest] (fixed where they are equal), e, b >= 0.
        # Buffers: within [0, M] after every cell but the last, empty after it.
        self.t_fixed = np.abs(longest - shortest) <= 1e-12 * longest
        self.t_free = (~self.t_fixed).astype(float)
        self.t_low, self.t_high = shortest, longest
        self.fixed = np.zeros((nc, K), dtype=bool)
        self.fixed[0] = self.t_fixed
        lower = np.zeros((nc, K))
        lower[0] = shortest
        self.lower_idx = np.flatnonzero(~self.fixed)  # into the nc * K core entries
        self.lower_value = lower.ravel()[self.lower_idx]
        self.upper_idx = np.flatnonzero(~self.t_fixed)  # cells with a free time
        self.upper_value = longest[self.upper_idx]
        self.buffer_max = np.array([nodes[r].buffer_bits for r in relays]) / bits_scale
        self.buffer_free = np.ones((R, K), dtype=bool)
        self.buffer_free[:, -1] = False
        self.buffer_idx = np.flatnonzero(self.buffer_free)  # into the R * K buffers
        self.buffer_bound = np.broadcast_to(self.buffer_max[:, None], (R, K)).ravel()[self.buffer_idx]
        self.free_float = (~self.fixed).astype(float)

        # Inequality rows of a cell: power caps, then every face of every receiver's capacity region.
        self.power_rows = np.zeros((len(transmitters), L))
        for i, node_id in enumerate(transmitters):
            self.power_rows[i] = [link[0] == node_id for link in links]
        faces = []
        for receiver in problem.receivers:
            incoming = [self.index[link] for link in problem.incoming(receiver) if link in self.index]
            for mask in subset_masks(len(incoming)) if incoming else ():
                faces.append([float(j in {k for k, chosen in zip(incoming, mask, strict=True) if chosen})
                              for j in range(L)])
        self.faces = np.array(faces, dtype=float).reshape(len(faces), L)
        self.P, self.F = len(self.power_rows), len(faces)
        self.m = self.P + self.F
        # Products of two links' memberships, L*L x rows: for the blocks of the Newton matrix.
        self.face_pairs = (self.faces[:, :, None] * self.faces[:, None, :]).reshape(self.F, L * L).T.copy()
        self.power_pairs = (self.power_rows[:, :, None] * self.power_rows[:, None, :]).reshape(self.P, L * L).T.copy()
        sizes = [self.m * K, self.lower_idx.size, self.upper_idx.size, self.buffer_idx.size, self.buffer_idx.size]
        self.segments = np.cumsum([0, *sizes])
        self.pairs = int(self.segments[-1])

        # Equalities: buffer recursions s_k - s_{k-1} + (sent - received)_k = [D at k = 0], then the
        # rows over all cells (the time, if some cell time is free; each source's data).
        alpha = np.zeros((R, nc))
        for i, relay in enumerate(relays):
            for j, (s, r) in enumerate(links):
                alpha[i, 1 + L + j] += (s == relay) - (r == relay)
        self.alpha = alpha
        self.buffer_rhs = np.zeros((R, K))
        self.buffer_rhs[:, 0] = [nodes[r].data_bits / bits_scale for r in relays]
        beta, rhs = [], []
        if not self.t_fixed.all():
            beta.append(np.eye(nc)[0])
            rhs.append(float(K))
        for source in sources:
            row = np.zeros(nc)
            row[self.b] = [float(link[0] == source) for link in links]
            beta.append(row)
            rhs.append(nodes[source].data_bits / bits_scale)
        self.beta = np.array(beta).reshape(-1, nc)
        self.global_rhs = np.array(rhs)
        self.G = len(rhs)
        self.columns = np.concatenate((alpha, self.beta)).T  # nc x (R + G)
        self.equality_scale = 1.0 + max(np.max(np.abs(self.global_rhs), initial=0.0),
                                        np.max(np.abs(self.buffer_rhs), initial=0.0))
        # For the start: each link's source's own data, and which links feed each link's source.
        own = {n: nodes[n].data_bits / bits_scale for n in transmitters}
        self.link_source_data = np.array([own[s] for s, _ in links])
        self.inflow_matrix = np.array([[float(links[i][0] == links[j][1]) for j in range(L)]
                                       for i in range(L)], dtype=float).reshape(L, L)
        # The box the constraints imply (for the certificate): e <= t_max, b <= t_max log2(1 + snr).
        self.box_low = lower
        self.box_high = np.empty((nc, K))
        self.box_high[0] = longest
        self.box_high[self.e] = longest
        self.box_high[self.b] = longest * np.log1p(snr) / _LN2

    # ------------------------------------------------------------------ functions of a point

    def objective(self, x: np.ndarray) -> float:
        t = x[0]
        return float(self.price @ x[self.e].sum(axis=1) + np.sum(self.a1 / t**2 + self.a2 * t**2))

    def drag_slope(self, t: np.ndarray) -> np.ndarray:
        """The objective's derivative in each cell time (drag, and the final kinetic term in the last)."""
        return -2 * self.a1 / t**3 + 2 * self.a2 * t

    def constraints(self, x: np.ndarray) -> tuple[np.ndarray, _Faces]:
        """Values g (m x K) of the power caps and faces, and what their derivatives need."""
        t = x[0]
        received = self.faces @ (self.snr * x[self.e])  # X_f, F x K
        ratio = received / t
        log_term = np.log1p(ratio)
        g = np.concatenate((self.power_rows @ x[self.e] - t, self.faces @ x[self.b] - t / _LN2 * log_term))
        share = t / (t + received)
        return g, _Faces(t, received, share, (ratio * share - log_term) / _LN2, 1.0 / (_LN2 * t * (t + received) ** 2))

    def jacobian_transpose(self, faces: _Faces, v: np.ndarray) -> np.ndarray:
        """``J^T v`` (nc x K) for v m x K."""
        P = self.P
        out = np.empty((self.nc, self.K))
        v_power, v_face = v[:P], v[P:]
        out[0] = np.sum(v_face * faces.slope_t, axis=0) - np.sum(v_power, axis=0)
        out[self.e] = self.power_rows.T @ v_power - self.snr * (self.faces.T @ (v_face * faces.share)) / _LN2
        out[self.b] = self.faces.T @ v_face
        return out

    def jacobian(self, faces: _Faces, dx: np.ndarray) -> np.ndarray:
        """``J dx`` (m x K)."""
        return np.concatenate((self.power_rows @ dx[self.e] - dx[0],
                               faces.slope_t * dx[0] - faces.share / _LN2 * (self.faces @ (self.snr * dx[self.e]))
                               + self.faces @ dx[self.b]))

    def newton_matrix(self, faces: _Faces, d: np.ndarray, curvature: np.ndarray, diagonal: np.ndarray) -> np.ndarray:
        """The lower triangle of ``J^T diag(d) J + sum_f curvature_f u_f u_f^T + diag(diagonal)`` (nc x nc x K)."""
        L, P, K = self.L, self.P, self.K
        e, b = self.e, self.b
        t = faces.t
        d_power, d_face = d[:P], d[P:]
        out = np.zeros((self.nc, self.nc, K))
        x_term = curvature * faces.received
        slope_d = d_face * faces.slope_t
        out[0, 0] = (np.sum(d_power, axis=0) + np.sum(slope_d * faces.slope_t + x_term * faces.received, axis=0)
                     + diagonal[0])
        out[e, 0] = -(self.power_rows.T @ d_power) - self.snr * (
            self.faces.T @ (slope_d * faces.share / _LN2 + x_term * t))
        out[b, 0] = self.faces.T @ slope_d
        ee = (self.power_pairs @ d_power + (self.face_pairs @ (d_face * (faces.share / _LN2) ** 2 + curvature * t**2))
              .reshape(L, L, K) .reshape(L * L, K) * self.snr_outer.reshape(L * L, K))
        out[e, e] = ee.reshape(L, L, K)
        out[b, e] = -(self.face_pairs @ (d_face * faces.share / _LN2)).reshape(L, L, K) * self.snr[None, :, :]
        out[b, b] = (self.face_pairs @ d_face).reshape(L, L, K)
        index = np.arange(1, self.nc)
        out[index, index] += diagonal[1:]
        return out

    def equality_residual(self, x: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        buffer = self.alpha @ x + s - self.buffer_rhs
        buffer[:, 1:] -= s[:, :-1]
        return buffer, self.beta @ x.sum(axis=1) - self.global_rhs

    def scatter_core(self, flat: np.ndarray, upper_sign: float = 1.0) -> np.ndarray:
        """The cores' bound terms (nc x K) of a flat pair vector: lower minus (or plus) upper."""
        out = np.zeros(self.nc * self.K)
        a, b, c = self.segments[1:4]
        out[self.lower_idx] = flat[a:b]
        out[self.upper_idx] -= upper_sign * flat[b:c]
        return out.reshape(self.nc, self.K)

    def scatter_buffer(self, flat: np.ndarray, upper_sign: float = 1.0) -> np.ndarray:
        out = np.zeros(self.R * self.K)
        c, d, e = self.segments[3:6]
        out[self.buffer_idx] = flat[c:d] - upper_sign * flat[d:e]
        return out.reshape(self.R, self.K)

    def slack_steps(self, dw: np.ndarray, dx: np.ndarray, ds: np.ndarray) -> np.ndarray:
        """The flat steps of all slacks from the steps of w, the cores and the buffers."""
        free_s = ds.ravel()[self.buffer_idx]
        return np.concatenate((dw.ravel(), dx.ravel()[self.lower_idx], -dx[0, self.upper_idx], free_s, -free_s))


@dataclass
class _Faces:
    """What the faces' derivatives need at a point (each F x K, or K)."""

    t: np.ndarray
    received: np.ndarray
    share: np.ndarray
    """``t / (t + X)``: the derivative of a face in X is ``-share / ln 2``."""
    slope_t: np.ndarray
    """The derivative of a face in t."""
    weight: np.ndarray
    """Face f's Hessian is ``weight_f u_f u_f^T``, ``u_f = (X_f, -t snr_l [l in f])`` in (t, e)."""


@dataclass
class _Result:
    """The converged point (cores, scaled), its objective, duality gap and largest violation (scaled units)."""

    x: np.ndarray
    iterations: int
    objective: float
    gap: float
    infeasibility: float
    y_b: np.ndarray
    """The buffer rows' multipliers (R x K)."""
    y_g: np.ndarray
    """The multipliers of the rows over all cells (G: the time, if a cell time is free; each source's data)."""
    time_slope: np.ndarray
    """Per cell, the Lagrangian's derivative in the cell time without the time bounds' multipliers (K)."""


def _interior_point(model: _Model) -> _Result:
    """Mehrotra predictor-corrector (see the module docstring)."""
    K, R, G, nc, m = model.K, model.R, model.G, model.nc, model.m
    x, s = _start(model)
    if not model.pairs:  # no data to send and the speed fixed: nothing to decide
        return _Result(x, 0, model.objective(x), 0.0, 0.0, np.zeros((R, K)), np.zeros(G), model.drag_slope(x[0]))
    g, faces = model.constraints(x)
    seg = model.segments
    slack = np.concatenate((np.maximum(-g, _START_SLACK).ravel(), x.ravel()[model.lower_idx] - model.lower_value,
                            model.upper_value - x[0, model.upper_idx], s.ravel()[model.buffer_idx],
                            model.buffer_bound - s.ravel()[model.buffer_idx]))
    dual = _START_BARRIER / slack
    y_b, y_g = np.zeros((R, K)), np.zeros(G)
    count = model.pairs
    diagonal = np.arange(nc)
    columns = model.columns[:, :, None] * model.free_float[:, None, :]  # nc x (R + G) x K
    for iteration in range(_MAX_ITERATIONS + 1):
        if iteration:
            g, faces = model.constraints(x)
        w, z = slack[:seg[1]].reshape(m, K), dual[:seg[1]].reshape(m, K)
        t = x[0]
        grad = np.zeros((nc, K))
        grad[0] = model.drag_slope(t)
        grad[model.e] = model.price[:, None]
        faces_transpose = model.jacobian_transpose(faces, z)
        r_core = (grad + model.alpha.T @ y_b + (model.beta.T @ y_g)[:, None] + faces_transpose
                  - model.scatter_core(dual))
        r_core[model.fixed] = 0.0
        r_buffer = y_b - model.scatter_buffer(dual)
        r_buffer[:, :-1] -= y_b[:, 1:]
        r_buffer[:, -1] = 0.0
        r_ineq = g + w
        r_b, r_g = model.equality_residual(x, s)
        complementarity = float(np.sum(slack * dual))
        mu = complementarity / count
        objective = model.objective(x)
        energy = objective  # transmit, drag and final kinetic energy: positive (the total may not be)
        infeasibility = max(float(np.max(g, initial=0.0)), max(np.max(np.abs(r_b), initial=0.0),
                                                              np.max(np.abs(r_g), initial=0.0)) / model.equality_scale)
        if not np.isfinite(mu + infeasibility):
            break
        if infeasibility <= _FEASIBILITY_TOLERANCE and complementarity <= _GAP_TOLERANCE * energy:
            gap = _duality_gap(model, x, s, slack, dual, y_b, y_g, objective, g, r_b, r_g, r_core, r_buffer)
            if gap <= _GAP_TOLERANCE * energy:
                return _Result(x, iteration, objective, gap, infeasibility, y_b, y_g, grad[0] + faces_transpose[0])
        if iteration == _MAX_ITERATIONS:
            break

        # The Newton equations, reduced to the cores' blocks: factor them (Jacobi-scaled Cholesky).
        ratio = dual / slack
        bound_curvature = model.scatter_core(ratio, upper_sign=-1.0)
        bound_curvature[0] += 6 * model.a1 / t**4 + 2 * model.a2
        matrix = model.newton_matrix(faces, ratio[:seg[1]].reshape(m, K), z[model.P:] * faces.weight,
                                     bound_curvature)
        if model.t_fixed.any():  # a fixed time: its row and column are the identity's
            matrix[0] *= model.t_free
            matrix[:, 0] *= model.t_free
            matrix[0, 0] += 1.0 - model.t_free
        scale = 1.0 / np.sqrt(matrix[diagonal, diagonal])
        matrix *= scale[:, None, :] * scale[None, :, :]
        matrix[diagonal, diagonal] += _REGULARIZATION
        factor = _cholesky(matrix)
        both = _cholesky_solve(factor, columns * scale[:, None, :]) * scale[:, None, :]
        qa, qb = both[:, :R], both[:, R:]  # M^-1 alpha^T, M^-1 beta^T (nc x . x K)
        corner = (model.beta @ qb.reshape(nc, -1)).reshape(G, G, K).sum(axis=2)
        if R:
            band = _Band(model, (model.alpha @ qa.reshape(nc, -1)).reshape(R, R, K),
                         (model.alpha @ qb.reshape(nc, -1)).reshape(R, G, K), corner,
                         model.scatter_buffer(ratio, upper_sign=-1.0))
        else:
            schur_inverse = np.linalg.inv(-corner) if G else np.zeros((0, 0))

        def newton_step(target: np.ndarray):
            """Steps of x, s, the flat slacks and multipliers, y_b, y_g for complementarity ``target``."""
            shift = target / slack - dual  # per pair: the right-hand side of its row, over its slack
            rho = -r_core - model.jacobian_transpose(faces, shift[:seg[1]].reshape(m, K) + z / w * r_ineq)
            rho += model.scatter_core(shift)
            rho[model.fixed] = 0.0
            q = _cholesky_solve(factor, (rho * scale)[:, None, :])[:, 0] * scale
            rhs_glob = -r_g - model.beta @ q.sum(axis=1)
            if R:
                rho_s = np.where(model.buffer_free, -r_buffer + model.scatter_buffer(shift), 0.0)
                dy_b, ds, dy_g = band.solve(-r_b - model.alpha @ q, rho_s, rhs_glob)
            else:
                dy_g = schur_inverse @ rhs_glob
                dy_b, ds = np.zeros((0, K)), np.zeros((0, K))
            dx = q - np.einsum("nrk,rk->nk", qa, dy_b) - np.einsum("ngk,g->nk", qb, dy_g)
            dw = -r_ineq - model.jacobian(faces, dx)
            d_slack = model.slack_steps(dw, dx, ds)
            d_dual = (target - dual * (slack + d_slack)) / slack
            return dx, ds, d_slack, d_dual, dy_b, dy_g

        affine = newton_step(np.zeros(count))
        alpha_p = _largest_step(slack, affine[2], 1.0)
        alpha_d = _largest_step(dual, affine[3], 1.0)
        predicted = float(np.sum((slack + alpha_p * affine[2]) * (dual + alpha_d * affine[3])))
        sigma = min(1.0, (predicted / complementarity) ** 3)
        aim = max(sigma * mu, _BARRIER_FLOOR * _GAP_TOLERANCE * energy / count)
        dx, ds, d_slack, d_dual, dy_b, dy_g = newton_step(aim - affine[2] * affine[3])
        fraction = max(_BOUNDARY_FRACTION, 1.0 - mu)
        step = min(_largest_step(slack, d_slack, fraction), _largest_step(dual, d_dual, fraction))
        x = x + step * dx
        s = s + step * ds
        slack = slack + step * d_slack
        dual = dual + step * d_dual
        y_b = y_b + step * dy_b
        y_g = y_g + step * dy_g
    raise SolverError(f"{NAME}: no convergence in {iteration} interior-point iterations (complementarity "
                      f"{complementarity / max(energy, 1e-300):.1e} of the energy, infeasibility {infeasibility:.1e})")


def _cholesky(a: np.ndarray) -> np.ndarray:
    """The lower Cholesky factor of every ``a[:, :, k]`` (n x n x K; only the lower triangle is read)."""
    n = a.shape[0]
    factor = np.zeros_like(a)
    for j in range(n):
        row = factor[j, :j]
        pivot = a[j, j] - np.sum(row * row, axis=0) if j else a[0, 0]
        if np.any(pivot <= 0.0):
            raise SolverError(f"{NAME}: a cell's Newton matrix is not positive definite")
        factor[j, j] = np.sqrt(pivot)
        if j + 1 < n:
            below = a[j + 1:, j] - np.einsum("ipk,pk->ik", factor[j + 1:, :j], row) if j else a[1:, 0]
            factor[j + 1:, j] = below / factor[j, j]
    return factor


def _cholesky_solve(factor: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``factor factor^T X = rhs`` in every cell (rhs n x r x K)."""
    n = factor.shape[0]
    inverse_diagonal = 1.0 / factor[np.arange(n), np.arange(n)]
    forward = np.empty_like(rhs)
    for j in range(n):
        known = rhs[j] - np.einsum("pk,prk->rk", factor[j, :j], forward[:j]) if j else rhs[0]
        forward[j] = known * inverse_diagonal[j]
    out = np.empty_like(rhs)
    for j in range(n - 1, -1, -1):
        known = forward[j] - np.einsum("pk,prk->rk", factor[j + 1:, j], out[j + 1:]) if j < n - 1 else forward[j]
        out[j] = known * inverse_diagonal[j]
    return out


class _Band:
    """The reduced Newton equations in the buffer steps and the buffer rows' multipliers.

    Unknowns per cell (dy_k, ds_k), 2R of them; the rows: buffer row k,
    ``-T_k dy_k + ds_k - ds_k-1 - C_k dy_g = rhs``, and buffer k's stationarity,
    ``dy_k - dy_k+1 + D_k ds_k = rhs``; bordered by the rows over all cells,
    ``-sum_k C_k^T dy_k - corner dy_g = rhs``. Banded with bandwidth R: one LU (``dgbtrf``).
    """

    def __init__(self, model: _Model, tt: np.ndarray, cross: np.ndarray, corner: np.ndarray, curvature):
        K, R, G = model.K, model.R, model.G
        self.K, self.R, self.G, self.free = K, R, G, model.buffer_free
        size = 2 * R * K
        ab = np.zeros((3 * R + 1, size))  # dgbtrf storage: A[i, j] at ab[2R + i - j, j]
        base = 2 * R * np.arange(K)
        free = model.buffer_free.astype(float)
        curvature = np.where(model.buffer_free, curvature, 1.0)  # ds = 0 after the last cell
        for r in range(R):
            for q in range(R):
                ab[2 * R + r - q, base + q] = -tt[r, q]
            ab[R, base + R + r] = free[r]  # row dy_k,r, column ds_k,r
            ab[3 * R, base + r] = free[r]  # row ds_k,r, column dy_k,r
            ab[2 * R, base + R + r] = curvature[r]
            ab[3 * R, base[:-1] + R + r] = -1.0  # row dy_k+1,r, column ds_k,r
            ab[R, base[1:] + r] = -1.0  # row ds_k,r, column dy_k+1,r
        self.lu, self.pivots, info = lapack.dgbtrf(ab, R, R)
        if info != 0:
            raise SolverError(f"{NAME}: the reduced Newton equations are singular (dgbtrf info {info})")
        border = np.zeros((K, 2 * R, G))
        border[:, :R] = -cross.transpose(2, 0, 1)
        self.border = border.reshape(size, G)
        self.border_solved = lapack.dgbtrs(self.lu, R, R, self.border, self.pivots)[0] if G else self.border
        self.schur_inverse = np.linalg.inv(-corner - self.border.T @ self.border_solved) if G else np.zeros((0, 0))

    def solve(self, rhs_rows: np.ndarray, rhs_stationarity: np.ndarray, rhs_glob: np.ndarray):
        K, R = self.K, self.R
        rhs = np.concatenate((rhs_rows, rhs_stationarity)).T.reshape(-1, 1)
        base = lapack.dgbtrs(self.lu, R, R, rhs, self.pivots)[0][:, 0]
        dy_g = self.schur_inverse @ (rhs_glob - self.border.T @ base)
        both = (base - self.border_solved @ dy_g).reshape(K, 2 * R).T
        return both[:R], np.where(self.free, both[R:], 0.0), dy_g


def _largest_step(value: np.ndarray, change: np.ndarray, fraction: float) -> float:
    """The largest step in (0, 1] with ``value + step * change >= (1 - fraction) value``."""
    smallest = np.min(change / value)  # the most negative relative change
    return 1.0 if smallest >= -fraction else -fraction / float(smallest)


def _start(model: _Model) -> tuple[np.ndarray, np.ndarray]:
    """A point near the data's needs: cruise (within the speed bounds); each transmitter's outflow
    (its data and all it receives) split over its links in proportion to their capacities at full
    power (shared evenly), and spread over the cells the same way, at a fraction of that capacity;
    the energy that carries it (a little more); buffers by their recursion, kept inside their bounds."""
    K, L = model.K, model.L
    x = np.zeros((model.nc, K))
    margin = 0.05 * (model.t_high - model.t_low)
    t = x[0] = np.where(model.t_fixed, model.t_low, np.clip(1.0, model.t_low + margin, model.t_high - margin))
    if not L:  # nothing to send: only the flight
        return x, np.zeros((model.R, K))
    share = (1.0 / (model.power_rows.T @ model.power_rows.sum(axis=1)))[:, None]  # of its source's power
    capacity = t * np.log1p(model.snr * share) / _LN2  # L x K
    total = capacity.sum(axis=1)
    split = total / (model.power_rows.T @ (model.power_rows @ total))
    flow = np.zeros(L)
    for _ in range(4 * L + 1):  # outflow = own data + inflow, split over the links (a fixed point)
        flow = split * (model.link_source_data + model.inflow_matrix @ flow)
    bits = np.minimum(flow / total, 0.5)[:, None] * capacity
    energy = np.clip(t / model.snr * np.expm1(_LN2 * bits / (0.8 * t)), 0.02 * share * t, 0.9 * share * t)
    # joint faces: scale a receiver's bits down where together they exceed 80% of a face
    face_capacity = t / _LN2 * np.log1p(model.faces @ (model.snr * energy) / t)
    excess = (model.faces @ bits) / (0.8 * face_capacity)  # F x K
    worst = np.max(np.where(model.faces[:, :, None] > 0, excess[:, None, :], 0.0), axis=0)  # L x K
    bits /= np.maximum(worst, 1.0)
    x[model.e] = energy
    x[model.b] = bits
    s = np.zeros((model.R, K))
    if model.R:
        net = model.alpha @ x  # sent - received, R x K
        held = model.buffer_rhs[:, :1] - np.cumsum(net, axis=1)
        scale = np.minimum(model.buffer_max, np.maximum(model.buffer_rhs[:, 0], np.sum(np.maximum(-net, 0), axis=1)))
        s[:, :-1] = np.clip(held[:, :-1], 0.05 * scale[:, None], (model.buffer_max - 0.05 * scale)[:, None])
    return x, s


def _duality_gap(model: _Model, x, s, slack, dual, y_b, y_g, objective, g, r_b, r_g, r_core, r_buffer) -> float:
    """The objective minus a lower bound on the optimum (scaled units).

    ``L(x, y, z)`` is convex in x, so over the box that the constraints imply it is at least
    ``L(x) + min_box grad L . (x' - x)``; its minimum over the box is at most the optimum (weak
    duality: every multiplier of an inequality is positive)."""
    seg = model.segments
    if np.any(dual < 0):
        return np.inf
    free_s = s.ravel()[model.buffer_idx]
    bounds = np.concatenate((model.lower_value - x.ravel()[model.lower_idx], x[0, model.upper_idx] - model.upper_value,
                             -free_s, free_s - model.buffer_bound))
    lagrangian = (objective + np.sum(y_b * r_b) + y_g @ r_g + np.sum(dual[:seg[1]] * g.ravel())
                  + np.sum(dual[seg[1]:] * bounds))
    worst = np.minimum(r_core * (model.box_low - x), r_core * (model.box_high - x))
    worst[model.fixed] = 0.0
    r_free = r_buffer.ravel()[model.buffer_idx]
    worst_buffer = np.minimum(-r_free * free_s, r_free * (model.buffer_bound - free_s))
    return objective - (lagrangian + float(np.sum(worst) + np.sum(worst_buffer)))
