"""Dask: every worker runs this aerocomm (others are refused in one line), a scheduler named by a
scheduler file, and a local cluster that closes without a stray CommClosedError on stderr."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from aerocomm_cli.cli import app
from aerocomm_cli.core import dask_cluster
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.runs import sweep as sweeps
from aerocomm_cli.runs.sweep import executors, load_sweep, read_rows, run_sweep
from conftest import PAPER_SINGLE, ROOT, one_error_line

distributed = pytest.importorskip("dask.distributed")

import aerocomm_cli  # noqa: E402  (after the skip: the version the workers must have)

SWEEP = f"""\
name: few
base: {PAPER_SINGLE}
set: {{solver.intervals: 100}}
vary:
  nodes.U1.data: {{from: 10 MB, to: 50 MB, steps: 3}}
"""


@pytest.fixture
def sweep_path(tmp_path: Path) -> Path:
    path = tmp_path / "few.yaml"
    path.write_text(SWEEP)
    return path


def _cluster(**options):
    return distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                                    scheduler_kwargs={"dashboard": False}, **options)


@pytest.fixture(scope="module")
def cluster():
    with _cluster() as running:
        yield running


@pytest.fixture(scope="module")
def older_cluster(tmp_path_factory):
    """A cluster whose worker runs another aerocomm version (a preload script changes the one it reports)."""
    preload = tmp_path_factory.mktemp("preload") / "older_aerocomm.py"
    preload.write_text("import aerocomm_cli\naerocomm_cli.__version__ = '0.0.9'\n")
    with _cluster(preload=[str(preload)]) as running:
        yield running


@pytest.fixture(scope="module")
def cluster_without_aerocomm(tmp_path_factory):
    preload = tmp_path_factory.mktemp("preload") / "no_aerocomm.py"
    preload.write_text("import sys\nsys.modules['aerocomm_cli'] = None  # import aerocomm_cli fails\n")
    with _cluster(preload=[str(preload)]) as running:
        yield running


# --------------------------------------------------------------------------- versions


def test_a_worker_of_another_aerocomm_version_is_refused_in_one_line(runner, sweep_path, tmp_path, older_cluster):
    address = older_cluster.scheduler_address
    result = runner.invoke(app, ["sweep", str(sweep_path), "-o", str(tmp_path / "out"), "--executor", "dask",
                                 "--address", address])
    line = one_error_line(result)
    (worker,) = older_cluster.scheduler_info["workers"]
    assert line == (f"error: --address: the Dask worker {worker} runs aerocomm 0.0.9, this is "
                    f"{aerocomm_cli.__version__}: every worker needs the same version (pip install "
                    f"aerocomm_cli=={aerocomm_cli.__version__}; docs/sweeps.md)")
    assert not (tmp_path / "out").exists()


def test_a_worker_without_aerocomm_is_refused_in_one_line(runner, sweep_path, tmp_path, cluster_without_aerocomm):
    result = runner.invoke(app, ["sweep", str(sweep_path), "-o", str(tmp_path / "out"), "--executor", "dask",
                                 "--address", cluster_without_aerocomm.scheduler_address])
    line = one_error_line(result)
    assert "cannot import aerocomm_cli: install aerocomm_cli==" in line, line


def test_a_worker_of_another_version_that_joins_later_solves_no_point(sweep_path, tmp_path, older_cluster):
    """Past the check at the start (a worker that joins later): its tasks return no row, and the sweep stops."""
    sweep = load_sweep(sweep_path)
    tasks = [(point, sweeps._task(sweep, tmp_path, point)) for point in sweep.points]
    recorded = []
    with distributed.Client(older_cluster) as client, pytest.raises(ScenarioError) as raised:
        executors._run_dask(tasks, lambda point, row: recorded.append(row), client, True, lambda worker: None)
    assert recorded == []
    assert "runs aerocomm 0.0.9, this is" in str(raised.value)


def test_workers_of_this_version_pass_the_check_and_solve(sweep_path, tmp_path, cluster):
    with distributed.Client(cluster) as client:
        dask_cluster.check_worker_versions(client, "--address")  # no error
    folder = run_sweep(load_sweep(sweep_path), tmp_path / "out", executor="dask", address=cluster.scheduler_address)
    assert [row["status"] for row in read_rows(folder / "sweep.csv")] == ["optimal"] * 3


# --------------------------------------------------------------------------- scheduler files


def test_a_scheduler_file_names_the_scheduler(runner, sweep_path, tmp_path, cluster):
    scheduler_file = tmp_path / "scheduler.json"
    scheduler_file.write_text(json.dumps({"type": "Scheduler", "address": cluster.scheduler_address}))
    result = runner.invoke(app, ["sweep", str(sweep_path), "-o", str(tmp_path / "out"), "--executor", "dask",
                                 "--scheduler-file", str(scheduler_file)])
    assert result.exit_code == 0, result.output
    assert len(read_rows(tmp_path / "out" / "few" / "sweep.csv")) == 3


def test_the_deadlines_are_the_ones_the_sweep_guide_states():
    """The tests that wait for a deadline shorten it; the deadlines themselves are docs/sweeps.md's."""
    guide = " ".join((ROOT / "docs" / "sweeps.md").read_text(encoding="utf-8").split())
    assert (f"The scheduler has {dask_cluster.CONNECT_TIMEOUT_S:g} s to answer as one (whatever listens at "
            f"the address), and {dask_cluster.WORKERS_TIMEOUT_S:g} s to have a worker") in guide
    assert (dask_cluster.CONNECT_TIMEOUT_S, dask_cluster.WORKERS_TIMEOUT_S) == (10.0, 30.0)


