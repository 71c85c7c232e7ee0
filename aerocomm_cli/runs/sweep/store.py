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
import errno
import io
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from aerocomm_cli.errors import OutputError, ScenarioError
from aerocomm_cli.io.files import atomic_path
from aerocomm_cli.runs.sweep.points import Sweep


def _csv_line(values: Iterable[Any]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(values)
    return buffer.getvalue()


def _write_header(table: Path, columns: Iterable[str]) -> None:
    """Start ``table`` afresh with its header line, atomically: a kill leaves the old table or the new one."""
    with atomic_path(table) as temporary:
        temporary.write_text(_csv_line(columns), encoding="utf-8")


def _append(table: Path, line: str) -> None:
    """Append one whole line in one write (O_APPEND), flushed to disk: a kill loses no finished row; a
    write that fails (disk full) is cut off again, so that the table never holds a torn row.

    Raises
    ------
    OutputError
        If the line cannot be appended.
    """
    data = line.encode("utf-8")
    try:
        descriptor = os.open(table, os.O_WRONLY | os.O_APPEND)
    except OSError as error:
        raise OutputError(f"cannot write {table}: {error.strerror or error}") from None
    try:
        size = os.fstat(descriptor).st_size
        try:
            if os.write(descriptor, data) != len(data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            os.fsync(descriptor)
        except OSError as error:
            try:
                os.ftruncate(descriptor, size)
            except OSError:
                pass  # a torn line: the next run drops it
            raise OutputError(f"cannot write {table}: {error.strerror or error}") from None
    finally:
        os.close(descriptor)


def _read(table: Path) -> str:
    """The text of ``table``.

    Raises
    ------
    ScenarioError
        If it is no regular file (a folder in its place), cannot be read, or is not UTF-8 text.
    """
    problem = None
    try:
        if not table.is_file():
            problem = "it is not a file" if os.path.lexists(table) else "it does not exist"
        else:
            return table.read_bytes().decode("utf-8")  # as written: no newlines translated
    except UnicodeDecodeError as error:
        problem = f"it is not UTF-8 text (byte {error.start})"
    except OSError as error:
        problem = error.strerror or str(error)
    raise ScenarioError("", f"cannot read {table}: {problem}; move it away, or use --force to start over", None)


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
    if not os.path.lexists(table):
        return {}
    text = _read(table)
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        with atomic_path(table) as temporary:
            temporary.write_text(text, encoding="utf-8", newline="")
    rows = _parse(table, text)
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
    header, *body = _parse(table, _read(table))
    order = {point.key: point.index for point in sweep.points}
    rows = {row[1]: [str(order[row[1]]), *row[1:]] for row in body if len(row) == len(header) and row[1] in order}
    with atomic_path(table) as temporary:
        temporary.write_text("".join(_csv_line(row) for row in [header, *sorted(rows.values(), key=lambda row:
                                                                                  order[row[1]])]), encoding="utf-8")


def read_rows(table: str | Path) -> list[dict[str, str]]:
    """The rows of a ``sweep.csv``, as text by column (``pandas.read_csv`` reads the numbers as numbers).

    Raises
    ------
    ScenarioError
        If it cannot be read as a CSV table.
    """
    table = Path(table)
    return _parse(table, _read(table), csv.DictReader)


def _parse(table: Path, text: str, reader: Callable[[Iterable[str]], Iterable[Any]] = csv.reader) -> list[Any]:
    try:
        return list(reader(io.StringIO(text, newline="")))
    except csv.Error as error:
        raise ScenarioError("", f"cannot read {table}: {error}; move it away, or use --force to start over",
                            None) from None


_INTEGER_COLUMNS = ("point", "iterations")


def typed_rows(sweep: Sweep, table: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``sweep.csv`` with each cell as the value it stands for (``sweep --json``): numbers
    as numbers (``point`` and ``iterations`` as integers), ``certified_global`` and ``<policy>_feasible``
    as booleans, ``key``, the status, method, message and a swept key's text values as text, and an
    empty cell as None.

    Raises
    ------
    ScenarioError
        If it cannot be read as a CSV table.
    """
    texts = {"key", "status", "method", "message"} | {column for axis in sweep.axes if not axis.numeric
                                                        for column in axis.columns}

    def value(column: str, cell: str) -> Any:
        if column in texts:
            return cell
        if cell == "":
            return None
        if column == "certified_global" or column.endswith("_feasible"):
            return {"True": True, "False": False}.get(cell, cell)
        try:
            return int(cell) if column in _INTEGER_COLUMNS else float(cell)
        except ValueError:
            return cell

    return [{column: value(column, cell) for column, cell in row.items()} for row in read_rows(table)]
