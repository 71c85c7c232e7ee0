"""``ferry``'s problem: the position-domain model in scaled per-cell arrays, and its functions of a point.

:class:`Model` holds the cells' unknowns, bounds, inequality rows (power caps and every face of every
receiver's capacity region), equality rows (buffer recursions and the rows over all cells) and the box
that the certificate uses; its methods evaluate the objective, the constraints and their derivatives
at a point, for :mod:`aerocomm_cli.methods._ferry_interior_point`. The model is described in
:mod:`aerocomm_cli.methods.ferry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.core.polymatroid import subset_masks

_LN2 = math.log(2)


def active_links(problem: Problem) -> tuple[tuple[str, str], ...]:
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


class Model:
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
        links = self.links = active_links(problem)
        L = self.L = len(links)
        self.index = {link: j for j, link in enumerate(links)}
        nodes = {node.id: node for node in problem.nodes}
        self.link_power_W = np.array([nodes[s].max_power_W for s, _ in links])
        # at the source's full power, the mover at each cell's midpoint
        snr = self.snr = midpoint_gains(problem, links) * self.link_power_W[:, None] / problem.noise_power_W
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
