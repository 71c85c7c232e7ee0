"""Result folders are written as a unit: kill -9 at any step, leftovers, a folder in the way, a full disk.

A folder holds either the whole old result or the whole new one; what an interrupted run
leaves beside it is removed by the next run; a failed write replaces nothing and is one line, exit 1.
"""

from __future__ import annotations

import itertools
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

import aerocomm_cli as ac
from aerocomm_cli.io import files
from aerocomm_cli.errors import OutputError
from conftest import PAPER_SINGLE, ROOT, SCENARIOS, written_with

NAME = "paper-single-node"
FAST = ("solver.intervals=50", "solver.tolerance=0.05")
"""A coarse grid, and a tolerance it meets (the free end speed: a grid error bounded by 1 % at 50 intervals)."""
OLD_BITS, NEW_BITS = 60e6 * 8, 75e6 * 8
NOTES = b"the user's notes stay\n"
HOOK = """
import os, signal, sys
real = os.replace
def replace(source, target, *args, **kwargs):
    real(source, target, *args, **kwargs)
    if os.fspath(target).endswith("solution.h5"):
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace
from aerocomm_cli.cli import main
sys.argv[0] = "aerocomm"
main()
"""
"""``python -c HOOK solve ...``: ``aerocomm`` that kills itself with SIGKILL once it has renamed a ``solution.h5``."""


def _snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every entry under ``folder`` -> its bytes (None for a folder)."""
    return {str(path.relative_to(folder)): None if path.is_dir() else path.read_bytes()
            for path in sorted(folder.rglob("*"))}


def _aerocomm(output: Path, plots: bool = False, hook: bool = False,
              file_size_limit: int | None = None) -> subprocess.CompletedProcess:
    """Run ``aerocomm solve`` on the paper's scenario at 50 intervals (written into the file, so that it
    goes to the folder of the paper's name) in a fresh process."""
    limit = (lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit, file_size_limit))
             if file_size_limit else None)
    command = ["-c", HOOK] if hook else ["-m", "aerocomm_cli"]
    variant = written_with(output.parent / f".{output.name}.scenarios", PAPER_SINGLE, *FAST)
    arguments = ["solve", str(variant), "-o", str(output)]
    return subprocess.run([sys.executable, *command, *arguments, *([] if plots else ["--no-plots"])],
                          capture_output=True, text=True, cwd=ROOT, preexec_fn=limit, check=False,
                          env={**os.environ, "MPLBACKEND": "Agg"})


def _state(folder: Path, old: dict[str, bytes | None]) -> str:
    """``"old"`` if ``folder`` is byte for byte the old result, ``"new"`` if it is the whole new one
    (``solution.h5`` and ``summary.json`` of the new scenario, no figure, the notes), else a failure."""
    now = _snapshot(folder)
    if now == old:
        return "old"
    assert sorted(set(now) - {"scenario.yaml"}) == ["notes.txt", "solution.h5", "summary.json"], (
        f"a mixed folder: {sorted(now)}")
    if "scenario.yaml" in now:  # written by the command with the result, of the same scenario
        assert f"data: {NEW_BITS / 8e6:g} MB".encode() in now["scenario.yaml"] or b"data: 75 MB" in now["scenario.yaml"]
    assert now["notes.txt"] == NOTES
    with h5py.File(folder / "solution.h5") as handle:
        stored = float(handle["data"][0])  # U1's data
    summary = json.loads(now["summary.json"])["nodes"]["U1"]["data_bits"]
    assert (stored, summary) == (NEW_BITS, NEW_BITS), "solution.h5 and summary.json of different results"
    return "new"


def _owns(name: str) -> bool:
    return name in ("solution.h5", "summary.json") or files.is_figure(name)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """The old result (60 MB, with figures, and a user's notes) as a template folder; the new solution (75 MB)."""
    template = tmp_path_factory.mktemp("template") / NAME
    ac.solve(ac.load(PAPER_SINGLE, [*FAST, "nodes.U1.data=60 MB"])).save(template, plots=True)
    (template / "notes.txt").write_bytes(NOTES)
    assert files.figure_files(template)
    return template, ac.solve(ac.load(PAPER_SINGLE, list(FAST)))


