"""Independent verification of a solution, on a grid finer than the solver's.

Nothing here uses the NLP: the stored speeds are integrated into positions, the
exact channel is evaluated at every sub-interval of a grid ``refinement`` times
finer (10 by default), and every constraint is checked there. The solver works
with the channel at each interval's midpoint; between midpoints the true channel
differs, and that difference is the discretization error this module measures:

* ``data_error_rel``: data the stored rates claim minus what the exact channel
  carries with the same powers, each link adapting its rate at every fine instant
  by the tightest face of the capacity region it belongs to; relative to all data
  (positive: the solver claimed more than the channel carries);
* ``energy_error_rel``: the transmit energy that difference is worth (each link's
  marginal energy per bit, ``(sigma^2/eta + p) ln 2 / B``), relative to the energy
  spent (transmit energy and drag work: the kinetic term can make the total small or
  negative).

A solution passes when every bound holds, the energies, buffers and per-node sums in
the file are what its arrays imply, its ``status``, ``method`` and ``certified_global``
are what the checks and the problem allow (:func:`_labels`), every face of every
capacity region holds at the solver's grid, and both discretization errors are below ``tolerance``.

:func:`verify` integrates each node's stored arrays once (:class:`_Flight`) and
scans every capacity region once per grid, a chunk of instants at a time to bound
the memory (:class:`_FaceScan`): every face of a receiver with at most
:data:`ENUMERATED_TRANSMITTERS` transmitters, above the exact check of
:mod:`aerocomm_cli.core.polymatroid` (the same figures without the ``2^n - 1`` faces).
Each check is then a function that computes its own figures and failures as a
:class:`Check`; :func:`verify` runs them in a fixed order and assembles their
metrics and failures into one :class:`Verification`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from aerocomm_cli.core import geometry, physics, polymatroid
from aerocomm_cli.model.problem import NodeSpec, Problem
from aerocomm_cli.core.polymatroid import subset_masks
from aerocomm_cli.methods import METHODS, SPECS
from aerocomm_cli.model.solution import LinkTrajectory, NodeTrajectory, Solution, decoding_orders
from aerocomm_cli.model.variables import LINK_ARRAYS, NODE_ARRAYS
from aerocomm_cli.core.units import BITS_PER_MB

REFINEMENT = 10
"""Sub-intervals per solver interval in the fine grid."""

EXACT_TOLERANCE = 1e-6
"""Relative tolerance of checks the solver must meet up to its own accuracy."""

_CELLS_PER_CHUNK = 2**21
"""Faces times instants evaluated at once: bounds the memory."""

ENUMERATED_TRANSMITTERS = 8
"""A receiver with at most this many transmitters has every face of its capacity region
evaluated; above, :func:`aerocomm_cli.core.polymatroid.membership` finds the same (exactly) from
``n (n + 1)`` candidate faces, where enumerating ``2^n - 1`` of them becomes the slow part of the
verification (timings in docs/methods.md, Verification)."""

DISCRETIZATION_TOLERANCE = 1e-3
"""Default tolerance of the discretization errors (``solver.tolerance`` overrides it)."""


@dataclass(frozen=True)
class Verification:
    """What the verification measured and which checks failed.

    Attributes
    ----------
    metrics : dict
        Every measured figure (see :func:`verify`).
    failures : tuple[str, ...]
        One line per failed check, naming the constraint and the value.
    """

    metrics: dict[str, float]
    failures: tuple[str, ...]
    thresholds: dict[str, float] = field(default_factory=dict)
    """The largest value each metric with a limit may have (the others are for information)."""
    notes: tuple[str, ...] = ()
    """What was not checked, and why (a result file without a digest, or without a summary.json beside it)."""
    warnings: tuple[str, ...] = ()
    """What a user should know that does not fail the result: the optimum still moving with the grid."""

    @property
    def passed(self) -> bool:
        return not self.failures

    def failed(self, key: str) -> bool:
        """Is metric ``key`` beyond its threshold (NaN is)?"""
        return key in self.thresholds and not self.metrics.get(key, np.nan) <= self.thresholds[key]

    def summary(self) -> dict[str, Any]:
        """The ``verify --json`` mapping: ``passed``, ``failures``, ``warnings``, ``notes``, and per metric its
        ``value`` (None where skipped), ``threshold`` (None where it has none) and whether it ``failed``."""
        return {
            "passed": self.passed,
            "failures": list(self.failures),
            "warnings": list(self.warnings),
            "notes": list(self.notes),
            "metrics": {key: {"value": None if value != value else float(value),
                              "threshold": None if key not in self.thresholds else float(self.thresholds[key]),
                              "failed": self.failed(key)}
                        for key, value in self.metrics.items()},
        }

    def __repr__(self) -> str:
        failed = f"fails {len(self.failures)} checks: {'; '.join(self.failures)[:200]}" if self.failures else "passed"
        return f"<Verification {failed}; {len(self.metrics)} metrics, data_error_rel " \
               f"{self.metrics.get('data_error_rel', float('nan')):.3g}>"


_EXACT_METRICS = ("bound_violation_rel", "path_end_error_rel", "energy_mismatch_rel", "buffer_mismatch_rel",
                  "derived_mismatch_rel", "horizon_error_rel", "data_shortfall_rel", "face_violation_rel")
"""Metrics the solver must meet up to its own accuracy (:data:`EXACT_TOLERANCE`)."""


def thresholds(tolerance: float) -> dict[str, float]:
    """The limit of every metric that has one, for a discretization ``tolerance``."""
    return {**dict.fromkeys(_EXACT_METRICS, EXACT_TOLERANCE), "data_error_rel": tolerance,
            "energy_error_rel": tolerance}


@dataclass(frozen=True)
class Check:
    """One check: the figures it measured and one line per way it failed."""

    name: str
    metrics: dict[str, float]
    failures: tuple[str, ...] = ()


def verify(problem: Problem, solution: Solution, *, refinement: int = REFINEMENT,
           tolerance: float = DISCRETIZATION_TOLERANCE) -> Verification:
    """Re-check ``solution`` against ``problem`` on a grid ``refinement`` times finer.

    Returns
    -------
    Verification
        ``metrics``: ``face_violation_bps`` / ``face_violation_rel`` (largest excess of a
        sum rate over its capacity-region bound at the solver's midpoints, in bit/s and
        relative to B); ``fine_face_violation_bps`` / ``fine_face_violation_rel`` (the same
        at every fine instant); ``data_shortfall_rel`` (demand minus delivered, over all
        demand); ``data_error_rel`` and ``energy_error_rel`` (discretization errors);
        ``bound_violation_rel``; ``buffer_mismatch_rel``; ``energy_mismatch_rel``;
        ``path_end_error_rel``; ``horizon_error_rel``; ``refinement``.
    """
    finite = _finite(solution)
    if finite.failures:  # nothing below can be trusted
        return Verification({"refinement": float(refinement)}, finite.failures, thresholds(tolerance))
    durations = np.diff(solution.time_s)
    flights = [_flight(problem, spec, solution.node(spec.id), solution.links, durations, refinement)
               for spec in problem.nodes]
    total_data = sum(node.data_bits for node in problem.nodes)
    # Buffers are compared against the data, or against what the band carries in the horizon
    # when there is (almost) none, so that solver round-off of a few bits never fails a check.
    data_scale = max(total_data, problem.bandwidth_Hz * problem.horizon_s)
    coarse = _scan_faces(problem, solution, {flight.spec.id: flight.coarse_along for flight in flights}, 1)
    fine = _scan_faces(problem, solution, {flight.spec.id: flight.fine_along for flight in flights}, refinement,
                       np.repeat(durations / refinement, refinement))
    checks = (
        _final_buffers(flights, data_scale),
        _bounds(problem, flights, data_scale),
        _path_ends(flights),
        _stored_energies(problem, flights),
        _buffers(flights, data_scale),
        _derived_arrays(problem, solution, flights, data_scale),
        _labels(problem, solution),
        _horizon(problem, solution),
        _demand(flights, total_data),
        _capacity_regions(problem, coarse, "face_violation", fails=True),
        _capacity_regions(problem, fine, "fine_face_violation", fails=False),
        _discretization(fine, flights, total_data, tolerance),
    )
    metrics: dict[str, float] = {"refinement": float(refinement)}
    for check in checks:
        metrics.update(check.metrics)
    return Verification(metrics, tuple(failure for check in checks for failure in check.failures),
                        thresholds(tolerance))


# --------------------------------------------------------------------------- what the arrays imply


@dataclass(frozen=True)
class _Flight:
    """One node's figures as its stored speeds, powers and rates imply them."""

    spec: NodeSpec
    node: NodeTrajectory
    outgoing: list[LinkTrajectory]
    flown: np.ndarray
    """Speed in each interval."""
    ends: np.ndarray
    """Distance flown at each instant of the solver's grid."""
    coarse_along: np.ndarray
    """Distance flown at each interval's midpoint."""
    fine_along: np.ndarray
    """Distance flown at each instant of the fine grid."""
    power: np.ndarray
    buffer: np.ndarray
    delivered_bits: float
    relayed_bits: float
    drag_work_J: float
    propulsion: float
    transmit: float
    thrust: np.ndarray


