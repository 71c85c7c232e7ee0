"""Issue 5: figures from any result, `show`, the HDF5 round trip and `make reproduce`."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import reference as ref
from aerocomm_cli import drawing, methods, plots, report
from aerocomm_cli.cli import app
from aerocomm_cli.errors import OutputError
from aerocomm_cli.hdf5 import read_solution, write_solution
from aerocomm_cli.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from conftest import PAPER_SINGLE, ROOT, SCENARIOS, one_error_line

CASES = {
    "one-node": (PAPER_SINGLE, "paper-single-node"),
    "two-node-mac": (SCENARIOS / "paper_two_node_mac.yaml", "paper-two-node-mac"),
    "relay": (SCENARIOS / "relay_far_node.yaml", "relay-far-node"),
}
EXPECTED_FIGURES = {
    "one-node": {"node_U1", "buffers", "geometry", "energy"},
    "two-node-mac": {"node_U1", "node_U2", "buffers", "geometry", "energy", "mac_AP", "capacity_region_AP"},
    # U2 sends everything through U1, so the AP hears one transmitter: no MAC figures there.
    "relay": {"node_U1", "node_U2", "buffers", "geometry", "energy"},
}


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """Each case solved once through the CLI, figures included."""
    from typer.testing import CliRunner

    out = tmp_path_factory.mktemp("out")
    outputs = {}
    for case, (path, name) in CASES.items():
        result = CliRunner().invoke(app, ["solve", str(path), "--output", str(out)])
        assert result.exit_code == 0, result.output
        outputs[case] = (out / name, result.stdout)
    return outputs


@pytest.mark.parametrize("case", CASES)
def test_solve_writes_every_figure_non_empty(solved, case):
    folder, _ = solved[case]
    pngs = {path.stem: path for path in folder.glob("*.png")}
    assert set(pngs) == EXPECTED_FIGURES[case]
    for path in pngs.values():
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(data) > 15_000, path  # a drawn figure, not an empty canvas


@pytest.mark.parametrize("case", CASES)
def test_show_prints_the_same_table_as_solve(solved, runner, case):
    folder, solve_output = solved[case]
    shown = runner.invoke(app, ["show", str(folder / "solution.h5")])
    assert shown.exit_code == 0, shown.output
    table = solve_output[: solve_output.rindex("wrote ")]
    assert shown.stdout == table


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_plot_writes_other_formats(solved, runner, tmp_path, fmt):
    folder, _ = solved["two-node-mac"]
    result = runner.invoke(app, ["plot", str(folder / "solution.h5"), "--output", str(tmp_path), "--format", fmt])
    assert result.exit_code == 0, result.output
    files = sorted(path.stem for path in tmp_path.glob(f"*.{fmt}"))
    assert set(files) == EXPECTED_FIGURES["two-node-mac"]
    assert all(path.stat().st_size > 5_000 for path in tmp_path.glob(f"*.{fmt}"))


def test_no_plots_writes_no_figures(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--output", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0
    assert sorted(p.name for p in (tmp_path / "paper-single-node").iterdir()) == ["solution.h5", "summary.json"]


def test_plotting_runs_headless_without_a_display(solved, tmp_path):
    folder, _ = solved["one-node"]
    environment = {key: value for key, value in os.environ.items() if key not in ("DISPLAY", "MPLBACKEND")}
    result = subprocess.run([sys.executable, "-m", "aerocomm_cli", "plot", str(folder / "solution.h5"), "-o",
                             str(tmp_path)], capture_output=True, text=True, env=environment, cwd=ROOT, check=False)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "node_U1.png").stat().st_size > 15_000


def test_show_rejects_a_file_that_is_not_a_result(runner, tmp_path):
    bogus = tmp_path / "solution.h5"
    bogus.write_text("not hdf5")
    result = runner.invoke(app, ["show", str(bogus)])
    assert result.exit_code == 1
    assert result.stderr.startswith(f"error: {bogus}: not an aerocomm result file")


@pytest.mark.parametrize("case", CASES)
def test_hdf5_round_trip_is_equal_array_by_array(tmp_path, case):
    path, _ = CASES[case]
    scenario, text = load_scenario(path)
    solution = methods.solve(build_problem(scenario))
    write_solution(tmp_path / "s.h5", solution, text)
    read, read_text = read_solution(tmp_path / "s.h5")
    assert read_text == text
    for field in dataclasses.fields(solution):
        mine, theirs = getattr(solution, field.name), getattr(read, field.name)
        if field.name in ("nodes", "links", "decoding"):
            assert len(mine) == len(theirs)
            for a, b in zip(mine, theirs, strict=True):
                for inner in dataclasses.fields(a):
                    x, y = getattr(a, inner.name), getattr(b, inner.name)
                    if isinstance(x, np.ndarray):
                        np.testing.assert_array_equal(x, y)
                    else:
                        assert x == y, (field.name, inner.name)
        elif isinstance(mine, np.ndarray):
            np.testing.assert_array_equal(mine, theirs)
        elif field.name == "check":  # NaN where a metric was not estimated (grid_error_rel of Ipopt methods)
            assert mine.keys() == theirs.keys()
            np.testing.assert_array_equal([mine[key] for key in sorted(mine)], [theirs[key] for key in sorted(mine)])
        else:
            assert mine == theirs, field.name


def test_reproduction_report_matches_the_tests_tolerances(tmp_path):
    rows = report.reproduce(SCENARIOS, tmp_path)
    assert all(row.ok for row in rows), [row for row in rows if not row.ok]
    by_quantity = {(row.case, row.quantity): row for row in rows}
    total = by_quantity["one node, 75 MB, 30..100 km/h", "total energy"]
    assert float(total.ours.split()[0]) * ref.KJ == pytest.approx(ref.PAPER_TOTAL_J, rel=ref.TOTAL_RTOL)
    u1 = by_quantity["two nodes, 25 MB each, fixed 65 km/h", "U1 transmit energy"]
    assert float(u1.ours.split()[0]) * ref.KJ == pytest.approx(ref.PAPER_MAC_U1_TRANSMIT_J, rel=ref.MAC_RTOL)
    text = (tmp_path / "reproduction.md").read_text()
    for published in ("309.50", "105.05", "204.51", "48.01", "infeasible", "78 MB", "56 MB", "120.00", "52.707",
                      "26.77", "| 42 |"):
        assert published in text
    assert {p.name for p in (tmp_path / "figures").iterdir()} == {
        "fig3_single_node.png", "fig4_two_node_mac.png", "single_node_energy.png", "two_node_capacity_region.png",
        "comparison_single_node_30MB.png", "comparison_single_node_50MB.png", "comparison_two_node_mac.png"}
    section = text[text.index("## Against today's policies"):]  # aerocomm compare on the paper's cases
    for case in ("one node, 30 MB", "one node, 50 MB", "two nodes, 25 MB each"):
        assert case in section
    assert "| cruise-full-power | 50.00 MB | 136.93 kJ |" in section  # the MAC at full power from t = 0


def test_the_committed_report_is_current():
    """results/reproduction.md is what `make reproduce` writes today (numbers, not timings)."""
    committed = (ROOT / "results" / "reproduction.md").read_text()
    assert "| one node, 75 MB, 30..100 km/h | total energy | 309.50 kJ | 309.57 kJ |" in committed
    assert "| two nodes, 25 MB each, fixed 65 km/h | U1 transmit energy | 52.707 kJ | 52.751 kJ |" in committed
    import re

    assert not re.search(r"\d\.\d+ s\b", committed), "timings would change the committed file on every run"


def test_plot_draws_the_capacity_region_at_the_chosen_instants(solved, runner, tmp_path):
    from aerocomm_cli.hdf5 import load_result
    from aerocomm_cli.plots import capacity_region_figure

    folder, _ = solved["two-node-mac"]
    result = runner.invoke(app, ["plot", str(folder / "solution.h5"), "--output", str(tmp_path), "--at", "8",
                                 "--at", "10"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "capacity_region_AP.png").stat().st_size > 15_000
    solution, problem = load_result(folder / "solution.h5")
    figure = capacity_region_figure(solution, problem, "AP", minutes=(8.0, 10.0))
    labels = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    assert labels[:2] == ["t = 8.0 min", "t = 10.0 min"]
    outside = runner.invoke(app, ["plot", str(folder / "solution.h5"), "--output", str(tmp_path), "--at", "30"])
    assert outside.exit_code == 1 and "--at: expected instants within 0..20 min" in outside.stderr


class _CountingPool(ProcessPoolExecutor):
    """A process pool that counts the tasks it is given."""

    tasks = 0

    def submit(self, *args, **kwargs):
        type(self).tasks += 1
        return super().submit(*args, **kwargs)


def _die(*args):
    """A drawing task whose process dies."""
    os._exit(9)


@pytest.fixture(scope="module")
def mac_solution():
    from aerocomm_cli import api

    return api.solve(api.load(SCENARIOS / "paper_two_node_mac.yaml"))


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked processes on Linux only")
def test_figures_drawn_by_several_processes_are_byte_for_byte_the_ones_drawn_here(mac_solution, tmp_path,
                                                                                    monkeypatch):
    monkeypatch.setattr(plots, "ProcessPoolExecutor", _CountingPool)
    _CountingPool.tasks = 0
    at = (8.0, 10.0)  # the capacity region's instants go to the processes too
    here = plots.write_figures(mac_solution, mac_solution.problem, tmp_path / "here", region_minutes=at)
    assert _CountingPool.tasks == 0
    forked = plots.write_figures(mac_solution, mac_solution.problem, tmp_path / "forked", region_minutes=at,
                                 workers=3)
    assert _CountingPool.tasks == len(EXPECTED_FIGURES["two-node-mac"])  # one task per figure
    assert [path.name for path in forked] == [path.name for path in here]
    assert {path.stem for path in here} == EXPECTED_FIGURES["two-node-mac"]
    for mine, theirs in zip(here, forked, strict=True):
        assert mine.read_bytes() == theirs.read_bytes(), mine.name


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked processes on Linux only")
@pytest.mark.parametrize("workers", [1, 3])
def test_a_figure_that_cannot_be_written_is_one_output_error_however_many_draw(mac_solution, tmp_path, workers):
    (tmp_path / "mac_AP.png").mkdir()  # a folder where the figure goes
    with pytest.raises(OutputError, match=r"^cannot write .*mac_AP\.png: Is a directory$"):
        plots.write_figures(mac_solution, mac_solution.problem, tmp_path, workers=workers)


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


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked processes on Linux only")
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
    assert len(pids) == len(EXPECTED_FIGURES["one-node"]) and str(os.getpid()) not in pids
    from aerocomm_cli.hdf5 import load_result

    here = plots.write_figures(*load_result(tmp_path / "paper-single-node" / "solution.h5"), tmp_path / "here")
    for figure in here:
        assert figure.read_bytes() == (tmp_path / "paper-single-node" / figure.name).read_bytes(), figure.name


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked processes on Linux only")
@pytest.mark.parametrize("dying", ["the drawing process", "a process it forked"])
def test_a_dying_drawing_process_is_one_error_line_and_leaves_the_result_as_it_was(runner, tmp_path, monkeypatch,
                                                                                   dying):
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    done = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "solver.intervals=200", "-o", str(tmp_path)])
    assert done.exit_code == 0, done.output
    before = {path.name: path.read_bytes() for path in (tmp_path / "paper-single-node").iterdir()}
    monkeypatch.setattr(*((drawing, "_write_figures") if dying == "the drawing process" else (plots, "_write_figure")),
                        _die)
    died = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "solver.intervals=100", "-o", str(tmp_path)])
    line = one_error_line(died)
    assert line.startswith(f"error: cannot write the figures into {tmp_path}"), line
    assert line.endswith(f"{dying.split()[0]} drawing process died"), line
    assert {path.name: path.read_bytes() for path in (tmp_path / "paper-single-node").iterdir()} == before


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked processes on Linux only")
def test_a_figure_process_reports_the_error_of_a_figure_and_stops_when_never_asked(mac_solution, tmp_path):
    (tmp_path / "mac_AP.png").mkdir()
    with drawing.FigureProcess(workers=2) as ahead:
        with pytest.raises(OutputError, match=r"^cannot write .*mac_AP\.png: Is a directory$"):
            ahead.write_figures(mac_solution, mac_solution.problem, tmp_path)
        with pytest.raises(RuntimeError, match="draws once"):
            ahead.write_figures(mac_solution, mac_solution.problem, tmp_path)
    with drawing.FigureProcess(workers=2) as unused:
        process = unused._process
        assert process.is_alive()
    assert not process.is_alive()


def test_a_figure_process_draws_here_where_it_cannot_fork(mac_solution, tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "platform", "darwin")
    with drawing.FigureProcess(workers=2) as ahead:
        assert ahead._process is None
        written = ahead.write_figures(mac_solution, mac_solution.problem, tmp_path)
    assert {path.stem for path in written} == EXPECTED_FIGURES["two-node-mac"]
