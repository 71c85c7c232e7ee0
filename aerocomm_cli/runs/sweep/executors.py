"""Solving the points: one point in a worker (:func:`solve_point`), a process pool, Dask.

Each worker process keeps the last optimal solution of each problem shape to
warm-start its next point. A point's own failure is a row, never an exception; a
worker that dies fails only the point it was solving. A pool's workers die with the
sweep (:func:`aerocomm_cli.core.processes.die_with`): a sweep killed with SIGKILL leaves none behind. Dask is
given deadlines: to answer as a scheduler, to have a worker, and to get one back when
every worker is lost.
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import aerocomm_cli
from aerocomm_cli import api, pipeline
from aerocomm_cli.io import hdf5
from aerocomm_cli.errors import AerocommError, InfeasibleError, ScenarioError
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.core.processes import die_with
from aerocomm_cli.scenario import apply_settings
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
        scenario = api.load(effective)
        shape = pipeline.shape(build_problem(scenario))
        solution = api.solve(scenario, warm_start=_WARM.get(shape) if warm_start else None)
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


def _pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers die with this process (:func:`aerocomm_cli.core.processes.die_with`)."""
    return ProcessPoolExecutor(max_workers=workers, initializer=die_with, initargs=(os.getpid(),))


def _run_pool(tasks, record, workers: int, warm_start: bool) -> None:
    """A process pool. A worker that dies breaks the pool for every point in flight, so
    those points are re-run one at a time, each in a fresh process: only a point that
    kills its process again is recorded as failed, and the others are unaffected."""
    broken = []
    with _pool(workers) as pool:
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
        with _pool(1) as alone:
            try:
                record(point, alone.submit(solve_point, *arguments, warm_start=False).result())
            except BrokenProcessPool:
                record(point, _died("the worker process died solving this point"))


def _died(message: str) -> dict[str, Any]:
    return {**{column: "" for column in RESULT_COLUMNS}, "status": "failed", "message": message}


_DASK_CONNECT_TIMEOUT_S = 10.0
"""How long a scheduler at ``--address`` has to answer as one [s]."""
_DASK_WORKERS_TIMEOUT_S = 30.0
"""How long a sweep waits for a Dask worker: at the start, and after every worker was lost [s]."""
_DASK_POLL_S = 1.0
"""How often a Dask sweep looks at its workers [s]."""


@contextmanager
def _dask(address: str | None, jobs: int | None, scheduler_file: str | Path | None = None) -> Iterator[Any]:
    """A Dask client: of the scheduler at ``address`` (or named by ``scheduler_file``, the JSON file
    ``dask scheduler --scheduler-file`` writes), or of a local cluster of ``jobs`` workers.

    The scheduler must answer as one within :data:`_DASK_CONNECT_TIMEOUT_S`, whatever listens there,
    and have a worker within :data:`_DASK_WORKERS_TIMEOUT_S`; every worker must run this aerocomm
    (:func:`_check_worker_versions`). A local cluster's workers stop their heartbeats before it closes
    (:func:`_stop_heartbeat`), so closing it prints nothing; its scheduler serves no dashboard.

    Raises
    ------
    ScenarioError
        If dask is not installed, the scheduler file cannot be read, the scheduler cannot be reached or
        is no Dask scheduler, no worker joins it in time, or a worker runs another aerocomm or none.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ScenarioError("--executor", "dask needs the optional extra: pip install 'aerocomm_cli[dask]'") from None
    if address is None and scheduler_file is None:
        # No dashboard; the scheduler's HTTP server on a free port, not on 8787 with a warning when taken
        with LocalCluster(n_workers=jobs or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                          dashboard_address=":0", scheduler_kwargs={"dashboard": False}) as cluster, \
                Client(cluster) as client:
            try:
                yield client
            finally:
                with suppress(Exception):  # the cluster closes anyway
                    client.run(_stop_heartbeat, on_error="ignore")
        return
    where = "--address"
    if scheduler_file is not None:
        address, where = scheduler_file_address(scheduler_file), "--scheduler-file"
    unreachable = f"cannot reach a Dask scheduler at {address} within {_DASK_CONNECT_TIMEOUT_S:g} s"
    what = _identity(address, _DASK_CONNECT_TIMEOUT_S)
    if what == "Worker":
        what = "a Dask worker answers there"
    if what != "Scheduler":
        raise ScenarioError(where, f"{unreachable} ({what})")
    try:
        client = Client(address, timeout=_DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as error:
        raise ScenarioError(where, f"{unreachable} ({type(error).__name__}: {error})") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=_DASK_WORKERS_TIMEOUT_S)
        except TimeoutError:
            raise ScenarioError(where, f"the Dask scheduler at {address} has no workers: none joined within "
                                f"{_DASK_WORKERS_TIMEOUT_S:g} s (start one: dask worker {address})") from None
        _check_worker_versions(client, where)
        yield client


def scheduler_file_address(path: str | Path) -> str:
    """The scheduler address in ``path``, a scheduler file (``dask scheduler --scheduler-file PATH`` writes one:
    JSON with ``address``).

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not JSON, or names no address.
    """
    import json

    try:
        found = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError("--scheduler-file", f"no such file {path} (dask scheduler --scheduler-file {path} "
                            "writes it)") from None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ScenarioError("--scheduler-file", f"{path} is not a Dask scheduler file ({type(error).__name__})") from None
    address = found.get("address") if isinstance(found, dict) else None
    if not isinstance(address, str) or not address:
        raise ScenarioError("--scheduler-file", f"{path} is not a Dask scheduler file (it has no address)")
    return address


def _stop_heartbeat(dask_worker) -> None:
    """Run on a worker of a local cluster about to close: no more heartbeats to its scheduler. One in
    flight while the scheduler closes is logged as a ``CommClosedError`` on the shared stderr."""
    callback = dask_worker.periodic_callbacks.get("heartbeat")
    if callback is not None:
        callback.stop()
    logging.getLogger("distributed.worker").addFilter(_HeartbeatToClosedScheduler())


class _HeartbeatToClosedScheduler(logging.Filter):
    """Drops the record of a heartbeat that was in flight when the (local) scheduler closed."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Failed to communicate with scheduler during heartbeat")


