"""The ``simulation`` section of a scenario (``aerocomm simulate``): how often the controller
re-plans, how the real world differs from the planning model (gain [dB], path-loss exponent [-],
shadowing [dB], speed [m/s], the line of sight of a probabilistic-LoS channel), and how the
controller estimates the gain from what it measures."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from aerocomm_cli.core import units
from aerocomm_cli.scenario.fields import (
    NonNegativeDecibels,
    NonNegativeNumber,
    NonNegativeSpeed,
    PositiveLength,
    PositiveTime,
    _Model,
    _quantity,
)

MAX_MEASUREMENT_NOISE_DB = 20.0
"""The largest ``simulation.measurement_noise`` [dB]: noise 100 times the gain it measures tells nothing."""
MeasurementNoise = _quantity(units.DECIBEL, non_negative=True, maximum=MAX_MEASUREMENT_NOISE_DB)


class GainError(_Model):
    """One gain offset per link and run, normal in dB."""

    std: NonNegativeDecibels = Field(0.0, description="standard deviation [dB]")


class ExponentError(_Model):
    """One path-loss exponent offset per link and run, normal."""

    std: NonNegativeNumber = Field(0.0, description="standard deviation of alpha [-]")


class Shadowing(_Model):
    """Log-normal shadowing, correlated along the path of each link's moving end."""

    std: NonNegativeDecibels = Field(0.0, description="standard deviation [dB]")
    correlation_distance: PositiveLength = Field(500.0, description="distance at which the correlation falls "
                                                 "to 1/e (exponential, Gudmundson) [m]")


class SpeedError(_Model):
    """The flown speed minus the commanded speed: a stationary Ornstein-Uhlenbeck process per node and run."""

    std: NonNegativeSpeed = Field(0.0, description="standard deviation [m/s]")
    correlation_time: PositiveTime = Field(30.0, description="time at which the correlation falls to 1/e [s]")


class Truth(_Model):
    """How the real world differs from the planning model (every error zero by default)."""

    gain_error: GainError = Field(GainError(), description="a constant offset per link and run")
    path_loss_exponent_error: ExponentError = Field(ExponentError(), description="an exponent offset per link and run")
    shadowing: Shadowing = Field(Shadowing(), description="spatially correlated log-normal shadowing")
    speed_error: SpeedError = Field(SpeedError(), description="flown minus commanded speed, before the flight is "
                                    "clipped to the node's speed range and to reaching its path's end at T (a fixed "
                                    "speed is the whole range: no effect)")
    los_correlation_distance: PositiveLength = Field(
        50.0, description="with radio.channel probabilistic-los: each link's line of sight is a state along the "
        "path, there with the probability P_LoS of the link's elevation, from a Gaussian process thresholded at "
        "P_LoS's quantile whose correlation falls to 1/e over this distance (docs/simulation.md) [m]")


class Simulation(_Model):
    """Closed-loop Monte Carlo: how often the controller re-plans, and how the world differs from its model."""

    replan_every: PositiveTime = Field(description="the controller re-solves the rest of the mission this often [s]")
    runs: int = Field(100, ge=1, le=100_000, description="Monte Carlo runs")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="seed of the realizations (run r uses seed and r)")
    truth: Truth = Field(Truth(), description="the real world's errors against the model")
    estimator: Literal["none", "measured-gain"] = Field(
        "measured-gain", description="none: plan on the model; measured-gain: after every interval, correct each "
        "link's model by the mean of the gain offsets [dB] measured on it so far (on the intervals it sent in, "
        "with measurement_noise), less margin times their spread")
    margin: NonNegativeNumber = Field(0.5, description="measured-gain plans this many standard deviations of the "
                                      "measured offsets below their mean: the shadowing ahead is unknown [-]")
    measurement_noise: MeasurementNoise = Field(
        1.0, description="standard deviation of the noise on each measured gain, per link and interval [dB]; "
        "a link that sent nothing in an interval is not measured in it")
