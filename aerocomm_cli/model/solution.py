"""Solutions: trajectories per node and link, energies, status and solver statistics.

Every method returns its decisions (speeds, and powers and rates per link, on a
time grid); positions, buffers, thrust and energies are derived here from those
arrays and the physics, never from the solver's internal variables.
:mod:`aerocomm_cli.verification.verify` re-checks every constraint independently.

:class:`Solution` is a plain record: its data, what is derived from it (energies, the
``summary.json`` mapping) and how it prints. What writes, draws or re-checks it lives above the
model, on :class:`aerocomm_cli.runs.solution.Solution`, the subclass the API returns.

Grid convention
---------------
``time_s`` has K+1 points. Node arrays (``distance_m``, ``position_m`` with its
three coordinates, ``speed_mps``, ``buffer_bits``) hold K+1 values; ``speed_mps[0]`` is the given initial speed
v(0) and interval k is flown at the constant speed ``speed_mps[k + 1]``.
Interval arrays (``power_W``, ``rate_bps``, ``thrust_N``) hold K values, constant
on each interval. ``thrust_N`` is the force whose work over the interval equals
its propulsion energy, ``Omega(v_{k+1}) + m (v_{k+1}^2 - v_k^2) / (2 v_{k+1} dt_k)``:
the force balance ``F = m dv/dt + Omega(v)`` discretized so that the energy
``sum F v dt`` is exactly the thrust-eliminated form.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from aerocomm_cli.core import geometry, physics, polymatroid
from aerocomm_cli.model.problem import NodeSpec, Problem
from aerocomm_cli.model.variables import SUMMARY_NODE_AMOUNTS

STATUSES = ("optimal", "infeasible", "failed")

SENDING_THRESHOLD_REL = 1e-4
"""A link counts as sending, for the SIC order, above this fraction of the band B in bit/s:
interior-point solutions leave rates of a few bit/s where the exact optimum has zero."""


@dataclass(frozen=True)
class SolverStats:
    """How a solution was computed.

    Attributes
    ----------
    solver : str
        The numerical engine (``ipopt``, ``bisection``).
    return_status : str
        The engine's own return code, verbatim (of the best start).
    iterations : int
        Iterations of the engine, summed over rounds and starts.
    build_time_s, solve_time_s : float
        Wall time to build the problem and to solve it [s].
    intervals : int
        Number of discretization intervals K.
    starts : int
        Initial guesses tried (``solver.multistart``, and the optimum without relaying).
    starts_converged : int
        Of those, how many Ipopt solved (the spread is over these).
    objective_spread_J : float
        Largest minus smallest objective over the starts that converged [J].
    rounds : int
        Solves of a growing set of capacity-region faces (1 unless lazy).
    face_constraints : int
        Capacity-region face constraints in the final NLP, over all intervals (0 for
        the exact methods, which impose no faces as constraints).
    inner_iterations : int
        Iterations of an inner solver, summed (``mac``: projected Newton steps on the
        intervals' powers); 0 where there is none.
    grids : tuple[int, ...]
        Interval counts solved, coarsest first (more than one with ``solver.intervals: auto``).
    duality_gap_J : float or None
        Objective minus a lower bound proven from the multipliers [J], where the method
        certifies one (``ferry``); None where it does not.
    """

    solver: str
    return_status: str
    iterations: int
    build_time_s: float
    solve_time_s: float
    intervals: int
    starts: int = 1
    starts_converged: int = 1
    objective_spread_J: float = 0.0
    rounds: int = 1
    face_constraints: int = 0
    inner_iterations: int = 0
    grids: tuple[int, ...] = ()
    duality_gap_J: float | None = None


@dataclass(frozen=True)
class LinkTrajectory:
    """Power and rate on one link ``source -> receiver`` (K values each)."""

    source: str
    receiver: str
    power_W: np.ndarray
    rate_bps: np.ndarray

    @property
    def name(self) -> str:
        return f"{self.source}->{self.receiver}"

    def __repr__(self) -> str:
        return (f"<LinkTrajectory {self.name}: {len(self.power_W)} intervals, peak power "
                f"{self.power_W.max(initial=0.0):.4g} W>")


@dataclass(frozen=True)
class NodeTrajectory:
    """One node's trajectory and energies (see the module's grid convention).

    ``power_W`` and ``rate_bps`` are summed over the node's outgoing links;
    ``delivered_bits`` is what it sent to access points (own and relayed data),
    ``relayed_bits`` what it received from other nodes. The units and grid of every field:
    :data:`aerocomm_cli.model.variables.NODE_ARRAYS` and :data:`~aerocomm_cli.model.variables.NODE_AMOUNTS`.
    """

    id: str
    distance_m: np.ndarray
    """Distance flown along the path (K+1) [m]; 0 throughout for a static node."""
    position_m: np.ndarray
    """``(x, y, z)`` at every grid point, (K+1) x 3 [m]."""
    speed_mps: np.ndarray
    buffer_bits: np.ndarray
    power_W: np.ndarray
    rate_bps: np.ndarray
    thrust_N: np.ndarray
    data_bits: float
    delivered_bits: float
    relayed_bits: float
    transmit_J: float
    propulsion_J: float
    extra_propulsion_J: float
    """Propulsion above flying the same path at the one constant speed that fits the horizon [J]."""

    @property
    def total_J(self) -> float:
        return self.transmit_J + self.propulsion_J

    def __repr__(self) -> str:
        from aerocomm_cli.core.units import format_data, format_energy

        return (f"<NodeTrajectory {self.id}: {len(self.power_W)} intervals, energy {format_energy(self.total_J)} "
                f"(transmit {format_energy(self.transmit_J)}, propulsion {format_energy(self.propulsion_J)}), "
                f"delivered {format_data(self.delivered_bits)} of {format_data(self.data_bits)}>")


@dataclass(frozen=True)
class DecodingOrder:
    """The successive-interference-cancellation order implied by the optimum at one receiver.

    Attributes
    ----------
    receiver : str
    transmitters : tuple[str, ...]
    rank : numpy.ndarray
        K x n: 0 for the transmitter decoded first (against the most interference),
        n-1 for the one decoded last (interference-free); NaN where it sends nothing.
    rho : numpy.ndarray or None
        For two transmitters, the paper's priority rho(t) in [0, 1] (K values): the
        operating point is ``rho R(1) + (1 - rho) R(2)``, rho = 1 when the first
        transmitter is decoded last; NaN where not both transmit.
    """

    receiver: str
    transmitters: tuple[str, ...]
    rank: np.ndarray
    rho: np.ndarray | None

    def __repr__(self) -> str:
        return f"<DecodingOrder at {self.receiver}: {', '.join(self.transmitters)} over {len(self.rank)} intervals>"


@dataclass(frozen=True)
class Solution:
    """The result of one solve, as a plain record (the API returns it as
    :class:`aerocomm_cli.runs.solution.Solution`, which saves, plots and re-checks it).

    Attributes
    ----------
    scenario : str
    status : str
        One of :data:`STATUSES`.
    method : str
    certified_global : bool
        True when the method solved a convex (or exact) formulation, so the optimum
        is global; False for a local optimum of a non-convex problem.
    time_s : numpy.ndarray
        K+1 grid points [s].
    nodes : tuple[NodeTrajectory, ...]
    links : tuple[LinkTrajectory, ...]
    stats : SolverStats
    check : dict
        What the independent verification measured (:func:`aerocomm_cli.verification.verify.verify`).
    failures : tuple[str, ...]
        The checks it failed; empty for a verified result.
    warnings : tuple[str, ...]
        What does not fail it but a user should know (the optimum still moving with the grid).
    decoding : tuple[DecodingOrder, ...]
        For every receiver with two or more transmitters.
    prices : dict
        The optimum's marginal prices (:func:`aerocomm_cli.model.prices.summary`): ``data_J_per_MB``,
        ``data_kind`` and ``data_subgradient_J_per_MB`` per node, and ``horizon_J_per_s``; empty where
        the method gives none.
    """

    scenario: str
    status: str
    method: str
    certified_global: bool
    time_s: np.ndarray
    nodes: tuple[NodeTrajectory, ...]
    links: tuple[LinkTrajectory, ...]
    stats: SolverStats
    check: dict[str, float] = field(default_factory=dict)
    failures: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    decoding: tuple[DecodingOrder, ...] = ()
    prices: dict[str, Any] = field(default_factory=dict, compare=False)
    problem: Problem | None = field(default=None, repr=False, compare=False)
    """The problem it solves (set by :func:`aerocomm_cli.pipeline.solve_scenario` and
    :func:`aerocomm_cli.io.hdf5.load_result`)."""
    scenario_yaml: str = field(default="", repr=False, compare=False)
    """The effective scenario it was solved from, as YAML (stored in ``solution.h5``)."""

    @property
    def transmit_J(self) -> float:
        return sum(node.transmit_J for node in self.nodes)

    @property
    def propulsion_J(self) -> float:
        return sum(node.propulsion_J for node in self.nodes)

    @property
    def total_J(self) -> float:
        return self.transmit_J + self.propulsion_J

    def node(self, node_id: str) -> NodeTrajectory:
        return next(node for node in self.nodes if node.id == node_id)

    def __repr__(self) -> str:
        """A few lines: name, status, method, what it claims, energies, size (:mod:`aerocomm_cli.core.notebook`)."""
        from aerocomm_cli.core.notebook import solution_text

        return solution_text(self)

    def _repr_html_(self) -> str:
        """The summary table, for a notebook."""
        from aerocomm_cli.core.notebook import solution_html

        return solution_html(self)

    def link(self, source: str, receiver: str) -> LinkTrajectory:
        return next(link for link in self.links if (link.source, link.receiver) == (source, receiver))

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` mapping (:func:`summary`)."""
        return summary(self)

    def _problem(self) -> Problem:
        if self.problem is None:
            raise ValueError("this solution does not carry its problem: get it from aerocomm_cli.solve or read")
        return self.problem


