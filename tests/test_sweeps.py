"""Issue 6: batch sweeps: same numbers as single solves, resumable, Dask, bad sweep files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aerocomm_cli import methods
from aerocomm_cli.cli import app
from aerocomm_cli.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from aerocomm_cli.sweep import load_sweep, read_rows, run_sweep
from conftest import PAPER_SINGLE, ROOT, SCENARIOS

SMALL = """\
name: small
base: {base}
set: {{solver.intervals: 100}}
vary:
  nodes.U1.data: {{from: 20 MB, to: 60 MB, steps: 3}}
  nodes.U1.speed: [{{min: 30 km/h, max: 100 km/h}}, 65 km/h]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text.format(base=PAPER_SINGLE))
    return path


def test_a_sweep_gives_the_same_numbers_as_solving_each_point_alone(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    assert len(sweep.points) == 6
    folder = run_sweep(sweep, tmp_path / "out", jobs=2)
    rows = {row["key"]: row for row in read_rows(folder / "sweep.csv")}
    assert len(rows) == 6
    for data_MB in (20, 40, 60):
        for speed in ("{min: 30 km/h, max: 100 km/h}", "65 km/h"):
            overrides = ["solver.intervals=100", f"nodes.U1.data={data_MB} MB", f"nodes.U1.speed={speed}"]
            row = next(r for r in rows.values() if float(r["nodes.U1.data [MB]"]) == data_MB
                       and r["nodes.U1.speed"] == speed)
            try:
                alone = methods.solve(build_problem(load_scenario(PAPER_SINGLE, overrides)[0]))
            except Exception as error:  # noqa: BLE001 - the sweep must say the same
                assert row["status"] == "infeasible", error
                assert "55.97 MB" in row["message"] or "at most" in row["message"]
                continue
            assert row["status"] == "optimal"
            assert row["method"] == alone.method
            assert float(row["total_energy_kJ"]) == pytest.approx(alone.total_J / 1e3, rel=1e-6)
            assert float(row["transmit_energy_kJ"]) == pytest.approx(alone.transmit_J / 1e3, rel=1e-6)
    assert sum(row["status"] == "infeasible" for row in rows.values()) == 1  # 60 MB at a fixed 65 km/h
    assert (folder / "sweep.png").stat().st_size > 20_000


def test_rerunning_skips_finished_points_and_force_recomputes(tmp_path):
    path = write(tmp_path, SMALL)
    folder = run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    first = read_rows(folder / "sweep.csv")
    seen = []
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1, on_progress=lambda p: seen.append((p.skipped, p.done)))
    assert seen[-1] == (6, 0)
    assert read_rows(folder / "sweep.csv") == first
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1, force=True)
    assert len(read_rows(folder / "sweep.csv")) == 6


def test_a_killed_sweep_loses_no_point_and_resumes(tmp_path):
    text = SMALL.replace("solver.intervals: 100", "solver.intervals: 3000").replace("steps: 3", "steps: 6")
    path = write(tmp_path, text)
    table = tmp_path / "out" / "small" / "sweep.csv"
    command = [sys.executable, "-m", "aerocomm_cli", "sweep", str(path), "--output", str(tmp_path / "out"), "-j", "1"]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if table.exists() and len(table.read_text().splitlines()) >= 4:  # header + 3 points
            break
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    finished = len(read_rows(table))
    assert 3 <= finished < 12
    with open(table, "a") as handle:  # a row torn by the kill
        handle.write("99,deadbeef,20.0,65 km/h,opt")
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    rows = read_rows(table)
    keys = [row["key"] for row in rows]
    assert len(keys) == 12 and len(set(keys)) == 12
    assert {point.key for point in load_sweep(path).points} == set(keys)


