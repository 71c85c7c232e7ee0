"""``radio.channel`` and ``radio.fading``: which model gives every link's gain, and the block fading
the links are planned against (docs/model.md, Channels).

``channel`` is told apart by its ``model`` (``free-space``, the default, or ``probabilistic-los``,
Al-Hourani et al., IEEE WCL 2014). Its union tags are the model names themselves: they appear in
pydantic's error locations, and :mod:`.messages` drops them from key paths.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from aerocomm_cli.core import units
from aerocomm_cli.core.channel import ENVIRONMENTS
from aerocomm_cli.scenario.fields import NonNegativeDecibels, Number, PositiveNumber, _Model, _quantity

FREE_SPACE = "free-space"
PROBABILISTIC_LOS = "probabilistic-los"
CHANNEL_MODELS = (FREE_SPACE, PROBABILISTIC_LOS)
"""The values of ``radio.channel.model``, the default first."""

MAX_RICIAN_K_DB = 40.0
"""The largest ``radio.fading.rician_k`` [dB]: at K = 10^4 the fading's 1e-4 quantile is 0.95 of
the mean, and beyond the fading is no fading at all."""
CarrierFrequency = _quantity(units.CARRIER_FREQUENCY, positive=True)
RicianK = _quantity(units.DECIBEL, maximum=MAX_RICIAN_K_DB)


class FreeSpaceChannel(_Model):
    """The paper's line-of-sight channel ``G / d^(2 alpha)``, with ``radio.path_loss_exponent``."""

    model: Literal["free-space"] = Field(FREE_SPACE, description="free-space: the gain G / d^(2 alpha), alpha the "
                                         "radio's path_loss_exponent")


class ProbabilisticLosChannel(_Model):
    """Al-Hourani, Kandeepan and Lardner (IEEE WCL 2014): free-space loss at the carrier frequency plus
    the mean of a LoS and an NLoS excess loss, weighted by the probability of a line of sight at the
    link's elevation angle theta, 1 / (1 + a exp(-b (theta - a))), theta in degrees."""

    model: Literal["probabilistic-los"] = Field(description="probabilistic-los: the mean loss of a line of sight "
                                                "or none, by the link's elevation angle")
    environment: Literal["suburban", "urban", "dense-urban", "highrise-urban"] | None = Field(
        None, description="the paper's fit of a, b, los_loss and nlos_loss (at 2 GHz): suburban (4.88, 0.43, "
        "0.1 dB, 21 dB), urban (9.61, 0.16, 1 dB, 20 dB), dense-urban (12.08, 0.11, 1.6 dB, 23 dB), "
        "highrise-urban (27.23, 0.08, 2.3 dB, 34 dB); or give all four numbers instead")
    a: PositiveNumber | None = Field(None, description="the S-curve's a [-] (with b, los_loss and nlos_loss, in "
                                     "place of environment)")
    b: PositiveNumber | None = Field(None, description="the S-curve's b [1/deg]")
    los_loss: NonNegativeDecibels | None = Field(None, description="eta_LoS, excess loss over free space with a "
                                                 "line of sight [dB]")
    nlos_loss: NonNegativeDecibels | None = Field(None, description="eta_NLoS, excess loss without one [dB]")
    carrier_frequency: CarrierFrequency = Field(description="the carrier f of the free-space loss "
                                                "20 log10(4 pi f d / c) [Hz], e.g. '2 GHz'")

    @model_validator(mode="after")
    def _environment_or_numbers(self) -> ProbabilisticLosChannel:
        numbers = {key: getattr(self, key) for key in ("a", "b", "los_loss", "nlos_loss")}
        given = [key for key, value in numbers.items() if value is not None]
        if self.environment is not None and given:
            raise ValueError(f"give environment or the four numbers a, b, los_loss and nlos_loss, not both "
                             f"(environment {self.environment} and {given[0]})")
        if self.environment is None and len(given) < 4:
            missing = [key for key in numbers if key not in given]
            raise ValueError(f"give environment ({', '.join(ENVIRONMENTS)}) or all four of a, b, los_loss and "
                             f"nlos_loss ({', '.join(missing)} missing)")
        return self

    def parameters(self) -> tuple[float, float, float, float]:
        """``(a, b, eta_LoS [dB], eta_NLoS [dB])``, from the environment or as given."""
        if self.environment is not None:
            return ENVIRONMENTS[self.environment]
        return (self.a, self.b, self.los_loss, self.nlos_loss)  # type: ignore[return-value]


def _channel_kind(value: Any) -> str | None:
    """The union tag of a channel: its model (``free-space`` when not given); None for no mapping."""
    if isinstance(value, (FreeSpaceChannel, ProbabilisticLosChannel)):
        return value.model
    if isinstance(value, dict):
        model = value.get("model", FREE_SPACE)
        return model if isinstance(model, str) else repr(model)
    return None


ChannelSpec = Annotated[
    Annotated[FreeSpaceChannel, Tag(FREE_SPACE)] | Annotated[ProbabilisticLosChannel, Tag(PROBABILISTIC_LOS)],
    Discriminator(_channel_kind),
]
"""``{model: free-space}`` or ``{model: probabilistic-los, ...}``."""

CHANNEL_TAG_MODELS = {FREE_SPACE: FreeSpaceChannel, PROBABILISTIC_LOS: ProbabilisticLosChannel}
"""Union tags of channel models -> their models (for error locations and unknown-key hints)."""


class Fading(_Model):
    """Block Rician fading: one draw per interval; every link is planned for the rate it carries with
    probability 1 - outage (its mean gain times the outage-quantile of the unit-mean Rician power)."""

    rician_k: RicianK = Field(description="the Rician factor K, power in the line of sight over the scattered "
                              "power, in dB (a bare number is dB too; -30 dB is all but Rayleigh) [dB]")
    outage: Number = Field(description="the probability in (0, 1) that a link carries less than it is planned "
                           "for, e.g. 0.01 [-]")

    @field_validator("outage")
    @classmethod
    def _probability(cls, outage: float) -> float:
        if not 0.0 < outage < 1.0:
            raise ValueError(f"expected an outage probability in (0, 1), got {outage:g}")
        return outage

    @property
    def rician_k_linear(self) -> float:
        """K as a power ratio [-]: ``10^(dB / 10)``."""
        return 10.0 ** (self.rician_k / 10.0)