def _old_result(results, output: Path) -> Path:
    """A copy of the old result (:func:`results`' template, figures and notes included) in ``output``,
    where ``aerocomm solve -o output`` writes the paper's."""
    template, _ = results
    return Path(shutil.copytree(template, output / NAME))


def _fails(*_):
    raise RuntimeError("cannot summarize")


def _save_killed_at(step: int, solution, folder: Path) -> int:
    """Save ``solution`` into ``folder`` in a forked child that kills itself with SIGKILL at its
    ``step``-th file-system step (before or after a rename, link, fsync, unlink, mkdir or rmtree);
    returns the signal that ended it, 0 if it finished first."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        try:
            steps = itertools.count()

            def stepping(function):
                def call(*args, **kwargs):
                    if next(steps) == step:
                        os.kill(os.getpid(), signal.SIGKILL)
                    result = function(*args, **kwargs)
                    if next(steps) == step:
                        os.kill(os.getpid(), signal.SIGKILL)
                    return result
                return call

            for module, name in ((os, "replace"), (os, "rename"), (os, "link"), (os, "fsync"), (os, "unlink"),
                                 (os, "mkdir"), (shutil, "rmtree")):
                setattr(module, name, stepping(getattr(module, name)))
            solution.save(folder, plots=False)
        except BaseException:
            os._exit(1)
        os._exit(0)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return os.WTERMSIG(status)
    assert os.WEXITSTATUS(status) == 0, "the save failed in the child"
    return 0


@pytest.mark.parametrize("swap", ["exchange", "rename aside"])
def test_kill_9_at_any_step_of_a_save_leaves_the_whole_old_or_the_whole_new_result(results, tmp_path, monkeypatch,
                                                                                    swap):
    template, solution = results
    old = _snapshot(template)
    if swap == "rename aside":  # the portable swap, where renameat2 is missing
        monkeypatch.setattr(files, "_renameat2", lambda: None, raising=False)
    seen = []
    for step in range(200):
        parent = tmp_path / str(step)
        folder = parent / NAME
        shutil.copytree(template, folder)
        killed = _save_killed_at(step, solution, folder)
        if not killed:
            break
        assert killed == signal.SIGKILL
        # Only the rename-aside swap has a moment without the folder; the next run puts the old one back.
        if folder.exists() or swap == "exchange":
            seen.append(_state(folder, old))
        with monkeypatch.context() as failing, pytest.raises(RuntimeError):
            failing.setattr(type(solution), "summary", _fails)
            solution.save(folder, plots=False)  # a next run that fails too, after removing the leftovers
        seen.append(_state(folder, old))
        assert [path.name for path in parent.iterdir()] == [NAME], "leftovers of the killed run"
    else:
        pytest.fail("the save never finished")
    assert step > 5 and {"old", "new"} <= set(seen)
    assert _state(folder, old) == "new"


def test_kill_9_of_aerocomm_solve_after_writing_solution_h5_keeps_the_old_result_and_the_next_run_cleans_up(
        results, tmp_path):
    folder = _old_result(results, tmp_path)
    old = _snapshot(folder)
    killed = _aerocomm(tmp_path, hook=True)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert _state(folder, old) == "old"
    again = _aerocomm(tmp_path)
    assert again.returncode == 0, again.stderr
    assert _state(folder, old) == "new"
    assert [path.name for path in tmp_path.iterdir()] == [NAME]


def test_the_leftovers_of_dead_runs_are_removed_and_those_of_live_ones_kept(results, tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", ""])
    dead.wait()
    folder = _old_result(results, tmp_path)
    leftovers = [tmp_path / f".{NAME}.{dead.pid}.k2j3h4g5.tmp", tmp_path / f".{NAME}.{dead.pid}.a1b2c3d4.old"]
    for leftover in leftovers:
        leftover.mkdir()
        (leftover / "solution.h5").write_bytes(b"half a file")
    for name in (".summary.json.k2j3h4g5.tmp", ".node_U1.png.a1b2c3d4.tmp", ".solution.h5.zz_09xyw.tmp"):
        (folder / name).write_bytes(b"half a file")  # atomic_path's, of a process killed in the folder
    kept = [tmp_path / f".{NAME}.{os.getpid()}.livelive.tmp",  # a run that is still writing
            tmp_path / f".other.{dead.pid}.a1b2c3d4.tmp"]      # another result's
    for path in kept:
        path.mkdir()
    again = _aerocomm(tmp_path)
    assert again.returncode == 0, again.stderr
    assert sorted(tmp_path.iterdir()) == sorted([folder, *kept])
    assert _state(folder, {}) == "new"


def test_an_old_result_set_aside_by_a_killed_swap_is_put_back(results, tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", ""])
    dead.wait()
    old = _old_result(results, tmp_path)
    old.rename(tmp_path / f".{NAME}.{dead.pid}.a1b2c3d4.old")  # killed between the two renames
    again = _aerocomm(tmp_path)
    assert again.returncode == 0, again.stderr
    assert _state(tmp_path / NAME, {}) == "new"  # with the notes of the old folder
    assert [path.name for path in tmp_path.iterdir()] == [NAME]


def test_a_folder_in_the_place_of_summary_json_fails_in_one_line_and_replaces_nothing(results, tmp_path):
    folder = _old_result(results, tmp_path)
    (folder / "summary.json").unlink()
    (folder / "summary.json").mkdir()
    (folder / "summary.json" / "mine.txt").write_bytes(NOTES)
    old = _snapshot(folder)
    again = _aerocomm(tmp_path)
    assert again.returncode == 1
    assert again.stderr.splitlines() == [f"error: cannot replace {folder / 'summary.json'}: it is a folder, not a "
                                         "result file; move it away"]
    assert _snapshot(folder) == old
    assert [path.name for path in tmp_path.iterdir()] == [NAME]


@pytest.mark.parametrize(("limit", "plots", "failing"), [(10 * 1024, False, "solution.h5"), (40 * 1024, True, ".png")])
def test_a_file_size_limit_is_one_line_exit_1_and_the_old_result_intact(results, tmp_path, limit, plots, failing):
    folder = _old_result(results, tmp_path)
    old = _snapshot(folder)
    again = _aerocomm(tmp_path, plots=plots, file_size_limit=limit)  # what a full disk (ENOSPC) does too
    assert again.returncode == 1, again.stderr
    [line] = again.stderr.splitlines()
    assert line.startswith(f"error: cannot write {folder}{os.sep}") and line.endswith(": File too large")
    assert failing in line
    assert _snapshot(folder) == old
    assert [path.name for path in tmp_path.iterdir()] == [NAME]


def test_simulation_results_are_written_as_a_unit(tmp_path):
    result = ac.simulate(ac.load(SCENARIOS / "closed_loop_single_node.yaml", ["solver.intervals=60"]), runs=2)
    folder = tmp_path / "simulation"
    written = result.save(folder, figures=False)
    assert written == [str(folder / "simulation.h5"), str(folder / "simulation.json")]
    (folder / "solution.h5").write_bytes(NOTES)  # another command's file stays
    (folder / "simulation_fan.png").write_bytes(NOTES)  # an older simulation's figure goes
    result.save(folder, figures=False)
    assert sorted(path.name for path in folder.iterdir()) == ["scenario.yaml", "simulation.h5", "simulation.json", "solution.h5"]
    old = _snapshot(folder)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (10 * 1024, hard))
    try:
        with pytest.raises(OutputError, match=r"simulation\.h5: File too large"):
            result.save(folder, figures=False)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert _snapshot(folder) == old
    (folder / "simulation.json").unlink()
    (folder / "simulation.json").mkdir()
    old = _snapshot(folder)
    with pytest.raises(OutputError, match="it is a folder"):
        result.save(folder, figures=False)
    assert _snapshot(folder) == old
    assert [path.name for path in tmp_path.iterdir()] == ["simulation"]
