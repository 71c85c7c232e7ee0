"""Solving the points: one point in a worker (:func:`solve_point`), a process pool, Dask.

Each worker process keeps the last optimal solution of each problem shape to
warm-start its next point. A point's own failure is a row, never an exception; a
worker that dies fails only the point it was solving. A pool's workers die with the
sweep (:func:`aerocomm_cli.core.processes.worker_pool`): a sweep killed with SIGKILL leaves none behind. Dask
(:mod:`aerocomm_cli.core.dask_cluster`) is given deadlines: to answer as a scheduler, to have a worker, and
to get one back when every worker is lost.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from concurrent.futures import as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from aerocomm_cli import pipeline
from aerocomm_cli.io import hdf5
from aerocomm_cli.errors import AerocommError, InfeasibleError, ScenarioError
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.core import dask_cluster
from aerocomm_cli.core.dask_cluster import on_checked_worker, refuse_wrong_version
from aerocomm_cli.core.processes import worker_pool
from aerocomm_cli.pipeline import solve_scenario
from aerocomm_cli.scenario import apply_settings
from aerocomm_cli.scenario.sources import load
from aerocomm_cli.model.solution import Solution
from aerocomm_cli.runs.sweep.points import COMPARE_COLUMNS, RESULT_COLUMNS
from aerocomm_cli.core.units import BITS_PER_MB, J_PER_KJ


_WARM: dict[tuple, Solution] = {}
"""Per worker process: the last solution of each problem shape, to warm-start the next point."""


def solve_point(
    base_raw: dict[str, Any], base_source: str, settings: tuple[tuple[str, Any], ...], solution_path: str | None,
    compare: bool = False, warm_start: bool = True,
) -> dict[str, Any]:
    """Solve one sweep point; never raises for the point's own failure (it is a row).

    Returns its cells by column (:data:`RESULT_COLUMNS`, and ``<id>.transmit_energy [kJ]`` and
    ``<id>.propulsion_energy [kJ]`` per node): energies [kJ], data [MB], time [s]; cells without a value
    (an infeasible or failed point) are empty, and ``message`` says why.
    ``compare``: also evaluate the baselines of :mod:`aerocomm_cli.analysis.compare` (the :data:`COMPARE_COLUMNS`).
    """
    started = time.perf_counter()
    row: dict[str, Any] = {column: "" for column in RESULT_COLUMNS + (COMPARE_COLUMNS if compare else ())}
    try:
        effective = apply_settings(base_raw, list(settings), base_source)
        effective.setdefault("name", Path(base_source).stem)
        scenario = load(effective)
        shape = pipeline.shape(build_problem(scenario))
        solution = solve_scenario(scenario, warm_start=_WARM.get(shape) if warm_start else None)
        if solution.status == "optimal":  # a failed result is no start for a neighbour
            _WARM[shape] = solution
        if solution_path is not None:
            hdf5.write_solution(solution_path, solution, solution.scenario_yaml)
        row.update({
            "status": solution.status, "message": "; ".join(solution.failures or
                                                            (f"warning: {warning}" for warning in solution.warnings)),
            "method": solution.method,
            "certified_global": solution.certified_global,
            "total_energy [kJ]": _number(solution.total_J / J_PER_KJ),
            "transmit_energy [kJ]": _number(solution.transmit_J / J_PER_KJ),
            "propulsion_energy [kJ]": _number(solution.propulsion_J / J_PER_KJ),
            "delivered_data [MB]": _number(sum(node.delivered_bits for node in solution.nodes) / BITS_PER_MB),
            "iterations": solution.stats.iterations,
        })
        for node in solution.nodes:  # the sweep keeps them for networks (NODE_ENERGY_COLUMNS)
            row[f"{node.id}.transmit_energy [kJ]"] = _number(node.transmit_J / J_PER_KJ)
            row[f"{node.id}.propulsion_energy [kJ]"] = _number(node.propulsion_J / J_PER_KJ)
        if compare and solution.status == "optimal":
            row.update(_compared(solution))
    except InfeasibleError as error:
        row.update(status="infeasible", message=str(error))
    except AerocommError as error:
        row.update(status="failed", message=str(error))
    except Exception as error:  # noqa: BLE001 - a bug in one point must not stop the sweep
        row.update(status="failed", message=f"internal error: {type(error).__name__}: {error}; "
                   + traceback.format_exc(limit=1).strip().splitlines()[-1])
    row["solve_time [s]"] = round(time.perf_counter() - started, 4)
    return row


def _compared(solution: Solution) -> dict[str, Any]:
    """The :data:`COMPARE_COLUMNS` of a solved point (empty cells where a baseline does not apply or
    is infeasible)."""
    from aerocomm_cli.analysis.compare import compare

    result = compare(solution.problem, solution)
    cells: dict[str, Any] = {}
    for policy in result.policies:
        if policy.name == "optimal":
            continue
        savings = result.savings(policy)
        cells[f"{policy.name}_feasible"] = "" if policy.feasible is None else policy.feasible
        for kind in ("transmit", "total"):
            cells[f"{policy.name}_saves_{kind}"] = "" if savings[kind] is None else _number(savings[kind])
    return cells


def _number(value: float) -> float:
    """Ten significant digits: beyond any solver tolerance, and identical across executors."""
    return float(f"{value:.10g}")


def _run_pool(tasks, record, workers: int, warm_start: bool) -> None:
    """A process pool. A worker that dies breaks the pool for every point in flight, so
    those points are re-run one at a time, each in a fresh process: only a point that
    kills its process again is recorded as failed, and the others are unaffected."""
    broken = []
    with worker_pool(workers) as pool:
        futures = {pool.submit(solve_point, *arguments, warm_start=warm_start): (point, arguments)
                   for point, arguments in tasks}
        try:
            for future in as_completed(futures):
                point, arguments = futures[future]
                try:
                    record(point, future.result())
                except BrokenProcessPool:
                    broken.append((point, arguments))
        except BaseException:  # a row that cannot be written, ^C: solve no more points
            pool.shutdown(cancel_futures=True)
            raise
    for point, arguments in broken:
        with worker_pool(1) as alone:
            try:
                record(point, alone.submit(solve_point, *arguments, warm_start=False).result())
            except BrokenProcessPool:
                record(point, _died("the worker process died solving this point"))


def _died(message: str) -> dict[str, Any]:
    return {**{column: "" for column in RESULT_COLUMNS}, "status": "failed", "message": message}


_DASK_POLL_S = 1.0
"""How often a Dask sweep looks at its workers [s]."""


def _run_dask(tasks, record, client, warm_start: bool, lost: Callable[[str], None]) -> None:
    """Dask. Dask solves the points of a lost worker again on the others (each at most
    ``distributed.scheduler.allowed-failures`` times, after which it is a failed row); each lost
    worker is told to ``lost`` (its address). Without any worker for
    :data:`~aerocomm_cli.core.dask_cluster.WORKERS_TIMEOUT_S` the sweep stops.

    Raises
    ------
    ScenarioError
        If every worker was lost and none joined in time.
    """
    from dask.distributed import KilledWorker, wait

    task = on_checked_worker(__name__, "solve_point")
    futures = {client.submit(task, *arguments, warm_start=warm_start, pure=False): point
               for point, arguments in tasks}
    waiting = set(futures)
    workers = set(client.nthreads())
    looked = alone_since = time.monotonic()
    while waiting:
        try:
            done, waiting = wait(waiting, timeout=_DASK_POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        for future in done:
            try:
                row = refuse_wrong_version(future.result())
            except KilledWorker:
                row = _died("the Dask workers died solving this point, every time it was tried")
            record(futures.pop(future), row)  # released: a lost worker's finished points are not solved again
        if time.monotonic() - looked < _DASK_POLL_S:
            continue
        looked = time.monotonic()
        now = set(client.nthreads())
        for address in sorted(workers - now):
            lost(address)
        workers = now
        if now:
            alone_since = looked
        elif looked - alone_since > dask_cluster.WORKERS_TIMEOUT_S:
            raise ScenarioError("--executor", f"every Dask worker was lost and none joined within "
                                f"{dask_cluster.WORKERS_TIMEOUT_S:g} s; {len(waiting)} points are not solved: run the "
                                "sweep again to solve them")