def build_solution(
    problem: Problem,
    *,
    method: str,
    certified_global: bool,
    time_s: np.ndarray,
    speeds_mps: dict[str, np.ndarray],
    link_power_W: dict[tuple[str, str], np.ndarray],
    link_rate_bps: dict[tuple[str, str], np.ndarray],
    stats: SolverStats,
    prices: dict[str, Any] | None = None,
) -> Solution:
    """Assemble a :class:`Solution` from a method's decisions.

    Parameters
    ----------
    speeds_mps
        Per node, K+1 speeds: v(0), then the speed of each interval [m/s].
    link_power_W, link_rate_bps
        Per link of ``problem.links``, K powers [W] and rates [bit/s].
    prices
        The method's marginal prices (:func:`aerocomm_cli.model.prices.summary`), if it has multipliers.
    """
    links = tuple(
        LinkTrajectory(source, receiver, np.asarray(link_power_W[source, receiver], dtype=float),
                       np.asarray(link_rate_bps[source, receiver], dtype=float))
        for source, receiver in problem.links
    )
    nodes = tuple(_node_trajectory(problem, node, time_s, speeds_mps[node.id], links) for node in problem.nodes)
    return Solution(problem.name, "optimal", method, certified_global, np.asarray(time_s, dtype=float), nodes, links, stats,
                    prices=prices or {})


