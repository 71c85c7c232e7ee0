"""Points of the NLP methods (``transcription``, ``network``) in physical units: the initial guesses,
and a solution built from a point.

:class:`Decisions` is one point of the NLP (speeds, powers and rates per link); the guesses are
the cruise point (:func:`cruise_guess`), a solution's point (:func:`decisions_of`) and random speed
profiles (:func:`perturbed_guess`); :func:`to_solution` turns a point into a
:class:`~aerocomm_cli.model.solution.Solution`. The method is described in
:mod:`aerocomm_cli.methods.transcription`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.core.waterfill import optimal_powers_W
from aerocomm_cli.model import prices
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution


@dataclass
class Decisions:
    """One point of the NLP in physical units: the initial guess or a solution.

    Attributes
    ----------
    speeds_mps : dict
        Per node, K interval speeds [m/s].
    power_W, rate_bps : dict
        Per link (source, receiver), K values [W], [bit/s].
    load_scale : float
        Factor applied to every data load (1 unless maximizing it).
    data_price_J_per_bit : dict
        Of a solution: per node with links, dE/dD from the multiplier of its data constraint [J/bit].
    """

    speeds_mps: dict[str, np.ndarray]
    power_W: dict[tuple[str, str], np.ndarray]
    rate_bps: dict[tuple[str, str], np.ndarray]
    load_scale: float = 1.0
    data_price_J_per_bit: dict[str, float] | None = None


def to_solution(problem: Problem, decisions: Decisions, *, certified_global: bool, stats: SolverStats) -> Solution:
    """Turn NLP decisions into a :class:`Solution` (positions etc. re-derived there)."""
    K = problem.intervals
    speeds = {
        node.id: np.concatenate(([node.initial_speed_mps], decisions.speeds_mps[node.id])) for node in problem.nodes
    }
    return build_solution(
        problem, method="transcription", certified_global=certified_global,
        time_s=np.linspace(0.0, problem.horizon_s, K + 1), speeds_mps=speeds,
        link_power_W=decisions.power_W, link_rate_bps=decisions.rate_bps, stats=stats,
        # no multiplier for the horizon: the grid is in time (dt = T/K enters every constraint)
        prices=prices.summary(problem, prices.multipliers(problem, decisions.data_price_J_per_bit), None, "multipliers")
        if decisions.data_price_J_per_bit is not None else None,
    )


def cruise_guess(problem: Problem) -> Decisions:
    """Constant cruise speeds; each node water-fills its own data over its links to access points
    (over all its links if it has none), alone."""
    K = problem.intervals
    dt_s = problem.horizon_s / K
    speeds, power, rate = {}, {}, {}
    for node in problem.nodes:
        speeds[node.id] = np.full(K, node.cruise_speed_mps(problem.horizon_s))
        outgoing = problem.outgoing(node.id)
        for link in outgoing:
            power[link] = np.zeros(K)
            rate[link] = np.zeros(K)
        direct = [link for link in outgoing if problem.is_access_point(link[1])] or list(outgoing)
        if not direct:
            continue
        gain = midpoint_gains(problem, direct)
        powers, _, _ = optimal_powers_W(gain, dt_s, data_bits=node.data_bits, max_power_W=node.max_power_W,
                                        noise_power_W=problem.noise_power_W, bandwidth_Hz=problem.bandwidth_Hz)
        for link, link_power, link_gain in zip(direct, powers, gain, strict=True):
            power[link] = link_power
            rate[link] = physics.shannon_rate_bps(link_power, link_gain, problem.noise_power_W, problem.bandwidth_Hz)
    return Decisions(speeds, power, rate)


def decisions_of(problem: Problem, solution: Solution) -> Decisions:
    """A solution's decisions, as an initial guess for a problem of the same shape."""
    return Decisions(
        {node.id: node.speed_mps[1:].copy() for node in solution.nodes},
        {(link.source, link.receiver): link.power_W.copy() for link in solution.links},
        {(link.source, link.receiver): link.rate_bps.copy() for link in solution.links},
    )


def perturbed_guess(problem: Problem, base: Decisions, seed: int) -> Decisions:
    """``base`` with a smooth random speed profile per free node (deterministic in ``seed``)."""
    rng = np.random.default_rng(seed)
    phase = np.linspace(0.0, 1.0, problem.intervals)
    speeds = dict(base.speeds_mps)
    for node in problem.nodes:
        if node.fixed_speed:
            continue
        profile = 1.0 + sum(rng.uniform(-0.4, 0.4) * np.cos(np.pi * (h + 1) * phase) for h in range(3))
        cruise = node.cruise_speed_mps(problem.horizon_s)
        speeds[node.id] = np.clip(cruise * profile / profile.mean(), node.speed_min_mps, node.speed_max_mps)
    return replace(base, speeds_mps=speeds)
