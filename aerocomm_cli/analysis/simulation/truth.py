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
  ``(seed, run, 1)``), so the world is the same whatever the measurement noise;
* with a ``probabilistic-los`` channel, per link, its line of sight along the path of its moving
  end: LoS where a stationary unit Gauss-Markov sequence (correlation
  ``exp(-d / los_correlation_distance)``) lies below the ``P_LoS`` quantile of the standard normal,
  ``P_LoS`` that of the link's elevation there, so that each point is LoS with probability
  ``P_LoS``; the true excess loss is ``eta_LoS`` or ``eta_NLoS``, not their mean (stream
  ``(seed, run, 2)``);
* with ``radio.fading``, per link and interval, block Rician fading: one unit-mean power
  ``|h|^2`` with the scenario's K per K-th of the moving end's path (the interval of a node at
  cruise speed, the cell of the position-domain world), in place of the ``outage``-quantile the
  plan assumed (stream ``(seed, run, 3)``).

The new draws come from streams of their own, so a scenario without them has the worlds it had.
The true channel is the model's gain (or the scenario's radio map) corrected by these, as a chain
of :class:`~aerocomm_cli.core.gain_map.GainMap` per link, so every method solves it exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from aerocomm_cli.core import geometry
from aerocomm_cli.core.channel import elevation_angle_deg
from aerocomm_cli.core.gain_map import GainMap, ratio_to_db
from aerocomm_cli.model.channel import PROBABILISTIC_LOS
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.scenario.schema import Truth

_SHADOWING_POINTS_PER_CORRELATION = 20
"""Table points per correlation distance: the correlation between neighbours is exp(-1/20)."""
_MAX_SHADOWING_POINTS = 20_001
_SPEED_STEPS_PER_CORRELATION = 20
"""Steps of the speed error per correlation time (or per step of the world, if those are shorter)."""
_MEASUREMENT_STREAM = 1
"""The measurement noise is drawn from the generator seeded by ``(seed, run, this)``."""
_LOS_STREAM = 2
"""The line-of-sight states are drawn from the generator seeded by ``(seed, run, this)``."""
_FADING_STREAM = 3
"""The Rician fading is drawn from the generator seeded by ``(seed, run, this)``."""
_LOS_CELLS_PER_CORRELATION = 10
"""Cells of one line-of-sight state per correlation distance."""
_MAX_LOS_CELLS = 10_000
_BLOCK_EDGE_REL = 1e-6
"""A cell of a line-of-sight state or a fading block ends in its table this fraction of it before the next
begins: a step (linear across that sliver)."""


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
    under = {link: _channel_truth(problem, link, truth, seed, run, scenario_maps.get(link)) for link in problem.links}
    maps = []
    for link in problem.links:
        offset_dB = generator.normal(0.0, truth.gain_error.std) if truth.gain_error.std else 0.0
        exponent = (generator.normal(0.0, truth.path_loss_exponent_error.std)
                    if truth.path_loss_exponent_error.std else 0.0)
        distance_m, shadow_dB = _shadowing(generator, _moving_end_length_m(problem, link), truth.shadowing.std,
                                           truth.shadowing.correlation_distance)
        maps.append((link, GainMap(distance_m=distance_m, table_dB=shadow_dB, offset_dB=float(offset_dB),
                                   exponent_offset=float(exponent), under=under[link])))
    error = truth.speed_error
    step_s = min(error.correlation_time / _SPEED_STEPS_PER_CORRELATION, problem.horizon_s / problem.intervals)
    steps = math.ceil(problem.horizon_s / step_s) + 1  # up to T: every flight ends there
    speeds = {node.id: _gauss_markov(generator, steps, error.std, math.exp(-step_s / error.correlation_time))
              for node in problem.moving_nodes} if error.std else {}
    noise = np.random.default_rng([seed, run, _MEASUREMENT_STREAM])
    measurement = {link: noise.normal(0.0, measurement_noise_dB, problem.intervals)
                   for link in problem.links} if measurement_noise_dB else {}
    return Realization(run, tuple(maps), step_s, speeds, measurement)


