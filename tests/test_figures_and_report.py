"""Figures from any result, `show`, the HDF5 round trip and `make reproduce`."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

import reference as ref
from aerocomm_cli import pipeline
from aerocomm_cli.runs import reproduce as report
from aerocomm_cli.cli import app
from aerocomm_cli.io.hdf5 import read_solution, write_solution
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from conftest import PAPER_SINGLE, ROOT, SCENARIOS, the_result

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
def solved(tmp_path_factory, paper_solved_with_figures):
    """Each case solved once through the CLI, figures included (the paper's single node by the session)."""
    from typer.testing import CliRunner

    out = tmp_path_factory.mktemp("out")
    result, folder = paper_solved_with_figures
    outputs = {"one-node": (folder, result.stdout)}
    for case, (path, name) in CASES.items():
        if case in outputs:
            continue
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
    assert sorted(p.name for p in the_result(tmp_path, "paper-single-node").iterdir()) == [
        "scenario.yaml", "solution.h5", "summary.json"]


def test_plotting_runs_headless_without_a_display(solved, tmp_path):
    folder, _ = solved["one-node"]
    environment = {key: value for key, value in os.environ.items() if key not in ("DISPLAY", "MPLBACKEND")}
    result = subprocess.run([sys.executable, "-m", "aerocomm_cli", "plot", str(folder / "solution.h5"), "-o",
                             str(tmp_path), "--figures", "node"], capture_output=True, text=True, env=environment,
                            cwd=ROOT, check=False)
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
    solution = pipeline.solve(build_problem(scenario))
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
    assert_the_readme_quotes(by_quantity)


README_ROWS = {  # the README's rows of the paper's cases -> the report row that prints the same number
    "total energy": ("one node, 75 MB, 30..100 km/h", "total energy"),
    "transmit energy": ("one node, 75 MB, 30..100 km/h", "transmit energy"),
    "propulsion energy": ("one node, 75 MB, 30..100 km/h", "propulsion energy"),
    "extra propulsion over 65 km/h cruise": ("one node, 75 MB, 30..100 km/h", "extra propulsion over 65 km/h cruise"),
    "75 MB at a fixed 65 km/h": ("one node, 75 MB, fixed 65 km/h", "feasibility"),
    "most data, 30..100 km/h": ("most data, 30..100 km/h", "data"),
    "most data, fixed 65 km/h": ("most data, fixed 65 km/h", "data"),
    "transmit energy used by that most data": ("most data, fixed 65 km/h", "transmit energy used"),
    "U1 transmit energy": ("two nodes, 25 MB each, fixed 65 km/h", "U1 transmit energy"),
    "U2 transmit energy": ("two nodes, 25 MB each, fixed 65 km/h", "U2 transmit energy"),
    "Ipopt iterations": ("two nodes, 25 MB each, fixed 65 km/h", "Ipopt iterations"),
}


def assert_the_readme_quotes(by_quantity) -> None:
    """Every number the README quotes for the paper's cases is the one the reproduction prints."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    quoted = {}
    for line in readme.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if line.startswith("| ") and len(cells) == 3 and cells[0] in README_ROWS | {"SIC priority ρ(t) while both "
                                                                                     "transmit": None}:
            quoted[cells[0]] = cells[2]
    assert set(README_ROWS) <= set(quoted), set(README_ROWS) - set(quoted)
    for quantity, key in README_ROWS.items():
        assert quoted[quantity] == by_quantity[key].ours, quantity
    rho = by_quantity["two nodes, 25 MB each, fixed 65 km/h", "SIC priority ρ(t) while both transmit"].ours
    assert quoted["SIC priority ρ(t) while both transmit"] == "0 to round-off (below 1e-12)"
    assert float(rho.removeprefix("at most ")) < 1e-12


def test_the_committed_report_is_current():
    """results/reproduction.md is what `make reproduce` writes today (numbers, not timings)."""
    committed = (ROOT / "results" / "reproduction.md").read_text()
    assert "| one node, 75 MB, 30..100 km/h | total energy | 309.50 kJ | 309.57 kJ |" in committed
    assert "| two nodes, 25 MB each, fixed 65 km/h | U1 transmit energy | 52.707 kJ | 52.751 kJ |" in committed
    import re

    assert not re.search(r"\d\.\d+ s\b", committed), "timings would change the committed file on every run"


def test_plot_draws_the_capacity_region_at_the_chosen_instants(solved, runner, tmp_path):
    from aerocomm_cli.io.hdf5 import load_result
    from aerocomm_cli.figures.plots import capacity_region_figure

    folder, _ = solved["two-node-mac"]
    result = runner.invoke(app, ["plot", str(folder / "solution.h5"), "--output", str(tmp_path), "--at", "8",
                                 "--at", "10", "--figures", "capacity_region"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "capacity_region_AP.png").stat().st_size > 15_000
    solution, problem = load_result(folder / "solution.h5")
    figure = capacity_region_figure(solution, problem, "AP", minutes=(8.0, 10.0))
    labels = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    assert labels[:2] == ["t = 8.0 min", "t = 10.0 min"]
    outside = runner.invoke(app, ["plot", str(folder / "solution.h5"), "--output", str(tmp_path), "--at", "30"])
    assert outside.exit_code == 1 and "--at: expected instants within 0..20 min" in outside.stderr

