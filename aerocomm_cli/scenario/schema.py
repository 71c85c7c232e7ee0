"""The scenario schema: the pydantic models and their field types.

Every quantity is stored in SI (see :mod:`aerocomm_cli.core.units`), parsed from a
number or a string with units; unknown keys are errors.
"""

from __future__ import annotations

import copy
import re
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Tag,
    WithJsonSchema,
    field_validator,
    model_validator,
)
from pydantic.json_schema import SkipJsonSchema

from aerocomm_cli.core import units
from aerocomm_cli.core.units import BITS_PER_MB, KMH_PER_MPS

MAX_NODES = 64
"""Largest number of nodes a scenario may have: the size the methods and the verification are
built and tested for (a receiver's capacity region has 2^n - 1 faces for n transmitters; the
verification checks them exactly without enumerating them, :mod:`aerocomm_cli.core.polymatroid`)."""

ACCESS_POINT = "AP"
"""Receiver id of the access point; no node may take it."""

MAX_INTERVALS = 200_000
"""Largest number of discretization intervals a scenario may ask for."""


def _quantity(dimension: units.Dimension, *, positive: bool = False, non_negative: bool = False,
              maximum: float | None = None):
    """An annotated float field parsed from a number (SI) or a string with units; ``maximum``
    [SI] is the largest value accepted."""

    def parse(value: object) -> float:
        magnitude = dimension.parse(value)
        if positive and not magnitude > 0:
            raise ValueError(f"expected a positive {dimension.name}, got {value!r}")
        if non_negative and magnitude < 0:
            raise ValueError(f"expected a non-negative {dimension.name}, got {value!r}")
        if maximum is not None and magnitude > maximum:
            raise ValueError(f"expected a {dimension.name} of at most {maximum:g} {dimension.si_unit}, got {value!r}")
        return magnitude

    return Annotated[float, BeforeValidator(parse),
                     WithJsonSchema(quantity_json_schema(dimension, positive=positive, non_negative=non_negative,
                                                         maximum=maximum))]


def quantity_json_schema(dimension: units.Dimension, *, positive: bool = False,
                         non_negative: bool = False, maximum: float | None = None) -> dict[str, Any]:
    """The JSON Schema of a quantity: a number in SI, or a string that starts with a number
    and may name a unit (the unit's dimension is checked when the scenario is validated)."""
    number: dict[str, Any] = {"type": "number", "description": f"{dimension.name} in {dimension.si_unit}"}
    if positive:
        number["exclusiveMinimum"] = 0
    elif non_negative:
        number["minimum"] = 0
    if maximum is not None:
        number["maximum"] = maximum
    text = {"type": "string", "pattern": units._NUMBER_THEN_UNIT.pattern,
            "description": f"{dimension.name} with units, e.g. '{dimension.example}'"}
    return {
        "anyOf": [number, text],
        "description": f"{dimension.name}: a number in {dimension.si_unit} or a string with units, "
        f"e.g. '{dimension.example}'",
        "examples": [dimension.example],
    }


Length = _quantity(units.LENGTH)
PositiveTime = _quantity(units.TIME, positive=True)
PositiveSpeed = _quantity(units.SPEED, positive=True)
NonNegativeData = _quantity(units.DATA, non_negative=True)
PositiveData = _quantity(units.DATA, positive=True)
PositiveMass = _quantity(units.MASS, positive=True)
PositivePower = _quantity(units.POWER, positive=True)
PositiveFrequency = _quantity(units.FREQUENCY, positive=True)
PositiveDensity = _quantity(units.DENSITY, positive=True)
PositiveArea = _quantity(units.AREA, positive=True)
NonNegativeParasitic = _quantity(units.PARASITIC_DRAG, non_negative=True)
NonNegativeInduced = _quantity(units.INDUCED_DRAG, non_negative=True)
Force = _quantity(units.FORCE)
PositiveNumber = _quantity(units.DIMENSIONLESS, positive=True)
Number = _quantity(units.DIMENSIONLESS)