def _channel_truth(problem: Problem, link: tuple[str, str], truth: Truth, seed: int, run: int,
                   under: GainMap | None) -> GainMap | None:
    """The channel models' truth of ``link`` over the scenario's map ``under``: its line of sight (a
    probabilistic-LoS channel) and its block fading (``radio.fading``); ``under`` itself without either.

    Each link's draws come from its own generator, seeded by ``(seed, run, stream, link index)``."""
    channel = problem.channel
    index = problem.links.index(link)
    if channel.model == PROBABILISTIC_LOS:
        los = np.random.default_rng([seed, run, _LOS_STREAM, index])
        distance_m, state_dB = _line_of_sight(los, problem, link, truth.los_correlation_distance)
        under = GainMap(distance_m=distance_m, table_dB=state_dB, under=under)
    if channel.faded:
        fading = np.random.default_rng([seed, run, _FADING_STREAM, index])
        distance_m, fading_dB = _rician_blocks(fading, _moving_end_length_m(problem, link), problem.intervals,
                                               channel.rician_k)
        # the plan's gain is the mean times the outage factor; the truth is the mean times the draw
        under = GainMap(distance_m=distance_m, table_dB=fading_dB, offset_dB=-float(ratio_to_db(channel.outage_factor)),
                        under=under)
    return under


def line_of_sight_positions(problem: Problem, link: tuple[str, str], along_m: np.ndarray
                            ) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """Where a link's two ends are when its moving end is ``along_m`` [m] along its whole path: the other end at
    its place, or, moving too, at the same fraction of its own path (as at cruise speeds) [m]."""
    source, receiver = link
    moving = source if not problem.node(source).static or problem.is_access_point(receiver) else receiver
    length_m = problem.node(moving).path_length_m
    fraction = along_m / length_m if length_m > 0 else 0.0 * along_m

    def where(end: str) -> tuple[np.ndarray, ...]:
        if problem.is_access_point(end):
            point = dict(problem.access_points)[end]
            return tuple(np.full_like(along_m, coordinate) for coordinate in point)
        node = problem.node(end)
        at_m = along_m if end == moving else fraction * node.path_length_m
        return tuple(np.asarray(coordinate, dtype=float) + 0.0 * along_m
                     for coordinate in geometry.points(node.path, at_m).T)

    return where(source), where(receiver)


def _line_of_sight(generator: np.random.Generator, problem: Problem, link: tuple[str, str], correlation_m: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Distances [m] along the link's moving end's path and the true excess loss there over the model's mean
    [dB]: ``mean - eta_LoS`` where the link has a line of sight, ``mean - eta_NLoS`` where not.

    The path is cut into cells of a tenth of the correlation distance (at most :data:`_MAX_LOS_CELLS`), each
    in one state, drawn with ``P_LoS`` at its middle; the mean is the model's at both ends of each cell, so that
    between them the table is the model's mean to second order and the state a step."""
    from scipy.signal import lfilter
    from scipy.special import ndtri

    length_m = _moving_end_length_m(problem, link)
    cells = 1 if length_m <= 0 else max(1, min(_MAX_LOS_CELLS, math.ceil(
        _LOS_CELLS_PER_CORRELATION * length_m / correlation_m)))
    cell_m = max(length_m, 1.0) / cells
    starts_m = cell_m * np.arange(cells)
    correlation = math.exp(-cell_m / correlation_m) if length_m > 0 else 1.0
    noise = generator.normal(0.0, 1.0, cells)
    noise[1:] *= math.sqrt(1.0 - correlation**2)  # the stationary Gauss-Markov sequence of _gauss_markov, by a filter
    process = lfilter([1.0], [1.0, -correlation], noise)
    channel = problem.channel

    def elevation_deg(along_m: np.ndarray) -> np.ndarray:
        return elevation_angle_deg(*line_of_sight_positions(problem, link, np.minimum(along_m, length_m)))

    line_of_sight = process < ndtri(channel.los_probability(elevation_deg(starts_m + 0.5 * cell_m)))
    state_dB = np.repeat(np.where(line_of_sight, channel.los_loss_dB, channel.nlos_loss_dB), 2)
    distance_m = np.stack((starts_m, starts_m + cell_m * (1.0 - _BLOCK_EDGE_REL)), axis=1).ravel()
    return distance_m, channel.mean_excess_loss_dB(elevation_deg(distance_m)) - state_dB


def _rician_blocks(generator: np.random.Generator, length_m: float, blocks: int, rician_k: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Distances [m] and block Rician fading [dB]: one unit-mean power ``|h|^2`` per ``length_m / blocks`` of
    path, constant over each block (one draw for the whole run on a link of two static ends)."""
    blocks = blocks if length_m > 0 else 1
    line = math.sqrt(rician_k / (rician_k + 1.0))
    scattered = generator.normal(0.0, math.sqrt(0.5 / (rician_k + 1.0)), (2, blocks))
    power_dB = ratio_to_db((line + scattered[0]) ** 2 + scattered[1] ** 2)
    block_m = max(length_m, 1.0) / blocks
    starts_m = block_m * np.arange(blocks)
    distance_m = np.stack((starts_m, starts_m + block_m * (1.0 - _BLOCK_EDGE_REL)), axis=1).ravel()
    return distance_m, np.repeat(power_dB, 2)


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
