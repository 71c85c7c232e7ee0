"""Water-filling: the least transmit energy that delivers a node's data over channels that are given.

With the gains ``eta_ak`` of a node's bands ``a`` (one per access point) in its cells ``k`` fixed,
minimizing ``sum_k sum_a p_ak dt_k`` subject to ``sum_k dt_k sum_a B log2(1 + eta_ak p_ak / sigma^2) >= D``
and ``sum_a p_ak <= P_max`` is solved by ``p_ak = max(0, min(w, L_k) - sigma^2/eta_ak)``: one water
level ``w`` [W] for every band and cell, capped in each cell at the level ``L_k`` at which its powers
sum to ``P_max`` (:func:`full_power_levels_W`). The delivered data grows monotonically with ``w``,
so ``w`` is found by bisection (:func:`optimal_powers_W`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from aerocomm_cli.core import physics

_RELATIVE_TOLERANCE = 1e-12
"""The bisection stops where the bracket of the water level is this share of its upper end [-]."""
_MAX_BISECTIONS = 200


def full_power_levels_W(noise_over_gain_W: np.ndarray, max_power_W: float) -> np.ndarray:
    """Per cell, the water level at which the powers over its bands sum to ``max_power_W``.

    Parameters
    ----------
    noise_over_gain_W
        ``sigma^2 / eta`` of each band (row) in each cell (column), A x K [W].
    max_power_W
        The node's power limit, summed over its bands [W].

    Returns
    -------
    Levels ``L_k`` [W] with ``sum_a max(0, L_k - sigma^2/eta_ak) = P_max`` (K values).
    """
    floors = np.sort(noise_over_gain_W, axis=0)
    bands = np.arange(1, len(floors) + 1)[:, None]
    candidates = (max_power_W + np.cumsum(floors, axis=0)) / bands  # the level if the j best bands are used
    next_floor = np.vstack((floors[1:], np.full((1, floors.shape[1]), np.inf)))
    fits = (candidates > floors) & (candidates <= next_floor)
    return candidates[np.argmax(fits, axis=0), np.arange(floors.shape[1])]


def band_powers_W(level_W: Any, noise_over_gain_W: np.ndarray, max_power_W: float) -> np.ndarray:
    """Water-filling over a node's bands in each cell, capped at ``max_power_W`` in all.

    ``p_ak = max(0, min(level, L_k) - sigma^2/eta_ak)`` with ``L_k`` the full-power level of
    cell k (:func:`full_power_levels_W`); with one band this is ``clip(level - sigma^2/eta, 0, P_max)``.

    Parameters
    ----------
    level_W
        The water level [W], a scalar or one per cell (``inf``: full power).
    noise_over_gain_W
        A x K [W], as in :func:`full_power_levels_W`.
    max_power_W
        The node's power limit, summed over its bands [W].

    Returns
    -------
    Powers, A x K [W].
    """
    level = np.minimum(level_W, full_power_levels_W(noise_over_gain_W, max_power_W))
    return np.maximum(level - noise_over_gain_W, 0.0)


def optimal_powers_W(gain: np.ndarray, duration_s: Any, *, data_bits: float, max_power_W: float,
                     noise_power_W: float, bandwidth_Hz: float) -> tuple[np.ndarray, float, int]:
    """The least-energy powers that deliver ``data_bits``: the water level found by bisection.

    Parameters
    ----------
    gain
        Channel gain ``eta_k`` in each interval [-]; A x K for a node with links to A access
        points (each its own band), where the power of each interval splits over them.
    duration_s
        Length of each interval [s] (a scalar or K values).
    data_bits
        The data to deliver ``D`` [bit].
    max_power_W
        The node's power limit ``P_max``, summed over its bands [W].
    noise_power_W, bandwidth_Hz
        ``sigma^2`` [W] and ``B`` [Hz] of every band.

    Returns
    -------
    powers_W, level_W, bisections
        Powers per interval [W] (the shape of ``gain``), the water level ``w`` [W] and the
        number of bisection steps. If even full power cannot deliver the data, full power
        everywhere (and the lowest level that gives it).
    """
    gains = np.atleast_2d(gain)
    noise_over_gain_W = noise_power_W / gains

    def bits_of(power_W: np.ndarray) -> float:
        rate_bps = physics.shannon_rate_bps(power_W, gains, noise_power_W, bandwidth_Hz)
        return float(np.sum(np.sum(rate_bps, axis=0) * duration_s))

    def powers(level_W: float) -> np.ndarray:
        return band_powers_W(level_W, noise_over_gain_W, max_power_W)

    shaped = (lambda p: p.reshape(np.shape(gain)))
    full_level_W = float(np.max(full_power_levels_W(noise_over_gain_W, max_power_W)))
    if data_bits <= 0:
        return shaped(np.zeros_like(gains)), 0.0, 0
    if bits_of(powers(np.inf)) <= data_bits:
        return shaped(powers(np.inf)), full_level_W, 0
    low_W, high_W = 0.0, full_level_W
    for bisections in range(1, _MAX_BISECTIONS + 1):
        level_W = 0.5 * (low_W + high_W)
        if bits_of(powers(level_W)) < data_bits:
            low_W = level_W
        else:
            high_W = level_W
        if high_W - low_W <= _RELATIVE_TOLERANCE * high_W:
            break
    return shaped(powers(high_W)), high_W, bisections
