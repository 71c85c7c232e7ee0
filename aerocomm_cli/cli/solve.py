"""The commands that solve a scenario: ``solve``, and ``compare`` against today's policies."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from aerocomm_cli.cli import console
from aerocomm_cli.cli.app import (
    DpiOption,
    FigureFormat,
    FiguresOption,
    ForceOption,
    FormatOption,
    SetOption,
    about,
    app,
    reports_errors,
    warn,
)
from aerocomm_cli.errors import AerocommError, InfeasibleError, SolverError, VerificationError

if TYPE_CHECKING:
    from aerocomm_cli.api import Claim, Solution


@app.command()
@reports_errors
def solve(
    file: Annotated[Path, typer.Argument(help="Scenario file.", show_default=False)],
    set_: SetOption = [],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON, nothing else.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Do not write figures.")] = False,
    fmt: FormatOption = FigureFormat.png,
    force: ForceOption = False,
    figures: FiguresOption = [],
    dpi: DpiOption = None,
) -> None:
    """Solve a scenario: print a summary, write solution.h5, summary.json and figures."""
    from aerocomm_cli import api

    families, resolution = api.parse_figure_options(figures, dpi, no_plots=no_plots)
    with api.drawing_ahead(plots=not no_plots) as drawing:
        claim, solution = load_and_solve(file, set_, as_json, output, "solution", force)
        folder = solution.save(claim.prepare(), plots=not no_plots, format=fmt.value, drawing=drawing,
                               figures=families, dpi=resolution)
    if as_json:
        typer.echo(json.dumps(solution.summary(), indent=2))
    else:
        from aerocomm_cli.cli import tables

        console.stdout.print(tables.summary_table(solution.summary(), relaying=_relays(solution)))
        written = len(api.figure_files(folder))
        console.stdout.print(f"wrote {folder / 'solution.h5'}, {folder / 'summary.json'} and {written} figures",
                             markup=False, highlight=False)
    fail_unless_verified(solution, folder / "solution.h5")


def _relays(solution: Solution) -> bool:
    """Whether a node of ``solution`` may receive: its table then shows what each relayed and sent on to APs."""
    ids = {node.id for node in solution.nodes}
    return any(node.relayed_bits > 0 for node in solution.nodes) or any(link.receiver in ids for link in solution.links)


@app.command("compare")
@reports_errors
def compare_command(
    file: Annotated[Path, typer.Argument(help="Scenario file.", show_default=False)],
    set_: SetOption = [],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    as_json: Annotated[bool, typer.Option("--json", help="Print comparison.json, nothing else.")] = False,
    force: ForceOption = False,
) -> None:
    """Solve a scenario and today's policies on its grid: one table, comparison.json and comparison.png."""
    from aerocomm_cli import api

    claim, optimum = load_and_solve(file, set_, as_json, output, "comparison", force)
    with about(file):
        with console.live_status(f"solving today's policies for {optimum.scenario}"):
            result = api.compare(optimum)
    summary = result.summary()
    folder = api.save_comparison(summary, claim)
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        from aerocomm_cli.cli import tables

        console.stdout.print(tables.comparison_table(summary))
        console.stdout.print(f"wrote {folder / 'comparison.json'} and {folder / 'comparison.png'}", markup=False,
                             highlight=False)
    fail_unless_verified(optimum, folder / "comparison.json")


def load_and_solve(file: Path, overrides: list[str], as_json: bool, output: Path, writes: str,
                   force: bool) -> tuple[Claim, Solution]:
    """Load ``file``, claim its result folder for the files of ``writes`` (:func:`aerocomm_cli.api.claim_folder`)
    and solve it; where it is infeasible or the solver fails, ``--json`` still gets the summary's shape
    (status and why) before the error is reported."""
    from aerocomm_cli import api

    scenario = api.load(file, overrides)
    claim = api.claim_folder(output, scenario, overrides, writes=writes, force=force)
    with about(file):
        try:
            with console.live_status(f"solving {scenario.name}"):
                return claim, api.solve(scenario)
        except (InfeasibleError, SolverError) as error:
            if as_json:
                status = "infeasible" if isinstance(error, InfeasibleError) else "failed"
                typer.echo(json.dumps({"scenario": scenario.name, "status": status, "message": str(error),
                                       **_limits_of(error)}, indent=2))
            raise


def _limits_of(error: AerocommError) -> dict[str, Any]:
    """The demand and limit [bit] an infeasible scenario's error names, where it names them."""
    known = {"demand_bits": getattr(error, "demand_bits", None), "limit_bits": getattr(error, "limit_bits", None)}
    return {key: value for key, value in known.items() if value is not None}


def fail_unless_verified(solution: Solution, where: Path) -> None:
    """Say each warning on stderr; exit 3, naming the failed checks, if the solution did not verify (its
    files say so too)."""
    warn(solution.warnings)
    if solution.failures:
        raise VerificationError(f"{where}: the result does not verify: " + "; ".join(solution.failures))
