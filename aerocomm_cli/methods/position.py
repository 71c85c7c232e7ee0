"""``position``: one moving node, any number of static nodes, in the moving node's position domain.

Convex; certified global. This covers a single UAV free to vary its speed (one or
several access points) and a data ferry or relay flying among ground sensors.

Change the independent variable from time to the distance the moving node has flown.
Its path is cut into K cells of length ``dq``; in cell k it spends ``tau_k = u_k dq``
seconds (``u`` the slowness), and every node, static ones included, spends that time
there too: every channel gain of cell k is a function of where the moving node is.
Per link l and cell k the unknowns are the transmit energy ``e_lk`` and the bits
``b_lk``. Then

* capacity regions: for every receiver and every non-empty set S of its links,
  ``sum_{l in S} b_lk <= tau_k B log2(1 + sum_{l in S} eta_lk e_lk / (tau_k sigma^2))``,
  the perspective of a concave function (a convex set); where a node receives nothing and
  every receiver of its links hears it alone (one UAV and its access points) the bits are
  that bound itself and its data constraint is ``sum b >= D`` (tight at the optimum);
* time: ``sum_k tau_k = T`` is linear; power: ``sum_{l out of n} e_lk <= P_max tau_k`` is linear;
* buffers (decode-and-forward): ``0 <= D_n + sum_{j <= k} (received - sent) <= M``,
  empty after the last cell, linear in the bits;
* drag work ``dq Omega(dq / tau_k) = C1 dq^3 / tau_k^2 + C2 tau_k^2 / dq`` is convex;
* the kinetic term ``m/2 (v_K^2 - v(0)^2)`` with ``v_K = dq / tau_K`` is convex (constant
  when ``final_speed`` fixes ``tau_K``).

Ipopt's KKT point is therefore the global optimum. Unknowns are scaled to O(1):
``tau / (T/K)``, ``e / (P_max T/K)``, ``b / (B T/K)``; the objective is in kJ.
"""

from __future__ import annotations

import time
from dataclasses import replace

import casadi
import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.core.polymatroid import subset_masks
from aerocomm_cli.core.waterfill import optimal_powers_W
from aerocomm_cli.model import prices
from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods._ipopt import CERTIFICATE_GAP_REL, METIS, ScaledNlp
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution

