"""Pydantic validation errors as one-line :class:`ScenarioError` with a dotted key path.

Nodes are addressed by id (``nodes.U1.speed.min``); an unknown key suggests the
closest allowed one.
"""

from __future__ import annotations

import difflib
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario.channels import CHANNEL_MODELS, CHANNEL_TAG_MODELS
from aerocomm_cli.scenario.fields import _SAFE_ID
from aerocomm_cli.scenario.nodes import TAG_MODELS
from aerocomm_cli.scenario.schema import MAX_NODES, Scenario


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
    if kind == "union_tag_invalid":  # the one union told apart by a value: radio.channel's model
        expected = " or ".join(CHANNEL_MODELS)
        return ScenarioError(f"{key_path}.model", f"expected {expected}, got {first['ctx']['tag']}", source)
    if kind == "union_tag_not_found":
        return ScenarioError(key_path, f"expected a mapping such as {{model: {CHANNEL_MODELS[0]}}}, got "
                             f"{_short(first.get('input'))}", source)
    message = first["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        message = message.removeprefix(prefix)
    if kind == "too_long" and key_path == "nodes":
        return ScenarioError(key_path, f"at most {MAX_NODES} nodes are supported (the size the methods and the "
                             f"verification are built and tested for), got {len(first['input'])}", source)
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


_ERROR_PRIORITY = {"extra_forbidden": 0, "missing": 2, "none_required": 3, "literal_error": 4}


def _most_relevant(errors: list[dict[str, Any]]) -> dict[str, Any]:
    """The error to report: an unknown key first (a misspelt required key is also
    reported missing under its right name), then wrong values, then missing keys;
    the ``None`` branch of an optional field is noise, and so is a word (``speed: cruise``)
    beside a mapping or a number that was meant."""
    return min(errors, key=lambda err: _ERROR_PRIORITY.get(err["type"], 1))


_TAG_MODELS = {**TAG_MODELS, **CHANNEL_TAG_MODELS}
_LOCATION_TAGS = {"float", "none", "str", *_TAG_MODELS}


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
            addressable = node_id is not None and _SAFE_ID.fullmatch(str(node_id))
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
        if part in _TAG_MODELS:
            model = _TAG_MODELS[part]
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
