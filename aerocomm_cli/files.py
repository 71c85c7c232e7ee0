"""Atomic file writes: a temporary name in the same folder, then a rename.

A reader (or a crash) never sees half a file, and an existing file is replaced
whole or not at all.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from aerocomm_cli.errors import OutputError


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_read_umask()
"""Mode of written files: mkstemp creates 0600 files, results should be readable as usual."""


def make_folder(folder: str | Path) -> Path:
    """Create ``folder`` (and its parents) if needed.

    Raises
    ------
    OutputError
        If it cannot be created (a file in the way, no permission).
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create the output folder {folder}: {error.strerror or error}") from None
    return folder


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; rename it onto ``target`` on success.

    On any exception the temporary file is removed and ``target`` is untouched.

    Raises
    ------
    OutputError
        If the folder cannot be created or the file cannot be written.
    """
    target = Path(target)
    make_folder(target.parent)
    try:
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror or error}") from None
    os.close(handle)
    temporary = Path(name)
    os.chmod(temporary, _FILE_MODE)
    try:
        yield temporary
        os.replace(temporary, target)
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror or error}") from None
    finally:
        temporary.unlink(missing_ok=True)


def write_json(target: str | Path, data: Any) -> None:
    """Write ``data`` as indented JSON, atomically."""
    with atomic_path(target) as temporary:
        temporary.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def folder_name(name: str) -> str:
    """A scenario or sweep name as a safe folder name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "unnamed"


FIGURE_FORMATS = ("png", "pdf", "svg")
"""File formats of figures (:func:`aerocomm_cli.plots.write_figures`); here, away from matplotlib,
so that ``--help`` and ``solve --no-plots`` do not import it."""

_FIGURE_NAMES = re.compile(r"(node_.+|buffers|geometry|energy|mac_.+|capacity_region_.+)\.(png|pdf|svg)")


def figure_files(folder: str | Path) -> list[Path]:
    """The figures :func:`aerocomm_cli.plots.write_figures` may have written into ``folder`` (by their names)."""
    folder = Path(folder)
    return sorted(path for path in folder.glob("*") if _FIGURE_NAMES.fullmatch(path.name)) if folder.is_dir() else []
