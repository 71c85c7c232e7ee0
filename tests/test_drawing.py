"""Figures drawn by processes (aerocomm_cli/figures/drawing.py, plots.write_figures(workers=N)): the same
files as one process draws, one error line for every failure, no process left behind, Ctrl-C.

The processes are forked, on Linux only; elsewhere the figures are drawn in the process itself.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import pytest

from aerocomm_cli import api
from aerocomm_cli.figures import drawing, plots
from aerocomm_cli.cli import app
from aerocomm_cli.errors import OutputError, ScenarioError
from aerocomm_cli.core.processes import FORKING, running
from conftest import PAPER_SINGLE, ROOT, one_error_line, the_result

forking = pytest.mark.skipif(not FORKING, reason="figures are drawn in forked processes on Linux only")
MAC_FIGURES = {"node_U1", "node_U2", "buffers", "geometry", "energy", "mac_AP", "capacity_region_AP"}
NODE_FIGURES = {"node_U1", "buffers", "geometry", "energy"}


class _CountingPool(ProcessPoolExecutor):
    """A process pool that counts the tasks it is given."""

    tasks = 0

    def submit(self, *args, **kwargs):
        type(self).tasks += 1
        return super().submit(*args, **kwargs)


def _die(*args):
    """A drawing task whose process dies."""
    os._exit(9)


@forking
def test_figures_drawn_by_several_processes_are_byte_for_byte_the_ones_drawn_here(mac_solution, tmp_path,
                                                                                    monkeypatch):
    monkeypatch.setattr(plots, "ProcessPoolExecutor", _CountingPool)
    _CountingPool.tasks = 0
    at = (8.0, 10.0)  # the capacity region's instants go to the processes too
    here = plots.write_figures(mac_solution, mac_solution.problem, tmp_path / "here", region_minutes=at)
    assert _CountingPool.tasks == 0
    forked = plots.write_figures(mac_solution, mac_solution.problem, tmp_path / "forked", region_minutes=at,
                                 workers=3)
    assert _CountingPool.tasks == len(MAC_FIGURES)  # one task per figure
    assert [path.name for path in forked] == [path.name for path in here]
    assert {path.stem for path in here} == MAC_FIGURES
    for mine, theirs in zip(here, forked, strict=True):
        assert mine.read_bytes() == theirs.read_bytes(), mine.name


@forking
@pytest.mark.parametrize("workers", [1, 3])
def test_a_figure_that_cannot_be_written_is_one_output_error_however_many_draw(mac_solution, tmp_path, workers):
    (tmp_path / "mac_AP.png").mkdir()  # a folder where the figure goes
    with pytest.raises(OutputError, match=r"^cannot write .*mac_AP\.png: Is a directory$"):  # among 3 figures
        plots.write_figures(mac_solution, mac_solution.problem, tmp_path, workers=workers, families=("node", "mac"))


def _recording_pid(*task):
    """``plots._write_figure`` that first notes which process runs it (in the file $AEROCOMM_TEST_PIDS)."""
    with open(os.environ["AEROCOMM_TEST_PIDS"], "a") as noted:
        noted.write(f"{os.getpid()}\n")
    return _WRITE_FIGURE(*task)


_WRITE_FIGURE = plots._write_figure


def _spying_on(initializer, asked: list):
    """``FigureProcess.__init__`` that notes the workers asked for."""
    def spy(self, workers: int = 1):
        asked.append(workers)
        initializer(self, workers)
    return spy


@forking
def test_solve_loads_matplotlib_ahead_and_draws_in_one_process_per_cpu(runner, tmp_path, monkeypatch):
    """With two CPUs, solve forks a FigureProcess before it solves; the figures are drawn by processes
    of that one, never by this one, and are the ones drawn here."""
    started = []
    monkeypatch.setattr(drawing.FigureProcess, "__init__", _spying_on(drawing.FigureProcess.__init__, started))
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(plots, "_write_figure", _recording_pid)
    monkeypatch.setenv("AEROCOMM_TEST_PIDS", str(tmp_path / "pids"))
    done = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "solver.intervals=200", "-o", str(tmp_path)])
    assert done.exit_code == 0, done.output
    assert started == [2]
    pids = (tmp_path / "pids").read_text().split()
    assert len(pids) == len(NODE_FIGURES) and str(os.getpid()) not in pids
    from aerocomm_cli.io.hdf5 import load_result

    here = plots.write_figures(*load_result(the_result(tmp_path, "paper-single-node") / "solution.h5"), tmp_path / "here")
    for figure in here:
        assert figure.read_bytes() == (the_result(tmp_path, "paper-single-node") / figure.name).read_bytes(), figure.name


@forking
@pytest.mark.parametrize("dying", ["the drawing process", "a process it forked"])
def test_a_dying_drawing_process_is_one_error_line_and_leaves_the_result_as_it_was(runner, tmp_path, monkeypatch,
                                                                                   dying):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    done = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "solver.intervals=200", "-o", str(tmp_path)])
    assert done.exit_code == 0, done.output
    before = {path.name: path.read_bytes() for path in (the_result(tmp_path, "paper-single-node")).iterdir()}
    monkeypatch.setattr(*((drawing, "_write_figures") if dying == "the drawing process" else (plots, "_write_figure")),
                        _die)
    died = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "solver.intervals=200", "-o", str(tmp_path)])
    line = one_error_line(died)
    assert line.startswith(f"error: cannot write the figures into {tmp_path}"), line
    assert line.endswith(": a process drawing them died"), line
    assert {path.name: path.read_bytes() for path in (the_result(tmp_path, "paper-single-node")).iterdir()} == before


@forking
def test_a_figure_process_reports_the_error_of_a_figure_and_stops_when_never_asked(mac_solution, tmp_path):
    (tmp_path / "mac_AP.png").mkdir()
    with drawing.FigureProcess(workers=2) as ahead:
        with pytest.raises(OutputError, match=r"^cannot write .*mac_AP\.png: Is a directory$"):  # among 3 figures
            ahead.write_figures(mac_solution, mac_solution.problem, tmp_path, families=("node", "mac"))
        with pytest.raises(RuntimeError, match="draws one set of figures"):
            ahead.write_figures(mac_solution, mac_solution.problem, tmp_path)
    with drawing.FigureProcess(workers=2) as unused:
        process = unused._process
        assert process.is_alive()
    assert not process.is_alive()


def test_a_figure_process_draws_here_where_it_cannot_fork(mac_solution, tmp_path, monkeypatch):
    monkeypatch.setattr(drawing, "FORKING", False)
    with drawing.FigureProcess(workers=2) as ahead:
        assert ahead._process is None
        written = ahead.write_figures(mac_solution, mac_solution.problem, tmp_path)
    assert {path.stem for path in written} == MAC_FIGURES


@forking
@pytest.mark.parametrize("raised", [ScenarioError("--at", "expected an instant"), ValueError("a bug")])
def test_an_error_while_drawing_comes_back_as_itself(mac_solution, tmp_path, monkeypatch, raised):
    """An aerocomm error keeps its class and parts (a ScenarioError its key path); any other error
    is a bug, shown with the traceback of the drawing process as its cause."""
    def failing(*task):
        raise raised

    monkeypatch.setattr(drawing, "_write_figures", failing)
    with drawing.FigureProcess(workers=2) as ahead, pytest.raises(type(raised)) as caught:
        ahead.write_figures(mac_solution, mac_solution.problem, tmp_path)
    assert str(caught.value) == str(raised)
    if isinstance(raised, ScenarioError):
        assert caught.value.key_path == "--at" and caught.value.message == "expected an instant"
    else:
        assert "in failing" in str(caught.value.__cause__)


DRIVER = """
import os, signal, sys, time
os.cpu_count = lambda: 2
from aerocomm_cli.figures import plots
from aerocomm_cli.cli import main
write_figure = plots._write_figure
def drawing(*task):
    with open({pids!r}, "a") as noted:
        noted.write(f"{{os.getpid()}}\\n")
    {then}
    return write_figure(*task)
