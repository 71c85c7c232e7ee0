"""Sweeps that survive kill -9, Dask with deadlines, and sweep files read back without tracebacks."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from aerocomm_cli.cli import app
from aerocomm_cli.errors import OutputError
from aerocomm_cli.core import dask_cluster
from aerocomm_cli.runs.sweep import load_sweep, read_rows, run_sweep
from aerocomm_cli.runs.sweep.store import _append
from conftest import PAPER_SINGLE, ROOT, one_error_line

FAST = """\
name: fast
base: {base}
set: {{solver.intervals: {intervals}}}
vary:
  nodes.U1.data: {{from: 10 MB, to: 50 MB, steps: {steps}}}
"""


def sweep_file(tmp_path: Path, steps: int, intervals: int = 50) -> Path:
    """A sweep of the paper's node over ``steps`` data loads from 10 to 50 MB, at ``intervals`` (50: fast)."""
    path = tmp_path / "fast.yaml"
    path.write_text(FAST.format(base=PAPER_SINGLE, steps=steps, intervals=intervals))
    return path


def children(pid: int) -> set[int]:
    """The child processes of ``pid``, from /proc."""
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found |= {int(child) for child in (task / "children").read_text().split()}
        except OSError:
            pass
    return found


def running(pid: int) -> bool:
    """Alive and not a zombie (a dead orphan that the container's init has not reaped)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def dead_pid() -> int:
    """The pid of a process that has ended."""
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads the workers from /proc")
def test_a_sweep_killed_with_sigkill_leaves_no_worker_and_resumes_at_once(tmp_path):
    path = sweep_file(tmp_path, steps=60)
    table = tmp_path / "out" / "fast" / "sweep.csv"
    command = [sys.executable, "-m", "aerocomm_cli", "sweep", str(path), "--jobs", "2", "-o", str(tmp_path / "out")]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process.poll() is None:
            workers |= children(process.pid)
            if table.exists() and len(table.read_bytes().splitlines()) >= 3:  # the header and two rows
                break
            time.sleep(0.005)
        workers |= children(process.pid)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        assert len(workers) >= 2, "the pool's workers were not seen"
        finished = len(read_rows(table))
        assert 2 <= finished < 60
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(running(pid) for pid in workers):
            time.sleep(0.05)
        assert not [pid for pid in workers if running(pid)], "workers outlived the killed sweep"
    finally:
        for pid in workers:
            if running(pid):
                os.kill(pid, signal.SIGKILL)
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False, timeout=120)
    assert result.returncode == 0, result.stderr
    keys = [row["key"] for row in read_rows(table)]
    assert keys == [point.key for point in load_sweep(path).points]  # every point once, in point order


def test_a_lock_held_for_a_sweep_that_died_is_taken_over_with_a_message(tmp_path, runner):
    import fcntl

    path = sweep_file(tmp_path, steps=2)
    folder = tmp_path / "out" / "fast"
    folder.mkdir(parents=True)
    pid = dead_pid()
    (folder / ".lock").write_text(f"{pid} {socket.gethostname()}\n")
    with open(folder / ".lock", "rb") as orphan:  # a process the dead sweep started still holds its lock
        fcntl.flock(orphan, fcntl.LOCK_EX | fcntl.LOCK_NB)
        result = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "out"), "-j", "1", "-v"])
        assert result.exit_code == 0, result.output
        assert f"took over the lock of {folder}: the sweep that held it (pid {pid}) is no longer running" \
            in result.stderr
    assert len(read_rows(folder / "sweep.csv")) == 2
    assert (folder / ".lock").read_text() == ""  # a finished sweep leaves nobody's lock


def test_a_lock_held_by_a_running_sweep_is_refused_with_its_pid(tmp_path):
    import fcntl

    folder = tmp_path / "out" / "fast"
    folder.mkdir(parents=True)
    (folder / ".lock").write_text(f"{os.getpid()} {socket.gethostname()}\n")
    with open(folder / ".lock", "rb") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(OutputError, match=rf"another sweep is writing to .* \(pid {os.getpid()}\)"):
            run_sweep(load_sweep(sweep_file(tmp_path, steps=2)), tmp_path / "out", jobs=1)


def test_a_sweep_that_died_unfinished_is_resumed_with_a_note(tmp_path):
    folder = tmp_path / "out" / "fast"
    folder.mkdir(parents=True)
    pid = dead_pid()
    (folder / ".lock").write_text(f"{pid} {socket.gethostname()}\n")  # its lock ended with it
    seen = []
    run_sweep(load_sweep(sweep_file(tmp_path, steps=2)), tmp_path / "out", jobs=1, on_progress=seen.append)
    assert seen[-1].notes == [f"resuming {folder}: the sweep that wrote it (pid {pid}) ended without finishing"]


def invoke(runner, arguments: list[str], within_s: float = 20) -> tuple[object, float]:
    """The command's result and its time [s]; in a thread, so that a command that hangs fails the test
    instead of hanging it."""
    outcome = []
    started = time.monotonic()
    thread = threading.Thread(target=lambda: outcome.append(runner.invoke(app, arguments)), daemon=True)
    thread.start()
    thread.join(within_s)
    assert outcome, f"still waiting after {within_s} s"
    return outcome[0], time.monotonic() - started


def dask_sweep(tmp_path: Path, runner, address: str) -> tuple[object, float]:
    return invoke(runner, ["sweep", str(sweep_file(tmp_path, steps=2)), "-o", str(tmp_path / "out"),
                           "--executor", "dask", "--address", address])


def test_a_listener_that_is_not_dask_fails_within_the_stated_deadline(tmp_path, runner, monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(dask_cluster, "CONNECT_TIMEOUT_S", 0.5)
    with socket.socket() as listener:  # accepts connections (the kernel does) and never answers
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
        result, elapsed_s = dask_sweep(tmp_path, runner, address)
    assert one_error_line(result) == (f"error: --address: cannot reach a Dask scheduler at {address} within 0.5 s "
                                      "(nothing answered there as a Dask scheduler)")
    assert elapsed_s < 0.5 + 3  # the deadline, and loading the sweep (on shared cores)
    assert not (tmp_path / "out").exists()


def test_a_scheduler_without_workers_fails_after_the_stated_wait(tmp_path, runner, monkeypatch):
    distributed = pytest.importorskip("dask.distributed")
    monkeypatch.setattr(dask_cluster, "WORKERS_TIMEOUT_S", 0.5)
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp://", dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        result, elapsed_s = dask_sweep(tmp_path, runner, address)
    assert one_error_line(result) == (f"error: --address: the Dask scheduler at {address} has no workers: none "
                                      f"joined within 0.5 s (start one: dask worker {address})")
    assert elapsed_s < 0.5 + 4  # the wait, connecting and loading the sweep (on shared cores)


def test_a_lost_dask_worker_is_reported_and_its_points_still_arrive(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    sweep = load_sweep(sweep_file(tmp_path, steps=20, intervals=200))
    seen = []
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        victims = list(client.run(os.getpid).values())  # its nanny starts another

        def progress(counts):
            seen.append(counts.lost_workers)
            if counts.done >= 2 and victims:
                os.kill(victims.pop(), signal.SIGKILL)

        folder = run_sweep(sweep, tmp_path / "out", executor="dask", address=cluster.scheduler_address,
                           on_progress=progress)
    assert seen[-1] == 1
    rows = read_rows(folder / "sweep.csv")
    assert [row["key"] for row in rows] == [point.key for point in sweep.points]
    assert {row["status"] for row in rows} == {"optimal"}


@pytest.mark.parametrize("damage", ["lock folder", "table folder", "table fifo", "table not UTF-8"])
def test_a_damaged_lock_or_table_is_one_line_and_exit_1(tmp_path, runner, damage):
    path = sweep_file(tmp_path, steps=2)
    folder = tmp_path / "out" / "fast"
    folder.mkdir(parents=True)
    table = folder / "sweep.csv"
    if damage == "lock folder":
        (folder / ".lock").mkdir()
    elif damage == "table folder":
        table.mkdir()
    elif damage == "table fifo":  # reading it would wait for a writer forever
        os.mkfifo(table)
    else:
        table.write_bytes(",".join(load_sweep(path).columns).encode() + b"\n0,\xff\xfe\x80,1\n")
    line = one_error_line(invoke(runner, ["sweep", str(path), "-o", str(tmp_path / "out"), "-j", "1"])[0])
    expected = {"lock folder": f"cannot lock {folder}: {folder / '.lock'}: Is a directory",
                "table folder": f"cannot read {table}: it is not a file",
                "table fifo": f"cannot read {table}: it is not a file",
                "table not UTF-8": f"cannot read {table}: it is not UTF-8 text"}[damage]
    assert expected in line


def test_a_row_that_cannot_be_appended_is_an_output_error(tmp_path):
    with pytest.raises(OutputError, match="cannot write"):
        _append(tmp_path, "0,key\n")  # a folder in the table's place
