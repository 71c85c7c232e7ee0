"""The scenario schema: the :class:`Scenario` model, its top-level sections (radio, access
points, solver options) and the JSON Schema of scenario files (:func:`scenario_json_schema`).

Every quantity is stored in SI (see :mod:`aerocomm_cli.core.units`), parsed from a
number or a string with units; unknown keys are errors. The field types are in
:mod:`.fields`, a node and its path in :mod:`.nodes` and :mod:`.paths`, the ``simulation``
section in :mod:`.simulation_schema`, the radio's channel and fading in :mod:`.channels`.
"""

from __future__ import annotations

import copy
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field, PrivateAttr, ValidationInfo, WithJsonSchema, field_validator
from pydantic.json_schema import SkipJsonSchema

from aerocomm_cli.core import units
from aerocomm_cli.scenario.fields import (
    MemorySize,
    Number,
    Point,
    PositiveFrequency,
    PositiveNumber,
    PositivePower,
    PositiveTime,
    SafeId,
    _Model,
    quantity_json_schema,
)
from aerocomm_cli.scenario.channels import ChannelSpec, Fading, ProbabilisticLosChannel
from aerocomm_cli.scenario.nodes import CRUISE, FLIGHT_KEYS, Node
from aerocomm_cli.scenario.nodes import STATIC_NODE_KEYS  # noqa: F401 (re-exported: the CLI imports it from here)
from aerocomm_cli.scenario.simulation_schema import Simulation
from aerocomm_cli.scenario.simulation_schema import Truth  # noqa: F401 (re-exported: the simulation imports it from here)

MAX_NODES = 64
"""Largest number of nodes a scenario may have: the size the methods and the verification are
built and tested for (a receiver's capacity region has 2^n - 1 faces for n transmitters; the
verification checks them exactly without enumerating them, :mod:`aerocomm_cli.core.polymatroid`)."""

ACCESS_POINT = "AP"
"""Receiver id of the access point; no node may take it."""

MAX_INTERVALS = 200_000
"""Largest number of discretization intervals a scenario may ask for."""


class Radio(_Model):
    """Receiver noise, band and path loss, shared by every link."""

    noise_power: PositivePower = Field(description="receiver noise power sigma^2 [W]")
    bandwidth: PositiveFrequency = Field(description="band B of each receiver [Hz]")
    antenna_gain: PositiveNumber = Field(1.0, description="combined antenna gain G [-]")
    channel: ChannelSpec | None = Field(None, description=(
        "the model of every link's gain: {model: free-space} (the default: G / d^(2 alpha)) or "
        "{model: probabilistic-los, environment or a, b, los_loss, nlos_loss, carrier_frequency} "
        "(Al-Hourani et al. 2014; docs/model.md, Channels)"))
    path_loss_exponent: Number | None = Field(None, validate_default=True, description=(
        "alpha >= 1; the gain falls as d^(-2 alpha) [-]: required with the free-space channel (the default), "
        "refused with probabilistic-los"))
    fading: Fading | None = Field(None, description=(
        "block Rician fading: every link is planned for the rate it carries with probability 1 - outage; "
        "default: none"))
    gain_map: str | None = Field(None, min_length=1, description=(
        "a CSV or HDF5 file (relative to the scenario file) of gains or dB corrections along a path or on an "
        "x-y grid, per link or for every link, in place of the model's gain where it applies"))

    @field_validator("path_loss_exponent")
    @classmethod
    def _alpha_with_free_space(cls, alpha: float | None, info: ValidationInfo) -> float | None:
        if "channel" not in info.data:  # the channel is wrong: its own error says how
            return alpha
        if isinstance(info.data["channel"], ProbabilisticLosChannel):
            if alpha is not None:
                raise ValueError("belongs to free space, not to the probabilistic-los channel (whose path loss is "
                                 "the free-space loss at its carrier_frequency plus its excess losses): leave it out")
            return alpha
        if alpha is None:
            raise ValueError("required key is missing: the free-space channel (the default) needs it")
        if alpha < 1:
            raise ValueError(f"expected a path loss exponent alpha >= 1, got {alpha:g}")
        return alpha


class AccessPoint(_Model):
    """The one-access-point form: its position; its id is ``AP``."""

    position: Point = Field((0.0, 0.0, 0.0), description="[x, y, z] [m] (along-track, lateral, altitude)")


class NamedAccessPoint(_Model):
    """One of several access points; data counts as delivered when it reaches any of them."""

    id: SafeId = Field(description="unique among nodes and access points; a receiver id in links")
    position: Point = Field(description="[x, y, z] [m], z the altitude")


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

_FLYING_REQUIRED = ("speed",)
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
    for key in ("mass", "drag"):
        properties[key]["description"] = (f"required for a fixed-wing node (here or in node_defaults), refused "
                                          f"with rotor: {properties[key]['description']}")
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