def propulsion_J(node: NodeSpec, durations_s: np.ndarray, speed_mps: np.ndarray) -> float:
    """Propulsion energy of flying ``speed_mps[k + 1]`` on interval k after the initial ``speed_mps[0]`` [J]:
    the drag work plus the change of kinetic energy (0 for a static node)."""
    speed_mps = np.asarray(speed_mps, dtype=float)
    flown_mps = speed_mps[1:]
    kinetic_step_J = physics.kinetic_energy_J(node.mass_kg, flown_mps) - physics.kinetic_energy_J(
        node.mass_kg, speed_mps[:-1]
    )
    return float(np.sum(node.interval_power_W(flown_mps) * durations_s) + np.sum(kinetic_step_J))


def _node_trajectory(
    problem: Problem, node: NodeSpec, time_s: np.ndarray, speed_mps: np.ndarray, links: tuple[LinkTrajectory, ...]
) -> NodeTrajectory:
    durations_s = np.diff(time_s)
    speed_mps = np.asarray(speed_mps, dtype=float)
    flown_mps = speed_mps[1:]
    outgoing = [link for link in links if link.source == node.id]
    incoming = [link for link in links if link.receiver == node.id]
    power_W = np.sum([link.power_W for link in outgoing], axis=0)
    out_bps = np.sum([link.rate_bps for link in outgoing], axis=0)
    in_bps = np.sum([link.rate_bps for link in incoming], axis=0) if incoming else np.zeros_like(out_bps)
    to_ap_bps = [link.rate_bps for link in outgoing if problem.is_access_point(link.receiver)]
    distance_m = np.concatenate(([0.0], np.cumsum(flown_mps * durations_s)))
    buffer_bits = node.data_bits + np.concatenate(([0.0], np.cumsum((in_bps - out_bps) * durations_s)))
    propulsion = propulsion_J(node, durations_s, speed_mps)
    return NodeTrajectory(
        id=node.id,
        distance_m=distance_m,
        position_m=geometry.points(node.path, distance_m),
        speed_mps=speed_mps,
        buffer_bits=buffer_bits,
        power_W=power_W,
        rate_bps=out_bps,
        thrust_N=node.thrust_N(flown_mps, speed_mps[:-1], durations_s),
        data_bits=node.data_bits,
        delivered_bits=float(np.sum(np.sum(to_ap_bps, axis=0) * durations_s)) if to_ap_bps else 0.0,
        relayed_bits=float(np.sum(in_bps * durations_s)),
        transmit_J=float(np.sum(power_W * durations_s)),
        propulsion_J=propulsion,
        extra_propulsion_J=propulsion - node.cruise_propulsion_J(problem.horizon_s),
    )


