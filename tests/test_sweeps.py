"""Batch sweeps: same numbers as single solves, resumable, Dask, bad sweep files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aerocomm_cli import pipeline
from aerocomm_cli.cli import app
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from aerocomm_cli.runs.sweep import load_sweep, read_rows, run_sweep
from aerocomm_cli.errors import ScenarioError
from conftest import MAC, PAPER_FIXED, PAPER_SINGLE, ROOT, SCENARIOS, once_per_run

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
        for speed, (low, high) in (("{min: 30 km/h, max: 100 km/h}", (30, 100)), ("65 km/h", (65, 65))):
            overrides = ["solver.intervals=100", f"nodes.U1.data={data_MB} MB", f"nodes.U1.speed={speed}"]
            row = next(r for r in rows.values() if float(r["nodes.U1.data [MB]"]) == data_MB
                       and (float(r["nodes.U1.speed.min [km/h]"]), float(r["nodes.U1.speed.max [km/h]"])) == (low, high))
            try:
                alone = pipeline.solve(build_problem(load_scenario(PAPER_SINGLE, overrides)[0]))
            except Exception as error:  # noqa: BLE001 - the sweep must say the same
                assert row["status"] == "infeasible", error
                assert "55.97 MB" in row["message"] or "at most" in row["message"]
                continue
            assert row["status"] == "optimal"
            assert row["method"] == alone.method
            assert float(row["total_energy [kJ]"]) == pytest.approx(alone.total_J / 1e3, rel=1e-6)
            assert float(row["transmit_energy [kJ]"]) == pytest.approx(alone.transmit_J / 1e3, rel=1e-6)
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
    assert keys == [point.key for point in load_sweep(path).points]  # in point order, the resumed ones too
    assert [row["point"] for row in rows] == [str(index) for index in range(12)]


def test_dask_and_the_process_pool_give_identical_rows(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    pool = read_rows(run_sweep(sweep, tmp_path / "pool", jobs=2, warm_start=False) / "sweep.csv")
    dask = read_rows(run_sweep(sweep, tmp_path / "dask", jobs=2, executor="dask", warm_start=False) / "sweep.csv")

    def comparable(rows):
        return [{k: v for k, v in row.items() if k != "solve_time [s]"} for row in rows]

    assert [row["point"] for row in pool] == [row["point"] for row in dask] == [str(i) for i in range(6)]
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
        assert float(a["total_energy [kJ]"]) == pytest.approx(float(b["total_energy [kJ]"]), rel=1e-7)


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
        (("steps: 3", "steps: 0"), "vary.nodes.U1.data.steps", "expected at least 2 steps, got 0"),
        (("steps: 3", "step: 3"), "vary.nodes.U1.data.step", "unknown key (expected from, to, steps, scale)"),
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


def test_an_unreachable_dask_scheduler_is_one_line_and_writes_nothing(runner, tmp_path, monkeypatch):
    pytest.importorskip("dask.distributed")
    from aerocomm_cli.core import dask_cluster

    monkeypatch.setattr(dask_cluster, "CONNECT_TIMEOUT_S", 0.25)  # nothing listens there: it waits it out
    result = runner.invoke(app, ["sweep", str(write(tmp_path, SMALL)), "--output", str(tmp_path / "out"),
                                 "--executor", "dask", "--address", "tcp://127.0.0.1:9"])
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith("error: --address: cannot reach a Dask scheduler at tcp://127.0.0.1:9")
    assert not (tmp_path / "out").exists()


def test_the_sweep_plot_has_one_line_per_combination_of_the_other_keys_in_file_order(tmp_path):
    from aerocomm_cli.figures.overview import sweep_figure

    text = SMALL + "  nodes.U1.altitude: [1000 m, 1200 m]\n"
    sweep = load_sweep(write(tmp_path, text))
    rows = read_rows(run_sweep(sweep, tmp_path / "out", jobs=2) / "sweep.csv")
    figure = sweep_figure(sweep, rows[::-1])  # rows in any order
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert labels == [
        "speed 30..100 km/h, altitude 1000 m",
        "speed 30..100 km/h, altitude 1200 m",
        "speed 65 km/h, altitude 1000 m",
        "speed 65 km/h, altitude 1200 m",
    ]  # the infeasible points are in the strip under the panels, whose row says so
    solved_at_20_MB = [line.get_ydata()[0] for line in figure.axes[0].get_lines() if line.get_label().startswith("speed")]
    expected = {(float(r["nodes.U1.speed.min [km/h]"]), r["nodes.U1.altitude [m]"]): float(r["total_energy [kJ]"])
                for r in rows if float(r["nodes.U1.data [MB]"]) == 20.0}
    assert solved_at_20_MB == [expected[(30.0, "1000.0")], expected[(30.0, "1200.0")], expected[(65.0, "1000.0")],
                               expected[(65.0, "1200.0")]]


# --------------------------------------------------------------------------- sweep.csv as a user reads it


def readme_header() -> list[str]:
    """The header of the data sweep's sweep.csv as the README names it (its ``point,key,...`` line)."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    lines = [line for line in readme.splitlines() if line.startswith("point,key,")]
    assert len(lines) == 1, lines
    return lines[0].split(",")


