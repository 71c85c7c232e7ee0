"""The sweep's table, ``sweep.csv``: one line per finished point, appended in one write, and in point
order once the sweep is complete.

A killed sweep loses no finished point (each line is one ``O_APPEND`` write,
flushed to disk) and leaves at most a torn last line, which is dropped on resume.
Points finish in any order (several processes, a resume); when every point has its
row, :func:`_write_in_point_order` rewrites the table sorted by point, atomically
(a kill during it leaves the appended table, which the next run sorts).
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


def _recorded_statuses(table: Path, sweep: Sweep) -> dict[str, str]:
    """The status (``optimal``, ``infeasible``, ``failed``) of every point already in ``table``, by key;
    a torn last line (a kill mid-write) is dropped from the file.

    Raises
    ------
    ScenarioError
        If the table's header is not this sweep's (another definition, or a table of an older
        version of aerocomm), or it holds points that are not in this sweep.
    """
    columns = sweep.columns
    if not table.exists():
        return {}
    text = table.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        with atomic_path(table) as temporary:
            temporary.write_text(text, encoding="utf-8")
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or tuple(rows[0]) != columns:
        raise ScenarioError("", f"{table} was written by a different sweep definition; use --force", None)
    status = columns.index("status")
    statuses = {row[1]: row[status] for row in rows[1:] if len(row) == len(columns)}
    stale = set(statuses) - {point.key for point in sweep.points}
    if stale:
        raise ScenarioError("", f"{table} holds {len(stale)} points that are not in this sweep (its definition "
                            "changed); use --force to start over", sweep.source)
    return statuses


def _write_in_point_order(table: Path, sweep: Sweep) -> None:
    """Rewrite ``table`` with its rows sorted by point, atomically; each point's ``point`` cell is its
    index in ``sweep`` (the order of the sweep file's values), and a point has one row (its last)."""
    with open(table, encoding="utf-8", newline="") as handle:
        header, *body = list(csv.reader(handle))
    order = {point.key: point.index for point in sweep.points}
    rows = {row[1]: [str(order[row[1]]), *row[1:]] for row in body if len(row) == len(header) and row[1] in order}
    with atomic_path(table) as temporary:
        temporary.write_text("".join(_csv_line(row) for row in [header, *sorted(rows.values(), key=lambda row:
                                                                                  order[row[1]])]), encoding="utf-8")


def read_rows(table: str | Path) -> list[dict[str, str]]:
    """The rows of a ``sweep.csv``, as text by column (``pandas.read_csv`` reads the numbers as numbers)."""
    with open(table, encoding="utf-8", newline="") as handle:
        return list(csv.DictReader(handle))
