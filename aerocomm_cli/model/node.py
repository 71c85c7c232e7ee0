"""A node in SI units (:class:`NodeSpec`): its path, speed range, load, radio and airframe, a fixed-wing
drag model or a :class:`Rotor`, and the propulsion power either spends."""

from __future__ import annotations

from dataclasses import astuple, dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from aerocomm_cli.core import geometry, physics


@dataclass(frozen=True)
class Rotor:
    """A rotary-wing aircraft's power model (:func:`aerocomm_cli.core.physics.rotary_power_W`).

    Attributes
    ----------
    profile_power_W, induced_power_W : float
        ``P0`` and ``Pi``, blade profile and induced power in hover [W].
    tip_speed_mps, induced_velocity_mps : float
        ``U_tip`` and ``v0`` [m/s].
    fuselage_drag_ratio, solidity : float
        ``d0`` and ``s`` [-].
    air_density_kgpm3 : float
        ``rho`` [kg/m^3].
    disc_area_m2 : float
        ``A`` [m^2].
    """

    profile_power_W: float
    induced_power_W: float
    tip_speed_mps: float
    induced_velocity_mps: float
    fuselage_drag_ratio: float
    air_density_kgpm3: float
    solidity: float
    disc_area_m2: float

    @property
    def parameters(self) -> dict[str, float]:
        """The keyword arguments of the physics functions."""
        return dict(zip(self.__dataclass_fields__, astuple(self), strict=True))

    @property
    def hover_power_W(self) -> float:
        """``P(0) = P0 + Pi`` [W]."""
        return self.profile_power_W + self.induced_power_W

    def power_W(self, speed_mps: Any) -> Any:
        """``P(V)`` [W] of flying at a constant ``speed_mps`` [m/s] (numpy or CasADi)."""
        return physics.rotary_power_W(speed_mps, **self.parameters)

    def hull_knot_mps(self, low_mps: float, high_mps: float) -> float:
        """Where the hull of ``P`` on ``[low, high]`` [m/s] leaves its chord from ``low`` (:func:`_hull_knot_mps`)."""
        return _hull_knot_mps(astuple(self), low_mps, high_mps)

    def max_range_speed_mps(self, low_mps: float, high_mps: float) -> float:
        """The speed in ``[low, high]`` [m/s] of least energy per metre ``P(V) / V``, where ``P = V P'``
        (:func:`physics.rotary_max_range_speed_mps`)."""
        return physics.rotary_max_range_speed_mps(low_mps, high_mps, **self.parameters)

    def least_power_W(self, mean_speed_mps: Any, low_mps: float, high_mps: float) -> Any:
        """The least power [W] that covers an interval at mean speed ``mean_speed_mps`` [m/s] with speeds in
        ``[low, high]``: the lower convex hull of ``P`` (:func:`physics.rotary_hull_power_W`)."""
        knot_mps = self.hull_knot_mps(low_mps, high_mps)
        return physics.rotary_hull_power_W(mean_speed_mps, low_mps, knot_mps, **self.parameters)


@lru_cache(maxsize=256)
def _hull_knot_mps(values: tuple[float, ...], low_mps: float, high_mps: float) -> float:
    """:func:`physics.rotary_hull_knot_mps` of a rotor's parameter values, computed once per range."""
    return physics.rotary_hull_knot_mps(low_mps, high_mps, **dict(zip(Rotor.__dataclass_fields__, values,
                                                                       strict=True)))


