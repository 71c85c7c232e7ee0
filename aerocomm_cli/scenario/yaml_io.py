"""Safe YAML reading and writing: a mapping or a one-line :class:`ScenarioError`.

The loader is a ``SafeLoader`` that also rejects duplicate keys, complex (non-scalar)
keys, recursive aliases and input beyond fixed bounds: more than :data:`MAX_BYTES`
bytes, nesting deeper than :data:`MAX_DEPTH` levels, more than :data:`MAX_ALIASES`
aliases, or a document of more than :data:`MAX_NODES` nodes once its aliases are
expanded. The bounds are checked on the composed node graph, where an alias is a
reference to its anchor's node: nothing is expanded until every bound holds. Merge
keys (``<<: *defaults``) are supported. Files and ``--set`` values
(:func:`parse_yaml_value`) are held to the same bounds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from aerocomm_cli.errors import ScenarioError

MAX_BYTES = 4 * 1024 * 1024
"""The largest YAML text read [bytes]: a scenario is a few kilobytes, a long waypoint list a few hundred."""
MAX_DEPTH = 64
"""The deepest nesting of mappings and sequences: a scenario nests about six levels."""
MAX_ALIASES = 100
"""A scenario needs a few YAML aliases at most; nested ones expand exponentially (a 'billion laughs')."""
_MAX_ALIASES = MAX_ALIASES
MAX_NODES = 200_000
"""The most YAML nodes (scalars, sequences, mappings) a document may hold with its aliases expanded."""
_MERGE_TAG = "tag:yaml.org,2002:merge"


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    dict
        The mapping it holds.

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not UTF-8, is too large, or does not hold a
        valid, bounded YAML mapping (:func:`parse_yaml_mapping`).
    """
    source = str(path)
    try:
        with open(path, "rb") as stream:
            raw_bytes = stream.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError("", "no such file", source) from None
    except IsADirectoryError:
        raise ScenarioError("", "is a directory, expected a YAML file", source) from None
    except OSError as error:
        raise ScenarioError("", f"cannot read: {error.strerror or error}", source) from None
    if len(raw_bytes) > MAX_BYTES:
        raise ScenarioError("", f"larger than {MAX_BYTES // 1024 // 1024} MiB, expected a scenario of a few kB",
                            source)
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError("", f"not UTF-8 text (byte {error.start})", source) from None
    return parse_yaml_mapping(text, source)


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe loader that bounds nesting and aliases while composing, and rejects a key given
    twice in one mapping (PyYAML keeps the last) while constructing.

    Parameters
    ----------
    stream
        The YAML text.
    source
        Where it came from, for messages.
    key_path
        The key path of the whole document, for messages.
    """

    def __init__(self, stream: str, source: str = "", key_path: str = "") -> None:
        super().__init__(stream)
        self.aliases = 0
        self.depth = 0
        self.source, self.key_path = source, key_path

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node | None:
        """Compose one node, refusing the alias past :data:`MAX_ALIASES` and the level past :data:`MAX_DEPTH`
        (PyYAML's composer recurses once per level: without the bound, deep input ends in RecursionError)."""
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise ScenarioError(self.key_path, f"line {mark.line + 1}, column {mark.column + 1}: more than "
                                    f"{MAX_ALIASES} aliases: a scenario needs only a few", self.source)
        elif self.check_event(yaml.CollectionStartEvent):
            if self.depth >= MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise ScenarioError(self.key_path, f"line {mark.line + 1}, column {mark.column + 1}: nested more "
                                    f"than {MAX_DEPTH} levels deep, expected a scenario of a few levels", self.source)
            self.depth += 1
            try:
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1
        return super().compose_node(parent, index)

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        """Construct one node; a scalar Python refuses (an integer of 5000 digits, the date 2001-13-45)
        is a YAML error at its position, not a ValueError."""
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, OverflowError) as error:
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {node.value!r:.40}: {error}" if isinstance(node, yaml.ScalarNode)
                else str(error), node.start_mark) from None

    def construct_scalar(self, node: yaml.ScalarNode) -> Any:
        """A scalar's text; a NUL character (``"\\0"``) is refused: names become file names and HDF5 strings."""
        value = super().construct_scalar(node)
        if isinstance(value, str) and "\0" in value:
            mark = node.start_mark
            raise ScenarioError(self.key_path, f"line {mark.line + 1}, column {mark.column + 1}: a NUL character "
                                "(\\0) in a value, expected printable text", self.source)
        return value

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        """A mapping whose explicit keys are distinct; keys merged in with ``<<`` may be overridden."""
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == _MERGE_TAG:
                continue
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _load_bounded(text: str, source: str, key_path: str = "") -> Any:
    """The value of the YAML document ``text``, built only once every bound holds.

    Parameters
    ----------
    text
        The YAML text.
    source
        Where it came from, for messages.
    key_path
        The key path of the whole document (a ``--set`` key), prefixed to key paths in messages.

    Raises
    ------
    ScenarioError
        Past a bound, or for a complex key or a recursive alias.
    yaml.YAMLError
        For a syntax error.
    """
    if len(text) > MAX_BYTES or len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise ScenarioError(key_path, f"larger than {MAX_BYTES // 1024 // 1024} MiB, expected a scenario of a few kB",
                            source)
    loader = _UniqueKeyLoader(text, source, key_path)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:  # the depth bound holds well before; a deep caller stack is the only way here
            raise ScenarioError(key_path, f"nested too deep, expected at most {MAX_DEPTH} levels", source) from None
        if node is None:
            return None
        _check_graph(node, source, key_path)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _check_graph(root: yaml.Node, source: str, key_path: str) -> None:
    """Refuse complex keys, recursive aliases and more than :data:`MAX_NODES` expanded nodes in the node
    graph under ``root``, without expanding it: each distinct node is visited once, its expanded size
    memoized (an alias is the same node object as its anchor)."""
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()

    def size(node: yaml.Node, path: tuple[str, ...]) -> int:
        known = sizes.get(id(node))
        if known is not None:
            return known
        if id(node) in open_nodes:
            raise ScenarioError(_join(key_path, path), "a recursive alias (a value that contains itself), expected "
                                "a tree of values", source)
        if isinstance(node, yaml.ScalarNode):
            sizes[id(node)] = 1
            return 1
        open_nodes.add(id(node))
        total = 1
        if isinstance(node, yaml.SequenceNode):
            for index, item in enumerate(node.value):
                total += size(item, (*path, _item_name(item, index)))
        else:
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    kind = "sequence" if isinstance(key_node, yaml.SequenceNode) else "mapping"
                    mark = key_node.start_mark
                    raise ScenarioError(_join(key_path, path), f"the key {_text_of(key_node)} (line {mark.line + 1}, "
                                        f"column {mark.column + 1}) is a {kind}, expected a plain name", source)
                total += 1
                total += size(value_node, (*path, str(key_node.value)) if key_node.tag != _MERGE_TAG else path)
        open_nodes.discard(id(node))
        if total > MAX_NODES:
            raise ScenarioError(_join(key_path, path), f"expands to more than {MAX_NODES} values with its aliases, "
                                "expected a scenario of a few hundred", source)
        sizes[id(node)] = total
        return total

    size(root, ())


