"""What each figure of a solution shows, read from its matplotlib objects: no figure or panel
without data, axes that follow the data, legends that name only what is drawn."""

from __future__ import annotations

import numpy as np
import pytest

from aerocomm_cli import api
from aerocomm_cli.figures import plots
from conftest import SCENARIOS

APART = """\
name: apart
description: Two UAVs pass the access point at different times and never send at once
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
access_point: {position: [0 m, 0 m, 0 m]}
node_defaults: {mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {parasitic: 9.26e-4, induced: 2250},
                altitude: 1000 m, speed: 65 km/h, data: 2 MB}
nodes:
  - {id: U1, path: {start: 0 km, end: 21666.666666666668 m}}
  - {id: U2, path: {start: -21666.666666666668 m, end: 0 km}, lateral: 300 m}
solver: {intervals: 200}
"""
"""U1 starts over the access point and flies away, U2 flies towards it: each sends alone."""
SENSOR = """\
name: sensor
description: A ground sensor under a relay's path sends 0.5 MB with some 70 mW
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
access_points: [{id: AP, position: [0 m, 0 m, 0 m]}]
node_defaults: {mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {parasitic: 9.26e-4, induced: 2250}}
nodes:
  - {id: S1, position: [-10 km, 0 m, 0 m], data: 0.5 MB}
  - {id: R, path: {from: [-19.2 km, 0 m, 1 km], to: [0 m, 0 m, 1 km]}, speed: 16 m/s, data: 0 MB, buffer: 15 MB}
links: [[S1, R], [R, AP]]
solver: {intervals: 200, tolerance: 1e-2}
"""


def several_senders(order) -> np.ndarray:
    """Per interval, whether two or more transmitters send to the receiver of ``order`` at once."""
    return np.sum(np.isfinite(order.rank), axis=1) >= 2


@pytest.fixture(scope="module")
def solved():
    """Each case solved once: name -> solution (which carries its problem)."""
    sources = {"apart": APART, "sensor": SENSOR, "sensor-1W": (SENSOR, ["nodes.S1.max_power=1 W"]),
               "mac": SCENARIOS / "paper_two_node_mac.yaml", "single": SCENARIOS / "paper_single_node.yaml",
               "ferry": SCENARIOS / "ground_sensors_ferry.yaml", "split": SCENARIOS / "split_over_two_relays.yaml"}
    solved = {}
    for name, source in sources.items():
        text, overrides = source if isinstance(source, tuple) else (source, [])
        solved[name] = api.solve(api.load(text, ["solver.intervals=200", *overrides]))
    return solved


def test_two_transmitters_that_never_send_at_once_have_no_capacity_region_figure(solved, tmp_path):
    solution = solved["apart"]
    (order,) = solution.decoding
    assert not several_senders(order).any()  # the case: each sends alone
    written = {path.stem for path in plots.write_figures(solution, solution.problem, tmp_path)}
    assert "mac_AP" in written and "capacity_region_AP" not in written
    assert not list(tmp_path.glob("capacity_region_*"))
    assert plots.capacity_region_receivers(solution) == []


def test_the_mac_figure_of_transmitters_that_never_send_at_once_has_no_empty_priority_panel(solved):
    figure = solved["apart"].plot("mac_AP")
    titles = [axis.get_title() for axis in figure.axes]
    assert len(figure.axes) == 2, titles
    assert titles[1].endswith("never two at once, so no decoding order")
    assert figure.axes[1].get_xlabel() == "time [min]"


@pytest.mark.parametrize("case", ["mac", "ferry", "split"])
def test_a_priority_panel_is_drawn_where_two_send_at_once_and_holds_a_point_at_each_such_instant(solved, case):
    solution = solved[case]
    for order in solution.decoding:
        if not several_senders(order).any():
            continue
        figure = solution.plot(f"mac_{order.receiver}")
        assert len(figure.axes) == 3
        points = np.concatenate([line.get_ydata() for line in figure.axes[2].get_lines()])
        assert np.isfinite(points).sum() >= several_senders(order).sum()


def test_every_capacity_region_figure_written_holds_a_region_of_both_transmitters(solved):
    for case in ("mac", "ferry", "split"):
        solution = solved[case]
        for receiver in plots.capacity_region_receivers(solution):
            (axis,) = solution.plot(f"capacity_region_{receiver}").axes
            pentagons = [line.get_xydata() for line in axis.get_lines() if len(line.get_xdata()) == 6]
            assert pentagons, (case, receiver)
            assert all(np.ptp(shape[:, 0]) > 0 and np.ptp(shape[:, 1]) > 0 for shape in pentagons), (case, receiver)


def _legend_texts(axis) -> list[str]:
    return [text.get_text() for text in axis.get_legend().get_texts()]


def _power_axis(figure):
    return next(axis for axis in figure.axes if axis.get_ylabel().startswith("transmit power"))


