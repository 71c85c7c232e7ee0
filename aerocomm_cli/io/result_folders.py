"""Result folders: one per scenario text, so that the results of two scenarios never share one.

A command writes into ``<output>/<name>/``: the scenario's name made safe for a file system, with a
short digest of the name where making it safe changed it (``my run`` and ``my/run`` both fold to
``my_run``, and are told apart), and with a short digest of the overrides where ``--set`` gave any
(a variant gets a folder of its own). Every result folder holds ``scenario.yaml``, the scenario text
its results were made from (after overrides). A command replaces its own result files whatever text
they came from, but refuses to write next to another command's results of another text, unless
``--force`` says to replace them (they are then removed; the user's other files stay).
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from aerocomm_cli.errors import OutputError
from aerocomm_cli.io.files import SCENARIO_RECORD, is_comparison_file, is_simulation_file, is_solution_file

_SHORT_DIGEST = 8
"""Hexadecimal digits of the digests in folder names."""


def short_digest(text: str) -> str:
    """The first :data:`_SHORT_DIGEST` hexadecimal digits of the SHA-256 of ``text``."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:_SHORT_DIGEST]


def safe_name(name: str) -> str:
    """``name`` as a folder name: runs of characters other than ``A-Za-z0-9._-`` become ``_``; where that
    changed it, a short digest of ``name`` follows, so that names that fold alike stay apart."""
    folded = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "unnamed"
    return folded if folded == name else f"{folded}-{short_digest(name)}"


def result_folder(output: str | Path, name: str, overrides: Sequence[str] = ()) -> Path:
    """Where the results of scenario ``name`` (with ``overrides``, as given on the command line) go."""
    folder = safe_name(name)
    if overrides:
        folder += f"-set-{short_digest(chr(10).join(overrides))}"
    return Path(output) / folder


def is_result_file(name: str) -> bool:
    """Whether a file name is one that some command writes as (part of) a result."""
    return is_solution_file(name) or is_comparison_file(name) or is_simulation_file(name)


@dataclass(frozen=True)
class Claim:
    """A result folder a command may write, for one scenario text."""

    folder: Path
    scenario_text: str
    stale: tuple[Path, ...] = ()
    """Result files of another scenario text, to remove before writing (``--force``)."""

    def prepare(self) -> Path:
        """Remove the stale results; returns the folder (the writers record the scenario text with their
        files, :func:`aerocomm_cli.io.files.write_scenario_record`).

        Raises
        ------
        OutputError
            If a file cannot be removed.
        """
        for path in self.stale:
            try:
                path.unlink(missing_ok=True)
            except OSError as error:
                raise OutputError(f"cannot replace {path}: {error.strerror or error}") from None
        return self.folder


def claim(folder: str | Path, scenario_text: str, owns: Callable[[str], bool], *, force: bool = False) -> Claim:
    """The right to write results of ``scenario_text`` into ``folder``, for a command that writes the
    result files ``owns`` claims: the folder holds no results of another scenario text but those the
    command replaces anyway, or ``force`` removes them.

    Raises
    ------
    OutputError
        If ``folder`` holds results of another command made from another scenario text (or results
        that do not say which) and ``force`` is not given; nothing is written then.
    """
    folder = Path(folder)
    record = folder / SCENARIO_RECORD
    try:
        recorded = record.read_text(encoding="utf-8") if record.is_file() else None
    except (OSError, UnicodeDecodeError):
        recorded = None
    if recorded == scenario_text or not folder.is_dir():
        return Claim(folder, scenario_text)
    others = sorted(entry for entry in folder.iterdir()
                    if is_result_file(entry.name) and entry.name != SCENARIO_RECORD and not owns(entry.name))
    if not others or force:
        return Claim(folder, scenario_text, stale=tuple(others))
    which = ("of another scenario text (its scenario.yaml differs)" if recorded is not None
             else f"that do not say which scenario they are of (no {SCENARIO_RECORD})")
    raise OutputError(f"{folder} holds results {which}, {others[0].name} among them: write elsewhere with "
                      "--output, or replace them with --force")
