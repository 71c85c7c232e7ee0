"""A node of a scenario: a UAV (a path, speed limits, an airframe's drag and thrust) or a static
node (a position), with its radio and data; quantities in SI (speeds [m/s], data [bit], power [W])."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Discriminator, Field, Tag, WithJsonSchema, model_validator

from aerocomm_cli.core import units
from aerocomm_cli.core.units import BITS_PER_MB, KMH_PER_MPS
from aerocomm_cli.scenario.fields import (
    Force,
    Length,
    NonNegativeData,
    NonNegativeInduced,
    NonNegativeParasitic,
    Point,
    PositiveArea,
    PositiveData,
    PositiveDensity,
    PositiveMass,
    PositiveNumber,
    PositivePower,
    PositiveSpeed,
    NonNegativeSpeed,
    SafeId,
    _Model,
    quantity_json_schema,
)
from aerocomm_cli.scenario.paths import PATH_TAG_MODELS, PathSpec


class DragCoefficients(_Model):
    """Drag Omega(v) = parasitic * v^2 + induced / v^2."""

    parasitic: NonNegativeParasitic = Field(description="C1 [kg/m]")
    induced: NonNegativeInduced = Field(description="C2 [kg m^3/s^4]")


class DragPhysical(_Model):
    """Drag from airframe parameters: C1 = rho C_D0 S / 2, C2 = 2 (m g)^2 / (pi e0 AR rho S)."""

    air_density: PositiveDensity = Field(description="rho [kg/m^3]")
    zero_lift_drag: PositiveNumber = Field(description="C_D0 [-]")
    wing_area: PositiveArea = Field(description="S [m^2]")
    oswald_efficiency: PositiveNumber = Field(description="e0 [-]")
    aspect_ratio: PositiveNumber = Field(description="AR [-]")


class RotorPower(_Model):
    """A rotary-wing aircraft's power in level flight (Zeng, Xu and Zhang, IEEE TWC 2019, eq. 12):
    ``P(V) = P0 (1 + 3 V^2/U_tip^2) + Pi (sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^(1/2) + d0 rho s A V^3/2``.
    The defaults are that paper's aircraft (its Table I), so ``rotor: {}`` is it."""

    profile_power: PositivePower = Field(79.86, description="P0, blade profile power in hover [W]")
    induced_power: PositivePower = Field(88.63, description="Pi, induced power in hover [W]")
    tip_speed: PositiveSpeed = Field(120.0, description="U_tip, rotor blade tip speed [m/s]")
    induced_velocity: PositiveSpeed = Field(4.03, description="v0, mean rotor induced velocity in hover [m/s]")
    fuselage_drag_ratio: PositiveNumber = Field(0.6, description="d0, fuselage drag ratio [-]")
    air_density: PositiveDensity = Field(1.225, description="rho [kg/m^3]")
    solidity: PositiveNumber = Field(0.05, description="s, rotor solidity [-]")
    disc_area: PositiveArea = Field(0.503, description="A, rotor disc area [m^2]")


CRUISE = "cruise"
"""``speed: cruise``: the one fixed speed that flies the node's path in the horizon."""


class SpeedRange(_Model):
    """Admissible speeds; ``min == max`` is a fixed speed."""

    min: NonNegativeSpeed = Field(description="lowest speed along the path [m/s]; 0 (hover) only for a rotary node")
    max: PositiveSpeed = Field(description="highest speed along the path [m/s]")

    @model_validator(mode="after")
    def _ordered(self) -> SpeedRange:
        if self.min > self.max:
            raise ValueError(
                f"expected speed.min <= speed.max, got {self.min * KMH_PER_MPS:g} km/h > {self.max * KMH_PER_MPS:g} km/h"
            )
        return self

    @property
    def fixed(self) -> bool:
        return self.min == self.max


def _speed_range(value: object) -> object:
    """A single value means a fixed speed; ``cruise`` the fixed speed that flies the path in the horizon."""
    if isinstance(value, dict) or value == CRUISE:
        return value
    fixed = units.SPEED.parse(value)
    if not fixed > 0:
        raise ValueError(f"expected {{min, max}}, a positive speed or cruise, got {value!r}")
    return {"min": fixed, "max": fixed}


def _drag_kind(value: object) -> str:
    """Which drag model a mapping describes (by its keys), or a model is (when serializing)."""
    if isinstance(value, DragPhysical) or (isinstance(value, dict) and not {"parasitic", "induced"} & set(value)):
        return "physical"
    return "coefficients"


Drag = Annotated[
    Annotated[DragCoefficients, Tag("coefficients")] | Annotated[DragPhysical, Tag("physical")],
    Discriminator(_drag_kind),
]


class ThrustRange(_Model):
    """Bounds on the propulsion force F = m dv/dt + Omega(v) [N]; bounded thrust is non-convex."""

    min: Force = Field(description="lowest propulsion force [N] (negative: braking)")
    max: Force = Field(description="highest propulsion force [N]")

    @model_validator(mode="after")
    def _ordered(self) -> ThrustRange:
        if self.min >= self.max:
            raise ValueError(f"expected thrust.min < thrust.max, got {self.min:g} N >= {self.max:g} N")
        return self


TAG_MODELS = {**PATH_TAG_MODELS, "coefficients": DragCoefficients, "physical": DragPhysical}
"""Every union tag in pydantic error locations -> the model it stands for."""

STATIC_NODE_KEYS = ("id", "position", "data", "max_power", "buffer")
"""The keys a static node has: ``node_defaults`` supplies only these to it."""

FLIGHT_KEYS = ("altitude", "lateral", "speed", "initial_speed", "final_speed", "path", "mass", "drag", "rotor", "thrust")
"""Keys of a flying node only."""


def _final_speed(value: object) -> object:
    if value in ("free", "initial"):
        return value
    speed = units.SPEED.parse(value)
    if not speed > 0:
        raise ValueError(f"expected free, initial or a positive speed, got {value!r}")
    return speed


FinalSpeed = Annotated[
    str | float, BeforeValidator(_final_speed),
    WithJsonSchema({"anyOf": [{"enum": ["free", "initial"]},
                              *quantity_json_schema(units.SPEED, positive=True)["anyOf"]],
                    "description": "free, initial, or a speed such as '65 km/h'"}),
]


class Node(_Model):
    """One node: a UAV (a path, speed limits, an airframe) or a static node (a position), its radio and data."""

    id: SafeId = Field(description="unique name, used in --set nodes.<id>.<key>")
    position: Point | None = Field(None, description="[x, y, z] [m]: a static node (ground sensor, mast)")
    altitude: Length | None = Field(None, description="z of an along-track path [m]")
    lateral: Length | None = Field(None, description="y of an along-track path [m]; default 0")
    speed: Annotated[SpeedRange | Literal["cruise"], BeforeValidator(_speed_range)] | None = Field(
        None, description="{min, max} along the path, a single value for a fixed speed [m/s], or cruise: the fixed "
        "speed that flies the path in the horizon"
    )
    initial_speed: NonNegativeSpeed | None = Field(None, description="v(0) [m/s]; default: midpoint of the range "
                                                   "(with speed cruise, the cruise speed)")
    final_speed: FinalSpeed = Field("free", description="v(T): free (the paper), initial (v(T) = v(0)), or a speed")
    path: PathSpec | None = Field(
        None, description="{start, end} along x, {from, to}, {waypoints} or {circle}; default: along x, symmetric "
        "about the (first) access point, horizon * initial_speed long")
    data: NonNegativeData = Field(description="D_n, data to offload [bit]")
    mass: PositiveMass | None = Field(None, description="m_n [kg] (flying nodes)")
    max_power: PositivePower = Field(description="P_max, summed over the node's links [W]")
    buffer: PositiveData = Field(description="M, buffer capacity [bit]")
    drag: Drag | None = Field(None, description="coefficients {parasitic, induced} or airframe parameters: a "
                              "fixed-wing node")
    rotor: RotorPower | None = Field(None, description="the rotor's power parameters: a rotary-wing node, which may "
                                     "hover (speed.min 0); {} is the reference aircraft")
    thrust: ThrustRange | None = Field(None, description="optional bounds on the propulsion force [N]")

    @model_validator(mode="after")
    def _consistent(self) -> Node:
        hover_start = self.initial_speed == 0 and self.rotor is None  # refused by the airframe check, by key
        if isinstance(self.speed, SpeedRange) and self.initial_speed is not None and not hover_start and not (
            self.speed.min * (1 - 1e-12) <= self.initial_speed <= self.speed.max * (1 + 1e-12)
        ):
            speeds_kmh = (self.initial_speed * KMH_PER_MPS, self.speed.min * KMH_PER_MPS, self.speed.max * KMH_PER_MPS)
            digits = units.distinct_significant_digits(*speeds_kmh, least=6)
            raise ValueError("initial_speed {:.{d}g} km/h is outside speed {:.{d}g}..{:.{d}g} km/h".format(
                *speeds_kmh, d=digits))
        if self.data > self.buffer:
            digits = units.distinct_significant_digits(self.data / BITS_PER_MB, self.buffer / BITS_PER_MB, least=6)
            raise ValueError(f"data {self.data / BITS_PER_MB:.{digits}g} MB exceeds buffer "
                             f"{self.buffer / BITS_PER_MB:.{digits}g} MB")
        return self

    @property
    def static(self) -> bool:
        return self.position is not None

    @property
    def start_speed(self) -> float | None:
        """v(0) [m/s]: ``initial_speed``, or the midpoint of the speed range (None for a cruise speed, which
        the path decides)."""
        if self.initial_speed is not None:
            return self.initial_speed
        if self.speed == CRUISE:
            return None
        return 0.5 * (self.speed.min + self.speed.max)  # type: ignore[union-attr]
