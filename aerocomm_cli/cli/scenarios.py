"""The commands about scenario files: ``validate``, ``schema`` and ``examples`` (list, copy)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from aerocomm_cli.cli import console
from aerocomm_cli.cli.app import Commands, SetOption, about, app, reports_errors
from aerocomm_cli.errors import ScenarioError


@app.command()
@reports_errors
def validate(
    files: Annotated[list[Path], typer.Argument(help="Scenario files.", show_default=False)],
    set_: SetOption = [],
) -> None:
    """Check scenario files and print each normalized, in SI units; sweep files: every point."""
    import yaml

    from aerocomm_cli import api
    from aerocomm_cli.cli import tables

    for path in files:
        if api.is_sweep_file(path):
            if set_:
                raise ScenarioError("--set", "applies to scenario files; a sweep file sets its points itself")
            definition = api.load_sweep(path)
            console.stdout.print(f"# {path}: a valid sweep of {len(definition.points)} points", markup=False,
                                 highlight=False)
            console.stdout.print(tables.points_table(definition))
            continue
        scenario = api.load(path, set_)
        with about(path):
            normalized = api.normalized(scenario)
        console.stdout.print(f"# {path}: valid; SI units (m, s, m/s, bit, kg, W, Hz, N)", markup=False, highlight=False)
        console.stdout.print(yaml.safe_dump(normalized, sort_keys=False).rstrip(), markup=False, highlight=False)


@app.command()
@reports_errors
def schema(
    summary: Annotated[bool, typer.Option("--summary", help="Print the JSON Schema of summary.json instead.")] = False,
    sweep: Annotated[bool, typer.Option("--sweep", help="Print the JSON Schema of sweep files instead.")] = False,
) -> None:
    """Print the JSON Schema of scenario files (--summary: of summary.json; --sweep: of sweep files)."""
    if summary and sweep:
        raise ScenarioError("--sweep", "prints another schema than --summary: give one of them")
    from aerocomm_cli import api

    typer.echo(json.dumps(api.json_schema("summary" if summary else "sweep" if sweep else "scenario"), indent=2))


examples_app = typer.Typer(cls=Commands, add_completion=False, pretty_exceptions_enable=False)
app.add_typer(examples_app, name="examples")


@examples_app.callback(invoke_without_command=True)
@reports_errors
def examples_list(ctx: typer.Context) -> None:
    """List the example scenarios and sweeps shipped with aerocomm; `examples copy NAME` copies one out."""
    if ctx.invoked_subcommand is not None:
        return
    from aerocomm_cli import api
    from aerocomm_cli.cli.tables import Table, escape

    table = Table(title="Examples shipped with aerocomm", caption="copy one out: aerocomm examples copy NAME [DIR]")
    table.add_column("name", no_wrap=True)
    table.add_column("description")
    for example in api.examples():
        table.add_row(escape(example.name), escape(example.description))
    console.stdout.print(table)


@examples_app.command("copy")
@reports_errors
def examples_copy(
    name: Annotated[str, typer.Argument(metavar="NAME", help="The example's name, as `aerocomm examples` lists it.",
                                        show_default=False)],
    folder: Annotated[Path, typer.Argument(metavar="DIR", help="Folder to copy it into (created if needed).")] = Path(
        "."),
) -> None:
    """Copy a shipped example into a folder, the current one by default; never overwrites a file.

    A sweep goes to DIR/sweeps/, with the scenario its base: names next to that folder."""
    from aerocomm_cli import api

    example = api.find_example(name)
    target = api.copy_example(example.name, folder)
    base = f", with its base scenario {folder / example.base}" if example.base else ""
    console.stdout.print(f"wrote {target}{base}; run it: aerocomm {example.command} {target}",
                         markup=False, highlight=False)