NAME = "position"
_ENERGY_SCALE_J = 1e3
_DELIVERED_REL = 1e-12
"""A node that sends alone and delivers more than its data by this fraction has its powers scaled down."""
_MAX_TRANSMITTERS = 6
"""A receiver with more transmitters has too many capacity-region faces for this form."""


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    moving = problem.moving_nodes
    if len(moving) != 1:
        return f"it solves one moving node (the others static), the scenario has {len(moving)}"
    if moving[0].thrust_bounded:
        return f"{moving[0].id} has thrust bounds (non-convex; use transcription)"
    crowded = [r for r in problem.receivers if len(problem.incoming(r)) > _MAX_TRANSMITTERS]
    if crowded:
        return f"{crowded[0]} hears more than {_MAX_TRANSMITTERS} transmitters (use transcription)"
    return None


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Minimum total energy with one node free to vary its speed and every other node static.

    ``warm_start``: a solution on the same grid whose cell times, energies and bits start Ipopt.
    """
    started = time.perf_counter()
    form = _PositionForm(problem, warm_start, maximize_load_scale=False)
    build_time_s = time.perf_counter() - started
    result = form.nlp.solve(form.objective, max_iterations=problem.max_iterations, tolerance=problem.ipopt_tolerance)
    if not result.converged:
        raise SolverError(f"{NAME}: Ipopt stopped with {result.stopped}")
    tau_s, power_W, rate_bps = form.decisions(result)
    time_s = np.concatenate(([0.0], np.cumsum(tau_s)))
    speeds = {node.id: (np.concatenate(([node.initial_speed_mps], form.cell_m / tau_s)) if node is form.mover
                        else np.zeros(problem.intervals + 1)) for node in problem.nodes}
    stats = SolverStats("ipopt", result.return_status, result.iterations, build_time_s, result.solve_time_s,
                        problem.intervals, face_constraints=form.faces)
    solution = build_solution(
        problem, method=NAME, certified_global=False, time_s=time_s, speeds_mps=speeds,
        link_power_W=power_W, link_rate_bps=rate_bps, stats=stats, prices=form.prices(result),
    )
    # convex: certified where the energy is within the tolerance of the bound the multipliers prove
    gap_J = abs(solution.total_J - form.nlp.lower_bound(form.objective, result) * _ENERGY_SCALE_J)
    certified = result.status == "optimal" and gap_J <= CERTIFICATE_GAP_REL * max(abs(solution.total_J), 1.0)
    solution = replace(solution, certified_global=certified, stats=replace(stats, duality_gap_J=gap_J))
    # a node without data: its multiplier is degenerate (or it has none); priced by a re-solve with a small load
    return prices.completed(problem, solution, prices.warm_then_cold(solve, solution),
                            step_share=prices.IPOPT_LOAD_STEP_SHARE)


def load_scale(problem: Problem) -> float:
    """The largest factor by which every data load can be scaled (convex: a global optimum) [-].

    Raises
    ------
    LocalInfeasibilityError
        If no trajectory within the speed limits exists (Ipopt: infeasible).
    SolverError
        If Ipopt fails otherwise.
    """
    form = _PositionForm(problem, None, maximize_load_scale=True)
    result = form.nlp.solve(form.objective, max_iterations=problem.max_iterations, tolerance=problem.ipopt_tolerance,
                            ipopt_options=METIS)  # 14x faster than QAMD here (measured on the ferry)
    result.require_converged(f"{NAME}: load scale")
    return float(form.nlp.value(result, "load_scale")[0])


class _PositionForm:
    """The position-domain NLP of ``problem`` (module docstring): minimum energy, or the largest
    common scale of the loads."""

    def __init__(self, problem: Problem, warm_start: Solution | None, *, maximize_load_scale: bool):
        (mover,) = problem.moving_nodes
        self.problem, self.mover = problem, mover
        cells = problem.intervals
        self.cell_m = cell_m = mover.path_length_m / cells
        gain = dict(zip(problem.links, midpoint_gains(problem, problem.links), strict=True))  # at the cells' midpoints
        time_scale_s = problem.horizon_s / cells
        bits_scale = problem.bandwidth_Hz * time_scale_s
        self.shortest_s = np.full(cells, cell_m / mover.speed_max_mps)
        self.longest_s = np.full(cells, min(mover.longest_time_s(cell_m), problem.horizon_s))  # a rotor may hover
        if mover.final_speed_mps is not None:
            self.shortest_s[-1] = self.longest_s[-1] = cell_m / mover.final_speed_mps
        tau_guess_s, energy_guess_J, bits_guess = _guess(problem, warm_start, gain, time_scale_s, self.shortest_s,
                                                         self.longest_s)

        self.nlp = nlp = ScaledNlp()
        tau_s = nlp.variable("cell_time", cells, scale=time_scale_s, lower=self.shortest_s, upper=self.longest_s,
                             guess=tau_guess_s)
        self.gain = gain
        self.implicit = {link for node in problem.nodes if _sends_alone(problem, node.id)
                         for link in problem.outgoing(node.id)}
        energy_J, bits = {}, {}
        for link in problem.links:
            source = problem.node(link[0])
            # the power cap and the singleton face bound energy and bits over the longest cell time
            most_J = source.max_power_W * self.longest_s
            energy_J[link] = nlp.variable(f"energy:{link}", cells, scale=source.max_power_W * time_scale_s,
                                          lower=0.0, upper=np.inf, guess=energy_guess_J[link], implied_upper=most_J)
            if link in self.implicit:  # the link's capacity itself: no variable, no face
                bits[link] = physics.bits_in_interval(tau_s, gain[link] * energy_J[link], 1.0, problem.noise_power_W,
                                                      problem.bandwidth_Hz)
            else:
                most_bits = physics.bits_in_interval(self.longest_s, gain[link] * most_J, 1.0, problem.noise_power_W,
                                                     problem.bandwidth_Hz)
                bits[link] = nlp.variable(f"bits:{link}", cells, scale=bits_scale, lower=0.0, upper=np.inf,
                                          guess=bits_guess[link], implied_upper=most_bits)
        largest_scale = min((node.buffer_bits / node.data_bits for node in problem.nodes if node.data_bits > 0),
                            default=np.inf)  # a load cannot exceed its buffer
        scale = nlp.variable("load_scale", 1, scale=1.0, lower=0.0, upper=largest_scale,
                             guess=min(1.0, largest_scale)) if maximize_load_scale else 1.0
        nlp.constrain(casadi.sum1(tau_s), problem.horizon_s, problem.horizon_s, scale=problem.horizon_s, name="time")
        for node in problem.nodes:
            outgoing = problem.outgoing(node.id)
            if outgoing:
                nlp.constrain(sum(energy_J[link] for link in outgoing) - node.max_power_W * tau_s, -np.inf, 0.0,
                              scale=node.max_power_W * time_scale_s)
        self.faces = 0
        for receiver in problem.receivers:
            incoming = problem.incoming(receiver)
            if set(incoming) <= self.implicit:
                continue
            for mask in subset_masks(len(incoming)):
                members = [link for link, chosen in zip(incoming, mask, strict=True) if chosen]
                received_J = sum(gain[link] * energy_J[link] for link in members)
                bound = physics.bits_in_interval(tau_s, received_J, 1.0, problem.noise_power_W, problem.bandwidth_Hz)
                nlp.constrain(sum(bits[link] for link in members) - bound, -np.inf, 0.0, scale=bits_scale)
                self.faces += cells
        data_scale = problem.bandwidth_Hz * problem.horizon_s
        for node in problem.nodes:
            sent = sum((bits[link] for link in problem.outgoing(node.id)), casadi.MX.zeros(cells))
            incoming = problem.incoming(node.id)
            if not incoming:  # a buffer that only drains: 0 <= s <= M holds once it is empty at the end
                # (at least the data where the bits are the capacity itself: the optimum sends no more)
                upper = np.inf if _sends_alone(problem, node.id) else 0.0
                nlp.constrain(casadi.sum1(sent) - node.data_bits * scale, 0.0, upper, scale=data_scale,
                              name=f"data:{node.id}")
                continue
            # The buffer after each cell, a variable with a sparse recursion (a cumulative sum would
            # make the constraint Jacobian dense): s_k = s_{k-1} + received_k - sent_k, s_0 = D, s_K = 0.
            upper = np.full(cells, node.buffer_bits)
            upper[-1] = 0.0
            received_guess = sum((bits_guess[link] for link in incoming), np.zeros(cells))
            sent_guess = sum((bits_guess[link] for link in problem.outgoing(node.id)), np.zeros(cells))
            held = nlp.variable(f"buffer:{node.id}", cells, scale=data_scale, lower=0.0, upper=upper,
                                guess=np.clip(node.data_bits + np.cumsum(received_guess - sent_guess), 0.0,
                                              node.buffer_bits))
            previous = casadi.vertcat(node.data_bits * scale, held[: cells - 1])
            nlp.constrain(held - previous - sum(bits[link] for link in incoming) + sent, 0.0, 0.0, scale=data_scale,
                          name=f"buffer:{node.id}")  # the first row holds the load

        if maximize_load_scale:
            self.objective = -scale
        else:
            drag_J = (tau_s * mover.interval_power_W(cell_m / tau_s) if mover.rotor is not None else
                      cell_m * physics.drag_energy_per_metre_J(tau_s / cell_m, mover.parasitic_drag, mover.induced_drag))
            kinetic_J = physics.kinetic_energy_J(mover.mass_kg, cell_m / tau_s[cells - 1]) - (
                physics.kinetic_energy_J(mover.mass_kg, mover.initial_speed_mps))
            transmit_J = sum(casadi.sum1(energy) for energy in energy_J.values())
            self.objective = (transmit_J + casadi.sum1(drag_J) + kinetic_J) / _ENERGY_SCALE_J

    def prices(self, result) -> dict:
        """dE/dD per node and dE/dT from Ipopt's multipliers (the objective is in kJ; with the load in a
        constraint as ``g(x) - D``, the objective grows by ``-lam`` per unit of D, and by ``-lam`` per
        second of ``sum tau = T``)."""
        data = {node.id: -_ENERGY_SCALE_J * float(self.nlp.multiplier(
            result, f"data:{node.id}" if not self.problem.incoming(node.id) else f"buffer:{node.id}")[0])
            for node in self.problem.nodes if self.problem.outgoing(node.id)}
        # At a fixed speed every cell time is fixed, Ipopt drops the time row with them and its
        # multiplier says nothing (it reads 0): no horizon price then (ferry and waterfill have one).
        horizon = None if self.mover.fixed_speed else -_ENERGY_SCALE_J * float(self.nlp.multiplier(result, "time")[0])
        return prices.summary(self.problem, prices.multipliers(self.problem, data), horizon, "multipliers")

    def decisions(self, result) -> tuple[np.ndarray, dict, dict]:
        """Cell times [s], and powers [W] and rates [bit/s] per link, from Ipopt's point."""
        tau_s = np.clip(self.nlp.value(result, "cell_time"), self.shortest_s, self.longest_s)
        power_W, rate_bps = {}, {}
        for link in self.problem.links:
            cap = self.problem.node(link[0]).max_power_W
            power_W[link] = np.clip(self.nlp.value(result, f"energy:{link}") / tau_s, 0.0, cap)
            if link in self.implicit:
                rate_bps[link] = physics.shannon_rate_bps(power_W[link], self.gain[link], self.problem.noise_power_W,
                                                          self.problem.bandwidth_Hz)
            else:
                rate_bps[link] = np.maximum(self.nlp.value(result, f"bits:{link}"), 0.0) / tau_s
        for node in self.problem.nodes:
            links = [link for link in self.problem.outgoing(node.id) if link in self.implicit]
            if links:
                self._deliver_exactly(node.data_bits, links, tau_s, power_W, rate_bps)
        return tau_s, power_W, rate_bps

    def _deliver_exactly(self, data_bits: float, links: list, tau_s: np.ndarray, power_W: dict, rate_bps: dict) -> None:
        """Scale the powers of a node that sends alone so that it delivers its data exactly.

        Its data row is ``sum b >= D`` (the bits are the concave capacity itself); sending more costs
        energy, but where the last bits are cheap (a hover over the receiver: a data price of 0.2 J/MB)
        Ipopt's tolerance leaves ``1e-5`` of the data too much. The powers times one factor in (0, 1],
        found by bisection, deliver ``D`` with less transmit energy: still feasible, no worse.
        """
        def delivered(factor: float) -> float:
            return float(sum(np.sum(tau_s * physics.shannon_rate_bps(factor * power_W[link], self.gain[link],
                                                                      self.problem.noise_power_W,
                                                                      self.problem.bandwidth_Hz)) for link in links))

        if not delivered(1.0) > data_bits * (1 + _DELIVERED_REL):
            return
        low, high = 0.0, 1.0
        for _ in range(100):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if delivered(middle) < data_bits else (low, middle)
        for link in links:
            power_W[link] = high * power_W[link]
            rate_bps[link] = physics.shannon_rate_bps(power_W[link], self.gain[link], self.problem.noise_power_W,
                                                      self.problem.bandwidth_Hz)


