"""The ``capacity`` command: the most data a scenario's horizon allows."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from aerocomm_cli.cli import console
from aerocomm_cli.cli.app import SetOption, about, app, reports_errors


@app.command()
@reports_errors
def capacity(
    file: Annotated[Path, typer.Argument(help="Scenario file: one node, or a network.", show_default=False)],
    set_: SetOption = [],
    as_json: Annotated[bool, typer.Option("--json", help="Print the limits as JSON, nothing else.")] = False,
) -> None:
    """The most data the horizon allows: for one node, with its speed range and at a fixed speed; for a
    network, the largest scale of all data loads, with the speed ranges and at cruise speeds."""
    from aerocomm_cli import api

    scenario = api.load(file, set_)
    with about(file):
        problem = api.build_problem(scenario)
        with console.live_status(f"finding the capacity of {problem.name}"):
            limits = api.capacity_of(problem)
    if as_json:
        typer.echo(json.dumps(api.capacity_summary(limits), indent=2))
        return
    from aerocomm_cli.cli import tables

    if len(problem.nodes) > 1:
        console.stdout.print(tables.network_capacity_table(problem, limits))
        return
    console.stdout.print(tables.node_capacity_table(problem, limits))
    console.stdout.print(
        f"a free speed profile offloads {limits.gain_percent:.1f}% more than the fixed speed; "
        f"{limits.node_id} is asked for {api.format_data(problem.nodes[0].data_bits)}",
        markup=False, highlight=False,
    )
