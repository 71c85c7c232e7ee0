"""The ``simulate`` command: the plan flown blindly and re-planned closed loop over Monte Carlo worlds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from aerocomm_cli.cli import console
from aerocomm_cli.cli.app import (
    Executor,
    ForceOption,
    SchedulerFileOption,
    SetOption,
    about,
    app,
    check_dask_options,
    reports_errors,
)
from aerocomm_cli.errors import ScenarioError


@app.command()
@reports_errors
def simulate(
    file: Annotated[Path, typer.Argument(help="Scenario file with a simulation section.", show_default=False)],
    set_: SetOption = [],
    runs: Annotated[int | None, typer.Option("--runs", min=1, help="Monte Carlo runs (default: simulation.runs).",
                                             show_default=False)] = None,
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Seed (default: simulation.seed).",
                                             show_default=False)] = None,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: CPU count).")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    executor: Annotated[Executor, typer.Option(help="Where the runs go.")] = Executor.local,
    address: Annotated[str | None, typer.Option(help="Dask scheduler, tcp://HOST:PORT (default: a local cluster).")] = None,
    scheduler_file: SchedulerFileOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the aggregates as JSON, nothing else.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Do not write figures.")] = False,
    force: ForceOption = False,
) -> None:
    """Fly the plan blindly, re-plan it closed loop, and compare both with the clairvoyant optimum over
    Monte Carlo worlds; write simulation.h5, simulation.json and figures."""
    check_dask_options(executor, address, scheduler_file)
    from aerocomm_cli import api

    scenario = api.load(file, set_)
    if scenario.simulation is None:
        raise ScenarioError("simulation", "the scenario has no simulation section (replan_every, runs, seed, truth, "
                            "estimator): see docs/simulation.md", str(file))
    claim = api.claim_folder(output, scenario, set_, writes="simulation", force=force)
    total = runs or scenario.simulation.runs
    slow = any(not node.fixed_speed for node in api.build_problem(scenario).nodes) and len(scenario.nodes) > 1
    bar, task = console.runs_bar(f"{scenario.name}" + (" (free-speed network: Ipopt replans, slow)" if slow else ""),
                                 total, hidden=as_json)
    with about(file), bar:
        result = api.simulate(scenario, runs=runs, seed=seed, jobs=jobs, executor=executor.value,
                              address=address, scheduler_file=scheduler_file,
                              progress=lambda done, _: bar.update(task, completed=done))
    folder = claim.prepare()
    result.save(folder, figures=not no_plots)
    summary = result.summary()
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    from aerocomm_cli.cli import tables

    console.stdout.print(tables.simulation_table(summary))
    latency = summary["replan_latency_s"]
    console.stdout.print(f"replans: median {latency['median'] * 1e3:.2f} ms, p99 {latency['p99'] * 1e3:.2f} ms, max "
                         f"{latency['max'] * 1e3:.2f} ms over {latency['count']}; wrote {folder / 'simulation.h5'}, "
                         f"{folder / 'simulation.json'}" + ("" if no_plots else " and 3 figures"), markup=False,
                         highlight=False)
