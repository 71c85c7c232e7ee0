"""The physical model of the paper, as pure functions.

Every function works on floats, numpy arrays and CasADi expressions alike, so
the same code builds the optimization problems and re-checks their answers.
Units are SI throughout and stated in each docstring.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy

STANDARD_GRAVITY_MPS2 = 9.80665
"""g [m/s^2], for the lift that induced drag supports."""


def _backend(*values: Any) -> ModuleType:
    """``casadi`` if any value is symbolic (MX, SX, DM), else ``numpy``.

    Told apart by the type's module, so that numeric callers never import casadi.
    """
    if any(type(value).__module__.startswith("casadi") for value in values):
        import casadi

        return casadi
    return numpy


def channel_gain(squared_distance: Any, antenna_gain: float, path_loss_exponent: float) -> Any:
    """Channel power gain ``eta = G / d^(2 alpha)`` of a line-of-sight link (paper eq. 1).

    Parameters
    ----------
    squared_distance
        ``d^2`` [m^2].
    antenna_gain
        Combined transmit and receive antenna gain ``G`` [-].
    path_loss_exponent
        ``alpha >= 1`` [-].

    Returns
    -------
    Gain ``eta`` [-] (received power per transmitted power).
    """
    return antenna_gain * squared_distance ** (-path_loss_exponent)


def capacity_bps(snr: Any, bandwidth_Hz: float) -> Any:
    """AWGN capacity ``B log2(1 + snr)`` of a received signal-to-noise ratio.

    Parameters
    ----------
    snr
        Received SNR [-]: ``eta p / sigma^2`` for one link, or its sum over a subset
        of a MAC's transmitters for that face of the capacity region.
    bandwidth_Hz
        Receiver band ``B`` [Hz].

    Returns
    -------
    Rate [bit/s].
    """
    return bandwidth_Hz / math.log(2) * _backend(snr).log1p(snr)


def shannon_rate_bps(power_W: Any, gain: Any, noise_power_W: float, bandwidth_Hz: float) -> Any:
    """Single-link capacity ``B log2(1 + eta p / sigma^2)`` (paper eq. 2).

    Parameters
    ----------
    power_W
        Transmit power ``p`` [W].
    gain
        Channel gain ``eta`` [-].
    noise_power_W
        Receiver noise power ``sigma^2`` [W].
    bandwidth_Hz
        Receiver band ``B`` [Hz].

    Returns
    -------
    Rate [bit/s].
    """
    return capacity_bps(gain * power_W / noise_power_W, bandwidth_Hz)


def bits_in_interval(duration_s: Any, energy_J: Any, gain: Any, noise_power_W: float, bandwidth_Hz: float) -> Any:
    """Bits sent in an interval at constant power, as a perspective function.

    ``duration * B log2(1 + eta * energy / (duration * sigma^2))``: jointly concave
    in (duration, energy), which makes the position-domain problem convex.

    Parameters
    ----------
    duration_s
        Length of the interval [s], strictly positive.
    energy_J
        Transmit energy spent in it [J].
    gain, noise_power_W, bandwidth_Hz
        As in :func:`shannon_rate_bps`.

    Returns
    -------
    Data [bit].
    """
    return duration_s * shannon_rate_bps(energy_J / duration_s, gain, noise_power_W, bandwidth_Hz)


def drag_force_N(speed_mps: Any, parasitic: float, induced: float) -> Any:
    """Resistive force ``Omega(v) = C1 v^2 + C2 / v^2`` (paper, Section V).

    Parameters
    ----------
    speed_mps
        Air speed ``v`` > 0 [m/s].
    parasitic
        ``C1`` [kg/m].
    induced
        ``C2`` [kg m^3/s^4] (= N m^2/s^2).

    Returns
    -------
    Force [N].
    """
    return parasitic * speed_mps**2 + induced / speed_mps**2


def thrust_N(speed_mps: Any, previous_speed_mps: Any, duration_s: Any, mass_kg: float, parasitic: float,
             induced: float) -> Any:
    """Thrust that changes the speed from ``previous_speed_mps`` to ``speed_mps`` over an interval.

    The force balance ``F = m dv/dt + Omega(v)`` discretized as
    ``F = Omega(v) + m (v^2 - v_prev^2) / (2 v dt)``, so that ``F v dt`` is the drag
    work plus the change of kinetic energy exactly.

    Parameters
    ----------
    speed_mps, previous_speed_mps
        Speed flown in the interval and at its start [m/s], ``speed_mps > 0``.
    duration_s
        Interval length ``dt`` [s].
    mass_kg
        ``m`` [kg].
    parasitic, induced
        ``C1`` [kg/m] and ``C2`` [kg m^3/s^4], as in :func:`drag_force_N`.

    Returns
    -------
    Force [N].
    """
    return drag_force_N(speed_mps, parasitic, induced) + mass_kg * (speed_mps**2 - previous_speed_mps**2) / (
        2 * speed_mps * duration_s)


def drag_power_W(speed_mps: Any, parasitic: float, induced: float) -> Any:
    """Power to overcome drag in level flight, ``v Omega(v)`` [W]; convex in ``v > 0``."""
    return speed_mps * drag_force_N(speed_mps, parasitic, induced)


def turning_flight_power_W(velocity_mps: tuple[Any, ...], acceleration_mps2: tuple[Any, ...], parasitic: float,
                           induced: float, mass_kg: float) -> Any:
    """Propulsion power of a fixed-wing aircraft with velocity ``v`` and acceleration ``a`` (Zeng and Zhang,
    "Energy-efficient UAV communication with trajectory optimization", IEEE TWC 2017, eq. 8)::

        P = C1 V^3 + (C2 / V) (1 + (|a|^2 - (a.v)^2 / V^2) / g^2) + m a.v,      V = |v|

    Lift balances the weight and the centripetal force ``|a_perp|``, so the induced drag grows with the
    square of the load factor ``n^2 = 1 + |a_perp|^2 / g^2``; ``m a.v`` is the rate of change of kinetic
    energy. On a straight path (``a`` along ``v``) it is :func:`drag_power_W` plus ``m a.v``.

    Parameters
    ----------
    velocity_mps, acceleration_mps2
        Components ``(x, y)`` or ``(x, y, z)`` of ``v`` [m/s] and ``a`` [m/s^2] (numpy or CasADi each).
    parasitic, induced
        ``C1`` [kg/m] and ``C2`` [kg m^3/s^4], as in :func:`drag_force_N`.
    mass_kg
        ``m`` [kg].

    Returns
    -------
    Power [W].
    """
    backend = _backend(*velocity_mps, *acceleration_mps2)
    squared_speed = sum(component**2 for component in velocity_mps)
    speed = backend.sqrt(squared_speed)
    along = sum(a * v for a, v in zip(acceleration_mps2, velocity_mps, strict=True))  # a.v [m^2/s^3]
    squared_acceleration = sum(component**2 for component in acceleration_mps2)
    lateral_squared = squared_acceleration - along**2 / squared_speed  # |a_perp|^2
    load_factor_squared = 1 + lateral_squared / STANDARD_GRAVITY_MPS2**2
    return parasitic * speed**3 + induced / speed * load_factor_squared + mass_kg * along


def drag_energy_per_metre_J(slowness_spm: Any, parasitic: float, induced: float) -> Any:
    """Drag work per metre flown, ``Omega(1/u) = C1/u^2 + C2 u^2``, in terms of slowness.

    Parameters
    ----------
    slowness_spm
        ``u = 1/v`` [s/m].

    Returns
    -------
    Energy per metre [J/m]; convex in ``u > 0``.
    """
    return parasitic / slowness_spm**2 + induced * slowness_spm**2


def kinetic_energy_J(mass_kg: float, speed_mps: Any) -> Any:
    """``m v^2 / 2`` [J]."""
    return 0.5 * mass_kg * speed_mps**2


def parasitic_drag_coefficient(air_density_kgpm3: float, zero_lift_drag: float, wing_area_m2: float) -> float:
    """``C1 = rho C_D0 S / 2`` [kg/m] (Zeng and Zhang's fixed-wing model)."""
    return air_density_kgpm3 * zero_lift_drag * wing_area_m2 / 2


def induced_drag_coefficient(
    mass_kg: float, air_density_kgpm3: float, wing_area_m2: float, oswald_efficiency: float, aspect_ratio: float
) -> float:
    """``C2 = 2 (m g)^2 / (pi e0 AR rho S)`` [kg m^3/s^4]: lift equals weight in level flight."""
    weight_N = mass_kg * STANDARD_GRAVITY_MPS2
    return 2 * weight_N**2 / (math.pi * oswald_efficiency * aspect_ratio * air_density_kgpm3 * wing_area_m2)


def rotary_power_W(speed_mps: Any, profile_power_W: float, induced_power_W: float, tip_speed_mps: float,
                   induced_velocity_mps: float, fuselage_drag_ratio: float, air_density_kgpm3: float,
                   solidity: float, disc_area_m2: float) -> Any:
    """Propulsion power of a rotary-wing aircraft in level flight at speed ``V`` (Zeng, Xu and Zhang,
    "Energy minimization for wireless communication with rotary-wing UAV", IEEE TWC 2019, eq. 12)::

        P(V) = P0 (1 + 3 V^2 / U_tip^2)                                 blade profile
             + Pi (sqrt(1 + V^4 / (4 v0^4)) - V^2 / (2 v0^2))^(1/2)     induced
             + d0 rho s A V^3 / 2                                       parasite (fuselage)

    The induced term is evaluated as ``(sqrt(1 + a^2) + a)^(-1/2)`` with ``a = V^2 / (2 v0^2)``, the
    same value without the cancellation of two large terms at high speed. ``P(0) = P0 + Pi`` is the
    hover power. ``P`` is not convex near hover (the induced term falls, then the others rise).

    Parameters
    ----------
    speed_mps
        ``V >= 0`` [m/s].
    profile_power_W, induced_power_W
        ``P0`` and ``Pi``, the blade profile and induced power in hover [W].
    tip_speed_mps
        Rotor blade tip speed ``U_tip`` [m/s].
    induced_velocity_mps
        Mean rotor induced velocity in hover ``v0`` [m/s].
    fuselage_drag_ratio
        ``d0`` [-].
    air_density_kgpm3
        ``rho`` [kg/m^3].
    solidity
        Rotor solidity ``s`` [-].
    disc_area_m2
        Rotor disc area ``A`` [m^2].

    Returns
    -------
    Power [W].
    """
    backend = _backend(speed_mps)
    ratio = speed_mps**2 / (2 * induced_velocity_mps**2)
    induced = induced_power_W / backend.sqrt(backend.sqrt(1 + ratio**2) + ratio)
    profile = profile_power_W * (1 + 3 * speed_mps**2 / tip_speed_mps**2)
    parasite = 0.5 * fuselage_drag_ratio * air_density_kgpm3 * solidity * disc_area_m2 * speed_mps**3
    return profile + induced + parasite


def rotary_power_slope_W_per_mps(speed_mps: Any, profile_power_W: float, induced_power_W: float,
                                 tip_speed_mps: float, induced_velocity_mps: float, fuselage_drag_ratio: float,
                                 air_density_kgpm3: float, solidity: float, disc_area_m2: float) -> Any:
    """``dP/dV`` [W/(m/s)] of :func:`rotary_power_W` (same parameters), in closed form.

    With ``a = V^2 / (2 v0^2)`` and ``w = sqrt(1 + a^2) + a`` the induced term is ``Pi w^(-1/2)``, and
    ``dw/dV = w V / (v0^2 sqrt(1 + a^2))``, so its slope is ``-Pi V / (2 v0^2 sqrt(1 + a^2) sqrt(w))``.
    """
    backend = _backend(speed_mps)
    ratio = speed_mps**2 / (2 * induced_velocity_mps**2)
    root = backend.sqrt(1 + ratio**2)
    induced = -induced_power_W * speed_mps / (2 * induced_velocity_mps**2 * root * backend.sqrt(root + ratio))
    profile = 6 * profile_power_W * speed_mps / tip_speed_mps**2
    parasite = 1.5 * fuselage_drag_ratio * air_density_kgpm3 * solidity * disc_area_m2 * speed_mps**2
    return profile + induced + parasite


def rotary_inflection_mps(low_mps: float, high_mps: float, **rotor: float) -> float:
    """Where ``P`` (:func:`rotary_power_W`) turns from concave to convex on ``[low, high]`` [m/s]: the
    minimum of its slope ``P'``, which falls while ``P`` is concave and rises once it is convex.

    ``P'' = 6 P0 / U_tip^2 + 3 d0 rho s A V + (Pi / v0^2) f''(V / v0)``, where the induced term's
    ``f''`` rises from -1/2 at hover to 0 near ``V = 1.075 v0`` and stays there: one inflection (or
    none, ``low``), so ``P'`` is unimodal and a golden-section search finds it (to ``1e-12`` of ``high``).
    """
    ratio = (math.sqrt(5) - 1) / 2
    left, right = float(low_mps), float(high_mps)
    while right - left > 1e-12 * max(high_mps, 1.0):
        inner_left, inner_right = right - ratio * (right - left), left + ratio * (right - left)
        if rotary_power_slope_W_per_mps(inner_left, **rotor) <= rotary_power_slope_W_per_mps(inner_right, **rotor):
            right = inner_right
        else:
            left = inner_left
    return 0.5 * (left + right)


def rotary_hull_knot_mps(low_mps: float, high_mps: float, **rotor: float) -> float:
    """Where the lower convex hull of the rotary power ``P`` on ``[low, high]`` meets ``P`` again [m/s].

    ``P`` (:func:`rotary_power_W`, parameters ``rotor``) is concave from hover up to its inflection
    (:func:`rotary_inflection_mps`) and convex beyond. Its lower convex hull on ``[low, high]`` is
    therefore the chord from ``(low, P(low))`` to the knot ``Vk``, where that chord is tangent to ``P``,
    and ``P`` itself beyond ``Vk``: ``Vk`` is the root of ``h(V) = P(V) - P(low) - P'(V) (V - low)``,
    positive up to the inflection and falling beyond it (``h' = -P'' (V - low)``), so the root is
    bracketed by the inflection and ``high``. ``Vk = low`` where ``P`` is convex on the whole range,
    ``Vk = high`` where the chord to ``high`` lies below ``P`` everywhere.
    """
    inflection_mps = rotary_inflection_mps(low_mps, high_mps, **rotor)
    if inflection_mps - low_mps <= 1e-6 * (high_mps - low_mps):  # convex on the range (to the search's precision)
        return float(low_mps)
    low_W = float(rotary_power_W(low_mps, **rotor))
    tangent_gap_W = float(rotary_power_W(high_mps, **rotor) - low_W
                          - rotary_power_slope_W_per_mps(high_mps, **rotor) * (high_mps - low_mps))
    if tangent_gap_W >= 0:
        return float(high_mps)
    return _rotary_tangent_point_mps(low_mps, low_W, inflection_mps, float(high_mps), rotor)


def _rotary_tangent_point_mps(from_mps: float, from_W: float, left_mps: float, right_mps: float,
                              rotor: dict[str, float]) -> float:
    """Where the tangent to ``P`` passes through ``(from_mps, from_W)``: the root of
    ``P(V) - from_W - P'(V) (V - from_mps)`` in ``[left, right]``, where it is ``>= 0`` at ``left`` and
    ``< 0`` at ``right`` [m/s], by bisection to ``1e-13`` of itself."""
    def gap(speed: float) -> float:
        return float(rotary_power_W(speed, **rotor) - from_W
                     - rotary_power_slope_W_per_mps(speed, **rotor) * (speed - from_mps))

    left, right = left_mps, right_mps
    for _ in range(200):
        middle = 0.5 * (left + right)
        if gap(middle) >= 0:
            left = middle
        else:
            right = middle
        if right - left <= 1e-13 * right:
            break
    return 0.5 * (left + right)


def rotary_hull_power_W(mean_speed_mps: Any, low_mps: float, knot_mps: float, **rotor: float) -> Any:
    """The least propulsion power [W] that covers a distance at mean speed ``V`` with speeds in ``[low, ...]``.

    Time-sharing two speeds in an interval (``low``, hover where ``low = 0``, for a share of its time,
    ``Vk`` for the rest) flies any mean speed between them at the power of the chord between them,
    which lies below ``P``. So the least power is the lower convex hull of ``P``
    (:func:`rotary_hull_knot_mps` gives ``Vk``): the chord below ``Vk``, ``P`` above.

    Parameters
    ----------
    mean_speed_mps
        Distance over duration, ``V`` in ``[low, high]`` [m/s] (numpy or CasADi).
    low_mps, knot_mps
        The slowest speed ``low`` and the knot ``Vk`` [m/s].
    rotor
        As in :func:`rotary_power_W`.

    Returns
    -------
    Power [W]; convex in ``V``, so ``tau P_hull(dq / tau)`` is convex in the duration ``tau``.
    """
    backend = _backend(mean_speed_mps)
    if knot_mps <= low_mps:
        return rotary_power_W(mean_speed_mps, **rotor)
    low_W = float(rotary_power_W(low_mps, **rotor))
    chord_slope = (float(rotary_power_W(knot_mps, **rotor)) - low_W) / (knot_mps - low_mps)
    chord = low_W + chord_slope * (mean_speed_mps - low_mps)
    curve = rotary_power_W(mean_speed_mps, **rotor)  # finite at every speed >= 0: no clamp (its slope would halve at Vk)
    if backend is numpy:
        return numpy.where(mean_speed_mps < knot_mps, chord, curve)
    return backend.if_else(mean_speed_mps < knot_mps, chord, curve)


def rotary_max_range_speed_mps(low_mps: float, high_mps: float, **rotor: float) -> float:
    """The maximum-range speed of a rotary-wing aircraft on ``[low, high]`` [m/s]: the speed of least
    energy per metre ``P(V) / V`` (:func:`rotary_power_W`, parameters ``rotor``).

    ``d(P/V)/dV = -g(V) / V^2`` with ``g(V) = P(V) - V P'(V)``, and ``g' = -V P''``: ``g`` starts at the
    hover power ``P(0) > 0``, rises while ``P`` is concave and falls once it is convex, so it crosses
    zero once, where ``P(V) = V P'(V)`` (the tangent to ``P`` through the origin). ``P/V`` falls below
    that speed and rises above it: the speed is that root, or ``high`` where ``P/V`` still falls there
    (``low`` where it already rises). Found by bisection to ``1e-13`` of itself.
    """
    def gap(speed: float) -> float:
        return float(rotary_power_W(speed, **rotor) - speed * rotary_power_slope_W_per_mps(speed, **rotor))

    if gap(high_mps) >= 0:
        return float(high_mps)
    if low_mps > 0 and gap(low_mps) <= 0:
        return float(low_mps)
    return _rotary_tangent_point_mps(0.0, 0.0, float(low_mps), float(high_mps), rotor)  # through the origin
