"""Scenario files: the pydantic schema, YAML loading, ``--set`` overrides.

Every quantity is stored in SI (see :mod:`aerocomm_cli.units`). Unknown keys are
errors, and every error names the dotted key path it concerns, with nodes
addressed by id (``nodes.U1.speed.min``).
"""

from __future__ import annotations

import copy
import difflib
import re
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from aerocomm_cli import units
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.units import BITS_PER_MB, KMH_PER_MPS

MAX_NODES = 16
"""Largest number of nodes a scenario may have: a receiver's capacity region has 2^n - 1
faces for n transmitters, and every one is re-checked at every instant."""

ACCESS_POINT = "AP"
"""Receiver id of the access point; no node may take it."""

MAX_INTERVALS = 200_000
"""Largest number of discretization intervals a scenario may ask for."""


def _quantity(dimension: units.Dimension, *, positive: bool = False, non_negative: bool = False):
    """An annotated float field parsed from a number (SI) or a string with units."""

    def parse(value: object) -> float:
        magnitude = dimension.parse(value)
        if positive and not magnitude > 0:
            raise ValueError(f"expected a positive {dimension.name}, got {value!r}")
        if non_negative and magnitude < 0:
            raise ValueError(f"expected a non-negative {dimension.name}, got {value!r}")
        return magnitude

    schema = {
        "anyOf": [{"type": "number"}, {"type": "string"}],
        "description": f"{dimension.name}: a number in {dimension.si_unit} or a string with units, "
        f"e.g. '{dimension.example}'",
    }
    return Annotated[float, BeforeValidator(parse), WithJsonSchema(schema)]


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


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Radio(_Model):
    """Receiver noise, band and path loss, shared by every link."""

    noise_power: PositivePower = Field(description="receiver noise power sigma^2 [W]")
    bandwidth: PositiveFrequency = Field(description="band B of each receiver [Hz]")
    antenna_gain: PositiveNumber = Field(1.0, description="combined antenna gain G [-]")
    path_loss_exponent: Number = Field(description="alpha >= 1; the gain falls as d^(-2 alpha) [-]")

    @field_validator("path_loss_exponent")
    @classmethod
    def _alpha_at_least_one(cls, alpha: float) -> float:
        if alpha < 1:
            raise ValueError(f"expected a path loss exponent alpha >= 1, got {alpha:g}")
        return alpha


class AccessPoint(_Model):
    """The stationary receiver that absorbs all data."""

    position: tuple[Length, Length, Length] = Field(
        (0.0, 0.0, 0.0), description="[along-track, lateral, altitude] [m]"
    )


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


class SpeedRange(_Model):
    """Admissible speeds; ``min == max`` is a fixed speed."""

    min: PositiveSpeed
    max: PositiveSpeed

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
    """A single value means a fixed speed."""
    if isinstance(value, dict):
        return value
    fixed = units.SPEED.parse(value)
    if not fixed > 0:
        raise ValueError(f"expected a positive speed, got {value!r}")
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

    min: Force
    max: Force

    @model_validator(mode="after")
    def _ordered(self) -> ThrustRange:
        if self.min >= self.max:
            raise ValueError(f"expected thrust.min < thrust.max, got {self.min:g} N >= {self.max:g} N")
        return self


class PathSpec(_Model):
    """The straight path, as along-track positions [m]."""

    start: Length
    end: Length


_NODE_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")

