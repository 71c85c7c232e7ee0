"""``ferry``'s solver: a Mehrotra predictor-corrector interior point on its model's arrays.

The model is :class:`aerocomm_cli.methods._ferry_model.Model`. Here: its start (:func:`start`), the
Newton equations reduced cell by cell (a Cholesky vectorized over the cells, :func:`_cholesky`;
the banded system of the buffers, :class:`_Band`), and the certificate, the duality gap from the
final multipliers (:func:`duality_gap`). The method is described in :mod:`aerocomm_cli.methods.ferry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods._ferry_model import Model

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


@dataclass
class Result:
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


def interior_point(model: Model) -> Result:
    """Mehrotra predictor-corrector (:mod:`aerocomm_cli.methods.ferry`, Method)."""
    K, R, G, nc, m = model.K, model.R, model.G, model.nc, model.m
    x, s = start(model)
    if not model.pairs:  # no data to send and the speed fixed: nothing to decide
        return Result(x, 0, model.objective(x), 0.0, 0.0, np.zeros((R, K)), np.zeros(G), model.drag_slope(x[0]))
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
            gap = duality_gap(model, x, s, slack, dual, y_b, y_g, objective, g, r_b, r_g, r_core, r_buffer)
            if gap <= _GAP_TOLERANCE * energy:
                return Result(x, iteration, objective, gap, infeasibility, y_b, y_g, grad[0] + faces_transpose[0])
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
    raise SolverError(f"ferry: no convergence in {iteration} interior-point iterations (complementarity "
                      f"{complementarity / max(energy, 1e-300):.1e} of the energy, infeasibility {infeasibility:.1e})")


def _cholesky(a: np.ndarray) -> np.ndarray:
    """The lower Cholesky factor of every ``a[:, :, k]`` (n x n x K; only the lower triangle is read)."""
    n = a.shape[0]
    factor = np.zeros_like(a)
    for j in range(n):
        row = factor[j, :j]
        pivot = a[j, j] - np.sum(row * row, axis=0) if j else a[0, 0]
        if np.any(pivot <= 0.0):
            raise SolverError("ferry: a cell's Newton matrix is not positive definite")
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

    def __init__(self, model: Model, tt: np.ndarray, cross: np.ndarray, corner: np.ndarray, curvature):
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
            raise SolverError(f"ferry: the reduced Newton equations are singular (dgbtrf info {info})")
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


def start(model: Model) -> tuple[np.ndarray, np.ndarray]:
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


def duality_gap(model: Model, x, s, slack, dual, y_b, y_g, objective, g, r_b, r_g, r_core, r_buffer) -> float:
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