@pytest.mark.parametrize(("arguments", "content", "message"), [
    (["--executor", "dask", "--scheduler-file", "{file}"], None,
     "error: --scheduler-file: no such file {file} (dask scheduler --scheduler-file {file} writes it)"),
    (["--executor", "dask", "--scheduler-file", "{file}"], "not json",
     "error: --scheduler-file: {file} is not a Dask scheduler file (JSONDecodeError)"),
    (["--executor", "dask", "--scheduler-file", "{file}"], '{"type": "Scheduler"}',
     "error: --scheduler-file: {file} is not a Dask scheduler file (it has no address)"),
    (["--executor", "dask", "--scheduler-file", "{file}"], '{"address": "tcp://127.0.0.1:9"}',
     "error: --scheduler-file: cannot reach a Dask scheduler at tcp://127.0.0.1:9 within 0.25 s"),
    (["--scheduler-file", "{file}"], '{"address": "tcp://127.0.0.1:9"}',
     "error: --scheduler-file: names a Dask scheduler: give --executor dask with it"),
    (["--executor", "dask", "--scheduler-file", "{file}", "--address", "tcp://127.0.0.1:9"], "{{}}",
     "error: --scheduler-file: names the scheduler as --address does: give one of them"),
])
def test_a_bad_scheduler_file_is_one_line_and_writes_nothing(runner, sweep_path, tmp_path, monkeypatch, arguments,
                                                             content, message):
    monkeypatch.setattr(dask_cluster, "CONNECT_TIMEOUT_S", 0.25)  # nothing listens there: it waits it out
    scheduler_file = tmp_path / "scheduler.json"
    if content is not None:
        scheduler_file.write_text(content)
    filled = [part.format(file=scheduler_file) for part in arguments]
    result = runner.invoke(app, ["sweep", str(sweep_path), "-o", str(tmp_path / "out"), *filled])
    line = one_error_line(result)
    assert line.startswith(message.format(file=scheduler_file)), line
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- a local cluster closes quietly


def _frequent_heartbeats():
    """A function for client.run: the worker sends a heartbeat every 2 ms while its heartbeat is on, so one
    is nearly always in flight when the cluster closes (normally every 0.5 s: a rare race)."""
    def start(dask_worker):
        async def beat():
            while dask_worker.periodic_callbacks["heartbeat"].is_running():
                await dask_worker.heartbeat()
                await asyncio.sleep(0.002)
        dask_worker.loop.add_callback(beat)
    return start


def test_a_local_cluster_closes_without_a_comm_closed_error_on_stderr(capfd):
    with dask_cluster.dask_client(None, 2) as client:
        client.run(_frequent_heartbeats())
        assert client.submit(sum, [1, 2]).result() == 3
        asyncio.run(asyncio.sleep(0.3))  # heartbeats in flight
    captured = capfd.readouterr()
    assert "CommClosedError" not in captured.err and "Failed to communicate" not in captured.err, captured.err


def test_a_local_cluster_says_nothing_when_the_dashboard_port_is_taken(capfd):
    with socket.socket() as taken:
        with contextlib.suppress(OSError):  # taken already, by another cluster: the same case
            taken.bind(("", 8787))
            taken.listen()
        with dask_cluster.dask_client(None, 1) as client:
            assert client.submit(sum, [1, 2]).result() == 3
    assert capfd.readouterr().err == ""


def test_aerocomm_sweep_on_a_local_cluster_prints_no_error_on_stderr(sweep_path, tmp_path):
    done = subprocess.run([sys.executable, "-m", "aerocomm_cli", "sweep", str(sweep_path), "-o", str(tmp_path / "out"),
                           "--executor", "dask", "--jobs", "2", "-q"], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    assert done.stderr == "", done.stderr
