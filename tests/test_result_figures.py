"""What the figures over many results show, read from their matplotlib objects: a sweep's energies
and savings, and a simulation's energy and fan chart."""

from __future__ import annotations

import numpy as np
import pytest

from aerocomm_cli.figures.overview import sweep_figure, sweep_savings_figure
from aerocomm_cli.runs.sweep.points import load_sweep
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
    assert failed.get_color() == "red" and list(failed.get_ydata()) == [pytest.approx(1, abs=0.4)]  # its row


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


def _flight(policy: str, plan, total_J: float, delivered: float, wobble: float = 0.0):
    """A flight of ``policy`` that follows ``plan`` (a one-node Solution) with its powers scaled by
    ``1 + wobble``, spends ``total_J`` and delivers the fraction ``delivered`` of the data."""
    from aerocomm_cli.analysis.simulation.world import Flight

    node = plan.nodes[0]
    return Flight(policy=policy, time_s=plan.time_s, distance_m={node.id: node.distance_m},
                  speed_mps={node.id: node.speed_mps * (1 + 0.1 * wobble)},
                  buffer_bits={node.id: node.buffer_bits}, power_W={f"{node.id}->AP": node.power_W * (1 + wobble)},
                  rate_bps={f"{node.id}->AP": node.rate_bps}, data_bits=node.data_bits,
                  delivered_bits=delivered * node.data_bits, transmit_J=0.2 * total_J, propulsion_J=0.8 * total_J)


@pytest.fixture(scope="module")
def plan():
    from aerocomm_cli import api

    return api.solve(api.load(SCENARIOS / "paper_single_node.yaml", ["solver.intervals=100"]))


def _simulation(plan, runs: list[dict]):
    """A SimulationResult of ``runs``: per run, per policy, (total energy [kJ], fraction delivered)."""
    from types import SimpleNamespace

    from aerocomm_cli.analysis.simulation import RunResult, SimulationResult

    return SimulationResult(
        scenario_name="synthetic", simulation=SimpleNamespace(replan_every=10.0), nominal=plan,
        runs=[RunResult(index, {policy: _flight(policy, plan, 1e3 * energy, share, wobble=0.05 * (index % 5 - 2))
                                for policy, (energy, share) in run.items()}) for index, run in enumerate(runs)])


def _runs(count: int, short_every: int) -> list[dict]:
    """Runs in which open loop spends 10 % above the clairvoyant's 300 kJ, closed loop 3 %; every
    ``short_every``-th run the open loop delivers 80 % and spends 10 % less than the clairvoyant."""
    runs = []
    for index in range(count):
        short = short_every and index % short_every == 0
        runs.append({"clairvoyant": (300.0, 1.0), "closed-loop": (309.0, 1.0),
                     "open-loop": (270.0, 0.8) if short else (330.0, 1.0)})
    return runs


def test_runs_that_delivered_less_are_drawn_apart_not_among_the_cheap_ones(plan):
    from aerocomm_cli.figures.simulation import energy_histogram

    figure = energy_histogram(_simulation(plan, _runs(12, short_every=3)))
    histogram, short = figure.axes
    heights = {patches[0].get_label().split(":")[0]: sum(patch.get_height() for patch in patches)
               for patches in histogram.containers}
    assert heights == {"open-loop": 8, "closed-loop": 12}  # the 4 short open-loop runs are not counted here
    lowest = min(patch.get_x() for patches in histogram.containers for patch in patches if patch.get_height())
    assert lowest >= 0.0  # no run cheaper than the clairvoyant among those that delivered everything
    labels = [text.get_text() for text in histogram.get_legend().get_texts()]
    assert labels[0] == "open-loop: mean +10.00 %, p95 +10.00 % (8 runs)"  # over the runs that delivered
    (points,) = short.get_lines()
    np.testing.assert_allclose(points.get_xydata(), [[-10.0, 80.0]] * 4)
    assert short.get_ylabel() == "delivered [%]" and points.get_label() == "open-loop: 4 short"


def test_a_simulation_whose_runs_all_delivered_has_no_panel_of_short_runs(plan):
    from aerocomm_cli.figures.simulation import energy_histogram

    figure = energy_histogram(_simulation(plan, _runs(6, short_every=0)))
    assert len(figure.axes) == 1 and "short" not in figure.axes[0].get_title()


