"""The real world of one Monte Carlo run: how its channel and its flown speeds differ from the model.

Every run draws, from a generator seeded by ``(seed, run)`` alone (so a run is the same
whichever process computes it):

* per link, a gain offset ``N(0, gain_error.std)`` [dB] and a path-loss exponent offset
  ``N(0, path_loss_exponent_error.std)`` [-];
* per link, log-normal shadowing along the path of the link's moving end: a stationary
  Gauss-Markov sequence with exponential correlation ``exp(-d / correlation_distance)``
  (Gudmundson's model), ``shadowing.std`` [dB];
* per moving node, the flown minus commanded speed: a stationary Ornstein-Uhlenbeck
  process with correlation ``exp(-t / correlation_time)``, ``speed_error.std`` [m/s];
* per link and step of the world, the noise of the controller's measurement of the link's
  gain: independent ``N(0, measurement_noise)`` [dB], from a stream of its own (seeded by
  ``(seed, run, 1)``), so the world is the same whatever the measurement noise.

The true channel is the model's gain (or the scenario's radio map) corrected by these, as
one :class:`~aerocomm_cli.core.gain_map.GainMap` per link, so every method solves it exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from aerocomm_cli.core.gain_map import GainMap
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.scenario.schema import Truth

_SHADOWING_POINTS_PER_CORRELATION = 20
"""Table points per correlation distance: the correlation between neighbours is exp(-1/20)."""
_MAX_SHADOWING_POINTS = 20_001
_SPEED_STEPS_PER_CORRELATION = 20
"""Steps of the speed error per correlation time (or per step of the world, if those are shorter)."""
_MEASUREMENT_STREAM = 1
"""The measurement noise is drawn from the generator seeded by ``(seed, run, this)``."""


@dataclass(frozen=True, eq=False)
class Realization:
    """One run's world.

    Attributes
    ----------
    run : int
    true_maps : tuple[tuple[tuple[str, str], GainMap], ...]
        Every link's true channel, as a map over the model's (or the scenario's radio map's).
    speed_step_s : float
        The speed error's time step [s]; it is constant over each step.
    speed_error_mps : dict[str, np.ndarray]
        Per moving node, the flown minus commanded speed on each step [m/s].
    measurement_noise_dB : dict[tuple[str, str], np.ndarray]
        Per link, the noise of its gain measurement on each step of the world [dB] (empty: none).
    """

    run: int
    true_maps: tuple[tuple[tuple[str, str], GainMap], ...]
    speed_step_s: float
    speed_error_mps: dict[str, np.ndarray]
    measurement_noise_dB: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)

    def speed_error(self, node_id: str, time_s: float) -> float:
        """The flown minus commanded speed of ``node_id`` at ``time_s`` [m/s] (0 for a static node)."""
        series = self.speed_error_mps.get(node_id)
        if series is None:
            return 0.0
        return float(series[min(int(time_s / self.speed_step_s), len(series) - 1)])

    def measurement_noise(self, link: tuple[str, str], step: int) -> float:
        """The noise of the measurement of ``link``'s gain on step ``step`` of the world [dB]."""
        series = self.measurement_noise_dB.get(link)
        return 0.0 if series is None else float(series[step])

    def true_problem(self, problem: Problem) -> Problem:
        """``problem`` with the true channel on every link."""
        return replace(problem, gain_maps=self.true_maps)


def draw(problem: Problem, truth: Truth, seed: int, run: int, measurement_noise_dB: float = 0.0) -> Realization:
    """The world of run ``run`` of a simulation seeded ``seed`` (see the module docstring), with
    measurements of the gains whose noise has the standard deviation ``measurement_noise_dB`` [dB]."""
    generator = np.random.default_rng([seed, run])
    scenario_maps = dict(problem.gain_maps)
    maps = []
    for link in problem.links:
        offset_dB = generator.normal(0.0, truth.gain_error.std) if truth.gain_error.std else 0.0
        exponent = (generator.normal(0.0, truth.path_loss_exponent_error.std)
                    if truth.path_loss_exponent_error.std else 0.0)
        distance_m, shadow_dB = _shadowing(generator, _moving_end_length_m(problem, link), truth.shadowing.std,
                                           truth.shadowing.correlation_distance)
        maps.append((link, GainMap(distance_m=distance_m, table_dB=shadow_dB, offset_dB=float(offset_dB),
                                   exponent_offset=float(exponent), under=scenario_maps.get(link))))
    error = truth.speed_error
    step_s = min(error.correlation_time / _SPEED_STEPS_PER_CORRELATION, problem.horizon_s / problem.intervals)
    steps = math.ceil(problem.horizon_s / step_s) + 1  # up to T: every flight ends there
    speeds = {node.id: _gauss_markov(generator, steps, error.std, math.exp(-step_s / error.correlation_time))
              for node in problem.moving_nodes} if error.std else {}
    noise = np.random.default_rng([seed, run, _MEASUREMENT_STREAM])
    measurement = {link: noise.normal(0.0, measurement_noise_dB, problem.intervals)
                   for link in problem.links} if measurement_noise_dB else {}
    return Realization(run, tuple(maps), step_s, speeds, measurement)


def _moving_end_length_m(problem: Problem, link: tuple[str, str]) -> float:
    """Length of the path a link's map runs along (its source's, or a moving receiver's) [m]."""
    source, receiver = link
    if not problem.node(source).static or problem.is_access_point(receiver):
        return problem.node(source).path_length_m
    return problem.node(receiver).path_length_m


def _shadowing(generator: np.random.Generator, length_m: float, std_dB: float, correlation_m: float
               ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Distances [m] and shadowing [dB] along a path of ``length_m``; a constant for a static link."""
    if not std_dB:
        return None, None
    if length_m <= 0:
        value = generator.normal(0.0, std_dB)
        return np.array([0.0, 1.0]), np.array([value, value])
    points = min(_MAX_SHADOWING_POINTS, math.ceil(_SHADOWING_POINTS_PER_CORRELATION * length_m / correlation_m) + 1)
    points = max(points, 2)
    distance_m = np.linspace(0.0, length_m, points)
    correlation = math.exp(-(distance_m[1] - distance_m[0]) / correlation_m)
    return distance_m, _gauss_markov(generator, points, std_dB, correlation)


def _gauss_markov(generator: np.random.Generator, count: int, std: float, correlation: float) -> np.ndarray:
    """A stationary first-order Gauss-Markov sequence: ``x_{i+1} = c x_i + sqrt(1 - c^2) w_i``, std ``std``."""
    noise = generator.normal(0.0, std, count)
    values = np.empty(count)
    values[0] = noise[0]
    innovation = math.sqrt(1.0 - correlation**2)
    for i in range(1, count):
        values[i] = correlation * values[i - 1] + innovation * noise[i]
    return values
