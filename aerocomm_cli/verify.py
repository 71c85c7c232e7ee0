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

A solution passes when every bound holds, the energies and buffers in the file
are what its arrays imply, every face of every capacity region holds at the
solver's grid, and both discretization errors are below ``tolerance``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aerocomm_cli import geometry, physics
from aerocomm_cli.problem import Problem
from aerocomm_cli.solution import Solution, decoding_orders, subset_masks
from aerocomm_cli.units import BITS_PER_MB

REFINEMENT = 10
"""Sub-intervals per solver interval in the fine grid."""

EXACT_TOLERANCE = 1e-6
"""Relative tolerance of checks the solver must meet up to its own accuracy."""

_CELLS_PER_CHUNK = 2**21
"""Faces times instants evaluated at once: bounds the memory of 16-transmitter receivers."""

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

    @property
    def passed(self) -> bool:
        return not self.failures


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
    failures: list[str] = [f"non-finite values in {name}" for name in _non_finite(solution)]
    if failures:  # nothing below can be trusted
        return Verification({"refinement": float(refinement)}, tuple(failures))
    durations = np.diff(solution.time_s)
    metrics: dict[str, float] = {"refinement": float(refinement)}
    fraction = (np.arange(refinement) + 0.5) / refinement
    coarse_along, fine_along = {}, {}
    total_data = sum(node.data_bits for node in problem.nodes)
    # Buffers are compared against the data, or against what the band carries in the horizon
    # when there is (almost) none, so that solver round-off of a few bits never fails a check.
    data_scale = max(total_data, problem.bandwidth_Hz * problem.horizon_s)
    bound_violation, bound_where = 0.0, ""
    path_error = energy_mismatch = buffer_mismatch = derived_mismatch = 0.0
    spent_J = 0.0  # transmit energy and drag work: what the energy error is relative to
    delivered_to_ap = 0.0
    for spec in problem.nodes:
        node = solution.node(spec.id)
        flown = node.speed_mps[1:]
        # Distances flown, integrated from the speeds; positions from the path's own geometry.
        ends = np.concatenate(([0.0], np.cumsum(flown * durations)))
        coarse_along[spec.id] = ends[:-1] + flown * durations / 2
        fine_along[spec.id] = (ends[:-1, None] + (flown * durations)[:, None] * fraction).ravel()
        path_error = max(path_error, abs(ends[-1] - spec.path_length_m) / max(spec.path_length_m, 1.0))
        outgoing = [link for link in solution.links if link.source == spec.id]
        incoming = [link for link in solution.links if link.receiver == spec.id]
        power = sum((link.power_W for link in outgoing), np.zeros_like(durations))
        net_bps = sum((link.rate_bps for link in incoming), np.zeros_like(durations)) - sum(
            (link.rate_bps for link in outgoing), np.zeros_like(durations))
        buffer = spec.data_bits + np.concatenate(([0.0], np.cumsum(net_bps * durations)))
        delivered_bits = float(sum(np.sum(link.rate_bps * durations) for link in outgoing
                                   if problem.is_access_point(link.receiver)))
        relayed_bits = float(sum(np.sum(link.rate_bps * durations) for link in incoming))
        delivered_to_ap += delivered_bits
        kinetic = physics.kinetic_energy_J(spec.mass_kg, flown) - physics.kinetic_energy_J(
            spec.mass_kg, node.speed_mps[:-1])
        drag_work_J = float(np.sum(spec.drag_power_W(flown) * durations))
        propulsion = drag_work_J + float(np.sum(kinetic))
        transmit = float(np.sum(power * durations))
        spent_J += transmit + drag_work_J
        thrust = spec.thrust_N(flown, node.speed_mps[:-1], durations)
        derived_mismatch = max(
            derived_mismatch,
            float(np.max(np.abs(ends - node.distance_m))) / max(spec.path_length_m, 1.0),
            float(np.max(np.abs(geometry.points(spec.path, ends) - node.position_m))) / max(spec.path_length_m, 1.0),
            float(np.max(np.abs(thrust - node.thrust_N))) / max(float(np.max(np.abs(thrust))), 1.0),
            max(abs(delivered_bits - node.delivered_bits), abs(relayed_bits - node.relayed_bits),
                abs(spec.data_bits - node.data_bits)) / data_scale,
        )
        scale_J = max(abs(propulsion) + transmit, 1.0)
        energy_mismatch = max(energy_mismatch, abs(transmit - node.transmit_J) / scale_J,
                              abs(propulsion - node.propulsion_J) / scale_J)
        buffer_mismatch = max(buffer_mismatch, float(np.max(np.abs(buffer - node.buffer_bits))) / data_scale)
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
        if abs(buffer[-1]) > EXACT_TOLERANCE * data_scale:
            failures.append(f"buffer of {spec.id} not empty at T: {buffer[-1] / BITS_PER_MB:.6g} MB left")
    metrics.update(bound_violation_rel=bound_violation, path_end_error_rel=path_error,
                   energy_mismatch_rel=energy_mismatch, buffer_mismatch_rel=buffer_mismatch,
                   derived_mismatch_rel=max(derived_mismatch, _decoding_mismatch(problem, solution)),
                   horizon_error_rel=abs(float(solution.time_s[-1]) - problem.horizon_s) / problem.horizon_s,
                   data_shortfall_rel=(total_data - delivered_to_ap) / total_data if total_data else 0.0)

    coarse_worst = fine_worst = 0.0
    coarse_where = fine_where = ""
    missing_bits = extra_J = 0.0
    fine_durations = np.repeat(durations / refinement, refinement)
    for receiver in problem.receivers:
        links = [link for link in solution.links if link.receiver == receiver]
        if not links:
            continue
        masks = subset_masks(len(links))
        for along, label in ((coarse_along, "coarse"), (fine_along, "fine")):
            repeat = 1 if label == "coarse" else refinement
            gains_all = np.array([problem.link_gain(link.source, receiver, along[link.source],
                                                    along.get(receiver, 0.0)) + np.zeros_like(along[link.source])
                                  for link in links])
            columns = gains_all.shape[1]
            step = max(1, _CELLS_PER_CHUNK // len(masks))  # (faces x instants) arrays stay small
            for first in range(0, columns, step):
                instants = slice(first, min(first + step, columns))
                intervals = np.arange(columns)[instants] // repeat
                gains = gains_all[:, instants]
                snr = gains * np.array([link.power_W[intervals] for link in links]) / problem.noise_power_W
                rates = np.array([link.rate_bps[intervals] for link in links])
                bounds = physics.capacity_bps(masks @ snr, problem.bandwidth_Hz)
                sums = masks @ rates
                excess = sums - bounds
                worst = np.unravel_index(np.argmax(excess), excess.shape)
                value = float(excess[worst])
                face = "+".join(links[i].source for i in np.flatnonzero(masks[worst[0]]))
                where = f"rate {face} -> {receiver} at t = {_time_of(solution, first + worst[1], repeat):.4g} s"
                if label == "coarse" and value > coarse_worst:
                    coarse_worst, coarse_where = value, where
                if label == "fine":
                    if value > fine_worst:
                        fine_worst, fine_where = value, where
                    with np.errstate(divide="ignore", invalid="ignore"):
                        ratio = np.where(sums > 0, bounds / sums, np.inf)
                    # Each link adapts its rate by the tightest face it belongs to: the scaled
                    # vector lies in the region (every face S: sum lambda_l r_l <= lambda_S sum r_l).
                    carried = np.array([np.min(ratio[masks[:, i]], axis=0) for i in range(len(links))])
                    lost_bps = rates * (1.0 - np.where(np.isfinite(carried), carried, 1.0))
                    lost_bits = lost_bps * fine_durations[instants]
                    missing_bits += float(np.sum(lost_bits))
                    marginal_J_per_bit = (problem.noise_power_W / gains + snr * problem.noise_power_W / gains) * (
                        np.log(2) / problem.bandwidth_Hz)
                    extra_J += float(np.sum(lost_bits * marginal_J_per_bit))
    metrics.update(
        face_violation_bps=coarse_worst, face_violation_rel=coarse_worst / problem.bandwidth_Hz,
        fine_face_violation_bps=fine_worst, fine_face_violation_rel=fine_worst / problem.bandwidth_Hz,
        data_error_rel=missing_bits / total_data if total_data else 0.0,
        energy_error_rel=abs(extra_J) / max(spent_J, 1.0),
    )

    exact = {
        "bound_violation_rel": f"a bound ({bound_where or 'none'})",
        "path_end_error_rel": "the path's end",
        "energy_mismatch_rel": "the stored energies (they differ from what the arrays imply)",
        "buffer_mismatch_rel": "the stored buffers (they differ from what the rates imply)",
        "derived_mismatch_rel": "the stored positions, thrust, data amounts or decoding order (they differ from "
                                "what the speeds and rates imply)",
        "horizon_error_rel": "the horizon",
        "data_shortfall_rel": "the data demand (less was delivered)",
    }
    for key, what in exact.items():
        if not metrics[key] <= EXACT_TOLERANCE:  # NaN fails too
            failures.append(f"{what}: {key} = {metrics[key]:.3g} > {EXACT_TOLERANCE:g}")
    if metrics["face_violation_rel"] > EXACT_TOLERANCE:
        failures.append(f"capacity region violated: {coarse_where} exceeds its bound by {coarse_worst:.4g} bit/s "
                        f"({metrics['face_violation_rel']:.3g} of B)")
    for key in ("data_error_rel", "energy_error_rel"):
        if not metrics[key] <= tolerance:
            failures.append(f"discretization error too large: {key} = {metrics[key]:.3g} > {tolerance:g} "
                            f"(worst at {fine_where}); refine the grid (solver.intervals or solver.refine)")
    return Verification(metrics, tuple(failures))


def _non_finite(solution: Solution) -> list[str]:
    """Names of the stored arrays and amounts that hold NaN or infinity."""
    named = [("time", solution.time_s)]
    for node in solution.nodes:
        named += [(f"{node.id}.{name}", getattr(node, name)) for name in node.ARRAY_UNITS]
        named += [(f"{node.id}.{name}", getattr(node, name))
                  for name in ("data_bits", "delivered_bits", "relayed_bits", "transmit_J", "propulsion_J")]
    named += [(f"{link.name}.{name}", getattr(link, name)) for link in solution.links for name in ("power_W", "rate_bps")]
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
    return replace(solution, status=status, check=dict(verification.metrics), failures=verification.failures)