def _peak(axis) -> float:
    """The highest value of the step curves drawn on ``axis``."""
    return max(float(np.max(patch.get_data().values)) for patch in axis.patches)


@pytest.mark.parametrize(("case", "unit", "limit"), [("sensor", "mW", "100 W"), ("sensor-1W", "mW", "1 W")])
def test_milliwatts_under_a_far_higher_limit_fill_the_power_axis_and_the_limit_is_a_note(solved, case, unit, limit):
    solution = solved[case]
    peak_W = float(np.max(solution.node("S1").power_W))
    assert 1e-3 < peak_W < 0.25 * solution.problem.node("S1").max_power_W  # the case: the limit dwarfs it
    axis = _power_axis(solution.plot("node_S1"))
    assert axis.get_ylabel() == f"transmit power [{unit}]"
    low, high = axis.get_ylim()
    assert _peak(axis) == pytest.approx(peak_W * 1e3)
    assert low <= 0.0 and _peak(axis) <= high <= 1.5 * _peak(axis)  # the axis follows the powers
    assert not [line for line in axis.get_lines() if len(line.get_xdata())]  # no limit line, far off the scale
    assert f"max power: {limit}, off the scale" in _legend_texts(axis)


@pytest.mark.parametrize(("case", "node"), [("single", "U1"), ("mac", "U1"), ("mac", "U2")])
def test_powers_that_reach_a_quarter_of_the_limit_are_drawn_under_the_limit_line(solved, case, node):
    """The paper's Fig. 3 and 4 keep their axes: up to 100 W, the limit a dashed line."""
    figure = solved[case].plot(f"node_{node}")
    axis = _power_axis(figure)
    assert axis.get_ylabel() == "transmit power [W]"
    limits = [line for line in axis.get_lines() if line.get_label() == "max power"]
    assert len(limits) == 1 and limits[0].get_ydata()[0] == 100.0
    assert axis.get_ylim()[1] >= 100.0


def test_the_mac_figure_power_axis_follows_transmitters_far_below_their_limit(solved):
    axis = _power_axis(solved["apart"].plot("mac_AP"))
    peak_W = max(float(np.max(link.power_W)) for link in solved["apart"].links)
    assert axis.get_ylabel() == "transmit power [mW]"
    assert _peak(axis) == pytest.approx(peak_W * 1e3) and axis.get_ylim()[1] <= 1.5 * _peak(axis)
    assert "max power: 100 W, off the scale" in _legend_texts(axis)
    paper = _power_axis(solved["mac"].plot("mac_AP"))
    assert paper.get_ylabel() == "transmit power [W]" and "max power" in _legend_texts(paper)


@pytest.mark.parametrize(("case", "kinetic"), [("mac", False), ("apart", False), ("sensor", False), ("single", True)])
def test_the_energy_figure_names_the_kinetic_energy_change_only_where_there_is_one(solved, case, kinetic):
    """At fixed speeds (and for static nodes) the kinetic energy change is zero: no legend entry."""
    (axis,) = solved[case].plot("energy").axes
    labels = _legend_texts(axis)
    assert ("propulsion: kinetic energy change" in labels) is kinetic
    assert "transmit" in labels and "propulsion: drag work" in labels
    drawn = {patch.get_label() for patch in axis.containers}
    assert drawn == set(labels)


def test_the_comparison_figure_explains_hatching_only_where_a_policy_is_infeasible(solved):
    from aerocomm_cli.analysis.compare import compare
    from aerocomm_cli.figures.overview import comparison_figure

    for case, infeasible in (("mac", False), ("single", True)):  # 75 MB: no cruise policy delivers it
        solution = solved[case]
        summary = compare(solution.problem, solution).summary()
        assert any(not policy["feasible"] for policy in summary["policies"].values()) is infeasible
        (axis,) = comparison_figure(summary).axes
        assert ("infeasible: what it spends trying" in _legend_texts(axis)) is infeasible


def test_the_sic_priority_is_written_rho(solved):
    figure = solved["mac"].plot("mac_AP")
    order_axis = figure.axes[2]
    assert order_axis.get_ylabel() == "SIC priority ρ"
    assert order_axis.get_title().startswith("(c) ρ(t): 1 = U1 decoded last, 0 = U2 decoded last")
    assert not any("rho" in text for axis in figure.axes for text in (axis.get_title(), axis.get_ylabel()))


PASSING = """\
name: passing
description: U1 passes the access point before U2 and both send at once for a few intervals around the middle
horizon: 20 min
radio: {{noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}}
access_point: {{position: [0 m, 0 m, 0 m]}}
node_defaults: {{mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {{parasitic: 9.26e-4, induced: 2250}},
                altitude: 1000 m, speed: 65 km/h, data: 8 MB}}
nodes:
  - {{id: U1, path: {{start: -{shift} m, end: {rest} m}}}}
  - {{id: U2, path: {{start: -{rest} m, end: {shift} m}}, lateral: 300 m}}
solver: {{intervals: 200}}
"""
"""Two UAVs whose windows of sending overlap by a few intervals, the more the larger ``shift`` [m]."""