def midpoints_m(solution: Solution) -> dict[str, np.ndarray]:
    """Each node's distance along its path at the middle of each interval [m]."""
    return {node.id: 0.5 * (node.distance_m[1:] + node.distance_m[:-1]) for node in solution.nodes}


def received_snr(problem: Problem, solution: Solution, receiver: str) -> tuple[list[LinkTrajectory], np.ndarray]:
    """The links into ``receiver`` and their received SNR ``eta p / sigma^2`` (n x K)."""
    along = midpoints_m(solution)
    incoming = [link for link in solution.links if link.receiver == receiver]
    snr = np.array([
        problem.link_gain(link.source, receiver, along[link.source], along.get(receiver, 0.0))
        * link.power_W / problem.noise_power_W
        for link in incoming
    ])
    return incoming, snr


def decoding_orders(problem: Problem, solution: Solution) -> tuple[DecodingOrder, ...]:
    """The SIC decoding order implied by the optimal rates at every multi-transmitter receiver
    (:func:`aerocomm_cli.core.polymatroid.decoding_ranks`; a link sends above
    :data:`SENDING_THRESHOLD_REL` of the bandwidth)."""
    orders = []
    for receiver in problem.receivers:
        incoming, snr = received_snr(problem, solution, receiver)
        if len(incoming) < 2:
            continue
        rates = np.array([link.rate_bps for link in incoming])
        sending = rates > SENDING_THRESHOLD_REL * problem.bandwidth_Hz
        rank = polymatroid.decoding_ranks(rates, snr, sending, problem.bandwidth_Hz)
        rho = polymatroid.two_user_priority(rates, snr, sending, problem.bandwidth_Hz) if len(incoming) == 2 else None
        orders.append(DecodingOrder(receiver, tuple(link.source for link in incoming), rank.T, rho))
    return tuple(orders)


def summary(solution: Solution) -> dict[str, Any]:
    """The ``summary.json`` mapping (docs/outputs.md): energies, per-node amounts, the SIC order, solver
    statistics and the independent verification."""
    from aerocomm_cli import __version__

    return {
        "scenario": solution.scenario,
        "status": solution.status,
        "method": solution.method,
        "certified_global": solution.certified_global,
        "energy_J": {"total": solution.total_J, "transmit": solution.transmit_J, "propulsion": solution.propulsion_J},
        "nodes": {node.id: {amount.field: getattr(node, amount.field) for amount in SUMMARY_NODE_AMOUNTS}
                  for node in solution.nodes},
        "decoding": {order.receiver: _decoding_summary(order) for order in solution.decoding},
        "prices": solution.prices or {"data_J_per_MB": {node.id: None for node in solution.nodes},
                                      "data_kind": {node.id: None for node in solution.nodes},
                                      "data_subgradient_J_per_MB": {}, "horizon_J_per_s": None, "source": None},
        "solver": {f.name: _plain(getattr(solution.stats, f.name)) for f in fields(solution.stats)},
        "verification": {"passed": not solution.failures, "failures": list(solution.failures),
                         "warnings": list(solution.warnings),
                         **{key: None if value != value else value for key, value in solution.check.items()}},
        "aerocomm_version": __version__,
    }


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _decoding_summary(order: DecodingOrder) -> dict[str, Any]:
    """Per transmitter, the share of the time it is decoded last among those sending."""
    rank = order.rank
    active = np.isfinite(rank)
    several = np.sum(active, axis=1) >= 2
    result: dict[str, Any] = {
        "transmitters": list(order.transmitters),
        "intervals_with_several_senders": int(np.sum(several)),
        "decoded_last_share": {
            source: float(np.mean(rank[several, i] == np.nanmax(rank[several], axis=1))) if several.any() else None
            for i, source in enumerate(order.transmitters)
        },
    }
    if order.rho is not None:
        rho = order.rho[np.isfinite(order.rho)]
        result["rho"] = {"min": float(rho.min()), "max": float(rho.max()), "mean": float(rho.mean())} if rho.size else None
    return result


