"""The channel a problem's links share: the one function of a link's two ends that gives its gain.

:class:`Channel` is built from a scenario's ``radio`` (:func:`channel_of`) and held by the
:class:`~aerocomm_cli.model.problem.Problem`, whose ``link_gain`` calls :meth:`Channel.gain` for every
link (and applies a gain map on top where the link has one): every method, the verification,
``capacity``, ``compare`` and ``simulate`` see the same channel. docs/model.md, Channels, derives it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from aerocomm_cli.core import channel as formulas
from aerocomm_cli.core import geometry, physics

if TYPE_CHECKING:
    from aerocomm_cli.scenario import Radio

FREE_SPACE = "free-space"
PROBABILISTIC_LOS = "probabilistic-los"


@dataclass(frozen=True)
class Channel:
    """Every link's gain as a function of where its two ends are.

    Attributes
    ----------
    model : str
        ``free-space`` (the paper's ``G / d^(2 alpha)``) or ``probabilistic-los`` (Al-Hourani et al.,
        IEEE WCL 2014: :func:`aerocomm_cli.core.channel.probabilistic_los_gain`).
    antenna_gain : float
        ``G`` [-].
    path_loss_exponent : float or None
        ``alpha`` [-] (free space only).
    carrier_frequency_Hz : float or None
        ``f`` [Hz] (probabilistic LoS only).
    environment : str or None
        The environment the four numbers below are the fit of, None where they were given.
    los_a, los_b, los_loss_dB, nlos_loss_dB : float or None
        ``a`` [-], ``b`` [1/deg], ``eta_LoS`` and ``eta_NLoS`` [dB] (probabilistic LoS only).
    rician_k_dB : float or None
        The Rician factor of ``radio.fading`` [dB]; None without fading.
    outage : float or None
        The outage probability links are planned for [-]; None without fading.
    outage_factor : float
        The ``outage``-quantile of the unit-mean Rician power
        (:func:`aerocomm_cli.core.channel.rician_outage_factor`), which multiplies every gain; 1 without fading.
    """

    model: str = FREE_SPACE
    antenna_gain: float = 1.0
    path_loss_exponent: float | None = None
    carrier_frequency_Hz: float | None = None
    environment: str | None = None
    los_a: float | None = None
    los_b: float | None = None
    los_loss_dB: float | None = None
    nlos_loss_dB: float | None = None
    rician_k_dB: float | None = None
    outage: float | None = None
    outage_factor: float = 1.0

    @property
    def faded(self) -> bool:
        """True when the links are planned against block Rician fading."""
        return self.outage is not None

    @property
    def default(self) -> bool:
        """True for the paper's channel: free space without fading."""
        return self.model == FREE_SPACE and not self.faded

    @property
    def rician_k(self) -> float | None:
        """The Rician factor as a power ratio [-] (None without fading)."""
        return None if self.rician_k_dB is None else 10.0 ** (self.rician_k_dB / 10.0)

    def mean_gain(self, source_xyz: tuple[Any, Any, Any], receiver_xyz: tuple[Any, Any, Any]) -> Any:
        """The model's mean gain [-] between the two ends [m], before the outage factor (numpy or CasADi)."""
        squared = geometry.squared_distance_m2(source_xyz, receiver_xyz)
        if self.model == FREE_SPACE:
            return physics.channel_gain(squared, self.antenna_gain, self.path_loss_exponent)
        return formulas.probabilistic_los_gain(squared, formulas.elevation_angle_deg(source_xyz, receiver_xyz),
                                               self.antenna_gain, self.carrier_frequency_Hz, self.los_a, self.los_b,
                                               self.los_loss_dB, self.nlos_loss_dB)

    def gain(self, source_xyz: tuple[Any, Any, Any], receiver_xyz: tuple[Any, Any, Any]) -> Any:
        """The gain a link is planned with [-] between ends at ``source_xyz`` and ``receiver_xyz`` [m]:
        the mean gain, times the outage factor under fading (numpy or CasADi)."""
        gain = self.mean_gain(source_xyz, receiver_xyz)
        return gain * self.outage_factor if self.faded else gain

    def mean_excess_loss_dB(self, elevation_deg: Any) -> Any:
        """The probabilistic LoS model's mean excess loss over free space at ``elevation_deg`` [deg]:
        ``eta_LoS P_LoS + eta_NLoS (1 - P_LoS)`` [dB]."""
        return formulas.mean_excess_loss_dB(elevation_deg, self.los_a, self.los_b, self.los_loss_dB, self.nlos_loss_dB)

    def los_probability(self, elevation_deg: Any) -> Any:
        """``P_LoS`` at ``elevation_deg`` [deg] (probabilistic LoS only)."""
        return formulas.los_probability(elevation_deg, self.los_a, self.los_b)

    def label(self) -> str:
        """The channel in words, for figures: ``probabilistic LoS, urban, 2 GHz; Rician K 10 dB, 1% outage``."""
        if self.model == FREE_SPACE:
            text = f"free space, alpha {self.path_loss_exponent:g}"
        else:
            where = self.environment or (f"a {self.los_a:g}, b {self.los_b:g}, LoS {self.los_loss_dB:g} dB, "
                                         f"NLoS {self.nlos_loss_dB:g} dB")
            text = f"probabilistic LoS, {where}, {_frequency_text(self.carrier_frequency_Hz)}"
        if self.faded:
            text += f"; Rician K {self.rician_k_dB:g} dB, {self.outage * 100:g}% outage"
        return text


def _frequency_text(frequency_Hz: float) -> str:
    for unit, size in (("GHz", 1e9), ("MHz", 1e6), ("kHz", 1e3)):
        if frequency_Hz >= size:
            return f"{frequency_Hz / size:g} {unit}"
    return f"{frequency_Hz:g} Hz"


def channel_of(radio: Radio) -> Channel:
    """The :class:`Channel` of a scenario's ``radio`` section (the outage factor computed once, here)."""
    fading = radio.fading
    faded = {} if fading is None else {
        "rician_k_dB": fading.rician_k, "outage": fading.outage,
        "outage_factor": formulas.rician_outage_factor(fading.rician_k_linear, fading.outage)}
    spec = radio.channel
    if spec is None or spec.model == FREE_SPACE:
        return Channel(FREE_SPACE, radio.antenna_gain, radio.path_loss_exponent, **faded)
    a, b, los_dB, nlos_dB = spec.parameters()
    return Channel(PROBABILISTIC_LOS, radio.antenna_gain, carrier_frequency_Hz=spec.carrier_frequency,
                   environment=spec.environment, los_a=a, los_b=b, los_loss_dB=los_dB, nlos_loss_dB=nlos_dB, **faded)