PositiveLength = _quantity(units.LENGTH, positive=True)
Angle = _quantity(units.ANGLE)
NonNegativeDecibels = _quantity(units.DECIBEL, non_negative=True)
MAX_MEASUREMENT_NOISE_DB = 20.0
"""The largest ``simulation.measurement_noise`` [dB]: noise 100 times the gain it measures tells nothing."""
MeasurementNoise = _quantity(units.DECIBEL, non_negative=True, maximum=MAX_MEASUREMENT_NOISE_DB)
NonNegativeSpeed = _quantity(units.SPEED, non_negative=True)
NonNegativeNumber = _quantity(units.DIMENSIONLESS, non_negative=True)

_MEMORY_EXPECTED = "expected a memory size (a number of bytes or a string like '4 GB')"


def _memory_bytes(value: object) -> float:
    """A memory size [byte]: a number is bytes; a string with units is a data amount (``"4 GB"``,
    ``"500 MB"``, ``"8 GiB"``), converted to bytes."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"{_MEMORY_EXPECTED}, got {value!r}")
    try:
        magnitude = units.DATA.parse(value)
    except ValueError as error:  # the data amount's message, in the words of a memory size
        got = f"got {value!r}"
        detail = str(error).split(got, 1)[1] if got in str(error) else ""
        raise ValueError(f"{_MEMORY_EXPECTED}, {got}{detail}") from None
    split = units.split_number_unit(value) if isinstance(value, str) else None
    size_bytes = magnitude / 8 if split is not None and split[1] else magnitude
    if not size_bytes > 0:
        raise ValueError(f"expected a positive memory size, got {value!r}")
    return size_bytes


MemorySize = Annotated[float, BeforeValidator(_memory_bytes), WithJsonSchema({
    "anyOf": [{"type": "number", "exclusiveMinimum": 0, "description": "memory size in bytes"},
              {"type": "string", "pattern": units._NUMBER_THEN_UNIT.pattern,
               "description": "memory size with units, e.g. '4 GB'"}],
    "description": "memory size: a number of bytes or a string with units, e.g. '4 GB'",
    "examples": ["4 GB"],
})]
"""A memory size [byte] (:func:`_memory_bytes`)."""

_SAFE_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")


def _id_text(value: object) -> object:
    """``id: 1`` means the name 1; anything but letters, digits, '_' and '-' is refused."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = str(value)
    if isinstance(value, str) and not _SAFE_ID.fullmatch(value):
        raise ValueError(f"expected at most 64 letters, digits, '_' or '-' (an id names files, HDF5 groups and "
                         f"--set paths), got {value!r}")
    return value


ID_JSON_SCHEMA: dict[str, Any] = {
    "anyOf": [{"type": "string", "pattern": "^[A-Za-z0-9_-]{1,64}$"}, {"type": "integer"}],
    "description": "an id: at most 64 letters, digits, '_' or '-' (a number is its text)",
}
"""The JSON Schema of an id (:data:`SafeId`)."""

SafeId = Annotated[str, BeforeValidator(_id_text), WithJsonSchema(ID_JSON_SCHEMA)]
"""A node or access point id."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Radio(_Model):
    """Receiver noise, band and path loss, shared by every link."""

    noise_power: PositivePower = Field(description="receiver noise power sigma^2 [W]")
    bandwidth: PositiveFrequency = Field(description="band B of each receiver [Hz]")
    antenna_gain: PositiveNumber = Field(1.0, description="combined antenna gain G [-]")
    path_loss_exponent: Number = Field(description="alpha >= 1; the gain falls as d^(-2 alpha) [-]")
    gain_map: str | None = Field(None, min_length=1, description=(
        "a CSV or HDF5 file (relative to the scenario file) of gains or dB corrections along a path or on an "
        "x-y grid, per link or for every link, in place of the model's gain where it applies"))

    @field_validator("path_loss_exponent")
    @classmethod
    def _alpha_at_least_one(cls, alpha: float) -> float:
        if alpha < 1:
            raise ValueError(f"expected a path loss exponent alpha >= 1, got {alpha:g}")
        return alpha


Point = tuple[Length, Length, Length]
"""``[x, y, z]`` [m], z the altitude."""


class AccessPoint(_Model):
    """The one-access-point form: its position; its id is ``AP``."""

    position: Point = Field((0.0, 0.0, 0.0), description="[x, y, z] [m] (along-track, lateral, altitude)")


class NamedAccessPoint(_Model):
    """One of several access points; data counts as delivered when it reaches any of them."""

    id: SafeId = Field(description="unique among nodes and access points; a receiver id in links")
    position: Point = Field(description="[x, y, z] [m], z the altitude")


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


CRUISE = "cruise"
"""``speed: cruise``: the one fixed speed that flies the node's path in the horizon."""


