"""Scenario files: the pydantic schema, YAML loading, ``--set`` overrides.

Every quantity is stored in SI (see :mod:`aerocomm_cli.core.units`). Unknown keys are
errors, and every error names the dotted key path it concerns, with nodes
addressed by id (``nodes.U1.speed.min``).

This module loads and validates a scenario; the work is split over
:mod:`.schema` (the models: a node in :mod:`.nodes`, its path in :mod:`.paths`, the field
types in :mod:`.fields`, the ``simulation`` section in :mod:`.simulation_schema`, the radio's
channel and fading in :mod:`.channels`),
:mod:`.yaml_io` (safe YAML),
:mod:`.overrides` (``--set`` and ``node_defaults``) and :mod:`.messages`
(pydantic errors as one-line messages). Their public names are re-exported here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario.messages import validation_error
from aerocomm_cli.scenario.overrides import (
    _blame_node_defaults,
    _merge_node_defaults,
    apply_settings,
    resolve_overrides,
    set_by_path,
)
from aerocomm_cli.scenario.nodes import (
    CRUISE,
    FLIGHT_KEYS,
    Drag,
    DragCoefficients,
    DragPhysical,
    Node,
    RotorPower,
    SpeedRange,
    ThrustRange,
)
from aerocomm_cli.scenario.paths import AlongTrackPath, CirclePath, PathSpec, SegmentPath, WaypointsPath
from aerocomm_cli.scenario.schema import (
    ACCESS_POINT,
    AUTO_INTERVALS,
    FIRST_AUTO_INTERVALS,
    MAX_INTERVALS,
    MAX_NODES,
    AccessPoint,
    NamedAccessPoint,
    Radio,
    Scenario,
    SolverOptions,
    scenario_json_schema,
)
from aerocomm_cli.scenario.yaml_io import dump_yaml, parse_yaml_mapping, read_yaml_mapping

__all__ = [
    "ACCESS_POINT",
    "AUTO_INTERVALS",
    "CRUISE",
    "FIRST_AUTO_INTERVALS",
    "MAX_INTERVALS",
    "MAX_NODES",
    "AccessPoint",
    "AlongTrackPath",
    "CirclePath",
    "NamedAccessPoint",
    "SegmentPath",
    "WaypointsPath",
    "Drag",
    "DragCoefficients",
    "DragPhysical",
    "Node",
    "PathSpec",
    "Radio",
    "RotorPower",
    "Scenario",
    "SolverOptions",
    "SpeedRange",
    "ThrustRange",
    "apply_settings",
    "dump_yaml",
    "load_scenario",
    "parse_yaml_mapping",
    "read_yaml_mapping",
    "resolve_overrides",
    "scenario_from_dict",
    "scenario_json_schema",
    "set_by_path",
    "validation_error",
]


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
    effective = _gain_map_beside(resolve_overrides(raw, overrides, source=str(path)), path.parent)
    try:
        scenario = scenario_from_dict(effective, source=str(path), default_name=path.stem)
    except ScenarioError as error:
        raise _blame_node_defaults(error, raw, overrides) from None
    yaml_text = dump_yaml(effective)
    scenario._source_yaml = yaml_text
    return scenario, yaml_text


def _gain_map_beside(raw: dict[str, Any], folder: Path) -> dict[str, Any]:
    """``radio.gain_map`` made absolute, relative to the scenario file's folder (results store the
    effective YAML, and ``verify`` must find the map from anywhere)."""
    radio = raw.get("radio")
    if isinstance(radio, dict) and isinstance(radio.get("gain_map"), str) and radio["gain_map"]:
        map_path = Path(radio["gain_map"]).expanduser()
        if not map_path.is_absolute():
            raw = {**raw, "radio": {**radio, "gain_map": str((folder / map_path).resolve())}}
    return raw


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
    """Checks across keys and nodes: what a static or a flying node must and must not have,
    unique ids across nodes and access points, and links between known ids."""
    for node in scenario.nodes:
        _check_node_kind(node, source)
    if scenario.access_point is not None and scenario.access_points is not None:
        raise ScenarioError("access_points", "give access_point (one) or access_points (several), not both", source)
    seen: dict[str, str] = {}
    for index, ap in enumerate(scenario.access_points or ()):
        if ap.id in seen:
            raise ScenarioError(f"access_points[{index}].id", f"duplicate id {ap.id!r}", source)
        seen[ap.id] = "access point"
    if scenario.access_points is None:
        seen[ACCESS_POINT] = "access point"
    for index, node in enumerate(scenario.nodes):
        if node.id in seen:
            reserved = " (the id of the access point)" if seen[node.id] == "access point" else ""
            raise ScenarioError(f"nodes[{index}].id", f"duplicate id {node.id!r}{reserved}", source)
        seen[node.id] = "node"
    if scenario.links is None:
        return
    if scenario.relaying:
        raise ScenarioError("relaying", "give links (the links that exist) or relaying: true (every link), not both",
                            source)
    given: set[tuple[str, str]] = set()
    for index, (sender, receiver) in enumerate(scenario.links):
        for position, end in ((0, sender), (1, receiver)):
            if end not in seen:
                raise ScenarioError(f"links[{index}][{position}]", f"unknown id {end!r} (ids: {', '.join(seen)})",
                                    source)
        if seen[sender] == "access point":
            raise ScenarioError(f"links[{index}][0]", f"{sender!r} is an access point: links start at nodes", source)
        if sender == receiver:
            raise ScenarioError(f"links[{index}]", f"a link from {sender!r} to itself", source)
        if (sender, receiver) in given:
            raise ScenarioError(f"links[{index}]", f"the link {sender} -> {receiver} is given twice", source)
        given.add((sender, receiver))


def _check_node_kind(node: Node, source: str) -> None:
    """A static node has a position and none of a flying node's keys; a flying node needs them."""
    given = node.model_fields_set
    if node.static:
        flying = [key for key in FLIGHT_KEYS if key in given and key not in ("speed", "mass", "drag", "rotor", "thrust")]
        if flying:
            raise ScenarioError(f"nodes.{node.id}.position", f"a node with {flying[0]!r} flies: it has no position "
                                "(give a path instead; a static node has only position, data, max_power and buffer)",
                                source)
        extra = [key for key in FLIGHT_KEYS if key in given]
        if extra:
            raise ScenarioError(f"nodes.{node.id}.{extra[0]}", f"a static node (it has a position) has no "
                                f"{extra[0]}: it does not fly", source)
        return
    _check_airframe(node, source)
    along_track = node.path is None or isinstance(node.path, AlongTrackPath)
    if along_track and node.altitude is None:
        raise ScenarioError(f"nodes.{node.id}.altitude", "required key is missing", source)
    if not along_track:
        for key in ("altitude", "lateral"):
            if key in given:
                raise ScenarioError(f"nodes.{node.id}.{key}", f"the path gives the coordinates: {key} applies only "
                                    "to the along-track forms ({start, end} or the default path)", source)