def _passing(shift_m: float):
    return api.solve(api.load(PASSING.format(shift=shift_m, rest=21666.666666666668 - shift_m)))


def _instants(axis) -> list[str]:
    return [text for text in _legend_texts(axis) if text.startswith("t = ")]


def _operating_points(axis) -> list:
    return [line for line in axis.get_lines() if line.get_marker() == "*" and len(line.get_xdata())]


@pytest.mark.parametrize(("shift_m", "shared"), [(10_400, 2), (10_500, 3)])
def test_a_short_shared_window_gets_as_many_distinct_default_instants_as_it_has(shift_m, shared):
    solution = _passing(shift_m)
    (order,) = solution.decoding
    assert several_senders(order).sum() == shared  # the case
    (axis,) = solution.plot("capacity_region_AP").axes
    instants = _instants(axis)
    assert len(instants) == min(3, shared) and len(set(instants)) == len(instants), instants
    points = {tuple(line.get_xydata()[0]) for line in _operating_points(axis)}
    assert len(points) == len(instants)


def test_the_default_instants_are_three_distinct_ones_in_the_first_half_of_the_shared_window(solved):
    solution = solved["mac"]
    (order,) = solution.decoding
    shared = solution.time_s[:-1][several_senders(order)] / 60
    (axis,) = solution.plot("capacity_region_AP").axes
    minutes = [float(text.removeprefix("t = ").removesuffix(" min")) for text in _instants(axis)]
    assert len(set(minutes)) == 3
    step = solution.time_s[1] / 60
    assert all(shared[0] <= minute <= 0.5 * (shared[0] + shared[-1]) + step for minute in minutes)


def test_instants_asked_for_in_one_interval_draw_one_region_and_close_ones_are_told_apart(solved):
    solution = solved["mac"]  # 200 intervals of 6 s
    (axis,) = solution.plot("capacity_region_AP", at_min=[8.0, 8.05]).axes
    assert _instants(axis) == ["t = 8.0 min"] and len(_operating_points(axis)) == 1
    fine = api.solve(api.load(SCENARIOS / "paper_two_node_mac.yaml", ["solver.intervals=2400"]))  # 0.5 s
    (axis,) = fine.plot("capacity_region_AP", at_min=[4.5, 4.51]).axes
    assert _instants(axis) == ["t = 4.50 min", "t = 4.51 min"]


@pytest.mark.parametrize("case", ["mac", "ferry", "split"])
def test_each_operating_point_carries_its_time_beside_it(solved, case):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    solution = solved[case]
    for receiver in plots.capacity_region_receivers(solution):
        figure = solution.plot(f"capacity_region_{receiver}")
        FigureCanvasAgg(figure).draw()
        renderer = figure.canvas.get_renderer()
        (axis,) = figure.axes
        labels = {text.get_text(): text for text in axis.texts}
        frame = axis.get_window_extent(renderer)
        boxes = []
        for point, instant in zip(_operating_points(axis), _instants(axis), strict=True):
            label = labels[instant.removeprefix("t = ")]
            assert np.allclose(label.xy, point.get_xydata()[0]) and label.get_color() == point.get_color()
            x, y = axis.transData.transform(point.get_xydata()[0])
            box = label.get_window_extent(renderer)
            gap_pt = max(box.x0 - x, x - box.x1, box.y0 - y, y - box.y1, 0.0) * 72 / figure.dpi
            assert gap_pt <= 25.0, (case, instant, gap_pt)  # beside its point, not anywhere
            assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
            assert not any(box.overlaps(other) for other in boxes)
            boxes.append(box)


def test_the_nodes_figure_colours_a_sensors_milliwatts_on_a_log_scale_beside_a_relays_watts():
    from matplotlib.colors import LogNorm

    solution = api.solve(api.load(SENSOR, ["nodes.S1.data=0.05 MB", "nodes.R.data=20 MB", "nodes.R.buffer=40 MB"]))
    sensor, relay = (float(np.max(solution.node(name).power_W)) for name in ("S1", "R"))
    assert sensor < 0.01 * relay  # the case: on a linear scale the sensor's row is one colour
    power = solution.plot("nodes").axes[0]
    (mesh,) = power.collections
    assert isinstance(mesh.norm, LogNorm) and "log scale" in power.get_title()
    assert 0.0 < mesh.norm(sensor) < mesh.norm(relay) == 1.0
    assert mesh.norm.vmin <= 0.01 * sensor


def test_the_nodes_figure_keeps_a_linear_scale_where_every_node_sends_watts(solved):
    from matplotlib.colors import LogNorm

    (mesh,) = solved["mac"].plot("nodes").axes[0].collections
    assert not isinstance(mesh.norm, LogNorm)