class Node(_Model):
    """One UAV: geometry, speed limits, airframe, radio, and its data."""

    id: str = Field(min_length=1, description="unique name, used in --set nodes.<id>.<key>")
    altitude: Length = Field(description="a_n [m]")
    lateral: Length = Field(0.0, description="lateral offset delta_n [m]")
    speed: Annotated[SpeedRange, BeforeValidator(_speed_range)] = Field(
        description="{min, max}, or a single value for a fixed speed [m/s]"
    )
    initial_speed: PositiveSpeed | None = Field(None, description="v(0) [m/s]; default: midpoint of the range")
    path: PathSpec | None = Field(None, description="default: symmetric about the AP, length horizon * initial_speed")
    data: NonNegativeData = Field(description="D_n, data to offload [bit]")
    mass: PositiveMass = Field(description="m_n [kg]")
    max_power: PositivePower = Field(description="P_max, summed over the node's links [W]")
    buffer: PositiveData = Field(description="M, buffer capacity [bit]")
    drag: Drag = Field(description="coefficients {parasitic, induced} or airframe parameters")
    thrust: ThrustRange | None = Field(None, description="optional bounds on the propulsion force [N]")

    @field_validator("id", mode="before")
    @classmethod
    def _id_is_text(cls, value: object) -> object:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return str(value)
        return value

    @field_validator("id")
    @classmethod
    def _id_is_a_safe_name(cls, value: str) -> str:
        if not _NODE_ID.fullmatch(value):
            raise ValueError(
                f"expected at most 64 letters, digits, '_' or '-' (an id names files, HDF5 groups and "
                f"--set paths), got {value!r}"
            )
        return value

    @model_validator(mode="after")
    def _consistent(self) -> Node:
        if self.initial_speed is not None and not (
            self.speed.min * (1 - 1e-12) <= self.initial_speed <= self.speed.max * (1 + 1e-12)
        ):
            raise ValueError(
                f"initial_speed {self.initial_speed * KMH_PER_MPS:g} km/h is outside speed "
                f"{self.speed.min * KMH_PER_MPS:g}..{self.speed.max * KMH_PER_MPS:g} km/h"
            )
        if self.data > self.buffer:
            raise ValueError(f"data {self.data / BITS_PER_MB:g} MB exceeds buffer {self.buffer / BITS_PER_MB:g} MB")
        if self.path is not None and self.path.start == self.path.end:
            raise ValueError("path.start equals path.end: the path has zero length")
        return self

    @property
    def start_speed(self) -> float:
        """v(0) [m/s]: ``initial_speed``, or the midpoint of the speed range."""
        if self.initial_speed is not None:
            return self.initial_speed
        return 0.5 * (self.speed.min + self.speed.max)


class SolverOptions(_Model):
    """How to solve: the method and its discretization."""

    method: Literal["auto", "waterfill", "dual", "mac", "position", "transcription"] = "auto"
    intervals: int = Field(400, ge=2, le=MAX_INTERVALS, description="number of discretization intervals")
    max_iterations: int = Field(3000, ge=1, le=100_000, description="Ipopt iteration limit")
    tolerance: float = Field(
        1e-3, gt=0, lt=1,
        description="largest verified discretization error (energy and data, relative) a result may have",
    )
    refine: bool = Field(False, description="double the intervals until the verified discretization error is "
                         "below tolerance")
    ipopt_tolerance: float = Field(1e-9, gt=0, lt=1, description="Ipopt convergence tolerance (scaled units)")
    multistart: int = Field(
        1, ge=1, le=100, description="variable-speed networks: number of initial speed profiles, keep the best"
    )
    subset_constraints: Literal["auto", "all", "lazy"] = Field(
        "auto",
        description="capacity-region faces: all of them, or lazily only those violated (re-checked at the end); "
        "auto: lazy when a receiver has more than 4 transmitters",
    )

    @field_validator("intervals", "max_iterations", "multistart", mode="before")
    @classmethod
    def _whole_number(cls, value: object) -> object:
        if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
            raise ValueError(f"expected a whole number, got {value!r}")
        return value


