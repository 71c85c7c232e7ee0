"""Scenario files: the pydantic schema, YAML loading, ``--set`` overrides.

Every quantity is stored in SI (see :mod:`aerocomm_cli.units`). Unknown keys are
errors, and every error names the dotted key path it concerns, with nodes
addressed by id (``nodes.U1.speed.min``).

This module loads and validates a scenario; the work is split over
:mod:`.schema` (the models), :mod:`.yaml_io` (safe YAML),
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
from aerocomm_cli.scenario.schema import (
    ACCESS_POINT,
    MAX_INTERVALS,
    MAX_NODES,
    AccessPoint,
    Drag,
    DragCoefficients,
    DragPhysical,
    Node,
    PathSpec,
    Radio,
    Scenario,
    SolverOptions,
    SpeedRange,
    ThrustRange,
    scenario_json_schema,
)
from aerocomm_cli.scenario.yaml_io import dump_yaml, parse_yaml_mapping, read_yaml_mapping

__all__ = [
    "ACCESS_POINT",
    "MAX_INTERVALS",
    "MAX_NODES",
    "AccessPoint",
    "Drag",
    "DragCoefficients",
    "DragPhysical",
    "Node",
    "PathSpec",
    "Radio",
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
    effective = resolve_overrides(raw, overrides, source=str(path))
    try:
        scenario = scenario_from_dict(effective, source=str(path), default_name=path.stem)
    except ScenarioError as error:
        raise _blame_node_defaults(error, raw, overrides) from None
    return scenario, dump_yaml(effective)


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