def _text_of(node: yaml.Node, limit: int = 40) -> str:
    """The YAML text of ``node`` on one line, cut to ``limit`` characters."""
    start, end = node.start_mark, node.end_mark
    text = start.buffer[start.index:end.index] if start.buffer is not None and end is not None else ""
    text = " ".join(text.replace("\0", "").split()) or "?"
    return repr(text if len(text) <= limit else f"{text[:limit]}...")


def _item_name(item: yaml.Node, index: int) -> str:
    """A sequence item in a key path: a mapping's scalar ``id`` (``nodes.U1``), else its index."""
    if isinstance(item, yaml.MappingNode):
        for key_node, value_node in item.value:
            if isinstance(key_node, yaml.ScalarNode) and key_node.value == "id" and isinstance(value_node, yaml.ScalarNode):
                return str(value_node.value)
    return str(index)


def _join(prefix: str, path: tuple[str, ...]) -> str:
    return ".".join(part for part in (prefix, *path) if part)


def parse_yaml_mapping(text: str, source: str) -> dict[str, Any]:
    """Parse YAML text that must hold a mapping.

    Parameters
    ----------
    text
        The YAML text.
    source
        Where it came from, for messages.

    Returns
    -------
    dict
        The mapping.

    Raises
    ------
    ScenarioError
        For a syntax error, input past a bound (size, depth, aliases, expanded nodes), a complex key,
        or a document that is not a mapping.
    """
    try:
        data = _load_bounded(text, source)
    except yaml.YAMLError as error:
        raise ScenarioError("", _yaml_message(error), source) from None
    if data is None:
        raise ScenarioError("", "the file is empty, expected a mapping of scenario keys", source)
    if not isinstance(data, dict):
        raise ScenarioError("", f"expected a mapping of scenario keys, got a {_yaml_kind(data)}", source)
    return data


def parse_yaml_value(text: str, source: str, key_path: str = "") -> Any:
    """Parse the YAML text of one value (a ``--set`` value), held to the bounds of a file.

    Parameters
    ----------
    text
        The YAML text.
    source
        Where it came from, for messages (``--set``).
    key_path
        The key the value is for, named in messages.

    Returns
    -------
    Any
        The value (None for an empty document).

    Raises
    ------
    ScenarioError
        Past a bound, or for a complex key or a recursive alias.
    yaml.YAMLError
        For a syntax error (a ``--set`` value that is not YAML is taken as text).
    """
    return _load_bounded(text, source, key_path)


def _yaml_message(error: yaml.YAMLError) -> str:
    """One line: where the parser failed and, for an unclosed construct, where it began."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or (str(error).splitlines() or [type(error).__name__])[0]
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    message = f"{where}YAML syntax error: {problem}"
    context, context_mark = getattr(error, "context", None), getattr(error, "context_mark", None)
    if context and context_mark is not None and (mark is None or context_mark.line != mark.line):
        message += f" ({context} at line {context_mark.line + 1}, column {context_mark.column + 1})"
    return " ".join(message.split())


def _yaml_kind(value: object) -> str:
    return {list: "list", str: "string", int: "number", float: "number", bool: "boolean"}.get(
        type(value), type(value).__name__
    )


def dump_yaml(raw: dict[str, Any]) -> str:
    """``raw`` as YAML text, keys in their order.

    Parameters
    ----------
    raw
        A mapping of plain values.

    Returns
    -------
    str
        The YAML text.
    """
    return yaml.safe_dump(raw, sort_keys=False, allow_unicode=True)
