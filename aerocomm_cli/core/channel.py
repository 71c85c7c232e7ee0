"""Air-to-ground channel models beside free space, as pure functions.

* The probabilistic line-of-sight model of Al-Hourani, Kandeepan and Lardner, "Optimal LAP
  altitude for maximum coverage", IEEE Wireless Communications Letters 3(6), 2014: the mean path
  loss of a link seen from the ground at elevation angle ``theta`` is the free-space loss plus an
  excess loss that is ``eta_LoS`` with the probability ``P_LoS(theta)`` of a line of sight and
  ``eta_NLoS`` otherwise (:func:`probabilistic_los_gain`).
* Block Rician fading: the rate a link is planned for is the one it carries with probability
  ``1 - outage`` over the fading about its model gain, that gain times the ``outage``-quantile of
  the unit-mean Rician power (:func:`rician_outage_factor`); under the probabilistic LoS model the
  model gain is the mean over the line-of-sight state, so the guarantee is conditional on it.

Two unit traps, both of which an open-source implementation of this model fell into: the fit
``P_LoS(theta)`` takes ``theta`` in *degrees* (not radians), and the excess losses are dB, turned
into power ratios by ``10^(-dB / 10)`` (not ``/ 20``, nor natural logarithms).

Every function but :func:`rician_outage_factor` works on floats, numpy arrays and CasADi
expressions alike (:func:`aerocomm_cli.core.physics._backend`). Units are SI and stated.
"""

from __future__ import annotations

import math
from typing import Any

from aerocomm_cli.core.physics import _backend

SPEED_OF_LIGHT_MPS = 299_792_458.0
"""c [m/s] (exact, by the definition of the metre)."""

ENVIRONMENTS: dict[str, tuple[float, float, float, float]] = {
    "suburban": (4.88, 0.43, 0.1, 21.0),
    "urban": (9.61, 0.16, 1.0, 20.0),
    "dense-urban": (12.08, 0.11, 1.6, 23.0),
    "highrise-urban": (27.23, 0.08, 2.3, 34.0),
}
"""The environments of Al-Hourani, Kandeepan and Lardner (IEEE WCL 2014, Table I and the S-curve fit
of its Fig. 2), at 2 GHz: name -> ``(a, b, eta_LoS [dB], eta_NLoS [dB])``, ``a`` and ``b`` the
parameters of :func:`los_probability` (``theta`` in degrees)."""

_HORIZONTAL_FLOOR_M2 = 1e-18
"""Added to the squared horizontal distance [m^2] before its square root: directly overhead the
root's derivative is infinite, which CasADi's derivatives turn into NaN; 1e-18 m^2 moves the angle
of a link 1 m off the vertical by 1e-19 rad."""


def elevation_angle_deg(source_xyz: tuple[Any, Any, Any], receiver_xyz: tuple[Any, Any, Any]) -> Any:
    """Elevation angle of the line between a link's two ends above the horizontal [deg].

    ``theta = atan2(|dz|, sqrt(dx^2 + dy^2))`` in degrees, in ``[0, 90]``: the same whichever
    end is the source (the model sees the link from its lower end).

    Parameters
    ----------
    source_xyz, receiver_xyz
        ``(x, y, z)`` of the two ends [m], z the altitude (numbers, arrays or CasADi values).

    Returns
    -------
    ``theta`` [deg].
    """
    backend = _backend(*source_xyz, *receiver_xyz)
    dx, dy, dz = (s - r for s, r in zip(source_xyz, receiver_xyz, strict=True))
    horizontal_m = backend.sqrt(dx**2 + dy**2 + _HORIZONTAL_FLOOR_M2)
    atan2 = backend.arctan2 if backend.__name__ == "numpy" else backend.atan2
    return atan2(abs(dz), horizontal_m) * (180.0 / math.pi)


def los_probability(elevation_deg: Any, a: float, b: float) -> Any:
    """Probability of a line of sight at elevation ``theta``: ``1 / (1 + a exp(-b (theta - a)))`` [-].

    Parameters
    ----------
    elevation_deg
        ``theta`` [deg] (degrees: the fit's unit).
    a, b
        The environment's S-curve parameters [-] and [1/deg] (:data:`ENVIRONMENTS`).

    Returns
    -------
    ``P_LoS`` in (0, 1) [-].
    """
    backend = _backend(elevation_deg)
    return 1.0 / (1.0 + a * backend.exp(-b * (elevation_deg - a)))


