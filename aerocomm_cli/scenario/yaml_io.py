"""Safe YAML reading and writing: a mapping or a one-line :class:`ScenarioError`.

The loader is a ``SafeLoader`` that also rejects duplicate keys and alias bombs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from aerocomm_cli.errors import ScenarioError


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


def dump_yaml(raw: dict[str, Any]) -> str:
    return yaml.safe_dump(raw, sort_keys=False, allow_unicode=True)