def _luminance(rgb) -> float:
    """Relative luminance of an sRGB colour (WCAG 2)."""
    linear = [channel / 12.92 if channel <= 0.04045 else ((channel + 0.055) / 1.055) ** 2.4 for channel in rgb[:3]]
    return 0.2126 * linear[0] + 0.7152 * linear[1] + 0.0722 * linear[2]


def _contrast(first, second) -> float:
    light, dark = sorted((_luminance(first), _luminance(second)), reverse=True)
    return (light + 0.05) / (dark + 0.05)


def _over(rgba, background) -> np.ndarray:
    """``rgba`` painted over ``background`` (RGB)."""
    return rgba[3] * np.asarray(rgba[:3]) + (1 - rgba[3]) * np.asarray(background[:3])


def test_the_fan_chart_bands_stand_out_from_the_page_from_each_other_and_from_the_median(plan):
    """Two nodes' colours at 5-95 % over 25-75 %: the outer band contrasts with white, the inner one with
    the outer, and the median with the inner band (at least 1.3:1, 1.3:1 and 2.5:1)."""
    from aerocomm_cli.figures.simulation import fan_chart
    from matplotlib.collections import PolyCollection

    figure = fan_chart(_simulation(plan, _runs(8, short_every=0)))
    white = (1.0, 1.0, 1.0)
    for axis in figure.axes:
        outer, inner = (collection for collection in axis.collections if isinstance(collection, PolyCollection))
        outer_rgb = _over(outer.get_facecolor()[0], white)
        inner_rgb = _over(inner.get_facecolor()[0], outer_rgb)
        assert _contrast(outer_rgb, white) >= 1.3, axis.get_title()
        assert _contrast(inner_rgb, outer_rgb) >= 1.3, axis.get_title()
        median = max(axis.get_lines(), key=lambda line: line.get_linewidth())
        assert _contrast(median.get_color(), inner_rgb) >= 2.5, axis.get_title()
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert labels == ["closed loop 5-95 %", "closed loop 25-75 %", "closed loop median", "nominal plan"]


def test_a_sweep_where_no_point_solved_has_no_empty_energy_panels(data_sweep):
    figure = sweep_figure(data_sweep, _rows(data_sweep, lambda point: "infeasible"))
    (strip,) = figure.axes
    assert len(_marked(strip, "x")) == len(data_sweep.points)
    assert _legend_texts(figure) == ["speed 30..100 km/h: none solved", "speed 65 km/h: none solved"]


def test_a_combination_none_of_whose_points_solved_is_named_by_its_mark_in_the_strip(data_sweep):
    def status(point):
        return "infeasible" if point.value_indices[1] == 1 else "optimal"

    figure = sweep_figure(data_sweep, _rows(data_sweep, status))
    assert _legend_texts(figure) == ["speed 30..100 km/h", "speed 65 km/h: none solved"]
    entry = figure.legends[0].legend_handles[1]
    assert entry.get_marker() == "x" and entry.get_linestyle() == "None"
    assert all(len(line.get_xdata()) in (0, 18) for panel in figure.axes[:3] for line in panel.get_lines())


def test_a_simulation_where_no_run_delivered_everything_has_no_empty_histogram(plan):
    from aerocomm_cli.figures.simulation import energy_histogram

    runs = [{"clairvoyant": (300.0, 0.9), "closed-loop": (295.0, 0.85), "open-loop": (280.0, 0.8)}] * 5
    (short,) = energy_histogram(_simulation(plan, runs)).axes
    assert short.get_title().endswith("no run delivered all its data")
    assert sorted(line.get_label() for line in short.get_lines()) == ["closed-loop: 5 short", "open-loop: 5 short"]


def test_the_fan_chart_shows_milliwatts_in_milliwatts(plan):
    """A plan of milliwatts (the paper's powers scaled down) gets a power axis in mW, not a line at zero."""
    import dataclasses

    from aerocomm_cli.figures.simulation import fan_chart

    node = plan.nodes[0]
    quiet = dataclasses.replace(plan, nodes=[dataclasses.replace(node, power_W=node.power_W * 1e-4)])
    result = _simulation(quiet, _runs(4, short_every=0))
    power = fan_chart(result).axes[0]
    assert power.get_ylabel() == "transmit power [mW]"
    assert 5.0 < power.get_ylim()[1] < 20.0  # the plan peaks at 10 mW