WRONG_VERSION = "aerocomm_version_of_the_worker"
"""Key of what a worker of another aerocomm (or none) returns instead of a task's result (:func:`on_checked_worker`)."""


def _worker_version_probe() -> Callable[[], str | None]:
    """A function (pickled by value: a worker without aerocomm loads it) that gives the worker's aerocomm
    version, None where it cannot import aerocomm_cli."""
    def version() -> str | None:
        try:
            import aerocomm_cli
        except ImportError:
            return None
        return str(aerocomm_cli.__version__)
    return version


def _version_refusal(worker: str, version: str | None) -> str:
    """Why a worker of aerocomm ``version`` (None: none) cannot take points, in one line."""
    ours = aerocomm_cli.__version__
    if version is None:
        return (f"the Dask worker {worker} cannot import aerocomm_cli: install aerocomm_cli=={ours} where the "
                "workers run (docs/sweeps.md)")
    return (f"the Dask worker {worker} runs aerocomm {version}, this is {ours}: every worker needs the same "
            f"version (pip install aerocomm_cli=={ours}; docs/sweeps.md)")


def _check_worker_versions(client, where: str) -> None:
    """Refuse a cluster any of whose workers runs another aerocomm than this one, or none.

    Raises
    ------
    ScenarioError
        Naming the first such worker and its version.
    """
    found = client.run(_worker_version_probe(), on_error="return")
    for worker, version in sorted(found.items()):
        if isinstance(version, BaseException) or version != aerocomm_cli.__version__:
            raise ScenarioError(where, _version_refusal(worker, None if isinstance(version, BaseException)
                                                        else version))


def on_checked_worker(module: str, name: str) -> Callable[..., Any]:
    """A task function (pickled by value) that calls ``module.name`` on a worker that runs this aerocomm; a
    worker of another version (one that joined after :func:`_check_worker_versions`) returns
    ``{WRONG_VERSION: its version, "worker": its address}`` instead (:func:`refuse_wrong_version`)."""
    expected, probe = aerocomm_cli.__version__, _worker_version_probe()
    wrong = WRONG_VERSION

    def run(*arguments: Any, **options: Any) -> Any:
        import importlib

        found = probe()
        if found != expected:
            from distributed import get_worker

            return {wrong: found, "worker": get_worker().address}
        return getattr(importlib.import_module(module), name)(*arguments, **options)
    return run


def refuse_wrong_version(result: Any, where: str = "--executor") -> Any:
    """``result`` of a task of :func:`on_checked_worker`; :class:`ScenarioError` if a worker of another
    aerocomm returned it."""
    if isinstance(result, dict) and WRONG_VERSION in result:
        raise ScenarioError(where, _version_refusal(result["worker"], result[WRONG_VERSION]))
    return result


def _identity(address: str, timeout_s: float) -> str:
    """What answers at ``address`` within ``timeout_s``: ``Scheduler``, ``Worker``, or why neither does.

    The question runs on an event loop of its own, in a thread that is abandoned at the deadline:
    neither a listener that never answers nor one that answers garbage holds the caller longer.
    """
    silence = "nothing answered there as a Dask scheduler"
    answer: list[str] = []

    async def ask() -> str:
        from distributed.core import rpc

        async with rpc(address, timeout=timeout_s) as remote:
            return str((await remote.identity()).get("type"))

    def run() -> None:
        try:
            answer.append(asyncio.run(asyncio.wait_for(ask(), timeout_s)))
        except TimeoutError:
            answer.append(silence)
        except Exception as error:  # noqa: BLE001 - whatever a stranger sends back
            answer.append(f"{type(error).__name__}: {error}"[:200])

    thread = threading.Thread(target=run, name="aerocomm-dask-identity", daemon=True)
    thread.start()
    thread.join(timeout_s)
    return answer[0] if answer else silence


def _run_dask(tasks, record, client, warm_start: bool, lost: Callable[[str], None]) -> None:
    """Dask. Dask solves the points of a lost worker again on the others (each at most
    ``distributed.scheduler.allowed-failures`` times, after which it is a failed row); each lost
    worker is told to ``lost`` (its address). Without any worker for :data:`_DASK_WORKERS_TIMEOUT_S`
    the sweep stops.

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
        elif looked - alone_since > _DASK_WORKERS_TIMEOUT_S:
            raise ScenarioError("--executor", f"every Dask worker was lost and none joined within "
                                f"{_DASK_WORKERS_TIMEOUT_S:g} s; {len(waiting)} points are not solved: run the "
                                "sweep again to solve them")