@dataclass(frozen=True)
class NodeSpec:
    """One node in SI units: a UAV flying its path, or a static node (ground sensor, mast).

    Attributes
    ----------
    id : str
    path : geometry.Path
        Where the node is after flying a distance ``s`` along it (:mod:`aerocomm_cli.core.geometry`);
        a :class:`~aerocomm_cli.core.geometry.Static` point for a static node.
    speed_min_mps, speed_max_mps, initial_speed_mps : float
        Speed bounds along the path and the given initial speed ``v(0)`` [m/s]; 0 for a static node.
    final_speed_mps : float or None
        ``v(T)`` [m/s] if the scenario fixes it, None if it is free (the paper's convention).
    data_bits, buffer_bits : float
        Initial load ``D_n`` and buffer capacity ``M`` [bit].
    mass_kg : float
        0 for a static node and a rotary one (its weight is in its induced power: no kinetic term).
    max_power_W : float
        Summed over the node's links [W].
    parasitic_drag : float
        ``C1`` [kg/m].
    induced_drag : float
        ``C2`` [kg m^3/s^4].
    thrust_min_N, thrust_max_N : float
        Bounds on the propulsion force [N]; infinite when the scenario sets none.
    rotor : Rotor or None
        A rotary-wing node's power model; None for a fixed-wing (drag) or static node.
    """

    id: str
    path: geometry.Path
    speed_min_mps: float
    speed_max_mps: float
    initial_speed_mps: float
    data_bits: float
    buffer_bits: float
    mass_kg: float
    max_power_W: float
    parasitic_drag: float
    induced_drag: float
    thrust_min_N: float = -np.inf
    thrust_max_N: float = np.inf
    final_speed_mps: float | None = None
    rotor: Rotor | None = None

    @property
    def static(self) -> bool:
        """True for a node that does not move: no speed, no propulsion."""
        return isinstance(self.path, geometry.Static)

    @property
    def thrust_bounded(self) -> bool:
        return bool(np.isfinite(self.thrust_min_N) or np.isfinite(self.thrust_max_N))

    @property
    def fixed_speed(self) -> bool:
        """True when the trajectory is given (a fixed speed, or a static node)."""
        return self.speed_min_mps == self.speed_max_mps

    @property
    def path_length_m(self) -> float:
        return self.path.length_m

    def longest_time_s(self, distance_m: Any) -> Any:
        """The longest ``distance_m`` [m] of path may take at the slowest speed [s]: unbounded (inf) for a
        rotary node that may hover."""
        if self.speed_min_mps > 0:
            return distance_m / self.speed_min_mps
        return np.full(np.shape(distance_m), np.inf) if np.ndim(distance_m) else np.inf

    def cell_midpoints_m(self, cells: int) -> np.ndarray:
        """Distances along the path [m] of the midpoints of ``cells`` equal cells (0 for a static node)."""
        return self.path_length_m * (np.arange(cells) + 0.5) / cells

    def coordinates(self, distance_m: Any) -> tuple[Any, Any, Any]:
        """``(x, y, z)`` [m] after flying ``distance_m`` [m] (numpy or CasADi)."""
        return self.path.coordinates(distance_m)

    def propulsion_power_W(self, mean_speed_mps: Any) -> Any:
        """The power [W] that flies an interval at mean speed ``mean_speed_mps`` [m/s] (numpy or CasADi),
        besides the change of kinetic energy; 0 when static.

        Fixed-wing: the drag power ``v Omega(v)`` (:func:`physics.drag_power_W`). Rotary-wing: at a fixed
        speed ``P(v)``; free to vary its speed, the least power of any speeds in the range with that
        mean, the convex hull of ``P`` (hover or the slowest speed for part of the interval, the hull's
        knot speed for the rest: :meth:`Rotor.least_power_W`).
        """
        if self.rotor is not None and not self.fixed_speed and not self.static:
            return self.rotor.least_power_W(mean_speed_mps, self.speed_min_mps, self.speed_max_mps)
        return self.constant_speed_power_W(mean_speed_mps)

    def constant_speed_power_W(self, speed_mps: Any) -> Any:
        """The power [W] of flying at ``speed_mps`` [m/s] throughout (numpy or CasADi), besides the change of
        kinetic energy: the drag power, or a rotor's ``P(v)``; 0 when static."""
        if self.static:
            return 0.0 * speed_mps
        if self.rotor is None:
            return physics.drag_power_W(speed_mps, self.parasitic_drag, self.induced_drag)
        return self.rotor.power_W(speed_mps)

    def interval_power_W(self, mean_speed_mps: Any) -> Any:
        """:meth:`propulsion_power_W` of each interval of a flight, ``mean_speed_mps`` one mean speed per
        interval [m/s] (a numpy or CasADi vector): a given ``final_speed`` is the last interval's speed,
        flown at that speed throughout, so a rotary node's last interval costs ``P(v(T))``, not the hull."""
        power_W = self.propulsion_power_W(mean_speed_mps)
        if self.rotor is None or self.final_speed_mps is None or self.fixed_speed:
            return power_W
        last_W = float(self.constant_speed_power_W(self.final_speed_mps))
        if isinstance(power_W, np.ndarray):
            power_W = power_W.copy()
            power_W[-1] = last_W
            return power_W
        import casadi

        return casadi.vertcat(power_W[0:power_W.shape[0] - 1], last_W)

    def propulsion_slope_W_per_mps(self, speed_mps: float) -> float:
        """``dP/dv`` [W/(m/s)] of :meth:`propulsion_power_W` at a constant ``speed_mps`` [m/s] > 0 (0 when static)."""
        if self.static:
            return 0.0
        if self.rotor is None:
            return float(3 * self.parasitic_drag * speed_mps**2 - self.induced_drag / speed_mps**2)
        return float(physics.rotary_power_slope_W_per_mps(speed_mps, **self.rotor.parameters))

    @property
    def hover_knot_mps(self) -> float | None:
        """A rotary node free to vary its speed: the speed above which it flies at one speed, below
        which it time-shares its slowest speed and this one [m/s] (:meth:`Rotor.hull_knot_mps`); else None."""
        if self.rotor is None or self.fixed_speed or self.static:
            return None
        return self.rotor.hull_knot_mps(self.speed_min_mps, self.speed_max_mps)

    def hover_share(self, mean_speed_mps: np.ndarray) -> np.ndarray:
        """The share of each interval [-] a rotary node free to vary its speed flies at its slowest speed
        (hovers, where that is 0) to fly the interval's mean speed ``mean_speed_mps`` [m/s] at the least
        power; it flies the rest at :attr:`hover_knot_mps`. Zero for every other node and above the knot."""
        mean_speed_mps = np.asarray(mean_speed_mps, dtype=float)
        knot_mps = self.hover_knot_mps
        if knot_mps is None or knot_mps <= self.speed_min_mps:
            return np.zeros_like(mean_speed_mps)
        return np.clip((knot_mps - mean_speed_mps) / (knot_mps - self.speed_min_mps), 0.0, 1.0)

    def interval_hover_share(self, mean_speed_mps: np.ndarray) -> np.ndarray:
        """:meth:`hover_share` of each interval of a flight (one mean speed per interval [m/s]): none in the
        last where a given ``final_speed`` flies it (:meth:`interval_power_W`)."""
        share = self.hover_share(mean_speed_mps)
        if self.rotor is not None and self.final_speed_mps is not None and share.size:
            share[-1] = 0.0
        return share

    def thrust_N(self, speed_mps: Any, previous_speed_mps: Any, duration_s: Any) -> Any:
        """The force whose work over an interval is its propulsion energy [N]: the force balance of a
        fixed-wing node (:func:`physics.thrust_N`), the propulsion power over the mean speed of a rotary
        one (0 in an interval it hovers throughout); 0 when static."""
        if self.static:
            return 0.0 * speed_mps
        if self.rotor is not None:  # no force does work in a whole interval of hover: 0 there
            speed_mps = np.asarray(speed_mps, dtype=float)
            power_W = np.asarray(self.propulsion_power_W(speed_mps), dtype=float)
            return np.divide(power_W, speed_mps, out=np.zeros_like(power_W), where=speed_mps > 0)
        return physics.thrust_N(speed_mps, previous_speed_mps, duration_s, self.mass_kg, self.parasitic_drag,
                                self.induced_drag)

    def cruise_speed_mps(self, horizon_s: float) -> float:
        """The one constant speed that flies the path in ``horizon_s`` [s] [m/s]; a fixed speed is this one."""
        return self.path_length_m / horizon_s

    def cruise_propulsion_J(self, horizon_s: float) -> float:
        """Propulsion energy of flying the whole path at cruise speed [J] (0 for a static node)."""
        return horizon_s * float(self.constant_speed_power_W(self.cruise_speed_mps(horizon_s)))