def _flight(problem: Problem, spec: NodeSpec, node: NodeTrajectory, links: tuple[LinkTrajectory, ...],
            durations: np.ndarray, refinement: int) -> _Flight:
    """Integrate ``node``'s stored speeds and rates, independently of what the solver stored beside them."""
    fraction = (np.arange(refinement) + 0.5) / refinement
    flown = node.speed_mps[1:]
    # Distances flown, integrated from the speeds; positions from the path's own geometry.
    ends = np.concatenate(([0.0], np.cumsum(flown * durations)))
    outgoing = [link for link in links if link.source == spec.id]
    incoming = [link for link in links if link.receiver == spec.id]
    power = sum((link.power_W for link in outgoing), np.zeros_like(durations))
    net_bps = sum((link.rate_bps for link in incoming), np.zeros_like(durations)) - sum(
        (link.rate_bps for link in outgoing), np.zeros_like(durations))
    kinetic = physics.kinetic_energy_J(spec.mass_kg, flown) - physics.kinetic_energy_J(
        spec.mass_kg, node.speed_mps[:-1])
    drag_work_J = float(np.sum(spec.interval_power_W(flown) * durations))
    return _Flight(
        spec=spec, node=node, outgoing=outgoing, flown=flown, ends=ends,
        coarse_along=ends[:-1] + flown * durations / 2,
        fine_along=(ends[:-1, None] + (flown * durations)[:, None] * fraction).ravel(),
        power=power,
        buffer=spec.data_bits + np.concatenate(([0.0], np.cumsum(net_bps * durations))),
        delivered_bits=float(sum(np.sum(link.rate_bps * durations) for link in outgoing
                                 if problem.is_access_point(link.receiver))),
        relayed_bits=float(sum(np.sum(link.rate_bps * durations) for link in incoming)),
        drag_work_J=drag_work_J,
        propulsion=drag_work_J + float(np.sum(kinetic)),
        transmit=float(np.sum(power * durations)),
        thrust=spec.thrust_N(flown, node.speed_mps[:-1], durations),
    )