plots._write_figure = drawing
sys.argv = ["aerocomm", "solve", "scenarios/paper_single_node.yaml", "--set", "solver.intervals=100", "-o", {out!r}]
main()
"""
"""``aerocomm solve`` as a process of its own, whose drawing tasks note their pid, then do ``then``."""


def _empty(folder) -> bool:
    """Whether ``folder`` holds nothing (a result folder that failed is created empty, where missing)."""
    return not folder.exists() or not any(folder.iterdir())


def _gone(pids: list[int]) -> bool:
    """Whether every process of ``pids`` has ended, within 10 s (a process killed with its parent is
    reaped by init)."""
    deadline = time.monotonic() + 10
    while any(map(running, pids)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not any(map(running, pids))


@forking
def test_a_drawing_process_killed_while_its_processes_draw_is_one_line_and_leaves_none_behind(tmp_path):
    """Killed after it forked the processes that draw: those keep its pipe open, so the command
    watches the process itself, and they die with it."""
    pids = tmp_path / "pids"
    driver = DRIVER.format(pids=str(pids), out=str(tmp_path / "out"),
                           then="os.kill(os.getppid(), signal.SIGKILL); time.sleep(60)")
    done = subprocess.run([sys.executable, "-c", driver], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 1, done.stderr
    assert done.stderr == (f"error: cannot write the figures into {the_result(tmp_path / 'out', 'paper-single-node')}: "
                           "a process drawing them died\n")
    assert _empty(the_result(tmp_path / "out", "paper-single-node"))
    workers = [int(pid) for pid in pids.read_text().split()]
    assert workers and _gone(workers)


@forking
def test_ctrl_c_while_drawing_ends_every_process_at_once_with_no_traceback(tmp_path):
    pids = tmp_path / "pids"
    driver = DRIVER.format(pids=str(pids), out=str(tmp_path / "out"), then="time.sleep(60)")
    process = subprocess.Popen([sys.executable, "-c", driver], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT, start_new_session=True)
    deadline = time.monotonic() + 60
    while not (pids.exists() and pids.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C does: every process of the group
    _, stderr = process.communicate(timeout=30)  # not a minute of drawing
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    assert process.returncode != 0
    assert _empty(the_result(tmp_path / "out", "paper-single-node"))
    assert _gone([int(pid) for pid in pids.read_text().split()])


def test_where_no_process_pool_can_be_made_the_figures_are_drawn_here(mac_solution, tmp_path, monkeypatch):
    def no_semaphores(*args, **kwargs):
        raise PermissionError(13, "Permission denied")  # what a container without /dev/shm answers

    monkeypatch.setattr(plots, "ProcessPoolExecutor", no_semaphores)
    written = plots.write_figures(mac_solution, mac_solution.problem, tmp_path, workers=4)
    assert {path.stem for path in written} == MAC_FIGURES and all(path.stat().st_size for path in written)
