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
  marginal energy per bit, ``(sigma^2/eta + p) ln 2 / B``), relative to the total
  energy.

A solution passes when every bound holds, the energies and buffers in the file
are what its arrays imply, every face of every capacity region holds at the
solver's grid, and both discretization errors are below ``tolerance``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aerocomm_cli import physics
from aerocomm_cli.problem import ACCESS_POINT, Problem
from aerocomm_cli.solution import Solution, subset_masks

REFINEMENT = 10
"""Sub-intervals per solver interval in the fine grid."""

EXACT_TOLERANCE = 1e-6
"""Relative tolerance of checks the solver must meet up to its own accuracy."""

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
    durations = np.diff(solution.time_s)
    failures: list[str] = []
    metrics: dict[str, float] = {"refinement": float(refinement)}
    fraction = (np.arange(refinement) + 0.5) / refinement
    coarse_along, fine_along = {}, {}
    total_data = sum(node.data_bits for node in problem.nodes)
    # Buffers are compared against the data, or against what the band carries in the horizon
    # when there is (almost) none, so that solver round-off of a few bits never fails a check.
    data_scale = max(total_data, problem.bandwidth_Hz * problem.horizon_s)
    bound_violation = path_error = 0.0
    energy_mismatch = buffer_mismatch = 0.0
    delivered_to_ap = 0.0
    for spec in problem.nodes:
        node = solution.node(spec.id)
        flown = node.speed_mps[1:]
        ends = spec.path_start_m + spec.direction * np.concatenate(([0.0], np.cumsum(flown * durations)))
        coarse_along[spec.id] = ends[:-1] + spec.direction * flown * durations / 2
        fine_along[spec.id] = (ends[:-1, None] + spec.direction * (flown * durations)[:, None] * fraction).ravel()
        path_error = max(path_error, abs(ends[-1] - spec.path_end_m) / spec.path_length_m)
        outgoing = [link for link in solution.links if link.source == spec.id]
        incoming = [link for link in solution.links if link.receiver == spec.id]
        power = np.sum([link.power_W for link in outgoing], axis=0)
        net_bps = sum((link.rate_bps for link in incoming), np.zeros_like(durations)) - np.sum(
            [link.rate_bps for link in outgoing], axis=0)
        buffer = spec.data_bits + np.concatenate(([0.0], np.cumsum(net_bps * durations)))
        delivered_to_ap += float(sum(np.sum(link.rate_bps * durations) for link in outgoing
                                     if link.receiver == ACCESS_POINT))
        kinetic = physics.kinetic_energy_J(spec.mass_kg, flown) - physics.kinetic_energy_J(
            spec.mass_kg, node.speed_mps[:-1])
        propulsion = float(np.sum(spec.drag_power_W(flown) * durations) + np.sum(kinetic))
        transmit = float(np.sum(power * durations))
        thrust = spec.thrust_N(flown, node.speed_mps[:-1], durations)
        scale_J = max(abs(propulsion) + transmit, 1.0)
        energy_mismatch = max(energy_mismatch, abs(transmit - node.transmit_J) / scale_J,
                              abs(propulsion - node.propulsion_J) / scale_J)
        buffer_mismatch = max(buffer_mismatch, float(np.max(np.abs(buffer - node.buffer_bits))) / data_scale)
        bound_violation = max(
            bound_violation,
            _over(power, spec.max_power_W, spec.max_power_W),
            _over(-np.array([link.power_W for link in outgoing]), 0.0, spec.max_power_W),
            _over(-np.array([link.rate_bps for link in outgoing]), 0.0, problem.bandwidth_Hz),
            _over(node.speed_mps, spec.speed_max_mps, spec.speed_max_mps),
            _over(-node.speed_mps, -spec.speed_min_mps, spec.speed_min_mps),
            _over(buffer, spec.buffer_bits, spec.buffer_bits),
            _over(-buffer, 0.0, min(spec.buffer_bits, data_scale)),
            _over(thrust, spec.thrust_max_N, max(abs(spec.thrust_max_N), 1.0)),
            _over(-thrust, -spec.thrust_min_N, max(abs(spec.thrust_min_N), 1.0)),
        )
        if abs(buffer[-1]) > EXACT_TOLERANCE * data_scale:
            failures.append(f"buffer of {spec.id} not empty at T: {buffer[-1] / 8e6:.6g} MB left")
    metrics.update(bound_violation_rel=bound_violation, path_end_error_rel=path_error,
                   energy_mismatch_rel=energy_mismatch, buffer_mismatch_rel=buffer_mismatch,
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
            gains = np.array([problem.link_gain(problem.node(link.source), receiver, along[link.source],
                                                along.get(receiver, 0.0)) for link in links])
            snr = gains * np.array([np.repeat(link.power_W, repeat) for link in links]) / problem.noise_power_W
            rates = np.array([np.repeat(link.rate_bps, repeat) for link in links])
            bounds = physics.capacity_bps(masks @ snr, problem.bandwidth_Hz)
            sums = masks @ rates
            excess = sums - bounds
            worst = np.unravel_index(np.argmax(excess), excess.shape)
            value = float(excess[worst])
            face = "+".join(links[i].source for i in np.flatnonzero(masks[worst[0]]))
            where = f"rate {face} -> {receiver} at t = {_time_of(solution, worst[1], repeat):.4g} s"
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
                missing_bits += float(np.sum(lost_bps * fine_durations))
                marginal_J_per_bit = (problem.noise_power_W / gains + snr * problem.noise_power_W / gains) * (
                    np.log(2) / problem.bandwidth_Hz)
                extra_J += float(np.sum(lost_bps * fine_durations * marginal_J_per_bit))
    metrics.update(
        face_violation_bps=coarse_worst, face_violation_rel=coarse_worst / problem.bandwidth_Hz,
        fine_face_violation_bps=fine_worst, fine_face_violation_rel=fine_worst / problem.bandwidth_Hz,
        data_error_rel=missing_bits / total_data if total_data else 0.0,
        energy_error_rel=abs(extra_J) / max(solution.total_J, 1.0),
    )

    exact = {
        "bound_violation_rel": "a power, speed, buffer or thrust bound",
        "path_end_error_rel": "the path's end",
        "energy_mismatch_rel": "the stored energies (they differ from what the arrays imply)",
        "buffer_mismatch_rel": "the stored buffers (they differ from what the rates imply)",
        "horizon_error_rel": "the horizon",
        "data_shortfall_rel": "the data demand (less was delivered)",
    }
    for key, what in exact.items():
        if metrics[key] > EXACT_TOLERANCE:
            failures.append(f"{what}: {key} = {metrics[key]:.3g} > {EXACT_TOLERANCE:g}")
    if metrics["face_violation_rel"] > EXACT_TOLERANCE:
        failures.append(f"capacity region violated: {coarse_where} exceeds its bound by {coarse_worst:.4g} bit/s "
                        f"({metrics['face_violation_rel']:.3g} of B)")
    for key in ("data_error_rel", "energy_error_rel"):
        if metrics[key] > tolerance:
            failures.append(f"discretization error too large: {key} = {metrics[key]:.3g} > {tolerance:g} "
                            f"(worst at {fine_where}); refine the grid (solver.intervals or solver.refine)")
    return Verification(metrics, tuple(failures))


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
