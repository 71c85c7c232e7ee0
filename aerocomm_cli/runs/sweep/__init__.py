"""Batch parameter sweeps: grids of overrides, solved in parallel, resumable.

A sweep file names a base scenario and the keys to vary::

    base: ../paper_single_node.yaml        # relative to the sweep file
    vary:
      nodes.U1.data: {from: 10 MB, to: 78 MB, steps: 18}
      nodes.U1.speed.max: [80 km/h, 100 km/h, 120 km/h]
    mode: grid                             # grid (every combination) or zip
    outputs: {solutions: false}            # also keep every point's solution.h5

Every point is validated before anything runs. Points are keyed by a hash of
their resolved scenario (SI, so "10 MB" and "80 Mbit" are one point). Each
finished point is appended to ``sweep.csv`` as one line in one write, so a
killed sweep loses no finished point, and a re-run skips the points already in
the file; once every point has its row the table is rewritten in point order.
Infeasible and failed points are rows too.

This module runs a sweep; the work is split over :mod:`.schema` (the sweep
file's models and JSON Schema), :mod:`.points` (loading, axes, points and keys), :mod:`.executors` (solving one
point, a process pool, Dask), :mod:`.store` (``sweep.csv``) and :mod:`.lock`
(one writer per folder). Their public names are re-exported here.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from aerocomm_cli.core import verbosity
from aerocomm_cli.io.files import make_folder
from aerocomm_cli.io.result_folders import safe_name
from aerocomm_cli.core.dask_cluster import dask_client
from aerocomm_cli.runs.sweep.executors import _run_dask, _run_pool, solve_point
from aerocomm_cli.runs.sweep.lock import _only_writer
from aerocomm_cli.runs.sweep.points import RESULT_COLUMNS, Axis, Point, Sweep, load_sweep
from aerocomm_cli.runs.sweep.schema import MAX_POINTS, Outputs, Range, SweepFile, sweep_json_schema
from aerocomm_cli.runs.sweep.store import (
    _append,
    _csv_line,
    _recorded_statuses,
    _write_header,
    _write_in_point_order,
    read_rows,
    typed_rows,
)

__all__ = [
    "MAX_POINTS", "RESULT_COLUMNS", "Axis", "Outputs", "Point", "Progress", "Range", "Sweep", "SweepFile",
    "load_sweep", "read_rows", "run_sweep", "solve_point", "sweep_json_schema", "typed_rows",
]


@dataclass
class Progress:
    """Counts reported to the caller when a sweep starts and after every finished point.

    The outcome counts cover every point with a row: those of earlier runs by their recorded status,
    and those solved in this run; ``optimal + infeasible + failed == skipped + done``.

    Attributes
    ----------
    total
        The sweep's points.
    skipped
        Points with a row from an earlier run, not solved again.
    done
        Points solved in this run so far.
    optimal, infeasible, failed
        Points with that status, of the ``skipped + done``.
    lost_workers
        Dask workers lost so far; Dask solves their points again on the others.
    notes
        What the user should be told, oldest first: the lock of a sweep that is no longer running
        taken over, a Dask worker lost. Each also goes to :func:`aerocomm_cli.core.verbosity.say`.
    """

    total: int
    skipped: int = 0
    done: int = 0
    optimal: int = 0
    infeasible: int = 0
    failed: int = 0
    lost_workers: int = 0
    notes: list[str] = field(default_factory=list)

    def count(self, status: str) -> None:
        """Count one point of ``status`` (``optimal``, ``infeasible`` or ``failed``)."""
        if status in ("optimal", "infeasible", "failed"):
            setattr(self, status, getattr(self, status) + 1)
        else:  # a status a table should not hold: not solved
            self.failed += 1


def run_sweep(
    sweep: Sweep,
    output: str | Path,
    *,
    jobs: int | None = None,
    executor: Literal["local", "dask"] = "local",
    address: str | None = None,
    scheduler_file: str | Path | None = None,
    force: bool = False,
    warm_start: bool = True,
    on_progress: Callable[[Progress], None] | None = None,
) -> Path:
    """Solve every point not yet in ``output/<name>/sweep.csv``; returns the sweep's folder.

    Rows are appended as points finish; when every point has one, ``sweep.csv`` is rewritten in
    point order, and ``sweep.png`` (and ``sweep_savings.png``) drawn.

    Parameters
    ----------
    jobs
        Worker processes (default: the CPU count); 1 solves in this process.
    executor
        ``local`` (a process pool) or ``dask`` (``address`` of a running scheduler, or the
        ``scheduler_file`` that names it (``dask scheduler --scheduler-file PATH`` writes one), or a
        local cluster of ``jobs`` workers when both are None). Every Dask worker must run this
        aerocomm version (docs/sweeps.md).
    force
        Forget earlier rows and solve every point again.
    on_progress
        Called with the counts (:class:`Progress`) when the points start and after each finishes.
    """
    with ExitStack() as stack:
        client = (stack.enter_context(dask_client(address, jobs, scheduler_file))  # before any write
                  if executor == "dask" else None)
        folder = make_folder(Path(output) / safe_name(sweep.name))
        with _only_writer(folder) as note:
            _run(sweep, folder, client, jobs, force, warm_start, on_progress, [note] if note else [])
    return folder


def _run(sweep: Sweep, folder: Path, client, jobs: int | None, force: bool, warm_start: bool,
         on_progress: Callable[[Progress], None] | None, notes: list[str]) -> None:
    table = folder / "sweep.csv"
    recorded = {} if force else _recorded_statuses(table, sweep)
    if force or not table.exists():
        _write_header(table, sweep.columns)
    # A point with a row but without the solution file asked for (outputs.solutions switched on
    # after it ran) is solved again for its file; its row stays the one it has.
    solved = {row["key"] for row in read_rows(table) if row["method"]} if sweep.keep_solutions else set()
    unfiled = {point.key for point in sweep.points if point.key in recorded and point.key in solved
               and not Path(_task(sweep, folder, point)[3]).exists()}
    pending = [point for point in sweep.points if point.key not in recorded or point.key in unfiled]
    progress = Progress(total=len(sweep.points), skipped=len(sweep.points) - len(pending), notes=notes)
    for point in sweep.points:
        if point.key in recorded and point.key not in unfiled:
            progress.count(recorded[point.key])
    if on_progress:
        on_progress(progress)

    def record(point: Point, row: dict[str, Any]) -> None:
        values = {"point": point.index, "key": point.key, **sweep.cells(point), **row}
        if point.key not in unfiled:
            _append(table, _csv_line([values.get(column, "") for column in sweep.columns]))
        progress.done += 1
        progress.count(recorded[point.key] if point.key in unfiled else row["status"])
        if on_progress:
            on_progress(progress)

    def lost(worker: str) -> None:
        progress.lost_workers += 1
        progress.notes.append(f"lost Dask worker {worker}; its points are solved again on the others")
        verbosity.say(progress.notes[-1])
        if on_progress:
            on_progress(progress)

    tasks = [(point, _task(sweep, folder, point)) for point in pending]
    workers = jobs or os.cpu_count() or 1
    if client is not None:
        _run_dask(tasks, record, client, warm_start, lost)
    elif workers == 1 or len(tasks) <= 1:
        for point, arguments in tasks:
            record(point, solve_point(*arguments, warm_start=warm_start))
    else:
        _run_pool(tasks, record, workers, warm_start)
    _write_in_point_order(table, sweep)  # every point has its row now
    from aerocomm_cli.figures.overview import write_sweep_figure, write_sweep_savings_figure  # matplotlib: here only

    rows = read_rows(table)
    write_sweep_figure(sweep, rows, folder / "sweep.png")
    if sweep.compare:
        write_sweep_savings_figure(sweep, rows, folder / "sweep_savings.png")


def _task(sweep: Sweep, folder: Path, point: Point) -> tuple:
    solution = str(folder / "points" / point.key / "solution.h5") if sweep.keep_solutions else None
    return (sweep.base_raw, sweep.base_source, point.settings, solution, sweep.compare)
