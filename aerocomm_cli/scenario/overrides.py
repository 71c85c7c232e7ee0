"""``--set`` overrides and ``node_defaults`` merging: the effective scenario mapping.

Key paths are dotted (``nodes.U1.speed.min``), with nodes addressed by id or index.
"""

from __future__ import annotations

import copy
from typing import Any

import yaml

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario.messages import _unknown_key_message
from aerocomm_cli.scenario.nodes import STATIC_NODE_KEYS, Node
from aerocomm_cli.scenario.schema import _TOP_KEYS
from aerocomm_cli.scenario.yaml_io import _yaml_kind, parse_yaml_value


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
        merged["nodes"] = [_with_defaults(node, defaults) if isinstance(node, dict) else node for node in nodes]
    return merged


def _parse_override(override: str) -> tuple[str, Any]:
    """``"dotted.path=value"`` -> (path, value); values are YAML (``60``, ``"60 MB"``, ``true``, ``[1, 2]``).

    A value is held to the bounds of a scenario file (:func:`parse_yaml_value`: size, depth, aliases,
    expanded nodes, no complex keys); one that is not YAML is taken as text.

    Raises
    ------
    ScenarioError
        For a malformed override or a value past a bound.
    """
    key_path, separator, text = override.partition("=")
    key_path = key_path.strip()
    if not separator or not key_path:
        raise ScenarioError("", f"expected KEY=VALUE, got {_shortened(override)!r}", "--set")
    try:
        value = parse_yaml_value(text, "--set", key_path) if text.strip() else ""
    except yaml.YAMLError:
        value = text
    if value is None and text.strip() not in ("null", "Null", "NULL", "~"):
        value = text  # YAML read it as a comment ('# note'): the user meant the text
    return key_path, value


def _shortened(text: str, limit: int = 80) -> str:
    """``text`` cut to ``limit`` characters for a message."""
    return text if len(text) <= limit else f"{text[:limit]}..."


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


def _with_defaults(node: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """``defaults`` under ``node``, each key only where it applies: a static node (one with a
    ``position``) takes none of a flying node's keys, and a path given in coordinates takes
    no along-track ``altitude`` or ``lateral``."""
    applicable = dict(defaults)
    if "position" in node:
        applicable = {key: value for key, value in applicable.items() if key in STATIC_NODE_KEYS}
    path = node.get("path", applicable.get("path"))
    if isinstance(path, dict) and {"from", "to", "waypoints", "circle"} & set(path):
        applicable = {key: value for key, value in applicable.items() if key not in ("altitude", "lateral")}
    if "rotor" in node:  # a rotary node: the defaults' fixed-wing airframe is not its own
        applicable = {key: value for key, value in applicable.items() if key not in ("drag", "mass", "thrust")}
    elif "drag" in node:
        applicable.pop("rotor", None)
    # A copy of the defaults per node: an override of one node's nested key changes that node only.
    return {**copy.deepcopy(applicable), **node}
