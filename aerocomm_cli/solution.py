"""Solutions: trajectories per node, energies, status and solver statistics.

Every method returns its decisions (speeds, powers, rates on a time grid); the
positions, buffers, thrust and energies are derived here, from those arrays and
the physics, never from the solver's internal variables. :func:`check` re-checks
the constraints the same way.

Grid convention
---------------
``time_s`` has K+1 points. Node arrays (``position_m``, ``speed_mps``,
``buffer_bits``) hold K+1 values; ``speed_mps[0]`` is the given initial speed
v(0) and interval k is flown at the constant speed ``speed_mps[k + 1]`` (without
thrust bounds a speed change costs only its kinetic energy, so the profile is
piecewise constant and positions integrate exactly). Interval arrays
(``power_W``, ``rate_bps``, ``thrust_N``) hold K values, constant on each interval.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from aerocomm_cli import physics
from aerocomm_cli.problem import NodeSpec, Problem

STATUSES = ("optimal", "infeasible", "failed")


@dataclass(frozen=True)
class SolverStats:
    """How a solution was computed.

    Attributes
    ----------
    solver : str
        The numerical engine (``ipopt``, ``bisection``).
    return_status : str
        The engine's own return code, verbatim.
    iterations : int
    build_time_s, solve_time_s : float
        Wall time to build the problem and to solve it [s].
    intervals : int
        Number of discretization intervals K.
    """

    solver: str
    return_status: str
    iterations: int
    build_time_s: float
    solve_time_s: float
    intervals: int


@dataclass(frozen=True)
class NodeTrajectory:
    """One node's optimal trajectory and energies (see the module's grid convention)."""

    id: str
    position_m: np.ndarray
    speed_mps: np.ndarray
    buffer_bits: np.ndarray
    power_W: np.ndarray
    rate_bps: np.ndarray
    thrust_N: np.ndarray
    data_bits: float
    delivered_bits: float
    transmit_J: float
    propulsion_J: float
    extra_propulsion_J: float
    """Propulsion above flying the same path at the one constant speed that fits the horizon [J]."""

    ARRAY_UNITS = {
        "position_m": ("m", "nodes"),
        "speed_mps": ("m/s", "nodes"),
        "buffer_bits": ("bit", "nodes"),
        "power_W": ("W", "intervals"),
        "rate_bps": ("bit/s", "intervals"),
        "thrust_N": ("N", "intervals"),
    }

    @property
    def total_J(self) -> float:
        return self.transmit_J + self.propulsion_J


@dataclass(frozen=True)
class Solution:
    """The result of one solve.

    Attributes
    ----------
    scenario : str
        Scenario name.
    status : str
        One of :data:`STATUSES`.
    method : str
        ``waterfill``, ``position`` or ``transcription``.
    certified_global : bool
        True when the method solved a convex formulation (or an exact one), so the
        optimum is global; False for a local optimum of a non-convex problem.
    time_s : numpy.ndarray
        K+1 grid points [s].
    nodes : tuple[NodeTrajectory, ...]
    stats : SolverStats
    check : dict
        Independent re-check of the constraints (see :func:`check`).
    """

    scenario: str
    status: str
    method: str
    certified_global: bool
    time_s: np.ndarray
    nodes: tuple[NodeTrajectory, ...]
    stats: SolverStats
    check: dict[str, float] = field(default_factory=dict)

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


def build_trajectory(
    problem: Problem, node: NodeSpec, time_s: np.ndarray, speed_mps: np.ndarray, power_W: np.ndarray, rate_bps: np.ndarray
) -> NodeTrajectory:
    """Derive a node's positions, buffer, thrust and energies from its decisions.

    Parameters
    ----------
    problem, node
        What was solved.
    time_s
        K+1 grid points [s].
    speed_mps
        K+1 speeds: v(0), then the speed of each interval [m/s].
    power_W, rate_bps
        K transmit powers [W] and rates to the AP [bit/s].
    """
    durations_s = np.diff(time_s)
    flown_mps = speed_mps[1:]
    position_m = node.path_start_m + node.direction * np.concatenate(([0.0], np.cumsum(flown_mps * durations_s)))
    buffer_bits = node.data_bits - np.concatenate(([0.0], np.cumsum(rate_bps * durations_s)))
    kinetic_step_J = physics.kinetic_energy_J(node.mass_kg, flown_mps) - physics.kinetic_energy_J(node.mass_kg, speed_mps[:-1])
    # Interval-average thrust whose work equals the interval's propulsion energy.
    thrust_N = node.drag_power_W(flown_mps) / flown_mps + kinetic_step_J / (flown_mps * durations_s)
    propulsion_J = float(np.sum(node.drag_power_W(flown_mps) * durations_s) + np.sum(kinetic_step_J))
    return NodeTrajectory(
        id=node.id,
        position_m=position_m,
        speed_mps=np.asarray(speed_mps, dtype=float),
        buffer_bits=buffer_bits,
        power_W=np.asarray(power_W, dtype=float),
        rate_bps=np.asarray(rate_bps, dtype=float),
        thrust_N=thrust_N,
        data_bits=node.data_bits,
        delivered_bits=float(np.sum(rate_bps * durations_s)),
        transmit_J=float(np.sum(power_W * durations_s)),
        propulsion_J=propulsion_J,
        extra_propulsion_J=propulsion_J - node.cruise_propulsion_J(problem.horizon_s),
    )


def check(problem: Problem, solution: Solution) -> dict[str, float]:
    """Re-check a solution against the constraints, independently of the solver.

    Rates are compared with the link capacity at each interval's midpoint position,
    integrated from the speeds.

    Returns
    -------
    dict
        ``rate_excess_rel``: largest rate above capacity, relative to the largest capacity;
        ``data_shortfall_rel``: largest (demand - delivered) / demand;
        ``bound_violation_rel``: largest relative violation of a power, speed or buffer bound;
        ``path_end_error_rel``: largest distance between a node's final and required
        position, relative to the path length;
        ``horizon_error_rel``: |end of the time grid - T| / T.
    """
    durations_s = np.diff(solution.time_s)
    rate_excess = shortfall = bound = path_error = 0.0
    for spec in problem.nodes:
        trajectory = solution.node(spec.id)
        midpoint_m = trajectory.position_m[:-1] + 0.5 * (trajectory.position_m[1:] - trajectory.position_m[:-1])
        capacity_bps = problem.rate_to_access_point_bps(spec, midpoint_m, trajectory.power_W)
        full_power_bps = float(np.max(problem.rate_to_access_point_bps(spec, midpoint_m, spec.max_power_W)))
        rate_excess = max(rate_excess, float(np.max(trajectory.rate_bps - capacity_bps, initial=0.0)) / full_power_bps)
        if spec.data_bits > 0:
            shortfall = max(shortfall, (spec.data_bits - trajectory.delivered_bits) / spec.data_bits)
        bound = max(
            bound,
            _excess_rel(-trajectory.power_W, 0.0, spec.max_power_W),
            _excess_rel(trajectory.power_W, spec.max_power_W, spec.max_power_W),
            _excess_rel(-trajectory.rate_bps, 0.0, full_power_bps),
            _excess_rel(-trajectory.speed_mps, -spec.speed_min_mps, spec.speed_min_mps),
            _excess_rel(trajectory.speed_mps, spec.speed_max_mps, spec.speed_max_mps),
            _excess_rel(-trajectory.buffer_bits, 0.0, spec.buffer_bits),
            _excess_rel(trajectory.buffer_bits, spec.buffer_bits, spec.buffer_bits),
        )
        path_error = max(path_error, float(abs(trajectory.position_m[-1] - spec.path_end_m)) / spec.path_length_m)
    return {
        "rate_excess_rel": rate_excess,
        "data_shortfall_rel": shortfall,
        "bound_violation_rel": bound,
        "path_end_error_rel": path_error,
        "horizon_error_rel": abs(float(solution.time_s[-1]) - problem.horizon_s) / problem.horizon_s,
        "min_interval_s": float(np.min(durations_s)),
    }


def _excess_rel(values: np.ndarray, limit: float, scale: float) -> float:
    return float(np.max(values - limit, initial=0.0)) / scale


def summary(solution: Solution) -> dict[str, Any]:
    """The ``summary.json`` mapping (DESIGN section 4), plus the re-check and extra propulsion."""
    from aerocomm_cli import __version__

    return {
        "scenario": solution.scenario,
        "status": solution.status,
        "method": solution.method,
        "certified_global": solution.certified_global,
        "energy_J": {"total": solution.total_J, "transmit": solution.transmit_J, "propulsion": solution.propulsion_J},
        "nodes": {
            node.id: {
                "transmit_J": node.transmit_J,
                "propulsion_J": node.propulsion_J,
                "extra_propulsion_J": node.extra_propulsion_J,
                "data_bits": node.data_bits,
                "delivered_bits": node.delivered_bits,
            }
            for node in solution.nodes
        },
        "solver": {f.name: getattr(solution.stats, f.name) for f in fields(solution.stats)},
        "check": dict(solution.check),
        "aerocomm_version": __version__,
    }
