"""``network``'s NLP of one round: the decoding chains, buffers and, with powers, extra faces and power limits.

:class:`Nlp` lays out the scaled unknowns and rows, assembles them in casadi for Ipopt, and
evaluates the objective, constraints and Lagrangian at a point for the certificate's lower bound.
The method is described in :mod:`aerocomm_cli.methods.network`.
"""

from __future__ import annotations

import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.methods._ipopt import METIS, NlpResult, lagrangian_lower_bound, solve_nlp
from aerocomm_cli.methods._network_data import Face, Network, Receiver
from aerocomm_cli.methods._sparse import Layout, Rows, times, times_transpose

_TIGHTER_TOLERANCE = 1e-2
"""Ipopt runs to ``solver.ipopt_tolerance`` times this: its stopping test scales with the multipliers,
and at 1e-9 the duality gap of 32 relaying nodes was 1.2e-4 of the energy (1e-11: 1e-7 at 16 nodes)."""
_LN2 = np.log(2.0)


class Nlp:
    """The NLP of one round: the decoding chains, buffers and, with powers, extra faces and power limits.

    Without powers (``with_powers=False``) the unknowns are the rates alone and the objective is the
    least power that carries them, ``sum_j (c_j - c_{j+1}) (2^{R_j} - 1)`` per receiver and interval
    (``c_j`` the price of a unit of received SNR of the ``j``-th weakest, ``R`` in units of B): the
    problem without power limits, smooth, convex, with linear constraints only.
    """

    def __init__(self, network: Network, faces: list[Face], power: np.ndarray, rate: np.ndarray,
                 with_powers: bool = True) -> None:
        K, L = network.K, len(network.links)
        self.network, self.with_powers = network, with_powers
        self.layout, self.rows, self.face_rows, self.prefix_rows = Layout(), Rows(), Rows(), Rows()
        self.active = active = np.flatnonzero(network.active)
        self.unit_weight = network.max_power_W * network.dt_s / network.energy_scale_J  # objective per p / P_max
        self.power = np.full((L, K), -1)
        self.rate = np.full((L, K), -1)
        if with_powers:
            self.power[active] = self.layout.add(len(active) * K, 0.0, 1.0, np.clip(power[active], 0.0, 1.0).ravel()
                                                 ).reshape(len(active), K)
        upper = network.largest_rate[active]
        self.rate[active] = self.layout.add(len(active) * K, 0.0, upper.ravel(),
                                            np.clip(rate[active], 0.0, upper).ravel()).reshape(len(active), K)
        self.chain_rates, self.chain_snr, self.chain_scale = [], [], []
        self.least_power_weights = []
        for receiver in network.receivers:
            if len(receiver.links):
                self._add_chain(receiver, power, rate)
        self.face_snr, self.face_scale = [], []
        for face in faces if with_powers else ():
            self._add_face(face, power)
        self.face_constraints = sum(len(face.intervals) for face in faces) * with_powers + sum(
            len(receiver.links) * K for receiver in network.receivers)
        # per node and interval: the powers of its links within P_max (scaled: sum p / P_max <= 1)
        self._budget_rows = {}
        for node in network.problem.nodes:
            outgoing = network.outgoing[node.id]
            if len(outgoing) > 1 and with_powers:
                self._budget_rows[node.id] = self.rows.add(K, [(self.power[outgoing].T, 1.0)], -np.inf, 1.0)
        # Every node that holds data or may receive some keeps its data rows, whatever links this round
        # takes in: without them a node left with no outgoing link would drop its data.
        self._data_rows = {}
        for node in network.problem.nodes:
            if node.data_bits > 0 or len(network.outgoing[node.id]) or len(network.incoming[node.id]):
                self._add_buffer(node, rate)
        self._assemble()

    def _add_chain(self, receiver: Receiver, power: np.ndarray, rate: np.ndarray) -> None:
        """``R_j = R_{j-1} + r_{sigma_j}`` along the receiver's chain; with powers also ``A_j`` and
        ``R_j <= B log2(1 + A_j)``, without them the least power of the ``R_j`` as the objective."""
        network, layout, rows = self.network, self.layout, self.rows
        K, n = network.K, len(receiver.links)
        chain_links = np.asarray(receiver.links)[receiver.chain]  # (n, K): link index per position
        intervals = np.broadcast_to(np.arange(K), (n, K))
        per_power = np.take_along_axis(network.snr_per_power[receiver.links], receiver.chain, axis=0)
        cumulative_rate = np.cumsum(np.take_along_axis(np.maximum(rate[receiver.links], 0), receiver.chain, axis=0),
                                    axis=0)
        if not self.with_powers:
            # the least power of the prefix sums R_j = sum_{i <= j} r_{sigma_i}, as an objective
            with np.errstate(divide="ignore"):
                price = np.where(per_power > 0, self.unit_weight[chain_links] / per_power, np.inf)
            following = np.vstack((price[1:], np.zeros((1, K))))
            # zero-gain links sort first and carry nothing: their R_j is 0
            self.least_power_weights.append(np.where(np.isfinite(price), price - following, 0.0).ravel())
            members = np.broadcast_to(self.rate[chain_links, intervals].T[None], (n, K, n))  # (j, k, i)
            prefix = np.broadcast_to((np.arange(n)[None, :] <= np.arange(n)[:, None])[:, None, :], (n, K, n))
            self.prefix_rows.add(n * K, [(members.reshape(n * K, n), prefix.reshape(n * K, n))], -np.inf, np.inf)
            return
        rate_upper = physics.capacity_bps(receiver.full_snr, 1.0)
        rate_columns = layout.add(n * K, 0.0, rate_upper.ravel(),
                                  np.minimum(cumulative_rate, rate_upper).ravel()).reshape(n, K)
        previous_rate = np.vstack((rate_columns[:1], rate_columns[:-1]))
        first = np.vstack((np.zeros((1, K)), np.ones((n - 1, K))))
        rows.add(n * K, [(rate_columns, 1.0), (previous_rate, -first),
                         (self.rate[chain_links, intervals], -1.0)], 0.0, 0.0)
        cumulative_snr = np.cumsum(per_power * np.take_along_axis(np.clip(power[receiver.links], 0, 1),
                                                                  receiver.chain, axis=0), axis=0)
        snr_columns = layout.add(n * K, 0.0, 1.0, np.clip(cumulative_snr / receiver.full_snr, 0, 1).ravel())
        snr_columns = snr_columns.reshape(n, K)
        previous_scale = np.vstack((np.zeros((1, K)), receiver.full_snr[:-1])) / receiver.full_snr
        previous_snr = np.vstack((snr_columns[:1], snr_columns[:-1]))
        # A_j - A_{j-1} - a_{sigma_j} = 0, divided by the scale of A_j
        rows.add(n * K, [(snr_columns, 1.0), (previous_snr, -previous_scale),
                         (self.power[chain_links, intervals], -per_power / receiver.full_snr)], 0.0, 0.0)
        self.chain_rates.append(rate_columns.ravel())
        self.chain_snr.append(snr_columns.ravel())
        self.chain_scale.append(receiver.full_snr.ravel())

    def _add_face(self, face: Face, power: np.ndarray) -> None:
        """A face beyond the chain: its rates sum to at most ``B log2(1 + y)``, ``y`` their SNR over the
        full set's scale."""
        network = self.network
        receiver = network.receivers[face.receiver]
        members = np.asarray(face.members)
        scale = receiver.full_snr[-1, face.intervals]
        per_power = network.snr_per_power[members][:, face.intervals]
        snr_now = np.sum(np.clip(power[members][:, face.intervals], 0, 1) * per_power, axis=0)
        y = self.layout.add(len(face.intervals), 0.0, 1.0, np.clip(snr_now / scale, 0.0, 1.0))
        self.rows.add(len(y), [(y, 1.0), (self.power[members][:, face.intervals].T, -(per_power / scale).T)], 0.0, 0.0)
        self.face_rows.add(len(y), [(self.rate[members][:, face.intervals].T, 1.0)], -np.inf, np.inf)
        self.face_snr.append(y)
        self.face_scale.append(scale)

    def _add_buffer(self, node, rate: np.ndarray) -> None:
        """The node's data, as in :mod:`.transcription` (in units of ``B T``): a source that receives
        nothing sends its load; a relay's buffer ``s`` balances what it receives and sends,
        ``0 <= s <= M``, empty at the end."""
        network, K = self.network, self.network.K
        outgoing, incoming = network.outgoing[node.id], network.incoming[node.id]
        data_scale_bits = network.problem.bandwidth_Hz * network.problem.horizon_s
        load = node.data_bits / data_scale_bits
        if not len(incoming):
            self._data_rows[node.id] = self.rows.add(1, [(self.rate[outgoing].ravel(), 1.0 / K)], load, load)
            return
        upper = np.full(K, node.buffer_bits / data_scale_bits)
        upper[-1] = 0.0
        sent = np.sum(np.maximum(rate[outgoing], 0), axis=0)
        received = np.sum(np.maximum(rate[incoming], 0), axis=0)
        buffer = self.layout.add(K, 0.0, upper, np.clip(load + np.cumsum(received - sent) / K, 0.0, upper))
        previous = np.concatenate(([buffer[0]], buffer[:-1]))
        first = np.concatenate(([0.0], np.ones(K - 1)))
        initial = np.zeros(K)
        initial[0] = load
        self._data_rows[node.id] = self.rows.add(K, [
            (buffer, 1.0), (previous, -first),
            (self.rate[incoming].T, -1.0 / K), (self.rate[outgoing].T, 1.0 / K)], initial, initial)

    def _assemble(self) -> None:
        """The casadi expressions of the objective and the constraints, and their bounds."""
        import casadi

        def joined(parts: list, dtype=float) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

        size = self.layout.size
        z = self.z = casadi.MX.sym("z", size)
        self.linear_matrix = self.rows.matrix(size)
        self.chain_rates, self.chain_snr = joined(self.chain_rates, int), joined(self.chain_snr, int)
        self.chain_scale = joined(self.chain_scale)
        self.face_matrix = self.face_rows.matrix(size) if self.face_rows.count else None
        self.face_snr, self.face_scale = joined(self.face_snr, int), joined(self.face_scale)
        parts = [casadi.mtimes(self.linear_matrix, z)]
        if len(self.chain_rates):
            parts.append(z[self.chain_rates.tolist()]
                         - casadi.log1p(casadi.DM(self.chain_scale) * z[self.chain_snr.tolist()]) / _LN2)
        if self.face_matrix is not None:
            parts.append(casadi.mtimes(self.face_matrix, z)
                         - casadi.log1p(casadi.DM(self.face_scale) * z[self.face_snr.tolist()]) / _LN2)
        self.g = casadi.vertcat(*parts)
        nonlinear_rows = len(self.chain_rates) + len(self.face_snr)
        self.lbg = np.concatenate(self.rows.lower + [np.full(nonlinear_rows, -np.inf)])
        self.ubg = np.concatenate(self.rows.upper + [np.zeros(nonlinear_rows)])
        self.objective_weights = np.zeros(size)
        if self.with_powers:
            self.objective_weights[self.power[self.active].ravel()] = np.repeat(self.unit_weight[self.active],
                                                                                self.network.K)
            self.objective = casadi.dot(casadi.DM(self.objective_weights), z)
        else:
            self.prefix_matrix = self.prefix_rows.matrix(size)
            self.least_power_weights = joined(self.least_power_weights)
            self.objective = casadi.dot(casadi.DM(self.least_power_weights),
                                        casadi.expm1(_LN2 * casadi.mtimes(self.prefix_matrix, z)))

    def objective_value(self, z: np.ndarray) -> float:
        """The objective at ``z`` [energy units of the NLP]."""
        if self.with_powers:
            return float(self.objective_weights @ z)
        return float(self.least_power_weights @ np.expm1(_LN2 * times(self.prefix_matrix, z)))

    def objective_gradient(self, z: np.ndarray) -> np.ndarray:
        if self.with_powers:
            return self.objective_weights
        slope = self.least_power_weights * _LN2 * np.exp2(times(self.prefix_matrix, z))
        return times_transpose(self.prefix_matrix, slope, len(z))

    def solve(self) -> NlpResult:
        problem = self.network.problem
        return solve_nlp(self.z, self.objective, self.g, x0=np.concatenate(self.layout.guess),
                         lbx=np.concatenate(self.layout.lower), ubx=np.concatenate(self.layout.upper),
                         lbg=self.lbg, ubg=self.ubg, max_iterations=problem.max_iterations,
                         tolerance=problem.ipopt_tolerance * _TIGHTER_TOLERANCE, ipopt_options=METIS)

    def link_values(self, result: NlpResult) -> tuple[np.ndarray, np.ndarray]:
        """Scaled powers and rates per link (L, K) of a solution (0 on links not taken in)."""
        power, rate = np.zeros(self.power.shape), np.zeros(self.rate.shape)
        power[self.active], rate[self.active] = result.x[self.power[self.active]], result.x[self.rate[self.active]]
        return power, rate

    def lower_bound_J(self, result: NlpResult) -> float:
        """A lower bound on the optimum of this round's convex problem (its transmit energy), from Ipopt's
        multipliers [J] (:func:`._ipopt.lagrangian_lower_bound`)."""
        def evaluate(z: np.ndarray, lam: np.ndarray):
            return (self.objective_value(z), self._constraints(z),
                    self.objective_gradient(z) + self._jacobian_transpose(z, lam))

        bound = lagrangian_lower_bound(result.x, result.lam_g, lbx=np.concatenate(self.layout.lower),
                                       ubx=np.concatenate(self.layout.upper), lbg=self.lbg, ubg=self.ubg,
                                       evaluate=evaluate)
        return bound * self.network.energy_scale_J

    def _constraints(self, z: np.ndarray) -> np.ndarray:
        linear = times(self.linear_matrix, z)
        chain = z[self.chain_rates] - np.log1p(self.chain_scale * z[self.chain_snr]) / _LN2
        parts = [linear, chain]
        if self.face_matrix is not None:
            parts.append(times(self.face_matrix, z) - np.log1p(self.face_scale * z[self.face_snr]) / _LN2)
        return np.concatenate(parts)

    def _jacobian_transpose(self, z: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """``J(z)^T lam`` of :meth:`_constraints`."""
        count = self.rows.count
        result = times_transpose(self.linear_matrix, lam[:count], len(z))
        chain_lam = lam[count:count + len(self.chain_rates)]
        np.add.at(result, self.chain_rates, chain_lam)
        np.add.at(result, self.chain_snr,
                  -chain_lam * self.chain_scale / ((1.0 + self.chain_scale * z[self.chain_snr]) * _LN2))
        if self.face_matrix is not None:
            face_lam = lam[count + len(self.chain_rates):]
            result += times_transpose(self.face_matrix, face_lam, len(z))
            np.add.at(result, self.face_snr,
                      -face_lam * self.face_scale / ((1.0 + self.face_scale * z[self.face_snr]) * _LN2))
        return result

    def data_prices_J_per_bit(self, result: NlpResult) -> dict[str, float]:
        """dE/dD per node from the first row of its data (or buffer) constraint [J/bit]."""
        data_scale_bits = self.network.problem.bandwidth_Hz * self.network.problem.horizon_s
        return {node: -self.network.energy_scale_J * float(result.lam_g[rows[0]]) / data_scale_bits
                for node, rows in self._data_rows.items()}
