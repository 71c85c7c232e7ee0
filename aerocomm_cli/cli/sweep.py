"""The ``sweep`` command: a grid of overrides solved in parallel, with a progress bar."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from aerocomm_cli.cli import console
from aerocomm_cli.cli.app import Executor, SchedulerFileOption, app, check_dask_options, reports_errors
from aerocomm_cli.errors import SolverError


@app.command()
@reports_errors
def sweep(
    file: Annotated[Path, typer.Argument(help="Sweep file.", show_default=False)],
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: CPU count).")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    executor: Annotated[Executor, typer.Option(help="Where the points run.")] = Executor.local,
    address: Annotated[str | None, typer.Option(help="Dask scheduler, tcp://HOST:PORT (default: a local cluster).")] = None,
    scheduler_file: SchedulerFileOption = None,
    force: Annotated[bool, typer.Option("--force", help="Solve every point again, forgetting earlier rows.")] = False,
    warm_start: Annotated[bool, typer.Option(help="Start each point from the worker's previous solution.")] = True,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="List and validate the points; solve and write nothing.")]
    = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the outcome and every row as JSON, nothing else.")]
    = False,
) -> None:
    """Solve a grid of overrides in parallel; one row per point in sweep.csv; resumable."""
    check_dask_options(executor, address, scheduler_file)
    from aerocomm_cli import api
    from aerocomm_cli.cli import tables

    definition = api.load_sweep(file)
    if dry_run:  # load_sweep validated every point
        if as_json:
            typer.echo(json.dumps({"sweep": definition.name, "points": [
                {"point": point.index, "key": point.key, "values": definition.cells(point)}
                for point in definition.points]}, indent=2))
            return
        console.stdout.print(tables.points_table(definition))
        console.stdout.print(f"{len(definition.points)} points, every one valid; nothing solved or written",
                             markup=False, highlight=False)
        return
    bar, task = console.sweep_bar(definition.name, len(definition.points), hidden=as_json)
    reported: list[Any] = []  # the latest progress the sweep reported
    shown_notes = 0

    def update(progress: Any) -> None:
        nonlocal shown_notes
        if not reported:  # the first report: the output folder exists, the points are starting
            bar.start()
            bar.start_task(task)
        reported[:] = [progress]
        if api.verbosity.level() == api.verbosity.NORMAL:  # with -v the log has them already
            for note in progress.notes[shown_notes:]:
                bar.console.print(f"note: {note}", markup=False, highlight=False)
        shown_notes = len(progress.notes)
        pending = progress.total - progress.skipped
        bar.update(task, completed=progress.skipped + progress.done, counts=console.sweep_counts(progress, zeros=False),
                   solved_now=progress.done, pending=pending, solved_at_s=bar.tasks[0].elapsed or 0.0)
        if progress.done >= pending:
            bar.stop_task(task)  # the points' time: drawing the figures is not counted

    try:
        folder = api.run_sweep(definition, output, jobs=jobs, executor=executor.value, address=address,
                               scheduler_file=scheduler_file, force=force, warm_start=warm_start, on_progress=update)
    finally:
        if bar.live.is_started:
            bar.stop()
    final = reported[-1]  # the bar's last counts: the summary says the same
    if as_json:
        typer.echo(json.dumps(api.sweep_summary(definition, folder, final), indent=2))
    else:
        console.stdout.print(f"{final.total} points: {console.sweep_counts(final)}; wrote {folder / 'sweep.csv'} and "
                             f"{folder / 'sweep.png'}" + (f" and {folder / 'sweep_savings.png'}" if definition.compare
                                                          else ""), markup=False, highlight=False)
    if final.failed:
        raise SolverError(f"{final.failed} of {final.total} points failed; their rows in {folder / 'sweep.csv'} "
                          "say why")
