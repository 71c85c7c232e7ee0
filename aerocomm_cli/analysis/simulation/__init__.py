"""Closed-loop Monte Carlo: receding-horizon control when the channel is not what the plan assumed.

:func:`simulate` solves the nominal plan once, then flies three policies through each run's
world (:mod:`.truth` draws it, :mod:`.world` flies it): the plan flown blindly, the
receding-horizon controller, and the clairvoyant optimum. Runs are independent and seeded
by ``(seed, run)``, so the results do not depend on how many processes compute them.

:class:`SimulationResult` is a plain record of the runs; :class:`aerocomm_cli.runs.simulation.SimulationResult`,
the one :func:`aerocomm_cli.simulate` returns, writes its files and figures.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aerocomm_cli import pipeline
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.model.problem import Problem, build_problem
from aerocomm_cli.scenario import Scenario
from aerocomm_cli.scenario.schema import Simulation
from aerocomm_cli.scenario.sources import scenario_yaml
from aerocomm_cli.analysis.simulation.truth import draw
from aerocomm_cli.analysis.simulation.world import POLICIES, Flight, fly, position_world
from aerocomm_cli.model.solution import Solution

SHORT_FRACTION = 1 - 1e-6
"""A run delivering less than this fraction of its data counts as short."""


@dataclass(frozen=True)
class RunResult:
    """The three policies' flights through one run's world."""

    run: int
    flights: dict[str, Flight]

    def __repr__(self) -> str:
        return f"<RunResult {self.run}: " + ", ".join(f"{policy} {flight.total_J / 1e3:.2f} kJ, delivered "
                                                      f"{flight.delivered_fraction:.1%}"
                                                      for policy, flight in self.flights.items()) + ">"


@dataclass(frozen=True)
class SimulationResult:
    """Every run of a simulation, and the nominal plan they start from.

    Attributes
    ----------
    scenario_name : str
    seed : int
    simulation : Simulation
        The scenario's ``simulation`` section, with ``runs`` and ``seed`` as run.
    nominal : Solution
        The open-loop plan (verified).
    runs : list[RunResult]
        In run order.
    scenario_yaml : str
        The effective scenario, for provenance.
    """

    scenario_name: str
    simulation: Simulation
    nominal: Solution
    runs: list[RunResult]
    scenario_yaml: str = ""
    problem: Problem | None = field(default=None, repr=False)

    def summary(self) -> dict[str, Any]:
        """The aggregates (``simulation.json``; see :func:`aggregate`)."""
        return aggregate(self)

    def __repr__(self) -> str:
        from aerocomm_cli.core.notebook import simulation_text

        return simulation_text(self)

    def _repr_html_(self) -> str:
        from aerocomm_cli.core.notebook import simulation_html

        return simulation_html(self)


def simulate(scenario: Scenario, *, runs: int | None = None, seed: int | None = None, jobs: int | None = 1,
             executor: str = "local", address: str | None = None,
             progress: Callable[[int, int], None] | None = None,
             scheduler_file: str | Path | None = None) -> SimulationResult:
    """Fly the open-loop plan, the closed-loop controller and the clairvoyant optimum through ``runs`` worlds.

    Parameters
    ----------
    scenario
        With a ``simulation`` section.
    runs, seed
        Override ``simulation.runs`` and ``simulation.seed``.
    jobs
        Processes (``local``) or workers (a local Dask cluster); 1 runs in this process.
    executor, address
        ``local`` (a process pool) or ``dask`` (the scheduler at ``address``, or a local cluster).
    progress
        Called with (runs done, runs) after every run.
    scheduler_file
        With ``dask``: the scheduler file (``dask scheduler --scheduler-file PATH``) that names the
        scheduler, instead of ``address``.

    Raises
    ------
    ScenarioError
        If the scenario has no ``simulation`` section.
    InfeasibleError, SolverError
        If the nominal plan cannot be made.
    """
    if scenario.simulation is None:
        raise ScenarioError("simulation", "the scenario has no simulation section (replan_every, runs, seed, "
                            "truth, estimator): see docs/simulation.md")
    changes = {key: value for key, value in (("runs", runs), ("seed", seed)) if value is not None}
    settings = scenario.simulation.model_copy(update=changes) if changes else scenario.simulation
    if changes:
        settings = Simulation.model_validate(settings.model_dump())
    problem = build_problem(scenario)
    nominal = pipeline.solve(problem)
    if nominal.status != "optimal":
        from aerocomm_cli.errors import SolverError

        raise SolverError(f"the nominal plan did not verify ({'; '.join(nominal.failures)}): nothing to simulate")
    tasks = [(problem, nominal, settings, run) for run in range(settings.runs)]
    results = list(_run_all(tasks, jobs, executor, address, progress, scheduler_file))
    return SimulationResult(problem.name, settings, nominal, results, scenario_yaml(scenario), problem)


def run_once(problem: Problem, nominal: Solution, settings: Simulation, run: int) -> RunResult:
    """The three policies through the world of run ``run``."""
    realization = draw(problem, settings.truth, settings.seed, run, settings.measurement_noise)
    return RunResult(run, {policy: fly(problem, nominal, realization, settings, policy) for policy in POLICIES})


def _run_all(tasks: list[tuple], jobs: int | None, executor: str, address: str | None,
             progress: Callable[[int, int], None] | None, scheduler_file: str | Path | None = None
             ) -> Iterable[RunResult]:
    total = len(tasks)
    if executor == "dask":
        from aerocomm_cli.core.dask_cluster import dask_client, on_checked_worker, refuse_wrong_version

        with dask_client(address, jobs, scheduler_file) as client:
            checked = on_checked_worker(__name__, "run_once")  # a worker of another aerocomm runs nothing
            futures = [client.submit(checked, *task, pure=False) for task in tasks]
            for done, future in enumerate(futures, start=1):
                yield refuse_wrong_version(future.result())
                if progress:
                    progress(done, total)
        return
    workers = min(jobs or os.cpu_count() or 1, total)
    if workers <= 1:
        for done, task in enumerate(tasks, start=1):
            yield run_once(*task)
            if progress:
                progress(done, total)
        return
    from aerocomm_cli.core.processes import worker_pool

    with worker_pool(workers) as pool:  # workers that die with this process (kill -9 leaves none behind)
        for done, result in enumerate(pool.map(run_once, *zip(*tasks, strict=True), chunksize=1), start=1):
            yield result
            if progress:
                progress(done, total)


def _quantile(values: list[float], q: float) -> float:
    return float(np.quantile(values, q)) if values else math.nan


def aggregate(result: SimulationResult) -> dict[str, Any]:
    """Per policy: delivered fraction (min, mean), energy [J] (mean, p95), energy above the
    clairvoyant's, relative (mean, p95), and runs short; and the replans' latency [s]."""
    policies: dict[str, Any] = {}
    clairvoyant = [run.flights["clairvoyant"].total_J for run in result.runs]
    for policy in POLICIES:
        flights = [run.flights[policy] for run in result.runs]
        energy = [flight.total_J for flight in flights]
        above = [(e - c) / c for e, c in zip(energy, clairvoyant, strict=True)]
        delivered = [flight.delivered_fraction for flight in flights]
        policies[policy] = {
            "delivered_fraction": {"min": float(min(delivered)), "mean": float(np.mean(delivered))},
            "energy_J": {"mean": float(np.mean(energy)), "p95": _quantile(energy, 0.95)},
            "transmit_J": {"mean": float(np.mean([flight.transmit_J for flight in flights]))},
            "propulsion_J": {"mean": float(np.mean([flight.propulsion_J for flight in flights]))},
            "energy_above_clairvoyant_rel": {"mean": float(np.mean(above)), "p95": _quantile(above, 0.95)},
            "shortfall_MB": {"mean": float(np.mean([flight.shortfall_bits for flight in flights])) / 8e6,
                             "max": float(max(flight.shortfall_bits for flight in flights)) / 8e6},
            "runs_short": int(sum(fraction < SHORT_FRACTION for fraction in delivered)),
            "replans": {"mean": float(np.mean([flight.replans for flight in flights])),
                        "infeasible": int(sum(flight.infeasible_replans for flight in flights))},
        }
    latencies = [value for run in result.runs for value in run.flights["closed-loop"].replan_latency_s]
    return {
        "scenario": result.scenario_name,
        "runs": len(result.runs),
        "seed": result.simulation.seed,
        "replan_every_s": result.simulation.replan_every,
        "estimator": result.simulation.estimator,
        "measurement_noise_dB": result.simulation.measurement_noise,
        "world": "cells of path" if result.problem is not None and position_world(result.problem) else
        "intervals of time",
        "nominal": {"method": result.nominal.method, "total_J": result.nominal.total_J},
        "policies": policies,
        "replan_latency_s": {"median": _quantile(latencies, 0.5), "p99": _quantile(latencies, 0.99),
                             "max": float(max(latencies)) if latencies else math.nan, "count": len(latencies)},
    }


__all__ = ["POLICIES", "RunResult", "SimulationResult", "aggregate", "run_once", "simulate"]
