"""Solving the points: one point in a worker (:func:`solve_point`), a process pool, Dask.

Each worker process keeps the last optimal solution of each problem shape to
warm-start its next point. A point's own failure is a row, never an exception; a
worker that dies fails only the point it was solving.
"""

from __future__ import annotations

import os
import time
import traceback
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from aerocomm_cli import api, hdf5, methods
from aerocomm_cli.errors import AerocommError, InfeasibleError, ScenarioError
from aerocomm_cli.problem import build_problem
from aerocomm_cli.scenario import apply_settings
from aerocomm_cli.solution import Solution
from aerocomm_cli.sweep.points import COMPARE_COLUMNS, RESULT_COLUMNS
from aerocomm_cli.units import BITS_PER_MB, J_PER_KJ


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
    ``compare``: also evaluate the baselines of :mod:`aerocomm_cli.compare` (the :data:`COMPARE_COLUMNS`).
    """
    started = time.perf_counter()
    row: dict[str, Any] = {column: "" for column in RESULT_COLUMNS + (COMPARE_COLUMNS if compare else ())}
    try:
        effective = apply_settings(base_raw, list(settings), base_source)
        effective.setdefault("name", Path(base_source).stem)
        scenario = api.load(effective)
        shape = methods.shape(build_problem(scenario))
        solution = api.solve(scenario, warm_start=_WARM.get(shape) if warm_start else None)
        if solution.status == "optimal":  # a failed result is no start for a neighbour
            _WARM[shape] = solution
        if solution_path is not None:
            hdf5.write_solution(solution_path, solution, solution.scenario_yaml)
        row.update({
            "status": solution.status, "message": "; ".join(solution.failures), "method": solution.method,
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
    from aerocomm_cli.compare import compare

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
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(solve_point, *arguments, warm_start=warm_start): (point, arguments)
                   for point, arguments in tasks}
        for future in as_completed(futures):
            point, arguments = futures[future]
            try:
                record(point, future.result())
            except BrokenProcessPool:
                broken.append((point, arguments))
    for point, arguments in broken:
        with ProcessPoolExecutor(max_workers=1) as alone:
            try:
                record(point, alone.submit(solve_point, *arguments, warm_start=False).result())
            except BrokenProcessPool:
                record(point, {**{column: "" for column in RESULT_COLUMNS}, "status": "failed",
                               "message": "the worker process died solving this point"})


_DASK_CONNECT_TIMEOUT_S = 10


@contextmanager
def _dask(address: str | None, jobs: int | None) -> Iterator[Any]:
    """A Dask client: of the scheduler at ``address``, or of a local cluster of ``jobs`` workers.

    Raises
    ------
    ScenarioError
        If dask is not installed, or the scheduler cannot be reached (``--address``).
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ScenarioError("--executor", "dask needs the optional extra: pip install 'aerocomm_cli[dask]'") from None
    if address is None:
        with LocalCluster(n_workers=jobs or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(address, timeout=_DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as error:
        raise ScenarioError("--address", f"cannot reach a Dask scheduler at {address} within "
                            f"{_DASK_CONNECT_TIMEOUT_S} s ({type(error).__name__}: {error})") from None
    with client:
        yield client


def _run_dask(tasks, record, client, warm_start: bool) -> None:
    from dask.distributed import as_completed as dask_completed

    futures = {client.submit(solve_point, *arguments, warm_start=warm_start, pure=False): point
               for point, arguments in tasks}
    for future in dask_completed(futures):
        record(futures[future], future.result())
