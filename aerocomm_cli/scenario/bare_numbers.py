"""What a bare number in an override was read as, for a key that has units.

``--set nodes.U1.data=60`` sets 60 bit, not 60 MB: a number without a unit is in SI, as in a
scenario file. :func:`bare_number_notes` says so, one line per such override, for the command
line to print on stderr; overrides of keys without units (``solver.intervals=800``) and values
with units (``nodes.U1.data="60 MB"``) get none. The unit of a key is read from the scenario's
JSON Schema (:func:`aerocomm_cli.scenario.schema.scenario_json_schema`), so every quantity the
schema has is covered.
"""

from __future__ import annotations

import functools
import math
import re
import types
import typing
from collections.abc import Iterable, Sequence
from typing import Any

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.core.units import _COMMON, split_number_unit

SI_UNITS = frozenset({"m", "s", "m/s", "bit", "kg", "W", "N", "Hz", "kg/m^3", "m^2", "kg/m", "kg*m^3/s^4", "radian"})
"""The units a bare number is read in that are SI (a memory size is in bytes, a level in dB)."""
UNIT_NAMES = {"km": "kilometres", "min": "minutes", "km/h": "kilometres per hour", "MB": "megabytes",
              "GB": "gigabytes", "kHz": "kilohertz", "GHz": "gigahertz", "deg": "degrees"}
"""The units the notes suggest, in words."""
_NUMBER_IN_UNIT = re.compile(r"^(?P<what>.+) in (?P<unit>\S+)$")
"""The description of a quantity's number in the schema: ``data amount in bit``."""
_EXAMPLE = re.compile(r"e\.g\. '(?P<example>[^']+)'")
"""The example in the description of a quantity's text: ``data amount with units, e.g. '75 MB'``."""


def bare_number_notes(overrides: Iterable[str]) -> list[str]:
    """One line per override that gives a key with units a bare number (or a list of them).

    Parameters
    ----------
    overrides
        ``"dotted.path=value"`` strings, as ``--set`` takes them.

    Returns
    -------
    list of str
        ``note: nodes.U1.data=60 read as 60 bit (SI) = 7.5e-06 MB; write nodes.U1.data="60 MB" for
        megabytes``;
        nothing for an override that is malformed or names no quantity (loading reports those).
    """
    from aerocomm_cli.scenario.overrides import _parse_override

    notes = []
    for text in overrides:
        try:
            key_path, value = _parse_override(text)
        except ScenarioError:
            continue
        if isinstance(value, dict):  # {min: 30, max: 100}: each bare number of the mapping, at any depth
            readings = [(key, item, unit_of(f"{key_path}.{key}", listed=isinstance(item, list)))
                        for key, item in _leaves(value) if _bare(item)]
            readings = [f"{key} {_shown(item)} {quantity[0]}" for key, item, quantity in readings if quantity]
            if readings:
                notes.append(f"note: {key_path}={text.partition('=')[2].strip()} read as {', '.join(readings)} "
                             "(a bare number is in SI)")
            continue
        if not _bare(value):
            continue
        quantity = unit_of(key_path, listed=isinstance(value, list))
        if quantity is None:
            continue
        unit, example_unit = quantity
        written = value.strip() if isinstance(value, str) else text.partition("=")[2].strip()  # "60" as 60
        note = f"note: {key_path}={written} read as {written} {unit}" + (" (SI)" if unit in SI_UNITS else "")
        size = _COMMON.get(example_unit, ("", None))
        if unit in SI_UNITS and size[0] == unit and size[1] and example_unit != unit and not isinstance(value, list):
            note += f" = {float(written) / size[1]:.6g} {example_unit}"  # 60 bit (SI) = 7.5e-06 MB
        if example_unit and example_unit != unit and not isinstance(value, list):
            name = UNIT_NAMES.get(example_unit)
            note += f'; write {key_path}="{written} {example_unit}"' + (f" for {name}" if name else "")
        notes.append(note)
    return notes


