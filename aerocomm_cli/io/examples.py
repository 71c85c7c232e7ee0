"""The example scenarios and sweeps shipped with aerocomm: list them, copy one out.

They are the repository's ``scenarios/`` folder, which pyproject.toml installs as the package
:data:`PACKAGE` (one copy of each file, in an editable install and in a wheel alike), and are
read with :mod:`importlib.resources`. An example's name is its file's stem; a sweep's is
``sweeps/STEM``, as the files lie (``scenarios/sweeps/data_load.yaml`` is ``sweeps/data_load``).

A sweep names its base scenario relative to itself (``base: ../paper_single_node.yaml``), so
:func:`copy` lays a sweep out as the package does: ``DIR/sweeps/data_load.yaml``, unchanged,
next to ``DIR/paper_single_node.yaml``, and ``aerocomm sweep DIR/sweeps/data_load.yaml`` runs.
"""

from __future__ import annotations

import posixpath
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from importlib.abc import Traversable
from pathlib import Path

from aerocomm_cli.errors import OutputError, ScenarioError
from aerocomm_cli.io.files import make_folder
from aerocomm_cli.scenario import parse_yaml_mapping

PACKAGE = "aerocomm_cli.examples_data"
"""The package the examples are installed as (the repository's ``scenarios/`` folder)."""

SWEEPS = "sweeps"
"""The subfolder of the sweep files."""

SUFFIX = ".yaml"


@dataclass(frozen=True)
class Example:
    """One shipped example.

    Attributes
    ----------
    name : str
        ``paper_single_node``; a sweep's is ``sweeps/data_load``.
    description : str
        The file's ``description:`` key ("" where it has none).
    file : str
        Its path in the package, ``/``-separated: ``sweeps/data_load.yaml``.
    base : str or None
        For a sweep, the package path of its base scenario (``paper_single_node.yaml``).
    command : str
        The command that runs it: ``sweep``, ``simulate`` (a scenario with a ``simulation`` section)
        or ``solve``.
    """

    name: str
    description: str
    file: str
    base: str | None = None
    command: str = "solve"

    @property
    def is_sweep(self) -> bool:
        return self.file.startswith(SWEEPS + "/")


def _root() -> Traversable:
    return resources.files(PACKAGE)


def _resource(file: str) -> Traversable:
    return _root().joinpath(*file.split("/"))


def _read(file: str) -> dict:
    return parse_yaml_mapping(_resource(file).read_text(encoding="utf-8"), f"{PACKAGE}:{file}")


def _example(file: str) -> Example:
    raw = _read(file)
    description = " ".join(str(raw.get("description") or "").split())
    base = None
    if file.startswith(SWEEPS + "/"):
        base = posixpath.normpath(posixpath.join(posixpath.dirname(file), str(raw.get("base", ""))))
        if base.startswith("../") or posixpath.isabs(base) or not _resource(base).is_file():
            raise ScenarioError("base", f"names {raw.get('base')!r}, which is not a shipped scenario",
                                f"{PACKAGE}:{file}")
    command = "sweep" if base is not None else "simulate" if "simulation" in raw else "solve"
    return Example(file[: -len(SUFFIX)], description, file, base, command)


def _files(folder: Traversable, prefix: str = "") -> list[str]:
    return sorted(prefix + entry.name for entry in folder.iterdir()
                  if entry.is_file() and entry.name.endswith(SUFFIX) and not entry.name.startswith("."))


def examples() -> list[Example]:
    """Every shipped example: the scenarios by name, then the sweeps."""
    return list(_shipped())


@lru_cache(maxsize=1)
def _shipped() -> tuple[Example, ...]:
    """The examples, read once: the package's files do not change while it runs (parsing the 18 of them,
    the 64-node swarms among them, takes 0.2 s)."""
    root = _root()
    files = _files(root)
    if root.joinpath(SWEEPS).is_dir():
        files += _files(root.joinpath(SWEEPS), SWEEPS + "/")
    return tuple(_example(file) for file in files)


def find(name: str) -> Example:
    """The example called ``name``; ``paper_single_node.yaml`` and a sweep's bare stem (``data_load``)
    are accepted too.

    Raises
    ------
    ScenarioError
        If there is none, listing the names there are.
    """
    known = examples()
    wanted = name.strip().replace("\\", "/").removeprefix("./")
    wanted = wanted.removesuffix(SUFFIX)
    by_name = {example.name: example for example in known}
    if wanted in by_name:
        return by_name[wanted]
    sweeps = [example for example in known if example.is_sweep and example.name == f"{SWEEPS}/{wanted}"]
    if sweeps:
        return sweeps[0]
    raise ScenarioError("", f"no example named {name!r}; the examples are: {', '.join(by_name)}")


@contextmanager
def example_path(name: str) -> Iterator[Path]:
    """A file system path to the shipped example ``name``, for as long as the ``with`` lasts."""
    with resources.as_file(_resource(find(name).file)) as path:
        yield path


def text(name: str) -> str:
    """The shipped file of example ``name``, as it is."""
    return _resource(find(name).file).read_text(encoding="utf-8")


def copy(name: str, folder: str | Path = ".") -> Path:
    """Copy the example ``name`` into ``folder`` (created if needed), byte for byte; return the copy.

    A sweep goes to ``folder/sweeps/`` and its base scenario next to that folder, where its
    ``base:`` points; a base already there that is identical to the shipped one is kept.

    Raises
    ------
    ScenarioError
        If there is no such example.
    OutputError
        If the copy would overwrite a file (or a base scenario there differs from the shipped
        one), or cannot be written. Nothing is written then.
    """
    example = find(name)
    folder = Path(folder)
    target = folder.joinpath(*example.file.split("/"))
    if target.exists() or target.is_symlink():
        raise _exists(target)
    writes = [(example.file, target)]
    if example.base is not None:
        base_target = folder.joinpath(*example.base.split("/"))
        if base_target.exists() or base_target.is_symlink():
            if not _same(base_target, example.base):
                raise OutputError(f"{base_target} already exists and differs from the shipped {example.base}, which "
                                  f"{example.name} is based on; not overwriting it (remove it, or copy into another "
                                  "folder)")
        else:
            writes.insert(0, (example.base, base_target))
    for file, path in writes:
        _write_new(path, _resource(file).read_bytes())
    return target


def _exists(path: Path) -> OutputError:
    return OutputError(f"{path} already exists; not overwriting it (remove it, or copy into another folder)")


def _same(path: Path, file: str) -> bool:
    try:
        return path.is_file() and path.read_bytes() == _resource(file).read_bytes()
    except OSError:
        return False


def _write_new(path: Path, content: bytes) -> None:
    """Write ``path``, which must not exist (checked by the file system, not before)."""
    make_folder(path.parent)
    try:
        handle = path.open("xb")
    except FileExistsError:
        raise _exists(path) from None
    except OSError as error:
        raise OutputError(f"cannot write {path}: {error.strerror or error}") from None
    try:
        with handle:
            handle.write(content)
    except OSError as error:  # disk full: leave no half file behind
        path.unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {error.strerror or error}") from None