class SpeedRange(_Model):
    """Admissible speeds; ``min == max`` is a fixed speed."""

    min: PositiveSpeed = Field(description="lowest speed along the path [m/s]")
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


class AlongTrackPath(_Model):
    """A straight path parallel to x, at the node's ``lateral`` (y) and ``altitude`` (z)."""

    start: Length = Field(description="x at t = 0 [m]")
    end: Length = Field(description="x at t = T [m]")

    @model_validator(mode="after")
    def _not_empty(self) -> AlongTrackPath:
        if self.start == self.end:
            raise ValueError("path.start equals path.end: the path has zero length")
        return self


class SegmentPath(_Model):
    """A straight segment in 3-D, in any direction."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    from_: Point = Field(alias="from", description="[x, y, z] at t = 0 [m]")
    to: Point = Field(description="[x, y, z] at t = T [m]")

    @model_validator(mode="after")
    def _not_empty(self) -> SegmentPath:
        if tuple(self.from_) == tuple(self.to):
            raise ValueError("path.from equals path.to: the path has zero length")
        return self


class WaypointsPath(_Model):
    """A polyline flown in order."""

    waypoints: list[Point] = Field(min_length=2, description="at least two points [x, y, z] [m]; no point "
                                   "right after itself (a path may come back to a point, as a loiter does)")

    @field_validator("waypoints")
    @classmethod
    def _no_zero_length_leg(cls, waypoints: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
        for index in range(1, len(waypoints)):
            if tuple(waypoints[index]) == tuple(waypoints[index - 1]):
                raise ValueError(f"waypoint {index} repeats waypoint {index - 1} ({list(waypoints[index])}): "
                                 "a leg of zero length")
        return waypoints


class Circle(_Model):
    """A loiter circle at constant altitude."""

    center: tuple[Length, Length] = Field(description="[x, y] of the centre [m]")
    radius: PositiveLength = Field(description="[m]")
    altitude: Length = Field(description="z [m]")
    start_angle: Angle = Field(0.0, description="where it starts: center + radius (cos a, sin a) [rad]")
    turns: PositiveNumber = Field(1.0, description="how many times round (fractions allowed) [-]")
    direction: Literal["ccw", "cw"] = Field("ccw", description="counter-clockwise or clockwise, seen from above")


class CirclePath(_Model):
    """A loiter circle."""

    circle: Circle = Field(description="the circle: center, radius, altitude, start_angle, turns, direction")


def _path_kind(value: object) -> str:
    """Which path form a mapping describes (by its keys), or a model is (when serializing)."""
    for tag, model in PATH_TAG_MODELS.items():
        if type(value) is model:
            return tag
    keys = set(value) if isinstance(value, dict) else set()
    for key, tag in (("circle", "circle-path"), ("waypoints", "waypoints-path"), ("from", "segment-path"),
                     ("to", "segment-path")):
        if key in keys:
            return tag
    return "along-track-path"


PATH_TAG_MODELS = {"along-track-path": AlongTrackPath, "segment-path": SegmentPath, "waypoints-path": WaypointsPath,
                   "circle-path": CirclePath}
"""Union tags of path forms -> their models (tags must differ from field names: they appear in error locations)."""

TAG_MODELS = {**PATH_TAG_MODELS, "coefficients": DragCoefficients, "physical": DragPhysical}
"""Every union tag in pydantic error locations -> the model it stands for."""

PathSpec = Annotated[
    Annotated[AlongTrackPath, Tag("along-track-path")] | Annotated[SegmentPath, Tag("segment-path")]
    | Annotated[WaypointsPath, Tag("waypoints-path")] | Annotated[CirclePath, Tag("circle-path")],
    Discriminator(_path_kind),
]
"""``{start, end}``, ``{from, to}``, ``{waypoints}`` or ``{circle}``."""

STATIC_NODE_KEYS = ("id", "position", "data", "max_power", "buffer")
"""The keys a static node has: ``node_defaults`` supplies only these to it."""

FLIGHT_KEYS = ("altitude", "lateral", "speed", "initial_speed", "final_speed", "path", "mass", "drag", "thrust")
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
    initial_speed: PositiveSpeed | None = Field(None, description="v(0) [m/s]; default: midpoint of the range "
                                                "(with speed cruise, the cruise speed)")
    final_speed: FinalSpeed = Field("free", description="v(T): free (the paper), initial (v(T) = v(0)), or a speed")
    path: PathSpec | None = Field(
        None, description="{start, end} along x, {from, to}, {waypoints} or {circle}; default: along x, symmetric "
        "about the (first) access point, horizon * initial_speed long")
    data: NonNegativeData = Field(description="D_n, data to offload [bit]")
    mass: PositiveMass | None = Field(None, description="m_n [kg] (flying nodes)")
    max_power: PositivePower = Field(description="P_max, summed over the node's links [W]")
    buffer: PositiveData = Field(description="M, buffer capacity [bit]")
    drag: Drag | None = Field(None, description="coefficients {parasitic, induced} or airframe parameters (flying nodes)")
    thrust: ThrustRange | None = Field(None, description="optional bounds on the propulsion force [N]")

    @model_validator(mode="after")
    def _consistent(self) -> Node:
        if isinstance(self.speed, SpeedRange) and self.initial_speed is not None and not (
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


AUTO_INTERVALS = "auto"
"""``solver.intervals: auto``: the grid is chosen for ``solver.tolerance`` (docs/methods.md, The grid)."""

FIRST_AUTO_INTERVALS = 400
"""The grid ``solver.intervals: auto`` starts on (more where the loads need it), the paper's."""