def _leaves(mapping: dict[Any, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Every value of a nested mapping that is not itself a mapping, with its dotted key."""
    leaves = []
    for key, item in mapping.items():
        if isinstance(item, dict):
            leaves += _leaves(item, f"{prefix}{key}.")
        else:
            leaves.append((f"{prefix}{key}", item))
    return leaves


def _shown(value: Any) -> str:
    """A value as the user wrote it, near enough: ``30``, ``1e5``, ``[0, 0, 100]``."""
    return "[" + ", ".join(map(_shown, value)) + "]" if isinstance(value, list) else str(value).strip()


def _bare(value: Any) -> bool:
    """A number without a unit (as YAML reads it, or text such as ``1e5``, which YAML reads as text),
    or a non-empty list of them."""
    def number(item: Any) -> bool:
        if isinstance(item, str):
            split = split_number_unit(item)
            return split is not None and not split[1] and math.isfinite(split[0])
        return isinstance(item, (int, float)) and not isinstance(item, bool)

    return number(value) or (isinstance(value, list) and bool(value) and all(number(item) for item in value))


def unit_of(key_path: str, listed: bool = False) -> tuple[str, str] | None:
    """The unit a bare number at ``key_path`` is read in, and the unit of the schema's example.

    Parameters
    ----------
    key_path
        Dotted, as ``--set`` takes it (``nodes.U1.speed.max``; a list's entries by id or index).
    listed
        The value is a list of numbers: the unit of the list's entries.

    Returns
    -------
    (unit, example unit) or None
        None where the key has no units (``solver.intervals``, a dimensionless number), is
        unknown, or its forms disagree on a unit.
    """
    if not _may_be_a_quantity(key_path.split(".")):
        return None  # solver.intervals: no JSON Schema to build (it takes 50 ms)
    schema = _schema()
    options = [schema]
    for part in key_path.split("."):
        options = [child for option in _alternatives(options, schema) for child in _children(option, part)]
        if not options:
            return None
    if listed:
        options = [child for option in _alternatives(options, schema) for child in _children(option, "0")]
    units, examples = set(), []
    for option in _alternatives(options, schema):
        description = option.get("description", "")
        if option.get("type") == "number" and (match := _NUMBER_IN_UNIT.match(description)):
            units.add(match.group("unit"))
        elif option.get("type") == "string" and (match := _EXAMPLE.search(description)):
            examples.append(match.group("example"))
    if len(units) != 1 or units == {"dimensionless"}:
        return None
    unit = units.pop()
    example_unit = next((example.split(" ", 1)[1] for example in examples if " " in example), "")
    return unit, example_unit


def _may_be_a_quantity(parts: list[str]) -> bool:
    """Whether a key path can address a number that is not an integer (a quantity, or a mapping of
    them such as a speed range), by the scenario's models: a cheap test before the JSON Schema."""
    from pydantic import BaseModel

    from aerocomm_cli.scenario.schema import Scenario

    if parts[:1] == ["node_defaults"]:  # not a field of the model: its keys are a node's
        parts = ["nodes", "0", *parts[1:]]
    kinds: list[Any] = [Scenario]
    for part in parts:
        found: list[Any] = []
        for kind in _members(kinds):
            if isinstance(kind, type) and issubclass(kind, BaseModel):
                field = kind.model_fields.get(part) or next(
                    (field for field in kind.model_fields.values() if field.alias == part), None)
                if field is not None:
                    found.append(field.annotation)
            elif typing.get_origin(kind) in (list, tuple):
                found += [arg for arg in typing.get_args(kind) if arg is not Ellipsis]
        kinds = found
    return any(kind is float or (isinstance(kind, type) and issubclass(kind, BaseModel)) or typing.get_origin(kind)
               in (list, tuple) for kind in _members(kinds))


def _members(kinds: list[Any]) -> list[Any]:
    """``kinds`` with every ``Annotated`` unwrapped and every union spread into its members."""
    spread, pending = [], list(kinds)
    while pending:
        kind = pending.pop()
        origin = typing.get_origin(kind)
        if origin is typing.Annotated:
            pending.append(typing.get_args(kind)[0])
        elif origin in (typing.Union, types.UnionType):
            pending += list(typing.get_args(kind))
        else:
            spread.append(kind)
    return spread


@functools.cache
def _schema() -> dict[str, Any]:
    from aerocomm_cli.scenario.schema import scenario_json_schema

    return scenario_json_schema()


def _alternatives(options: Sequence[dict[str, Any]], schema: dict[str, Any]) -> list[dict[str, Any]]:
    """``options`` with every ``$ref`` resolved and every ``anyOf``/``oneOf``/``allOf`` spread into its
    members (a member may itself be a mapping of keys, a list or a number)."""
    spread: list[dict[str, Any]] = []
    pending = list(options)
    while pending:
        option = pending.pop(0)
        if not isinstance(option, dict):
            continue
        if "$ref" in option:
            pending.insert(0, _resolve(option["$ref"], schema))
            continue
        members = [member for key in ("anyOf", "oneOf", "allOf") for member in option.get(key, [])]
        if members:
            pending[:0] = members
            if not {"properties", "items", "prefixItems", "type"} & set(option):
                continue
        spread.append(option)
    return spread


def _resolve(reference: str, schema: dict[str, Any]) -> dict[str, Any]:
    target: Any = schema
    for part in reference.removeprefix("#/").split("/"):
        target = target.get(part, {}) if isinstance(target, dict) else {}
    return target if isinstance(target, dict) else {}


def _children(option: dict[str, Any], part: str) -> list[Any]:
    """The schemas ``part`` of a key path addresses inside ``option``: a key of a mapping, an entry of a
    list (by index, or by id for a list of mappings such as ``nodes``)."""
    found = []
    properties = option.get("properties")
    if isinstance(properties, dict) and part in properties:
        found.append(properties[part])
    prefix = option.get("prefixItems")
    if isinstance(prefix, list) and part.isdigit() and int(part) < len(prefix):
        found.append(prefix[int(part)])
    elif isinstance(option.get("items"), dict):
        found.append(option["items"])
    return found