def mean_excess_loss_dB(elevation_deg: Any, a: float, b: float, los_loss_dB: float, nlos_loss_dB: float) -> Any:
    """The mean excess loss over free space, ``eta_LoS P_LoS + eta_NLoS (1 - P_LoS)`` [dB]."""
    probability = los_probability(elevation_deg, a, b)
    return los_loss_dB * probability + nlos_loss_dB * (1.0 - probability)


def free_space_gain(squared_distance_m2: Any, antenna_gain: float, carrier_frequency_Hz: float) -> Any:
    """Friis' free-space gain ``G (c / (4 pi f d))^2`` [-] at carrier frequency ``f``.

    Parameters
    ----------
    squared_distance_m2
        ``d^2`` [m^2].
    antenna_gain
        Combined transmit and receive antenna gain ``G`` [-].
    carrier_frequency_Hz
        ``f`` [Hz].
    """
    wavelength_m = SPEED_OF_LIGHT_MPS / carrier_frequency_Hz
    return antenna_gain * (wavelength_m / (4.0 * math.pi)) ** 2 / squared_distance_m2


def probabilistic_los_gain(squared_distance_m2: Any, elevation_deg: Any, antenna_gain: float,
                           carrier_frequency_Hz: float, a: float, b: float, los_loss_dB: float,
                           nlos_loss_dB: float) -> Any:
    """Mean channel gain of the probabilistic line-of-sight model (Al-Hourani et al., IEEE WCL 2014).

    The mean path loss is ``20 log10(4 pi f d / c) + eta_LoS P_LoS + eta_NLoS (1 - P_LoS)`` [dB],
    so the gain is::

        G (c / (4 pi f d))^2 10^(-(eta_LoS P_LoS + eta_NLoS (1 - P_LoS)) / 10)

    Parameters
    ----------
    squared_distance_m2
        ``d^2`` between the link's ends [m^2].
    elevation_deg
        ``theta`` [deg] (:func:`elevation_angle_deg`).
    antenna_gain
        ``G`` [-].
    carrier_frequency_Hz
        ``f`` [Hz].
    a, b
        :func:`los_probability`'s parameters.
    los_loss_dB, nlos_loss_dB
        ``eta_LoS`` and ``eta_NLoS``, the excess losses over free space [dB].

    Returns
    -------
    Gain [-] (received power per transmitted power).
    """
    excess_dB = mean_excess_loss_dB(elevation_deg, a, b, los_loss_dB, nlos_loss_dB)
    return free_space_gain(squared_distance_m2, antenna_gain, carrier_frequency_Hz) * 10.0 ** (-excess_dB / 10.0)


def rician_outage_factor(rician_k: float, outage: float) -> float:
    """The ``outage``-quantile of the unit-mean Rician power ``|h|^2`` [-]: the fraction of its mean gain
    a link under block Rician fading reaches with probability ``1 - outage``.

    With ``h = sqrt(K / (K + 1)) + sqrt(1 / (K + 1)) w``, ``w`` circular complex normal of unit
    power, ``2 (K + 1) |h|^2`` is noncentral chi-square with 2 degrees of freedom and
    noncentrality ``2 K``, so the quantile is ``ncx2.ppf(outage, 2, 2 K) / (2 (K + 1))``; for
    ``K = 0`` (Rayleigh, ``|h|^2`` exponential) it is ``-ln(1 - outage)``.

    Parameters
    ----------
    rician_k
        The Rician factor ``K >= 0``, linear (power in the line of sight over the scattered power) [-].
    outage
        The probability in (0, 1) that the link carries less than it is planned for [-].

    Returns
    -------
    The factor in (0, 1) for ``outage`` below the median [-].
    """
    if not 0.0 < outage < 1.0:
        raise ValueError(f"expected an outage probability in (0, 1), got {outage!r}")
    if not rician_k >= 0.0:
        raise ValueError(f"expected a Rician factor K >= 0, got {rician_k!r}")
    if rician_k == 0.0:
        return -math.log1p(-outage)
    from scipy.stats import ncx2  # here: scipy takes a fifth of a second to load, which --help must not pay

    return float(ncx2.ppf(outage, 2.0, 2.0 * rician_k)) / (2.0 * (rician_k + 1.0))
