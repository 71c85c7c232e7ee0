"""The commands that read a result file back: ``verify``, ``show`` and ``plot``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from aerocomm_cli.cli import console
from aerocomm_cli.cli.app import DpiOption, FigureFormat, FiguresOption, FormatOption, app, reports_errors, warn
from aerocomm_cli.errors import ScenarioError, VerificationError


@app.command("verify")
@reports_errors
def verify_command(
    result: Annotated[Path, typer.Argument(help="A solution.h5 file.", show_default=False)],
    tolerance: Annotated[float | None, typer.Option(help="Discretization tolerance (default: the scenario's).")] = None,
    refinement: Annotated[int, typer.Option(min=10, max=1000, help="Sub-intervals per interval of the fine grid.")] = 10,
    as_json: Annotated[bool, typer.Option("--json", help="Print the checks as JSON, nothing else.")] = False,
) -> None:
    """Re-check a result independently of the solver, on a grid 10 times finer."""
    if tolerance is not None and not 0 < tolerance < float("inf"):
        raise ScenarioError("--tolerance", f"expected a positive, finite tolerance, got {tolerance:g}")
    from aerocomm_cli import api

    verification = api.verify(result, refinement=refinement, tolerance=tolerance)
    report = {"file": str(result), **verification.summary()}
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        from aerocomm_cli.cli import tables

        for note in verification.notes:
            console.stdout.print(f"note: {note}", markup=False, highlight=False)
        console.stdout.print(tables.verification_table(report))
    warn(verification.warnings)
    if verification.failures:
        raise VerificationError(f"{result}: the result does not verify: " + "; ".join(verification.failures))


ResultArgument = Annotated[Path, typer.Argument(
    help="A result: solution.h5, simulation.h5, summary.json, comparison.json or simulation.json.",
    show_default=False)]


@app.command()
@reports_errors
def show(
    result: ResultArgument,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result's summary as JSON, nothing else.")] = False,
) -> None:
    """Print the summary table of a result file (a solve, a comparison or a simulation), without solving again."""
    from aerocomm_cli import api

    kind, summary = api.read_mapping(result)
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    from aerocomm_cli.cli import tables

    try:
        table = tables.TABLE_OF_KIND[kind](summary)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as error:  # right keys, edited contents
        detail = " ".join(f"{type(error).__name__}: {error}".split())[:200]
        raise ScenarioError("", f"expected a {kind} written by aerocomm ({detail})", str(result)) from None
    console.stdout.print(table)
    checks = summary.get("verification", {}) if kind in ("solution", "summary") else {}
    for failure in checks.get("failures", []):
        console.stdout.print(f"failed check: {failure}", markup=False, highlight=False)
    for warning in checks.get("warnings", []):
        console.stdout.print(f"warning: {warning}", markup=False, highlight=False)


@app.command()
@reports_errors
def plot(
    result: Annotated[Path, typer.Argument(help="A result: solution.h5, simulation.h5 or comparison.json.",
                                           show_default=False)],
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Folder for the figures "
                                                "(default: next to the file).")] = None,
    fmt: FormatOption = FigureFormat.png,
    at: Annotated[list[str], typer.Option("--at", help='An instant for the capacity-region figures, e.g. "10 min" '
                                          'or "90 s"; a bare number is in minutes (repeatable; default: three '
                                          'where both transmit).')] = [],
    figures: FiguresOption = [],
    dpi: DpiOption = None,
) -> None:
    """Draw the figures of a result file: of a solve (trajectories, buffers, geometry, energy, MAC and capacity
    regions), a comparison (comparison.png) or a simulation (fan chart, energy, data delivered)."""
    from aerocomm_cli import api

    for path in api.plot_file(result, output, fmt.value, at=at, figures=figures, dpi=dpi):
        console.stdout.print(f"wrote {path}", markup=False, highlight=False)
