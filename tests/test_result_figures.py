"""What the figures over many results show, read from their matplotlib objects: a sweep's energies
and savings, and a simulation's energy and fan chart."""

from __future__ import annotations

import numpy as np
import pytest

from aerocomm_cli.overview_figures import sweep_figure, sweep_savings_figure
from aerocomm_cli.sweep.points import load_sweep
from conftest import SCENARIOS

POLICIES = ("cruise-waterfill", "cruise-constant-power", "cruise-full-power")


@pytest.fixture(scope="module")
def data_sweep():
    return load_sweep(SCENARIOS / "sweeps" / "data_load.yaml")


def _rows(sweep, status_of) -> list[dict[str, str]]:
    """A sweep.csv of ``sweep``: each point's row, with the status ``status_of(point)`` and, where
    solved, energies that grow with the data (and savings against each policy that delivers)."""
    rows = []
    for point in sweep.points:
        status = status_of(point)
        data_MB = float(point.shown[0])
        solved = status == "optimal"
        row = {"key": point.key, "status": status}
        for column, energy in (("total_energy [kJ]", 150 + data_MB), ("transmit_energy [kJ]", data_MB),
                               ("propulsion_energy [kJ]", 150.0)):
            row[column] = str(energy) if solved else ""
        for policy in POLICIES:
            feasible = data_MB < 56
            row[f"{policy}_feasible"] = str(feasible) if solved else ""
            for kind in ("total", "transmit"):
                row[f"{policy}_saves_{kind}"] = str(0.01 * data_MB) if solved and feasible else ""
        rows.append(row)
    return rows


def _fixed_speed_above_56_MB(point) -> str:
    return "infeasible" if point.value_indices[1] == 1 and float(point.shown[0]) > 56 else "optimal"


def _legend_texts(figure) -> list[str]:
    return [text.get_text() for legend in figure.legends for text in legend.get_texts()]


def _marked(axis, marker: str) -> list[float]:
    return [x for line in axis.get_lines() if line.get_marker() == marker for x in line.get_xdata()]


def test_infeasible_sweep_points_are_marked_in_a_strip_of_their_own_not_on_an_energy_axis(data_sweep):
    rows = _rows(data_sweep, _fixed_speed_above_56_MB)
    figure = sweep_figure(data_sweep, rows)
    *panels, strip = figure.axes
    assert [panel.get_ylabel() for panel in panels] == ["total energy [kJ]", "transmit energy [kJ]",
                                                        "propulsion energy [kJ]"]
    for panel in panels:
        assert not _marked(panel, "x") and not _marked(panel, "X")  # no marker an energy could be read off
        assert all(np.isfinite(line.get_ydata()).all() for line in panel.get_lines())
    infeasible = sorted(float(p.shown[0]) for p in data_sweep.points if _fixed_speed_above_56_MB(p) == "infeasible")
    assert sorted(_marked(strip, "x")) == infeasible
    assert [label.get_text() for label in strip.get_yticklabels()] == ["infeasible"]
    assert strip.get_xlabel() == "data load [MB]"
    assert not any("infeasible" in text for text in _legend_texts(figure))


def test_a_sweep_without_unsolved_points_has_no_strip_and_no_legend_entry_for_them(data_sweep):
    figure = sweep_figure(data_sweep, _rows(data_sweep, lambda point: "optimal"))
    assert len(figure.axes) == 3
    assert _legend_texts(figure) == ["speed 30..100 km/h", "speed 65 km/h"]


def test_failed_sweep_points_get_a_row_of_their_own(data_sweep):
    def status(point):
        return "failed" if point.index == 3 else _fixed_speed_above_56_MB(point)

    figure = sweep_figure(data_sweep, _rows(data_sweep, status))
    strip = figure.axes[-1]
    assert [label.get_text() for label in strip.get_yticklabels()] == ["infeasible", "failed"]
    (failed,) = [line for line in strip.get_lines() if line.get_marker() == "X"]
    assert failed.get_color() == "red" and list(failed.get_ydata()) == [pytest.approx(1, abs=0.2)]


def test_infeasible_baselines_of_a_savings_sweep_are_marked_apart_from_the_savings():
    sweep = load_sweep(SCENARIOS / "sweeps" / "savings.yaml")
    figure = sweep_savings_figure(sweep, _rows(sweep, lambda point: "optimal"))
    *panels, strip = figure.axes
    assert len(panels) == 2
    assert all(not _marked(panel, "x") for panel in panels)
    beyond = sorted(float(p.shown[0]) for p in sweep.points if float(p.shown[0]) >= 56)
    assert sorted(_marked(strip, "x")) == sorted(beyond * len(POLICIES))
    assert [label.get_text() for label in strip.get_yticklabels()] == ["baseline infeasible"]
    assert not any("infeasible" in text for text in _legend_texts(figure))
    delivering = [{**row, **{f"{policy}_feasible": "True" for policy in POLICIES}}
                  for row in _rows(sweep, lambda point: "optimal")]
    assert len(sweep_savings_figure(sweep, delivering).axes) == 2