def test_dask_and_the_process_pool_give_identical_rows(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    pool = read_rows(run_sweep(sweep, tmp_path / "pool", jobs=2, warm_start=False) / "sweep.csv")
    dask = read_rows(run_sweep(sweep, tmp_path / "dask", jobs=2, executor="dask", warm_start=False) / "sweep.csv")

    def comparable(rows):
        return sorted(({k: v for k, v in row.items() if k != "solve_time_s"} for row in rows), key=lambda r: r["key"])

    assert comparable(pool) == comparable(dask)


def test_dask_runs_on_an_existing_cluster_by_address(tmp_path):
    from dask.distributed import LocalCluster

    sweep = load_sweep(write(tmp_path, SMALL))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        folder = run_sweep(sweep, tmp_path / "out", executor="dask", address=cluster.scheduler_address)
    rows = read_rows(folder / "sweep.csv")
    assert sorted(row["key"] for row in rows) == sorted(point.key for point in sweep.points)
    assert {row["status"] for row in rows} == {"optimal", "infeasible"}


def test_warm_starts_save_iterations_and_keep_the_answer(tmp_path):
    text = SMALL.replace('[{{min: 30 km/h, max: 100 km/h}}, 65 km/h]', '[{{min: 30 km/h, max: 100 km/h}}]').replace(
        "steps: 3", "steps: 8").replace("solver.intervals: 100", "solver.intervals: 100, solver.method: position")
    sweep = load_sweep(write(tmp_path, text))
    cold = read_rows(run_sweep(sweep, tmp_path / "cold", jobs=1, warm_start=False) / "sweep.csv")
    warm = read_rows(run_sweep(sweep, tmp_path / "warm", jobs=1, warm_start=True) / "sweep.csv")
    assert sum(int(r["iterations"]) for r in warm) < sum(int(r["iterations"]) for r in cold)
    for a, b in zip(sorted(cold, key=lambda r: r["key"]), sorted(warm, key=lambda r: r["key"]), strict=True):
        assert float(a["total_energy_kJ"]) == pytest.approx(float(b["total_energy_kJ"]), rel=1e-7)


def test_failed_points_are_rows_not_crashes(tmp_path):
    text = f"""\
base: {PAPER_SINGLE}
set: {{solver.intervals: 100, solver.max_iterations: 2}}
vary:
  nodes.U1.data: {{from: 20 MB, to: 60 MB, steps: 3}}
  solver.method: [position, dual]
"""
    path = tmp_path / "sweep.yaml"
    path.write_text(text)
    rows = read_rows(run_sweep(load_sweep(path), tmp_path / "out", jobs=2) / "sweep.csv")
    assert len(rows) == 6
    for row in rows:
        if row["solver.method"] == "position":  # two Ipopt iterations are not enough
            assert row["status"] == "failed"
            assert "Maximum_Iterations_Exceeded" in row["message"]
        else:  # the exact method needs no Ipopt
            assert row["status"] == "optimal"


@pytest.mark.parametrize(
    ("change", "key_path", "expected"),
    [
        (("nodes.U1.data:", "nodes.U1.dta:"), "vary.nodes.U1.dta", "nodes.U1.dta: unknown key; did you mean 'data'?"),
        (("nodes.U1.data:", "nodes.U9.data:"), "vary.nodes.U9.data", "no node with id 'U9'"),
        (("from: 20 MB", "from: 20 kg"), "vary.nodes.U1.data", "expected a data amount"),
        (("to: 60 MB", "to: 60 km"), "vary.nodes.U1.data.to", "'60 km' cannot be converted to MB"),
        (("steps: 3", "steps: 0"), "vary.nodes.U1.data.steps", "greater than or equal to 1"),
        (("steps: 3", "step: 3"), "vary.nodes.U1.data.step", "unknown key (expected from, to, steps)"),
        (("[{{min: 30 km/h, max: 100 km/h}}, 65 km/h]", "[]"), "vary.nodes.U1.speed", "an empty list"),
        (("[{{min: 30 km/h, max: 100 km/h}}, 65 km/h]", "[65 km/h, 200 kg]"), "vary.nodes.U1.speed",
         "expected a speed"),
        (("name: small", "nmae: small"), "nmae", "unknown key"),
        (("base: {base}", "base: missing.yaml"), "base", "no such scenario file"),
        (("from: 20 MB, to: 60 MB, steps: 3", "from: 20 MB, to: 60 MB, steps: 1"), "vary.nodes.U1.data.steps",
         "1 step gives only 'from'"),
        (("from: 20 MB, to: 60 MB, steps: 3", "from: 20 MB, to: 20 MB, steps: 2"), "vary",
         "points 0 and 2 are the same scenario"),
        (("[{{min: 30 km/h, max: 100 km/h}}, 65 km/h]", "[65 km/h, 65.0 km/h]"), "vary",
         "are the same scenario"),
        (("name: small", "name: small\noutputs: {{solution: true}}"), "outputs.solution",
         "unknown key (expected one of: solutions, compare)"),
    ],
)
def test_bad_sweep_files_exit_1_with_the_key_path(tmp_path, runner, change, key_path, expected):
    path = write(tmp_path, SMALL.replace(*change))
    result = runner.invoke(app, ["sweep", str(path), "--output", str(tmp_path / "out")])
    assert result.exit_code == 1, result.output
    line = result.stderr.strip()
    assert len(line.splitlines()) == 1 and line.startswith("error: ")
    if key_path:
        assert f": {key_path}" in line, line
    assert expected in line, line
    assert not (tmp_path / "out").exists()


def test_the_shipped_sweep_files_are_valid():
    data = load_sweep(SCENARIOS / "sweeps" / "data_load.yaml")
    assert len(data.points) == 36
    speed = load_sweep(SCENARIOS / "sweeps" / "max_speed.yaml")
    assert len(speed.points) == 27


def test_a_scenario_given_as_a_sweep_file_is_named_as_such(runner, tmp_path):
    result = runner.invoke(app, ["sweep", str(PAPER_SINGLE), "--output", str(tmp_path / "out")])
    assert result.exit_code == 1
    assert "this is a scenario, not a sweep file" in result.stderr
    assert not (tmp_path / "out").exists()


def test_a_sweep_with_failed_points_exits_3_after_writing_every_row(runner, tmp_path):
    text = f"base: {PAPER_SINGLE}\nset: {{solver.intervals: 100, solver.max_iterations: 2, solver.method: position}}\n" \
           "vary:\n  nodes.U1.data: [20 MB, 30 MB]\n"
    path = tmp_path / "sweep.yaml"
    path.write_text(text)
    result = runner.invoke(app, ["sweep", str(path), "--output", str(tmp_path / "out"), "--jobs", "1"])
    assert result.exit_code == 3, result.output
    assert "2 of 2 points failed" in result.stderr
    assert len(read_rows(tmp_path / "out" / "sweep" / "sweep.csv")) == 2


def test_a_second_run_of_the_same_sweep_is_refused_while_the_first_writes(tmp_path):
    import fcntl

    sweep = load_sweep(write(tmp_path, SMALL))
    folder = tmp_path / "out" / "small"
    folder.mkdir(parents=True)
    with open(folder / ".lock", "a+b") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(Exception, match="another sweep is writing to"):
            run_sweep(sweep, tmp_path / "out", jobs=1)
    assert not (folder / "sweep.csv").exists()


def test_switching_on_solution_files_writes_them_without_repeating_rows(tmp_path):
    path = write(tmp_path, SMALL)
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    path.write_text(path.read_text() + "outputs: {solutions: true}\n")
    folder = run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    rows = read_rows(folder / "sweep.csv")
    assert sorted(int(row["point"]) for row in rows) == list(range(6))
    solved = [row["key"] for row in rows if row["status"] == "optimal"]
    assert solved and all((folder / "points" / key / "solution.h5").exists() for key in solved)


def test_an_unreachable_dask_scheduler_is_one_line_and_writes_nothing(runner, tmp_path):
    pytest.importorskip("dask.distributed")
    result = runner.invoke(app, ["sweep", str(write(tmp_path, SMALL)), "--output", str(tmp_path / "out"),
                                 "--executor", "dask", "--address", "tcp://127.0.0.1:9"])
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith("error: --address: cannot reach a Dask scheduler at tcp://127.0.0.1:9")
    assert not (tmp_path / "out").exists()


def test_the_sweep_plot_has_one_line_per_combination_of_the_other_keys_in_file_order(tmp_path):
    from aerocomm_cli.overview_figures import sweep_figure

    text = SMALL + "  nodes.U1.altitude: [1000 m, 1200 m]\n"
    sweep = load_sweep(write(tmp_path, text))
    rows = read_rows(run_sweep(sweep, tmp_path / "out", jobs=2) / "sweep.csv")
    figure = sweep_figure(sweep.axes, rows[::-1])  # rows in any order
    labels = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    assert labels[:4] == [
        "nodes.U1.speed = {min: 30 km/h, max: 100 km/h}, nodes.U1.altitude = 1000 m",
        "nodes.U1.speed = {min: 30 km/h, max: 100 km/h}, nodes.U1.altitude = 1200 m",
        "nodes.U1.speed = 65 km/h, nodes.U1.altitude = 1000 m",
        "nodes.U1.speed = 65 km/h, nodes.U1.altitude = 1200 m",
    ]
    assert labels[4] == "infeasible (along the bottom)"