@pytest.fixture(scope="module")
def data_sweep(tmp_path_factory, worker_id):
    """The shipped data sweep (scenarios/sweeps/data_load.yaml) run in two processes, once per run: (sweep, folder)."""
    def run():
        sweep = load_sweep(SCENARIOS / "sweeps" / "data_load.yaml")
        return sweep, run_sweep(sweep, tmp_path_factory.mktemp("data_sweep"), jobs=2)

    return once_per_run(tmp_path_factory, worker_id, "test_sweeps-data-sweep", run)


def test_the_data_sweeps_table_has_the_readmes_columns_in_point_order_and_numbers(data_sweep):
    pandas = pytest.importorskip("pandas")
    sweep, folder = data_sweep
    table = pandas.read_csv(folder / "sweep.csv")
    assert list(table.columns) == readme_header()
    assert len(set(table.columns)) == len(table.columns)
    assert list(table["point"]) == list(range(36))
    assert list(table["key"]) == [point.key for point in sweep.points]
    text_columns = {"key", "status", "method", "certified_global", "message"}
    for column in set(table.columns) - text_columns:
        assert pandas.api.types.is_numeric_dtype(table[column]), (column, table[column].dtype)
    assert all(column.endswith(("[MB]", "[kJ]", "[km/h]", "[s]")) for column in table.columns
               if column not in text_columns | {"point", "iterations"})
    # the grid: 18 data loads from 10 to 78 MB, each with the free speed (30..100 km/h) and a fixed 65 km/h
    assert list(table["nodes.U1.data [MB]"]) == [10.0 + 4.0 * (i // 2) for i in range(36)]
    assert list(table["nodes.U1.speed.min [km/h]"]) == [30.0, 65.0] * 18
    assert list(table["nodes.U1.speed.max [km/h]"]) == [100.0, 65.0] * 18
    fixed = table["nodes.U1.speed.max [km/h]"] == 65.0
    infeasible = table["status"] == "infeasible"
    assert list(table.loc[infeasible, "nodes.U1.data [MB]"]) == [58.0, 62.0, 66.0, 70.0, 74.0, 78.0]  # > 55.97 MB
    assert (infeasible == (fixed & (table["nodes.U1.data [MB]"] > 55.97))).all()
    assert table.loc[infeasible, "message"].str.contains("at most 55.97 MB").all()
    assert table.loc[infeasible, ["total_energy [kJ]", "transmit_energy [kJ]", "iterations"]].isna().all().all()
    solved = table[~infeasible]
    assert (solved["status"] == "optimal").all() and solved["message"].isna().all()
    assert (solved["total_energy [kJ]"] - solved["transmit_energy [kJ]"] - solved["propulsion_energy [kJ]"]).abs().max() < 1e-6
    assert solved["delivered_data [MB]"].to_numpy() == pytest.approx(solved["nodes.U1.data [MB]"].to_numpy(), rel=1e-6)
    free = solved[solved["nodes.U1.speed.max [km/h]"] == 100.0]["total_energy [kJ]"].to_numpy()
    assert len(free) == 18 and (free[1:] > free[:-1]).all()  # more data, more energy
    assert free[-1] == pytest.approx(337.48, rel=2e-3)  # 78 MB, near the variable-speed capacity


def test_rows_finished_out_of_order_are_written_in_point_order(tmp_path):
    path = write(tmp_path, SMALL)
    folder = run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    table = folder / "sweep.csv"
    header, *rows = table.read_text().splitlines(keepends=True)
    table.write_text(header + "".join(rows[i] for i in (4, 0)))  # as a killed run of two processes leaves it
    seen = []
    run_sweep(load_sweep(path), tmp_path / "out", jobs=2, on_progress=seen.append)
    resumed = table.read_text().splitlines(keepends=True)
    assert resumed[0] == header
    assert [line.split(",")[0] for line in resumed[1:]] == ["0", "1", "2", "3", "4", "5"]
    assert [resumed[1], resumed[5]] == [rows[0], rows[4]]  # kept as they were, not solved again
    assert (seen[0].skipped, seen[-1].done) == (2, 4)

    def without_time(line):
        cells = line.split(",")
        return cells[:header.split(",").index("solve_time [s]")]

    assert [without_time(line) for line in resumed[1:]] == [without_time(line) for line in rows]


def test_a_network_sweep_has_each_nodes_energies(tmp_path):
    path = tmp_path / "network.yaml"
    path.write_text(f"base: {SCENARIOS / 'paper_two_node_mac.yaml'}\nvary:\n  nodes.U2.data: [20 MB, 30 MB]\n")
    sweep = load_sweep(path)
    rows = read_rows(run_sweep(sweep, tmp_path / "out", jobs=1) / "sweep.csv")
    assert sweep.columns[2:12] == (
        "nodes.U2.data [MB]", "status", "method", "certified_global", "total_energy [kJ]", "transmit_energy [kJ]",
        "propulsion_energy [kJ]", "U1.transmit_energy [kJ]", "U1.propulsion_energy [kJ]", "U2.transmit_energy [kJ]")
    assert "U2.propulsion_energy [kJ]" in sweep.columns
    for row in rows:
        assert row["status"] == "optimal"
        for kind in ("transmit", "propulsion"):
            total = sum(float(row[f"{node}.{kind}_energy [kJ]"]) for node in ("U1", "U2"))
            assert total == pytest.approx(float(row[f"{kind}_energy [kJ]"]), rel=1e-8)
        assert float(row["U2.transmit_energy [kJ]"]) > 0
    assert float(rows[1]["U2.transmit_energy [kJ]"]) > float(rows[0]["U2.transmit_energy [kJ]"])  # 30 MB > 20 MB


def test_a_table_of_the_old_format_asks_for_force(tmp_path):
    path = write(tmp_path, SMALL)
    folder = tmp_path / "out" / "small"
    folder.mkdir(parents=True)
    (folder / "sweep.csv").write_text(
        "point,key,nodes.U1.data [MB],nodes.U1.speed,status,method,certified_global,total_energy_kJ,"
        "transmit_energy_kJ,propulsion_energy_kJ,data_MB,delivered_MB,iterations,solve_time_s,message\n")
    with pytest.raises(Exception, match="written by a different sweep definition; use --force"):
        run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    assert len(read_rows(run_sweep(load_sweep(path), tmp_path / "out", jobs=1, force=True) / "sweep.csv")) == 6


def test_a_rerun_counts_the_earlier_points_by_their_outcome_as_the_summary_does(runner, tmp_path):
    path = write(tmp_path, SMALL)
    first = runner.invoke(app, ["sweep", str(path), "--output", str(tmp_path / "out"), "--jobs", "1"])
    assert first.exit_code == 0, first.output
    assert "6 points: 5 solved, 1 infeasible, 0 failed; wrote" in first.stdout
    seen = []
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1, on_progress=seen.append)
    assert len(seen) == 1  # nothing to solve: the first report is the last
    assert (seen[0].skipped, seen[0].done, seen[0].optimal, seen[0].infeasible, seen[0].failed) == (6, 0, 5, 1, 0)
    again = runner.invoke(app, ["sweep", str(path), "--output", str(tmp_path / "out"), "--jobs", "1"])
    assert again.exit_code == 0, again.output
    assert "6 points: 5 solved, 1 infeasible, 0 failed (6 done before); wrote" in again.stdout
    bar = [line for line in again.stderr.splitlines() if "6/6" in line]
    assert len(bar) == 1 and "5 solved, 1 infeasible (6 done before)" in bar[0], again.stderr
    assert "0 infeasible" not in again.stderr and "-:--" not in again.stderr


def test_the_time_left_is_readable_from_the_start():
    from aerocomm_cli.cli.console import sweep_time_text

    assert sweep_time_text(None, 0, 10) == ""  # not started
    assert sweep_time_text(3.14, 0, 10) == "3.1 s so far"  # no rate yet: no dashes
    assert sweep_time_text(12.0, 3, 10, solved_at_s=12.0) == "12 s, ~28 s left"
    assert sweep_time_text(14.0, 3, 10, solved_at_s=12.0) == "14 s, ~26 s left"  # counts down between points
    assert sweep_time_text(600.0, 1, 10, solved_at_s=600.0) == "10:00, ~1:30:00 left"
    assert sweep_time_text(100.0, 10, 10) == "took 1:40"
    assert sweep_time_text(2.0, 0, 0) == ""  # every point done before


def test_the_sweep_figures_name_their_axes_with_units_and_keep_the_legend_below(data_sweep, tmp_path):
    from aerocomm_cli.figures.overview import sweep_figure

    sweep, folder = data_sweep
    figure = sweep_figure(sweep, read_rows(folder / "sweep.csv"))
    assert figure.axes[-1].get_xlabel() == "data load [MB]"
    assert [axis.get_ylabel() for axis in figure.axes] == [
        "total energy [kJ]", "transmit energy [kJ]", "propulsion energy [kJ]", ""]  # and the strip of unsolved points
    assert [label.get_text() for label in figure.axes[-1].get_yticklabels()] == ["infeasible"]
    assert [text.get_text() for text in figure.legends[0].get_texts()] == ["speed 30..100 km/h", "speed 65 km/h"]
    assert figure.get_suptitle() == "energy against data load: 30 solved, 6 infeasible, 0 failed"
    figure.canvas.draw()  # the layout places the legend
    width = figure.bbox.width
    panels = [axis.get_window_extent() for axis in figure.axes]
    legend = figure.legends[0].get_window_extent()
    assert min(panel.width for panel in panels) > 0.75 * width  # the panels keep the width (beside their labels) ...
    assert legend.y1 <= min(panel.y0 for panel in panels)  # ... the legend is below them
    assert legend.width < panels[-1].width
    speed = load_sweep(SCENARIOS / "sweeps" / "max_speed.yaml")
    figure = sweep_figure(speed, [])
    assert figure.axes[-1].get_xlabel() == "maximum speed [km/h]"
    assert speed.axis_label(speed.axes[1]) == "data load [MB]"
    assert "nodes.U1" not in figure.get_suptitle()


def test_a_changed_sweep_definition_is_not_mixed_into_old_rows(tmp_path):
    path = tmp_path / "sweep.yaml"
    text = f"name: sw\nbase: {PAPER_SINGLE}\nvary:\n  nodes.U1.data: {{from: 10 MB, to: 30 MB, steps: 3}}\n"
    path.write_text(text)
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    path.write_text(text.replace("from: 10 MB, to: 30 MB, steps: 3", "from: 40 MB, to: 50 MB, steps: 2"))
    with pytest.raises(ScenarioError, match="not in this sweep .* use --force"):
        run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    folder = run_sweep(load_sweep(path), tmp_path / "out", jobs=1, force=True)
    assert len(read_rows(folder / "sweep.csv")) == 2


def test_resuming_a_sweep_that_keeps_solutions_does_not_solve_infeasible_points_again(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {PAPER_FIXED}\nset: {{solver.intervals: 100}}\nvary:\n  nodes.U1.data: [20 MB, 60 MB]\n"
                    "outputs: {solutions: true}\n")
    seen = []
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1, on_progress=lambda progress: seen.append(progress.done))
    assert seen == [0]  # nothing solved again: the infeasible 60 MB point has its row and no file, rightly
    assert len(read_rows(tmp_path / "out" / "sweep" / "sweep.csv")) == 2


def test_a_sweep_over_a_boolean_draws_its_figure(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {MAC}\nset: {{solver.intervals: 40}}\nvary:\n  relaying: [false, true]\n")
    folder = run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    assert (folder / "sweep.png").stat().st_size > 10_000