def _check_airframe(node: Node, source: str) -> None:
    """A flying node is fixed-wing (``drag`` and ``mass``) or rotary-wing (``rotor``, which has its
    weight in its induced power), never both; only a rotary node may hover (``speed.min: 0``)."""
    key = f"nodes.{node.id}"
    if node.rotor is not None:
        for other, why in (("drag", "a node is fixed-wing (drag) or rotary-wing (rotor), not both"),
                           ("mass", "a rotary node's weight is in its rotor.induced_power"),
                           ("thrust", "thrust bounds apply to fixed-wing nodes")):
            if getattr(node, other) is not None:
                raise ScenarioError(f"{key}.{other}", f"{why}; this node has rotor", source)
        if node.speed is None:
            raise ScenarioError(f"{key}.speed", "required key is missing", source)
        return
    for required in ("speed", "mass", "drag"):
        if getattr(node, required) is None:
            missing = "required key is missing" + (" (or rotor, for a rotary-wing node)" if required == "drag" else "")
            raise ScenarioError(f"{key}.{required}", missing, source)
    if isinstance(node.speed, SpeedRange) and node.speed.min == 0:
        raise ScenarioError(f"{key}.speed.min", "expected a positive speed: a fixed-wing node cannot hover (a "
                            "rotary-wing node, with rotor, may)", source)
    if node.initial_speed == 0:
        raise ScenarioError(f"{key}.initial_speed", "expected a positive speed: a fixed-wing node cannot hover",
                            source)