def _interval_count(value: object) -> object:
    """``auto``, or a whole number of intervals in ``[2, MAX_INTERVALS]``."""
    if value == AUTO_INTERVALS:
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
        raise ValueError(f"expected auto or a whole number of intervals, got {value!r}")
    if not 2 <= value <= MAX_INTERVALS:
        raise ValueError(f"expected auto or 2 to {MAX_INTERVALS} intervals, got {value!r}")
    return int(value)


Intervals = Annotated[int | Literal["auto"], BeforeValidator(_interval_count), WithJsonSchema({
    "anyOf": [{"const": AUTO_INTERVALS, "description": "the grid chosen for solver.tolerance"},
              {"type": "integer", "minimum": 2, "maximum": MAX_INTERVALS}],
    "description": "number of discretization intervals, or auto",
})]
"""``solver.intervals`` (:func:`_interval_count`)."""


class SolverOptions(_Model):
    """How to solve: the method and its discretization."""

    method: Literal["auto", "waterfill", "dual", "mac", "ferry", "network", "position", "transcription"] = Field(
        "auto", description="the solution method; auto: the first that applies (waterfill, dual, mac, ferry, network, "
        "position, transcription)")
    intervals: Intervals = Field(
        AUTO_INTERVALS, description=f"number of discretization intervals; auto (the default): start on "
        f"{FIRST_AUTO_INTERVALS} (or what the loads need) and double while the verified discretization error "
        "exceeds tolerance, within the memory budget and time_limit")
    max_iterations: int = Field(3000, ge=1, le=100_000, description="Ipopt iteration limit")
    tolerance: float = Field(
        1e-3, gt=0, lt=1,
        description="largest verified discretization error a result may have (relative: energy and data, and "
                    "for the exact methods the optimal energy's distance to its grid limit, grid_error_rel: a "
                    "warning, not a failure, where the grid is fixed or auto's budget ends first)",
    )
    time_limit: PositiveTime = Field(
        60.0, description="intervals: auto stops doubling the grid where the next grid would end after this "
        "long since the solve started [s]")
    ipopt_tolerance: float = Field(1e-9, gt=0, lt=1, description="Ipopt convergence tolerance (scaled units)")
    multistart: int = Field(
        1, ge=1, le=100, description="variable-speed networks: number of initial speed profiles, keep the best"
    )
    subset_constraints: Literal["auto", "all", "lazy"] = Field(
        "auto",
        description="capacity-region faces: all of them, or lazily only those violated (re-checked at the end); "
        "auto: lazy when a receiver has more than 4 transmitters",
    )
    memory_limit: MemorySize | None = Field(
        None, description="largest estimated peak memory a solve may need [byte], e.g. '4 GB' (decimal, 1 GB = 1e9 "
        "bytes; GiB binary); a bigger problem is refused before it is built, with the estimate (docs/methods.md, "
        "Memory budgets); default: the memory the machine has available (a limit may exceed it, for a machine with swap)")

    refine: SkipJsonSchema[None] = Field(None, exclude=True, description="no longer a key: intervals: auto")

    @field_validator("refine", mode="before")
    @classmethod
    def _no_refine(cls, value: object) -> object:
        raise ValueError("no longer a key: solver.intervals: auto (the default) refines the grid until the "
                         "verified error is below solver.tolerance; a number fixes the grid")

    @field_validator("max_iterations", "multistart", mode="before")
    @classmethod
    def _whole_number(cls, value: object) -> object:
        if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
            raise ValueError(f"expected a whole number, got {value!r}")
        return value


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


