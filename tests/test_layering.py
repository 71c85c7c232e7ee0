"""The package's layering: every import runs down the layers, no module is part of a circle, and
the command line is built on the API alone.

The graph is read from the source (``ast``), every ``import`` statement, at module level or inside
a function (a lazy import is still a dependency); imports under ``if TYPE_CHECKING:`` are for type
annotations only and are left out.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "aerocomm_cli"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("aerocomm_cli", "aerocomm_cli.errors", "aerocomm_cli.core"),
    ("aerocomm_cli.scenario",),
    ("aerocomm_cli.model",),
    ("aerocomm_cli.limits",),
    ("aerocomm_cli.methods",),
    ("aerocomm_cli.verification",),
    ("aerocomm_cli.pipeline",),
    ("aerocomm_cli.analysis",),
    ("aerocomm_cli.io",),
    ("aerocomm_cli.figures",),
    ("aerocomm_cli.runs",),
    ("aerocomm_cli.api",),
    ("aerocomm_cli.cli", "aerocomm_cli.__main__"),
)
"""Bottom first: a module may import its own layer and those below it. ``aerocomm_cli`` itself is
only the package's lazy front door (``__init__.py`` imports nothing of its own at import time)."""

CLI_MAY_IMPORT = ("aerocomm_cli.errors", "aerocomm_cli.api", "aerocomm_cli.cli")
"""What the command line's modules may import of the package (besides ``aerocomm_cli`` itself, for
``__version__``): the API, its errors and their own."""



def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _type_checking_only(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and isinstance(test, ast.Name) and test.id == "TYPE_CHECKING"


def _imports(name: str, path: Path) -> set[str]:
    """The package's modules that ``name`` imports (a name imported from a package counts as its
    module where it is one, else as the package)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if _type_checking_only(node):
            return
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source.split(".")[0] == "aerocomm_cli":
                for alias in node.names:
                    candidate = f"{source}.{alias.name}"
                    found.add(candidate if candidate in MODULES else source)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.split(".")[0] == "aerocomm_cli")
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    found.discard(name)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def layer_of(name: str) -> int:
    """The index in :data:`LAYERS` of the most specific prefix naming ``name``."""
    best, best_length = None, -1
    for index, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (name == prefix or name.startswith(prefix + ".")) and len(prefix) > best_length:
                best, best_length = index, len(prefix)
    assert best is not None, f"{name} is in no layer: add it to LAYERS"
    return best


def test_every_module_is_in_a_layer() -> None:
    for name in MODULES:
        layer_of(name)


def test_no_module_imports_from_a_layer_above_its_own() -> None:
    upward = sorted(f"{name} -> {target}" for name, targets in GRAPH.items() for target in targets
                    if layer_of(target) > layer_of(name))
    assert upward == [], "imports run upward:\n" + "\n".join(upward)


def _circles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in GRAPH.get(node, ()):
            if target not in index:
                connect(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for node in sorted(GRAPH):
        if node not in index:
            connect(node)
    return circles


def test_no_modules_import_each_other_in_a_circle() -> None:
    circles = _circles()
    assert circles == [], "circles of imports:\n" + "\n".join(" <-> ".join(circle) for circle in circles)


def test_the_command_line_is_built_on_the_api_alone() -> None:
    beyond = sorted(f"{name} -> {target}" for name, targets in GRAPH.items()
                    if layer_of(name) == len(LAYERS) - 1 for target in targets
                    if target != "aerocomm_cli"
                    and not any(target == allowed or target.startswith(allowed + ".") for allowed in CLI_MAY_IMPORT))
    assert beyond == [], "the CLI reaches past the API:\n" + "\n".join(beyond)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_is_longer_than_600_lines(name: str) -> None:
    lines = MODULES[name].read_text(encoding="utf-8").count("\n")
    assert lines <= 600, f"{MODULES[name].relative_to(PACKAGE.parent)} has {lines} lines: split it along its jobs"


def test_the_graph_sees_lazy_imports() -> None:
    """A function-level import is a dependency too (the CLI imports the API inside its commands)."""
    assert "aerocomm_cli.api" in GRAPH["aerocomm_cli.cli.solve"]
    assert "aerocomm_cli.analysis.capacity" in GRAPH["aerocomm_cli.api"]