def _sends_alone(problem: Problem, node_id: str) -> bool:
    """True if ``node_id`` receives nothing and every receiver of its links hears it alone: then
    each of its links carries its capacity, and its bits need no variables (the single node)."""
    return not problem.incoming(node_id) and bool(problem.outgoing(node_id)) and all(
        len(problem.incoming(receiver)) == 1 for _, receiver in problem.outgoing(node_id))


def _guess(problem: Problem, warm_start: Solution | None, gain: dict, time_scale_s: float, shortest_s: np.ndarray,
           longest_s: np.ndarray) -> tuple[np.ndarray, dict, dict]:
    """Cell times, energies and bits to start from: a warm start's, or cruise and each node's own
    water-filling over its links (as if each link were alone)."""
    if warm_start is not None:
        tau_s = np.diff(warm_start.time_s)
        links = {(link.source, link.receiver): link for link in warm_start.links}
        return (np.clip(tau_s, shortest_s, longest_s),
                {key: link.power_W * tau_s for key, link in links.items()},
                {key: link.rate_bps * tau_s for key, link in links.items()})
    tau_s = np.clip(np.full(problem.intervals, time_scale_s), shortest_s, longest_s)
    energy_J, bits = {}, {}
    for node in problem.nodes:
        outgoing = problem.outgoing(node.id)
        if not outgoing:
            continue
        gains = np.array([gain[link] for link in outgoing])
        power_W = optimal_powers_W(gains, tau_s, data_bits=node.data_bits, max_power_W=node.max_power_W,
                                   noise_power_W=problem.noise_power_W, bandwidth_Hz=problem.bandwidth_Hz)[0]
        for link, power, link_gain in zip(outgoing, power_W, gains, strict=True):
            energy_J[link] = power * tau_s
            bits[link] = tau_s * physics.shannon_rate_bps(power, link_gain, problem.noise_power_W,
                                                          problem.bandwidth_Hz)
    return tau_s, energy_J, bits