class Scenario(_Model):
    """A validated scenario, every quantity in SI."""

    name: str = Field(min_length=1, description="default: the file's stem")
    description: str = ""
    horizon: PositiveTime = Field(description="T [s]")
    radio: Radio
    access_point: AccessPoint = AccessPoint()
    nodes: list[Node] = Field(min_length=1, max_length=MAX_NODES)
    relaying: bool = Field(False, description="may nodes relay each other's data (decode-and-forward)")
    solver: SolverOptions = SolverOptions()

    @field_validator("name", "description", mode="before")
    @classmethod
    def _numbers_are_text(cls, value: object) -> object:
        """``--set name=2024`` means the text 2024 (YAML reads it as a number)."""
        return str(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else value


# --------------------------------------------------------------------------- loading

_TOP_KEYS = tuple(Scenario.model_fields) + ("node_defaults",)


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema of scenario files (as written, before ``node_defaults`` merging)."""
    schema = Scenario.model_json_schema()
    schema["properties"]["node_defaults"] = {
        "type": "object",
        "description": "keys of a node, merged under every node (a node's own key wins, whole)",
    }
    schema["properties"]["name"]["description"] = "default: the file's stem"
    schema["required"] = [key for key in schema.get("required", []) if key != "name"]
    schema["title"] = "aerocomm scenario"
    return schema


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping; errors are :class:`ScenarioError`."""
    source = str(path)
    try:
        raw_bytes = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError("", "no such file", source) from None
    except IsADirectoryError:
        raise ScenarioError("", "is a directory, expected a YAML file", source) from None
    except OSError as error:
        raise ScenarioError("", f"cannot read: {error.strerror}", source) from None
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError("", f"not UTF-8 text (byte {error.start})", source) from None
    return parse_yaml_mapping(text, source)


_MAX_ALIASES = 100
"""A scenario needs a few YAML aliases at most; nested ones expand exponentially (a 'billion laughs')."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe loader that rejects a key given twice in one mapping (PyYAML keeps the last) and
    more than :data:`_MAX_ALIASES` aliases."""

    aliases = 0

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node | None:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > _MAX_ALIASES:
                raise yaml.composer.ComposerError(
                    None, None, f"more than {_MAX_ALIASES} aliases: a scenario needs only a few",
                    self.peek_event().start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def parse_yaml_mapping(text: str, source: str) -> dict[str, Any]:
    """Parse YAML text that must hold a mapping."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as error:
        raise ScenarioError("", _yaml_message(error), source) from None
    if data is None:
        raise ScenarioError("", "the file is empty, expected a mapping of scenario keys", source)
    if not isinstance(data, dict):
        raise ScenarioError("", f"expected a mapping of scenario keys, got a {_yaml_kind(data)}", source)
    return data


def _yaml_message(error: yaml.YAMLError) -> str:
    """One line: where the parser failed and, for an unclosed construct, where it began."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    message = f"{where}YAML syntax error: {problem}"
    context, context_mark = getattr(error, "context", None), getattr(error, "context_mark", None)
    if context and context_mark is not None and (mark is None or context_mark.line != mark.line):
        message += f" ({context} at line {context_mark.line + 1}, column {context_mark.column + 1})"
    return message


def _yaml_kind(value: object) -> str:
    return {list: "list", str: "string", int: "number", float: "number", bool: "boolean"}.get(
        type(value), type(value).__name__
    )


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> tuple[Scenario, str]:
    """Load, override and validate a scenario file.

    Parameters
    ----------
    path
        The YAML file.
    overrides
        ``"dotted.path=value"`` strings; values are parsed as YAML scalars.

    Returns
    -------
    scenario, yaml_text
        The validated scenario, and the YAML text of the effective input
        (after overrides), for provenance in result files.
    """
    path = Path(path)
    raw = read_yaml_mapping(path)
    effective = resolve_overrides(raw, overrides, source=str(path))
    try:
        scenario = scenario_from_dict(effective, source=str(path), default_name=path.stem)
    except ScenarioError as error:
        raise _blame_node_defaults(error, raw, overrides) from None
    return scenario, dump_yaml(effective)


def _blame_node_defaults(error: ScenarioError, raw: dict[str, Any], overrides: list[str] | tuple[str, ...]
                         ) -> ScenarioError:
    """An error at ``nodes.<id>.<key>...`` whose key the file wrote only under ``node_defaults``
    (and no override set) is reported there: that is the line to fix."""
    parts = error.key_path.split(".")
    defaults, nodes = raw.get("node_defaults"), raw.get("nodes")
    if len(parts) < 3 or parts[0] != "nodes" or not isinstance(defaults, dict) or parts[2] not in defaults:
        return error
    own = next((node for node in nodes if isinstance(node, dict) and str(node.get("id")) == parts[1]), None) \
        if isinstance(nodes, list) else None
    overridden = any(text.split("=", 1)[0].strip() in ("nodes", f"nodes.{parts[1]}")
                     or text.split("=", 1)[0].strip().startswith(f"nodes.{parts[1]}.{parts[2]}") for text in overrides)
    if own is None or parts[2] in own or overridden:
        return error
    return ScenarioError(".".join(["node_defaults", *parts[2:]]), f"{error.message} (merged into nodes.{parts[1]})",
                         error.source)


def resolve_overrides(raw: dict[str, Any], overrides: list[str] | tuple[str, ...], source: str) -> dict[str, Any]:
    """Apply overrides and merge ``node_defaults``: the effective scenario mapping.

    Overrides of ``node_defaults.*`` apply before the merge, all others after it,
    so ``nodes.U1.drag.parasitic=...`` changes one key of U1's merged drag (and no
    other node's); a new ``nodes`` list gets the defaults merged in too.
    """
    return apply_settings(raw, [_parse_override(text) for text in overrides], source)


def apply_settings(
    raw: dict[str, Any], settings: list[tuple[str, Any]], source: str, setting_source: str = "--set"
) -> dict[str, Any]:
    """Like :func:`resolve_overrides`, with (dotted key path, value) pairs already parsed.

    ``setting_source`` names where the settings came from, for error messages.
    """
    parsed = list(settings)
    result = copy.deepcopy(raw)
    for key_path, value in parsed:
        if key_path.split(".")[0] == "node_defaults":
            set_by_path(result, key_path, value, setting_source)
    defaults = {"node_defaults": result.get("node_defaults")}
    result = _merge_node_defaults(result, source)
    for key_path, value in parsed:
        if key_path == "nodes":
            value = _merge_node_defaults({**defaults, "nodes": value}, source)["nodes"]
        if key_path.split(".")[0] != "node_defaults":
            set_by_path(result, key_path, value, setting_source)
    return result


def dump_yaml(raw: dict[str, Any]) -> str:
    return yaml.safe_dump(raw, sort_keys=False, allow_unicode=True)


def scenario_from_dict(raw: dict[str, Any], source: str = "<scenario>", default_name: str = "scenario") -> Scenario:
    """Validate a raw mapping (as read from YAML) into a :class:`Scenario`."""
    merged = _merge_node_defaults(raw, source)
    merged.setdefault("name", default_name)
    try:
        scenario = Scenario.model_validate(merged)
    except ValidationError as error:
        raise validation_error(error, merged, source) from None
    _check_nodes(scenario, source)
    return scenario


def _check_nodes(scenario: Scenario, source: str) -> None:
    """Checks across nodes: unique ids, no path through the AP or (with relaying) another node."""
    seen: set[str] = set()
    for index, node in enumerate(scenario.nodes):
        if node.id in seen:
            raise ScenarioError(f"nodes[{index}].id", f"duplicate node id {node.id!r}", source)
        if node.id == ACCESS_POINT:
            raise ScenarioError(f"nodes[{index}].id", f"node id {ACCESS_POINT!r} is reserved for the access point", source)
        seen.add(node.id)
    _, ap_lateral, ap_altitude = scenario.access_point.position
    for node in scenario.nodes:
        if node.lateral == ap_lateral and node.altitude == ap_altitude:
            raise ScenarioError(
                f"nodes.{node.id}",
                f"node {node.id!r} flies through the access point (same lateral offset and altitude): "
                "the channel gain would be infinite",
                source,
            )
    if scenario.relaying:
        lines: dict[tuple[float, float], str] = {}
        for node in scenario.nodes:
            line = (node.lateral, node.altitude)
            if line in lines:
                raise ScenarioError(
                    f"nodes.{node.id}",
                    f"nodes {lines[line]!r} and {node.id!r} fly on the same line (lateral offset and altitude); "
                    "with relaying their link gain would be infinite where they meet",
                    source,
                )
            lines[line] = node.id


def _merge_node_defaults(raw: dict[str, Any], source: str) -> dict[str, Any]:
    merged = dict(raw)
    unknown = [key for key in merged if key not in _TOP_KEYS]
    if unknown:
        raise ScenarioError(str(unknown[0]), _unknown_key_message(str(unknown[0]), _TOP_KEYS), source)
    defaults = merged.pop("node_defaults", None) or {}
    if not isinstance(defaults, dict):
        raise ScenarioError("node_defaults", f"expected a mapping of node keys, got a {_yaml_kind(defaults)}", source)
    for key in defaults:
        if key not in Node.model_fields or key == "id":
            allowed = tuple(k for k in Node.model_fields if k != "id")
            raise ScenarioError(f"node_defaults.{key}", _unknown_key_message(str(key), allowed), source)
    nodes = merged.get("nodes")
    if isinstance(nodes, list):
        # A copy of the defaults per node: an override of one node's nested key changes that node only.
        merged["nodes"] = [{**copy.deepcopy(defaults), **node} if isinstance(node, dict) else node for node in nodes]
    return merged


def _unknown_key_message(key: str, allowed: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"unknown key{hint} (expected one of: {', '.join(allowed)})"


def validation_error(error: ValidationError, raw: dict[str, Any], source: str) -> ScenarioError:
    """The most relevant pydantic error as a one-line :class:`ScenarioError` with a key path."""
    first = _most_relevant(error.errors())
    loc = list(first["loc"])
    key_path = _key_path(loc, raw)
    kind = first["type"]
    if kind == "extra_forbidden":
        parent_model = _model_at(loc[:-1], raw)
        allowed = tuple(parent_model.model_fields) if parent_model else ()
        return ScenarioError(key_path, _unknown_key_message(str(loc[-1]), allowed), source)
    if kind == "missing":
        return ScenarioError(key_path, "required key is missing", source)
    message = first["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        message = message.removeprefix(prefix)
    if kind == "too_long" and key_path == "nodes":
        return ScenarioError(key_path, f"at most {MAX_NODES} nodes are supported (a receiver's capacity region "
                             f"has 2^n - 1 faces for n transmitters), got {len(first['input'])}", source)
    if kind in {"too_short", "too_long"}:
        return ScenarioError(key_path, f"{message[0].lower()}{message[1:]}", source)
    if kind in {"literal_error", "int_parsing", "int_from_float", "bool_parsing", "string_type",
                "greater_than_equal", "less_than_equal", "greater_than",
                "less_than", "float_parsing", "float_type", "list_type", "tuple_type", "model_type",
                "dict_type", "int_type", "bool_type", "finite_number"}:
        message = f"{message[0].lower()}{message[1:]}, got {_short(first.get('input'))}"
    return ScenarioError(key_path, message, source)


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters so a message stays one readable line."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


_ERROR_PRIORITY = {"extra_forbidden": 0, "missing": 2, "none_required": 3}


def _most_relevant(errors: list[dict[str, Any]]) -> dict[str, Any]:
    """The error to report: an unknown key first (a misspelt required key is also
    reported missing under its right name), then wrong values, then missing keys;
    the ``None`` branch of an optional field is noise."""
    return min(errors, key=lambda err: _ERROR_PRIORITY.get(err["type"], 1))


_LOCATION_TAGS = {"coefficients", "physical", "float", "none"}


def _field_parts(loc: list[Any]) -> list[Any]:
    """Drop union tags and validator names from a pydantic location."""
    return [part for part in loc if not (isinstance(part, str) and (part in _LOCATION_TAGS or "[" in part))]


def _key_path(loc: list[Any], raw: dict[str, Any]) -> str:
    """Render a pydantic location as a dotted key path, nodes by id."""
    parts: list[str] = []
    nodes = raw.get("nodes")
    fields = _field_parts(loc)
    for index, part in enumerate(fields):
        if isinstance(part, int) and index == 1 and fields[0] == "nodes" and isinstance(nodes, list):
            node = nodes[part] if part < len(nodes) else None
            node_id = node.get("id") if isinstance(node, dict) else None
            addressable = node_id is not None and _NODE_ID.fullmatch(str(node_id))
            parts.append(str(node_id) if addressable else f"[{part}]")
        elif isinstance(part, int):
            parts.append(f"[{part}]")
        else:
            parts.append(str(part))
    return ".".join(parts).replace(".[", "[")


def _model_at(loc: list[Any], raw: dict[str, Any]) -> type[BaseModel] | None:
    """The pydantic model class describing the mapping at ``loc``."""
    model: Any = Scenario
    for part in loc:
        if part in {"coefficients", "physical"}:
            model = DragCoefficients if part == "coefficients" else DragPhysical
            continue
        if not isinstance(part, str) or part in _LOCATION_TAGS or "[" in part:
            continue
        field = model.model_fields.get(part) if _is_model(model) else None
        if field is None:
            return None
        model = _model_in_annotation(field.annotation)
    return model if _is_model(model) else None


def _is_model(candidate: Any) -> bool:
    return isinstance(candidate, type) and issubclass(candidate, BaseModel)


def _model_in_annotation(annotation: Any) -> Any:
    if _is_model(annotation):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in_annotation(arg)
        if found is not None:
            return found
    return None


# --------------------------------------------------------------------------- overrides


def _parse_override(override: str) -> tuple[str, Any]:
    """``"dotted.path=value"`` -> (path, value); values are YAML scalars (``60``, ``"60 MB"``, ``true``)."""
    key_path, separator, text = override.partition("=")
    key_path = key_path.strip()
    if not separator or not key_path:
        raise ScenarioError("", f"expected KEY=VALUE, got {override!r}", "--set")
    try:
        value = yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError:
        value = text
    if value is None and text.strip() not in ("null", "Null", "NULL", "~"):
        value = text  # YAML read it as a comment ('# note'): the user meant the text
    return key_path, value


def set_by_path(raw: dict[str, Any], key_path: str, value: Any, source: str = "--set") -> None:
    """Set ``raw[key_path] = value`` in place; ``nodes.<id>`` (or ``nodes.<index>``) addresses a node."""
    parts = key_path.split(".")
    if any(not part for part in parts):
        raise ScenarioError(key_path, "empty segment in key path", source)
    if parts[0] not in _TOP_KEYS:
        raise ScenarioError(key_path, _unknown_key_message(parts[0], _TOP_KEYS), source)
    cursor: Any = raw
    for depth, part in enumerate(parts[:-1]):
        prefix = ".".join(parts[: depth + 1])
        if isinstance(cursor, list):
            cursor = _node_entry(cursor, part, prefix, source)
            continue
        if not isinstance(cursor, dict):
            raise ScenarioError(prefix, "is not a mapping, cannot set a key inside it", source)
        if part not in cursor or cursor[part] is None:
            if part == "nodes":
                raise ScenarioError(key_path, "the scenario has no nodes to override", source)
            cursor[part] = {}
        cursor = cursor[part]
    last = parts[-1]
    if isinstance(cursor, list) and parts[0] == "nodes" and len(parts) == 2:
        raise ScenarioError(key_path, "cannot replace a whole node; set its keys (nodes.<id>.<key>)", source)
    if isinstance(cursor, list):  # an element of a list such as access_point.position
        if not (last.isdigit() and int(last) < len(cursor)):
            raise ScenarioError(key_path, f"expected an index 0..{len(cursor) - 1} into the list, got {last!r}",
                                source)
        cursor[int(last)] = value
        return
    if not isinstance(cursor, dict):
        raise ScenarioError(".".join(parts[:-1]), "is not a mapping, cannot set a key inside it", source)
    cursor[last] = value


def _node_entry(nodes: list[Any], part: str, prefix: str, source: str) -> dict[str, Any]:
    for node in nodes:
        if isinstance(node, dict) and str(node.get("id")) == part:
            return node
    if part.isdigit() and int(part) < len(nodes) and isinstance(nodes[int(part)], dict):
        return nodes[int(part)]
    ids = ", ".join(str(node.get("id")) for node in nodes if isinstance(node, dict))
    raise ScenarioError(prefix, f"no node with id {part!r} (ids: {ids})", source)

