"""A Dask client whose workers run this aerocomm: sweeps and simulations send their tasks to it.

:func:`dask_client` connects to a scheduler (or starts a local cluster) within stated deadlines and
refuses workers of another aerocomm; :func:`on_checked_worker` wraps a task so that a worker of
another version that joins later runs nothing (:func:`refuse_wrong_version` turns what it returns
into an error). dask is imported only here, and only when a client is asked for.
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import aerocomm_cli
from aerocomm_cli.errors import ScenarioError

CONNECT_TIMEOUT_S = 10.0
"""How long a scheduler at ``--address`` has to answer as one [s]."""
WORKERS_TIMEOUT_S = 30.0
"""How long a sweep waits for a Dask worker: at the start, and after every worker was lost [s]."""


@contextmanager
def dask_client(address: str | None, jobs: int | None, scheduler_file: str | Path | None = None) -> Iterator[Any]:
    """A Dask client: of the scheduler at ``address`` (or named by ``scheduler_file``, the JSON file
    ``dask scheduler --scheduler-file`` writes), or of a local cluster of ``jobs`` workers.

    The scheduler must answer as one within :data:`CONNECT_TIMEOUT_S`, whatever listens there,
    and have a worker within :data:`WORKERS_TIMEOUT_S`; every worker must run this aerocomm
    (:func:`check_worker_versions`). A local cluster's workers stop their heartbeats before it closes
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
    unreachable = f"cannot reach a Dask scheduler at {address} within {CONNECT_TIMEOUT_S:g} s"
    what = _identity(address, CONNECT_TIMEOUT_S)
    if what == "Worker":
        what = "a Dask worker answers there"
    if what != "Scheduler":
        raise ScenarioError(where, f"{unreachable} ({what})")
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as error:
        raise ScenarioError(where, f"{unreachable} ({type(error).__name__}: {error})") from None
    with client:
        try:
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
        except TimeoutError:
            raise ScenarioError(where, f"the Dask scheduler at {address} has no workers: none joined within "
                                f"{WORKERS_TIMEOUT_S:g} s (start one: dask worker {address})") from None
        check_worker_versions(client, where)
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


def check_worker_versions(client, where: str) -> None:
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
    worker of another version (one that joined after :func:`check_worker_versions`) returns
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
