"""Shared helpers and fixtures: the shipped scenarios, a CLI runner, and the solves many modules read.

The session-scoped solutions and result folders are solved once per run (:func:`once_per_run`: by
the first xdist worker that needs one, for all) and only read: a test that changes one works on a
copy (``dataclasses.replace``, or a file copied to its own ``tmp_path``).
"""

from __future__ import annotations

import copy
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import pytest
from typer.testing import CliRunner

# One BLAS thread per test process, as aerocomm_cli.cli.main gives an aerocomm process (the tests call
# the app in-process, past main), set before numpy loads OpenBLAS (this file is imported before any
# test module): xdist gives every core a worker, so more threads in a worker only compete with the
# others, and OpenBLAS's idle threads spin (the 16-node swarm: 11.4 s of processor time with a
# thread per core, 6.5 s with one, in the same wall time).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PAPER_SINGLE = SCENARIOS / "paper_single_node.yaml"
PAPER_FIXED = SCENARIOS / "paper_single_node_fixed_speed.yaml"
MAC = SCENARIOS / "paper_two_node_mac.yaml"


def problem_of(path, *overrides: str):
    """The problem of scenario ``path`` with the ``--set`` ``overrides``."""
    from aerocomm_cli.model.problem import build_problem
    from aerocomm_cli.scenario import load_scenario

    return build_problem(load_scenario(path, list(overrides))[0])


def solve(path, *overrides: str):
    """The solution of scenario ``path`` with the ``--set`` ``overrides`` (``pipeline.solve``: no problem
    or scenario text attached, as the API attaches them)."""
    from aerocomm_cli import pipeline

    return pipeline.solve(problem_of(path, *overrides))


def result_folder(output: Path, name: str, *overrides: str) -> Path:
    """Where a command writes the results of scenario ``name`` run with ``--set`` ``overrides``."""
    from aerocomm_cli.io.result_folders import result_folder as folder_of

    return folder_of(output, name, overrides)


def written_with(folder: Path, scenario: Path, *overrides: str) -> Path:
    """A copy of ``scenario`` in ``folder`` with ``overrides`` written into it (so that its results go to
    the folder of its name, not to a variant's)."""
    from aerocomm_cli.scenario import dump_yaml, read_yaml_mapping, resolve_overrides

    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / scenario.name
    copy.write_text(dump_yaml(resolve_overrides(read_yaml_mapping(scenario), overrides, str(scenario))),
                    encoding="utf-8")
    return copy


def the_result(output: Path, name: str) -> Path:
    """The one folder a command wrote in ``output`` for scenario ``name``, with or without ``--set``
    (``output / name`` where there is none)."""
    written = [folder for folder in (output / name, *sorted(output.glob(f"{name}-set-*"))) if folder.exists()]
    assert len(written) <= 1, f"several results of {name}: {written}"
    return written[0] if written else output / name


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


T = TypeVar("T")


def once_per_run(tmp_path_factory, worker_id: str, name: str, compute: Callable[[], T]) -> T:
    """``compute()``, once for the whole run: each xdist worker is a session of its own, so the first
    worker that asks computes it and pickles it beside the workers' temporary folders, under a file
    lock that the others wait on, and they read it from there (``name``: the file's, unique in the run)."""
    if worker_id == "master":  # not distributed: the session fixture's own cache is the run's
        return compute()
    from filelock import FileLock

    path = tmp_path_factory.getbasetemp().parent / f"{name}.pickle"
    with FileLock(f"{path}.lock"):
        if path.is_file():
            return pickle.loads(path.read_bytes())
        value = compute()
        path.write_bytes(pickle.dumps(value))
    return value


def picklable(result):
    """A copy of a CliRunner ``result`` without its traceback (which cannot be pickled), for
    :func:`once_per_run`."""
    shared = copy.copy(result)
    shared.exc_info = None
    return shared


# --------------------------------------------------------------------------- solves many modules read

@pytest.fixture(scope="session")
def paper_solution(tmp_path_factory, worker_id):
    """The paper's single-node case as shipped, solved through the API (it carries its problem)."""
    import aerocomm_cli as ac

    return once_per_run(tmp_path_factory, worker_id, "paper-solution", lambda: ac.solve(ac.load(PAPER_SINGLE)))


@pytest.fixture(scope="session")
def mac_solution(tmp_path_factory, worker_id):
    """The paper's two-node MAC case as shipped, solved through the API (it carries its problem)."""
    import aerocomm_cli as ac

    return once_per_run(tmp_path_factory, worker_id, "mac-solution", lambda: ac.solve(ac.load(MAC)))


@pytest.fixture(scope="session")
def swarm_16_solved(tmp_path_factory, worker_id):
    """The shipped 16-node relaying swarm as shipped, solved through the API, and the processor time
    that solve took in the process that solved it [s]."""
    import time

    import aerocomm_cli as ac

    def solved():
        started = time.process_time()
        solution = ac.solve(ac.load(SCENARIOS / "swarm_16_relaying.yaml"))
        return solution, time.process_time() - started

    return once_per_run(tmp_path_factory, worker_id, "swarm-16", solved)


@pytest.fixture(scope="session")
def mac_coarse_h5(tmp_path_factory, worker_id) -> Path:
    """``solution.h5`` of the two-node MAC case that ``aerocomm solve`` writes on 20 intervals, without
    figures (it has links and decoding orders). Read only: copy it to change it."""
    from aerocomm_cli.cli import app

    def written() -> Path:
        out = tmp_path_factory.mktemp("mac-coarse")
        result = CliRunner().invoke(app, ["solve", str(MAC), "--set", "solver.intervals=20", "--no-plots",
                                          "-o", str(out)])
        assert result.exit_code in (0, 3), result.output
        (path,) = out.glob("*/solution.h5")
        return path

    return once_per_run(tmp_path_factory, worker_id, "mac-coarse-h5", written)


@pytest.fixture(scope="session")
def paper_solved_with_figures(tmp_path_factory, worker_id):
    """``aerocomm solve`` of the paper's single-node case, figures included: its result and the folder
    it wrote. Read only."""
    from aerocomm_cli.cli import app

    def solved():
        out = tmp_path_factory.mktemp("paper-with-figures")
        result = CliRunner().invoke(app, ["solve", str(PAPER_SINGLE), "--output", str(out)])
        assert result.exit_code == 0, result.output
        return picklable(result), the_result(out, "paper-single-node")

    return once_per_run(tmp_path_factory, worker_id, "paper-with-figures", solved)


def one_error_line(result, exit_code: int = 1) -> str:
    """Check the failure contract shared by every failing run (a clean exit with ``exit_code``, no
    traceback, one ``error:`` line on stderr); return that line."""
    assert isinstance(result.exception, SystemExit), (
        f"expected a clean exit, got {result.exception!r}\n{result.output}"
    )
    assert result.exit_code == exit_code, result.output
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, f"expected exactly one line on stderr, got {result.stderr!r}"
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]
