"""The sweep's table, ``sweep.csv``: one line per finished point, appended in one write.

A killed sweep loses no finished point (each line is one ``O_APPEND`` write,
flushed to disk) and leaves at most a torn last line, which is dropped on resume.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.files import atomic_path
from aerocomm_cli.sweep.points import Sweep


def _csv_line(values: Iterable[Any]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(values)
    return buffer.getvalue()


def _write_header(table: Path, columns: Iterable[str]) -> None:
    """Start ``table`` afresh with its header line, atomically: a kill leaves the old table or the new one."""
    with atomic_path(table) as temporary:
        temporary.write_text(_csv_line(columns), encoding="utf-8")


def _append(table: Path, line: str) -> None:
    """Append one whole line in one write (O_APPEND), flushed to disk: a kill loses no finished row."""
    descriptor = os.open(table, os.O_WRONLY | os.O_APPEND)
    try:
        os.write(descriptor, line.encode("utf-8"))
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _finished_keys(table: Path, sweep: Sweep) -> set[str]:
    """Keys already in ``table``; a torn last line (a kill mid-write) is dropped.

    Raises
    ------
    ScenarioError
        If the table holds points that are not in this sweep (its definition changed).
    """
    columns = sweep.columns
    if not table.exists():
        return set()
    text = table.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        with atomic_path(table) as temporary:
            temporary.write_text(text, encoding="utf-8")
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or tuple(rows[0]) != columns:
        raise ScenarioError("", f"{table} was written by a different sweep definition; use --force", None)
    keys = {row[1] for row in rows[1:] if len(row) == len(columns)}
    stale = keys - {point.key for point in sweep.points}
    if stale:
        raise ScenarioError("", f"{table} holds {len(stale)} points that are not in this sweep (its definition "
                            "changed); use --force to start over", sweep.source)
    return keys


def read_rows(table: str | Path) -> list[dict[str, str]]:
    """The rows of a ``sweep.csv``."""
    with open(table, encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))