class Scenario(_Model):
    """A validated scenario, every quantity in SI."""

    name: str = Field(min_length=1, description="default: the file's stem")
    description: str = Field("", description="free text about the scenario")
    horizon: PositiveTime = Field(description="T [s]")
    radio: Radio = Field(description="noise, band and path loss, shared by every link")
    access_point: AccessPoint | None = Field(None, description="the one-access-point form (id AP); default at the origin")
    access_points: list[NamedAccessPoint] | None = Field(None, min_length=1, description="several access points")
    nodes: list[Node] = Field(min_length=1, max_length=MAX_NODES,
                              description=f"the UAVs and static nodes, 1 to {MAX_NODES}")
    links: list[tuple[SafeId, SafeId]] | None = Field(
        None, description="[source, receiver] pairs: the only links that exist (receivers are node or AP ids); "
        "default: every node to every access point")
    relaying: bool = Field(False, description="every node to every other node and to every access point "
                           "(decode-and-forward); the shorthand for the full links")
    solver: SolverOptions = Field(SolverOptions(), description="how to solve: method and discretization")
    simulation: Simulation | None = Field(None, description="closed-loop Monte Carlo (aerocomm simulate)")

    @field_validator("name", "description", mode="before")
    @classmethod
    def _numbers_are_text(cls, value: object) -> object:
        """``--set name=2024`` means the text 2024 (YAML reads it as a number)."""
        return str(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else value

    _source_yaml: str = PrivateAttr("")
    """The effective YAML it was loaded from (after overrides), for provenance; see ``aerocomm_cli.api``."""

    def __repr__(self) -> str:  # a few lines, not every field of every node (aerocomm_cli.core.notebook)
        from aerocomm_cli.core.notebook import scenario_text

        return scenario_text(self)

    def access_point_list(self) -> list[NamedAccessPoint]:
        """Every access point with its id (the one-AP form is ``AP``)."""
        if self.access_points is not None:
            return list(self.access_points)
        position = self.access_point.position if self.access_point is not None else (0.0, 0.0, 0.0)
        return [NamedAccessPoint(id=ACCESS_POINT, position=position)]


_TOP_KEYS = tuple(Scenario.model_fields) + ("node_defaults",)


JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
"""The JSON Schema dialect of :func:`scenario_json_schema` (Draft 2020-12)."""

SCENARIO_SCHEMA_FORM = (
    "The schema of scenario files as written, before node_defaults is merged into the nodes: node_defaults "
    "supplies keys, so within nodes only id is required, and node_defaults takes every key of a node but id, "
    "none required. That every node ends up with what it needs (data, max_power and buffer; a flying node "
    "speed, mass and drag, and altitude on an along-track path), and every check across keys and nodes "
    "(unique ids, links between known ids, a route to an access point, paths that can be flown), is decided "
    "on the merged scenario by aerocomm validate. Quantities are numbers in SI base units or strings with "
    "units; their dimension and range are checked there too."
)
"""Which form :func:`scenario_json_schema` describes (its ``description``, and docs/scenarios.md)."""

_FLYING_REQUIRED = ("speed", "mass", "drag")
_NUMBER_TEXT = r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$"


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema (Draft 2020-12) of scenario files as written, before ``node_defaults`` is
    merged: :data:`SCENARIO_SCHEMA_FORM` says what that means.

    Every shipped scenario validates against it; a file it rejects is rejected by
    ``aerocomm validate`` too (the schema is the structure; the checks on the merged scenario
    are more).
    """
    schema = Scenario.model_json_schema()
    defs = schema["$defs"]
    node = defs["Node"]
    required_by_merge = [key for key in node.get("required", []) if key != "id"]
    node["required"] = ["id"]
    properties = node["properties"]
    for key in required_by_merge:
        properties[key]["description"] = f"required (here or in node_defaults): {properties[key]['description']}"
    for key in _FLYING_REQUIRED:
        properties[key]["description"] = (f"required for a flying node (here or in node_defaults): "
                                          f"{properties[key]['description']}")
    properties["altitude"]["description"] = ("required for an along-track path ({start, end} or the default "
                                             f"path): {properties['altitude']['description']}")
    # A speed is a range {min, max} or one value (a fixed speed).
    properties["speed"]["anyOf"] = [{"$ref": "#/$defs/SpeedRange"}, {"const": CRUISE},
                                    *quantity_json_schema(units.SPEED, positive=True)["anyOf"], {"type": "null"}]
    # A node with a position is static: none of a flying node's keys (node_defaults gives it none).
    node["if"] = {"required": ["position"], "properties": {"position": {"type": "array"}}}
    node["then"] = {"properties": {key: False for key in FLIGHT_KEYS}}
    node["description"] += (" A node with a position is static and has none of a flying node's keys "
                            f"({', '.join(FLIGHT_KEYS)}).")
    defaults = {key: value for key, value in properties.items() if key != "id"}
    defs["NodeDefaults"] = {
        "title": "NodeDefaults",
        "type": "object",
        "additionalProperties": False,
        "properties": copy.deepcopy(defaults),
        "description": "keys of a node (every key but id, none required), merged under every node: a node's own "
        "key replaces the default whole; a static node takes only max_power, buffer and data, a node whose "
        "path is given in coordinates no altitude or lateral",
    }
    node_defaults = {"anyOf": [{"$ref": "#/$defs/NodeDefaults"}, {"type": "null"}], "default": None,
                     "description": "keys merged under every node (a node's own key wins, whole)"}
    top: dict[str, Any] = {}
    for key, value in schema["properties"].items():  # node_defaults just before nodes, as files write them
        if key == "nodes":
            top["node_defaults"] = node_defaults
        top[key] = value
    schema["properties"] = top
    for key in ("name", "description"):  # ``name: 2024`` is the text 2024
        top[key]["type"] = ["string", "number"]
    top["name"]["description"] = "default: the file's stem"
    schema["required"] = [key for key in schema.get("required", []) if key != "name"]
    # YAML reads 1e-3 (no dot) as text, which the solver options accept as a number.
    solver = defs["SolverOptions"]["properties"]
    for key in ("tolerance", "ipopt_tolerance"):
        number = {part: solver[key].pop(part) for part in ("type", "exclusiveMinimum", "exclusiveMaximum")
                  if part in solver[key]}
        solver[key]["anyOf"] = [number, {"type": "string", "pattern": _NUMBER_TEXT,
                                         "description": "a number as YAML may read it: text such as 1e-3"}]
    schema["allOf"] = [
        {"not": {"required": ["access_point", "access_points"],
                 "properties": {"access_point": {"type": "object"}, "access_points": {"type": "array"}}},
         "description": "access_point (one) or access_points (several), not both"},
        {"not": {"required": ["links", "relaying"],
                 "properties": {"links": {"type": "array"}, "relaying": {"const": True}}},
         "description": "links (the links that exist) or relaying: true (every link), not both"},
    ]
    return {"$schema": JSON_SCHEMA_DIALECT, "title": "aerocomm scenario", "description": SCENARIO_SCHEMA_FORM,
            **{key: value for key, value in schema.items() if key not in ("title", "description")}}