@dataclass(frozen=True)
class _FaceScan:
    """The capacity regions of every receiver, evaluated at the instants of one grid."""

    worst_bps: float
    """Largest excess of a face's sum rate over its bound."""
    where: str
    """The face and instant of ``worst_bps``."""
    missing_bits: float
    """Data the rates claim beyond what the exact channel carries (fine grid only)."""
    extra_J: float
    """The transmit energy ``missing_bits`` is worth (fine grid only)."""


def _scan_faces(problem: Problem, solution: Solution, along: dict[str, np.ndarray], repeat: int,
                fine_durations: np.ndarray | None = None) -> _FaceScan:
    """Every face of every capacity region at the ``along`` instants (``repeat`` per solver interval).

    With ``fine_durations`` (the instants' durations), also the data each link cannot carry
    there, each adapting its rate by the tightest face it belongs to, and its energy.
    """
    worst, worst_where = 0.0, ""
    missing_bits = extra_J = 0.0
    for receiver in problem.receivers:
        links = [link for link in solution.links if link.receiver == receiver]
        if not links:
            continue
        masks = subset_masks(len(links)) if len(links) <= ENUMERATED_TRANSMITTERS else None
        gains_all = np.array([problem.link_gain(link.source, receiver, along[link.source],
                                                along.get(receiver, 0.0)) + np.zeros_like(along[link.source])
                              for link in links])
        columns = gains_all.shape[1]
        faces = len(masks) if masks is not None else len(links) * (len(links) + 1)
        step = max(1, _CELLS_PER_CHUNK // faces)  # (faces x instants) arrays stay small
        for first in range(0, columns, step):
            instants = slice(first, min(first + step, columns))
            intervals = np.arange(columns)[instants] // repeat
            gains = gains_all[:, instants]
            snr = gains * np.array([link.power_W[intervals] for link in links]) / problem.noise_power_W
            rates = np.array([link.rate_bps[intervals] for link in links])
            excess, members, carried = (_enumerated(masks, rates, snr, problem.bandwidth_Hz) if masks is not None
                                        else polymatroid.membership(rates, snr, problem.bandwidth_Hz))
            at = int(np.argmax(excess))
            face = "+".join(links[i].source for i in np.flatnonzero(members[:, at]))
            where = f"rate {face} -> {receiver} at t = {_time_of(solution, first + at, repeat):.4g} s"
            if excess[at] > worst:
                worst, worst_where = float(excess[at]), where
            if fine_durations is not None:
                # Each link adapts its rate by the tightest face it belongs to: the scaled
                # vector lies in the region (every face S: sum lambda_l r_l <= lambda_S sum r_l).
                lost_bps = rates * (1.0 - np.where(np.isfinite(carried), carried, 1.0))
                lost_bits = lost_bps * fine_durations[instants]
                missing_bits += float(np.sum(lost_bits))
                marginal_J_per_bit = (problem.noise_power_W / gains + snr * problem.noise_power_W / gains) * (
                    np.log(2) / problem.bandwidth_Hz)
                extra_J += float(np.sum(lost_bits * marginal_J_per_bit))
    return _FaceScan(worst, worst_where, missing_bits, extra_J)


def _enumerated(masks: np.ndarray, rates: np.ndarray, snr: np.ndarray, bandwidth_Hz: float) -> polymatroid.Membership:
    """:func:`aerocomm_cli.core.polymatroid.membership` by evaluating every face in ``masks`` (faces x links)."""
    bounds = physics.capacity_bps(masks @ snr, bandwidth_Hz)
    sums = masks @ rates
    excess = sums - bounds
    best = np.argmax(excess, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sums > 0, bounds / sums, np.inf)
    tightest = np.array([np.min(ratio[masks[:, i]], axis=0) for i in range(masks.shape[1])])
    return polymatroid.Membership(excess[best, np.arange(excess.shape[1])], masks[best].T, tightest)


# --------------------------------------------------------------------------- the checks


def _finite(solution: Solution) -> Check:
    """Every stored array and amount is finite: nothing else can be trusted otherwise."""
    return Check("finite values", {}, tuple(f"non-finite values in {name}" for name in _non_finite(solution)))


def _final_buffers(flights: list[_Flight], data_scale: float) -> Check:
    """Every buffer is empty at the horizon."""
    return Check("final buffers", {}, tuple(
        f"buffer of {flight.spec.id} not empty at T: {flight.buffer[-1] / BITS_PER_MB:.6g} MB left"
        for flight in flights if abs(flight.buffer[-1]) > EXACT_TOLERANCE * data_scale))


def _bounds(problem: Problem, flights: list[_Flight], data_scale: float) -> Check:
    """Powers, rates, speeds, buffers and thrust within their bounds; the worst one named."""
    bound_violation, bound_where = 0.0, ""
    for flight in flights:
        spec, node, outgoing, power, buffer, thrust = (flight.spec, flight.node, flight.outgoing, flight.power,
                                                       flight.buffer, flight.thrust)
        for value, what in (
            (_over(power, spec.max_power_W, spec.max_power_W), f"transmit power of {spec.id} above max_power"),
            (_over(-np.array([link.power_W for link in outgoing]), 0.0, spec.max_power_W),
             f"a link power of {spec.id} negative"),
            (_over(-np.array([link.rate_bps for link in outgoing]), 0.0, problem.bandwidth_Hz),
             f"a link rate of {spec.id} negative"),
            (_over(node.speed_mps, spec.speed_max_mps, max(spec.speed_max_mps, 1.0)),
             f"speed of {spec.id} above speed.max"),
            (_over(-node.speed_mps, -spec.speed_min_mps, max(spec.speed_min_mps, 1.0)),
             f"speed of {spec.id} below speed.min"),
            (_over(abs(node.speed_mps[-1] - spec.final_speed_mps), 0.0, spec.final_speed_mps)
             if spec.final_speed_mps is not None else 0.0, f"final speed of {spec.id} not final_speed"),
            (_over(buffer, spec.buffer_bits, spec.buffer_bits), f"buffer of {spec.id} above its capacity"),
            (_over(-buffer, 0.0, min(spec.buffer_bits, data_scale)), f"buffer of {spec.id} negative"),
            (_over(thrust, spec.thrust_max_N, max(abs(spec.thrust_max_N), 1.0)), f"thrust of {spec.id} above thrust.max"),
            (_over(-thrust, -spec.thrust_min_N, max(abs(spec.thrust_min_N), 1.0)),
             f"thrust of {spec.id} below thrust.min"),
        ):
            if value > bound_violation:
                bound_violation, bound_where = value, what
    return _exact("bounds", "bound_violation_rel", bound_violation, f"a bound ({bound_where or 'none'})")


def _path_ends(flights: list[_Flight]) -> Check:
    """The integrated speeds cover each path exactly."""
    path_error = 0.0
    for flight in flights:
        spec = flight.spec
        path_error = max(path_error, abs(flight.ends[-1] - spec.path_length_m) / max(spec.path_length_m, 1.0))
    return _exact("path ends", "path_end_error_rel", path_error, "the path's end")


def _stored_energies(problem: Problem, flights: list[_Flight]) -> Check:
    """The stored transmit, propulsion and extra propulsion energies are those the arrays imply."""
    energy_mismatch, where = 0.0, ""
    for flight in flights:
        node, propulsion, transmit = flight.node, flight.propulsion, flight.transmit
        scale_J = max(abs(propulsion) + transmit, 1.0)
        extra_J = propulsion - flight.spec.cruise_propulsion_J(problem.horizon_s)
        for name, stored, implied in (("transmit_energy", node.transmit_J, transmit),
                                      ("propulsion_energy", node.propulsion_J, propulsion),
                                      ("extra_propulsion_energy", node.extra_propulsion_J, extra_J)):
            if abs(stored - implied) / scale_J > energy_mismatch:
                energy_mismatch, where = abs(stored - implied) / scale_J, f"/{name} of {node.id}"
    return _exact("stored energies", "energy_mismatch_rel", energy_mismatch,
                  f"the stored energies ({where or 'none'} differs from what the arrays imply)")


def _buffers(flights: list[_Flight], data_scale: float) -> Check:
    """The stored buffers are those the rates imply."""
    buffer_mismatch = 0.0
    for flight in flights:
        buffer_mismatch = max(buffer_mismatch,
                              float(np.max(np.abs(flight.buffer - flight.node.buffer_bits))) / data_scale)
    return _exact("stored buffers", "buffer_mismatch_rel", buffer_mismatch,
                  "the stored buffers (they differ from what the rates imply)")


def _derived_arrays(problem: Problem, solution: Solution, flights: list[_Flight], data_scale: float) -> Check:
    """The stored positions, thrust, per-node power and rate, data amounts and decoding orders are those
    the speeds and the links' powers and rates imply; the worst one named."""
    candidates = [(_decoding_mismatch(problem, solution), "/decoding_rank or /sic_priority")]
    for flight in flights:
        spec, node, ends, thrust = flight.spec, flight.node, flight.ends, flight.thrust
        length_m = max(spec.path_length_m, 1.0)
        for name, value in (
            ("distance", _largest(ends - node.distance_m) / length_m),
            ("position", _largest(geometry.points(spec.path, ends) - node.position_m) / length_m),
            ("thrust", _largest(thrust - node.thrust_N) / max(_largest(thrust), 1.0)),
            ("power", _largest(flight.power - node.power_W) / max(spec.max_power_W, 1e-300)),
            ("rate", _largest(
                sum((link.rate_bps for link in flight.outgoing), np.zeros_like(flight.flown)) - node.rate_bps)
             / problem.bandwidth_Hz),
            ("delivered", abs(flight.delivered_bits - node.delivered_bits) / data_scale),
            ("relayed", abs(flight.relayed_bits - node.relayed_bits) / data_scale),
            ("data", abs(spec.data_bits - node.data_bits) / data_scale),
        ):
            candidates.append((value, f"/{name} of {node.id}"))
    derived_mismatch, where = max(candidates, key=lambda c: np.inf if np.isnan(c[0]) else c[0])  # NaN is worst
    return _exact("derived arrays", "derived_mismatch_rel", derived_mismatch,
                  "the stored positions, thrust, power, rate, data amounts or decoding order "
                  f"({where} differs from what the speeds and links imply)")


def _labels(problem: Problem, solution: Solution) -> Check:
    """``status`` is ``failed`` exactly when failures are stored; ``method`` is one that applies to
    the problem; ``certified_global`` is what that method can claim (its spec's ``certifies``)."""
    failures = []
    if solution.status not in ("optimal", "failed") or (solution.status == "failed") != bool(solution.failures):
        failures.append(f"status {solution.status!r} does not match the {len(solution.failures)} stored failures")
    why = METHODS[solution.method].unsuitable(problem) if solution.method in METHODS else "no such method"
    if why is not None:
        failures.append(f"method {solution.method!r} cannot have solved this problem ({why})")
    else:
        when = SPECS[solution.method].certifies
        free = any(not node.fixed_speed for node in problem.nodes)
        if (solution.certified_global and when == "fixed speeds" and free) or (
                when == "always" and not solution.certified_global):
            failures.append(f"certified_global {int(solution.certified_global)} is not what method "
                            f"{solution.method!r} certifies ({when})")
    return Check("labels", {}, tuple(failures))


def _horizon(problem: Problem, solution: Solution) -> Check:
    """The time grid ends at the horizon."""
    return _exact("horizon", "horizon_error_rel",
                  abs(float(solution.time_s[-1]) - problem.horizon_s) / problem.horizon_s, "the horizon")


def _demand(flights: list[_Flight], total_data: float) -> Check:
    """Every bit of data reaches an access point."""
    delivered_to_ap = 0.0
    for flight in flights:
        delivered_to_ap += flight.delivered_bits
    return _exact("data demand", "data_shortfall_rel",
                  (total_data - delivered_to_ap) / total_data if total_data else 0.0,
                  "the data demand (less was delivered)")


def _capacity_regions(problem: Problem, scan: _FaceScan, key: str, *, fails: bool) -> Check:
    """The worst face of any capacity region on one grid (``key_bps``, ``key_rel``).

    Only the solver's grid ``fails``: between its midpoints the excess is discretization error.
    """
    relative = scan.worst_bps / problem.bandwidth_Hz
    failures = ()
    if fails and relative > EXACT_TOLERANCE:
        failures = (f"capacity region violated: {scan.where} exceeds its bound by {scan.worst_bps:.4g} bit/s "
                    f"({relative:.3g} of B)",)
    return Check(f"capacity regions ({key})", {f"{key}_bps": scan.worst_bps, f"{key}_rel": relative}, failures)


def _discretization(fine: _FaceScan, flights: list[_Flight], total_data: float, tolerance: float) -> Check:
    """The data the exact channel does not carry on the fine grid, and its energy, within ``tolerance``."""
    spent_J = 0.0  # transmit energy and drag work: what the energy error is relative to
    for flight in flights:
        spent_J += flight.transmit + flight.drag_work_J
    metrics = {"data_error_rel": fine.missing_bits / total_data if total_data else 0.0,
               "energy_error_rel": abs(fine.extra_J) / max(spent_J, 1.0)}
    failures = tuple(f"discretization error too large: {key} = {metrics[key]:.3g} > {tolerance:g} "
                     f"(worst at {fine.where}); refine the grid (solver.intervals: auto, or more intervals)"
                     for key in ("data_error_rel", "energy_error_rel") if not metrics[key] <= tolerance)
    return Check("discretization", metrics, failures)


def _exact(name: str, key: str, value: float, what: str) -> Check:
    """A check the solver must meet up to its own accuracy: ``value`` at most :data:`EXACT_TOLERANCE`."""
    failures = () if value <= EXACT_TOLERANCE else (  # NaN fails too
        f"{what}: {key} = {value:.3g} > {EXACT_TOLERANCE:g}",)
    return Check(name, {key: value}, failures)


def _non_finite(solution: Solution) -> list[str]:
    """Names of the stored arrays and amounts that hold NaN or infinity."""
    named = [("time", solution.time_s)]
    for node in solution.nodes:
        named += [(f"{node.id}.{variable.field}", getattr(node, variable.field)) for variable in NODE_ARRAYS]
        named += [(f"{node.id}.{name}", getattr(node, name))
                  for name in ("data_bits", "delivered_bits", "relayed_bits", "transmit_J", "propulsion_J")]
    named += [(f"{link.name}.{variable.field}", getattr(link, variable.field))
              for link in solution.links for variable in LINK_ARRAYS]
    return [name for name, values in named if not np.all(np.isfinite(np.asarray(values, dtype=float)))]


def _decoding_mismatch(problem: Problem, solution: Solution) -> float:
    """1 if the stored decoding orders are not those the rates imply, else 0."""
    if not solution.decoding:  # nothing stored (yet: a solve attaches the orders after verifying)
        return 0.0
    implied = {order.receiver: order for order in decoding_orders(problem, solution)}
    for stored in solution.decoding:
        again = implied.get(stored.receiver)
        same = again is not None and np.array_equal(stored.rank, again.rank, equal_nan=True) and (
            (stored.rho is None and again.rho is None)
            or (stored.rho is not None and again.rho is not None
                and np.allclose(stored.rho, again.rho, rtol=0.0, atol=1e-9, equal_nan=True)))
        if not same:
            return 1.0
    return 0.0


def _largest(values: Any) -> float:
    """The largest absolute value of ``values`` (NaN if any is)."""
    return float(np.max(np.abs(np.asarray(values, dtype=float)), initial=0.0))


def _time_of(solution: Solution, index: int, repeat: int) -> float:
    interval, sub = divmod(int(index), repeat)
    start, end = solution.time_s[interval], solution.time_s[interval + 1]
    return float(start + (sub + 0.5) / repeat * (end - start))


def _over(values: Any, limit: float, scale: float) -> float:
    if not np.isfinite(limit):
        return 0.0
    return float(np.max(np.asarray(values, dtype=float) - limit, initial=0.0)) / scale


def verified(solution: Solution, verification: Verification) -> Solution:
    """``solution`` carrying ``verification``; its status is ``failed`` unless it passed."""
    status = solution.status if verification.passed else "failed"
    return replace(solution, status=status, check=dict(verification.metrics), failures=verification.failures,
                   warnings=verification.warnings)
