"""How the figures are laid out, checked on the figure objects: each quantity in its own band, labels
clear of markers and of each other, everything inside the canvas, legends that count large networks."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from aerocomm_cli import api
from aerocomm_cli.figures import base as figure_base, geometry as geometry_figures, plots
from aerocomm_cli.core.units import BITS_PER_MBIT, S_PER_MIN
from conftest import PAPER_FIXED, PAPER_SINGLE, SCENARIOS

FAST = ["solver.intervals=100"]
CLEAR_OF_AP_PT = 6.0
"""How far a time label keeps from an access point's marker [pt]: it reads as the snapshot's."""
SIX_NODES = """\
name: six-node-mac
description: Six UAVs at a fixed 65 km/h share the access point's band
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
node_defaults: {mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {parasitic: 9.26e-4, induced: 2250},
                altitude: 1000 m, speed: 65 km/h, data: 2 MB}
nodes:
  - {id: U1, lateral: 0 m}
  - {id: U2, lateral: 500 m}
  - {id: U3, lateral: 1000 m}
  - {id: U4, lateral: 1500 m}
  - {id: U5, lateral: 2000 m}
  - {id: U6, lateral: 2500 m}
relaying: false
"""


@pytest.fixture(scope="module")
def solved():
    """Each case solved once, on a coarse grid: name -> solution (which carries its problem)."""
    sources = {"fixed": PAPER_FIXED, "single": PAPER_SINGLE, "mac": SCENARIOS / "paper_two_node_mac.yaml",
               "two-ap": SCENARIOS / "two_access_points.yaml", "six": SIX_NODES}
    return {name: api.solve(api.load(source, FAST)) for name, source in sources.items()}


def _renderer(figure):
    """Lay the figure out as it is written, and the renderer that measures its texts."""
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return canvas.get_renderer()


def _pixel_range(axis) -> tuple[float, float]:
    """Where an axis' data (curves and bounds) lie on the screen, bottom and top [px]."""
    low, high = axis.dataLim.intervaly
    return tuple(axis.transData.transform([(0.0, low), (0.0, high)])[:, 1])


@pytest.mark.parametrize("case", ["fixed", "single"])
def test_node_figure_gives_each_quantity_its_own_band(solved, case):
    """Each axis' curves and bounds have a band of the panel that the twin's do not enter (the force at a
    fixed speed is not drawn on the max-power line, nor the speed on the rate's peak)."""
    figure = solved[case].plot("node_U1")
    _renderer(figure)
    by_label = {axis.get_ylabel(): axis for axis in figure.axes}
    for left, right in (("transmit power [W]", "propulsion force [N]"), ("data rate [Mbit/s]", "speed [km/h]")):
        primary, twin = by_label[left], by_label[right]
        primary_low, primary_high = _pixel_range(primary)
        twin_low, twin_high = _pixel_range(twin)
        assert primary_high + 5 < twin_low, (left, right)  # 5 px apart at least
        legend = primary.get_legend().get_window_extent()
        assert legend.y0 > twin_high, "the legend covers the twin's curves"
        frame = primary.get_window_extent()
        assert frame.y0 - 1 <= primary_low and twin_high <= frame.y1 + 1


def test_a_fixed_speed_is_drawn_once_not_on_top_of_its_bounds(solved):
    figure = solved["fixed"].plot("node_U1")
    rate = next(axis for axis in figure.axes if axis.get_title().startswith("(b)"))
    labels = [text.get_text() for text in rate.get_legend().get_texts()]
    assert "speed (fixed)" in labels and "speed bounds" not in labels
    speed = next(axis for axis in figure.axes if axis.get_ylabel() == "speed [km/h]")
    assert not speed.get_lines()  # no bound lines: min = max = the speed itself


def _views(figure):
    return (next(axis for axis in figure.axes if axis.get_title().startswith(prefix))
            for prefix in ("(a) top view", "(b) side view"))


def test_the_single_node_top_view_fits_its_straight_track(solved):
    """At equal scale, the top view is about as flat as the track it shows (neither a band of +-0.04 km
    nor a strip in an empty square) and still holds the AP and every label."""
    solution = solved["single"]
    figure = solution.plot("geometry")
    renderer = _renderer(figure)
    top, _ = _views(figure)
    assert top.get_aspect() == 1.0
    frame = top.get_window_extent(renderer)
    assert frame.height / frame.width <= 0.4
    low, high = top.get_ylim()
    assert high - low >= geometry_figures.GEOMETRY_MIN_EXTENT_KM and low < 0.0 < high
    x_low, x_high = top.get_xlim()
    track = solution.node("U1").position_m / 1e3
    assert x_low <= track[:, 0].min() and track[:, 0].max() <= x_high
    for text in top.texts:
        box = text.get_window_extent(renderer)
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1, text
    assert figure.get_figheight() < figure_base.SIZES["geometry"][1]  # the room it saves goes, not to white space


@pytest.mark.parametrize("case", ["single", "mac"])
def test_time_labels_keep_clear_of_the_access_point(solved, case):
    """The '10 min' label of the snapshot over the AP keeps clear of the AP's marker."""
    solution = solved[case]
    figure = solution.plot("geometry")
    renderer = _renderer(figure)
    top, _ = _views(figure)
    gap = CLEAR_OF_AP_PT * figure.dpi / 72
    half = geometry_figures.MARKERS["access_point"]["markersize"] / 2 * figure.dpi / 72
    times = [text for text in top.texts if text.get_text().endswith(" min")]
    assert any(text.get_text() == "10 min" for text in times)
    for _, point in solution.problem.access_points:
        x, y = top.transData.transform(np.asarray(point)[:2] / 1e3)
        for text in times:
            box = text.get_window_extent(renderer)
            clear = max(x - half - box.x1, box.x0 - (x + half), y - half - box.y1, box.y0 - (y + half))
            assert clear >= gap - 0.5, (text.get_text(), clear, gap)


def test_time_labels_sit_across_the_path(solved):
    """On the diagonal track between two APs, each time label is offset perpendicular to the path."""
    solution = solved["two-ap"]
    figure = solution.plot("geometry")
    top, _ = _views(figure)
    track = solution.node("U1").position_m[:, :2]
    heading = (track[-1] - track[0]) / np.hypot(*(track[-1] - track[0]))  # the track is one straight line
    times = [text for text in top.texts if text.get_text().endswith(" min")]
    assert len(times) == 5
    for text in times:
        offset = np.asarray(text.xyann, dtype=float)
        assert abs(np.dot(offset, heading)) <= 0.3 * np.hypot(*offset), (text.get_text(), offset)


def test_six_node_energy_labels_do_not_overlap(solved):
    solution = solved["six"]
    assert len(solution.nodes) == 6
    figure = solution.plot("energy")
    renderer = _renderer(figure)
    (axis, *_) = figure.axes
    labels = [text for text in axis.texts if text.get_text().endswith("kJ")]
    assert len(labels) == 6
    for text in labels:
        assert re.fullmatch(r"\d+\.\d kJ", text.get_text()), text.get_text()
    boxes = [text.get_window_extent(renderer) for text in labels]
    for index, box in enumerate(boxes):
        assert not any(box.overlaps(other) for other in boxes[index + 1:]), [text.get_text() for text in labels]
    frame = axis.get_window_extent(renderer)
    assert all(frame.x0 <= box.x0 and box.x1 <= frame.x1 for box in boxes)  # inside the axes, not over the legend
    totals = sorted(float(text.get_text().split()[0]) for text in labels)
    expected = sorted((node.transmit_J + node.propulsion_J) / 1e3 for node in solution.nodes)
    np.testing.assert_allclose(totals, expected, atol=0.051)


def _markers(axis, marker: str) -> list:
    return [line for line in axis.get_lines() if line.get_marker() == marker and len(line.get_xdata())]


def test_region_corners_stay_visible_over_the_operating_point(solved):
    """Where both transmit, U2 is decoded last (the paper's rho = 0): the operating point is R(2).
    The corners are hollow, larger and drawn over it, so both show."""
    figure = solved["mac"].plot("capacity_region_AP")
    (axis,) = figure.axes
    stars, squares, diamonds = (_markers(axis, marker) for marker in ("*", "s", "D"))
    assert len(stars) == len(squares) == len(diamonds) == 3
    on_a_corner = 0
    for star, square, diamond in zip(stars, squares, diamonds, strict=True):
        for corner in (square, diamond):
            assert corner.get_markerfacecolor() == "none"
            assert corner.get_markersize() > star.get_markersize()
            assert corner.get_zorder() > star.get_zorder()
        on_a_corner += np.allclose(star.get_xydata(), diamond.get_xydata(), rtol=0, atol=2e-3)
    assert on_a_corner >= 1
    labels = [text.get_text() for text in axis.get_legend().get_texts()]
    assert {"R(1): U1 decoded last", "R(2): U2 decoded last", "operating point"} <= set(labels)


def test_the_region_at_the_first_minute_is_no_line(solved):
    """At 1 min U1 does not send yet: the region at the planned powers is a segment on the U2
    axis. The region at full power is drawn too, and the limits hold it."""
    solution = solved["mac"]
    k = np.searchsorted(solution.time_s, 1.0 * S_PER_MIN, side="right") - 1
    assert solution.link("U1", "AP").rate_bps[k] / BITS_PER_MBIT < 1e-3  # why it collapsed
    figure = solution.plot("capacity_region_AP", at_min=[1.0])
    (axis,) = figure.axes
    x_low, x_high = axis.get_xlim()
    y_low, y_high = axis.get_ylim()
    outlines = [line.get_xydata() for line in axis.get_lines() if len(line.get_xdata()) > 2]
    widest = max(outlines, key=lambda data: np.ptp(data[:, 0]) * np.ptp(data[:, 1]))
    assert np.ptp(widest[:, 0]) >= 0.8 * (x_high - x_low)
    assert np.ptp(widest[:, 1]) >= 0.8 * (y_high - y_low)
    assert x_low <= widest[:, 0].min() and widest[:, 0].max() <= x_high
    assert y_low <= widest[:, 1].min() and widest[:, 1].max() <= y_high
    assert "at full power" in [text.get_text() for text in axis.get_legend().get_texts()]


def test_stairs_draw_what_axes_stairs_draws():
    """The node and MAC figures' step curves (2000 steps at the paper's grid) skip the limits that
    ``Axes.stairs`` computes segment by segment; patch, data and view limits stay the same."""
    values = 50.0 * np.sin(np.linspace(0.0, 7.0, 2000)) + 20.0
    edges = np.linspace(0.0, 20.0, 2001)
    theirs, ours = Figure().subplots(1, 2)
    expected = theirs.stairs(values, edges, baseline=None, color="tab:red", label="propulsion force")
    patch = figure_base.stairs(ours, values, edges, color="tab:red", label="propulsion force")
    np.testing.assert_array_equal(patch.get_path().vertices, expected.get_path().vertices)
    np.testing.assert_allclose(ours.dataLim.get_points(), theirs.dataLim.get_points(), rtol=1e-12)
    assert ours.get_xlim() == theirs.get_xlim() and ours.get_ylim() == theirs.get_ylim()
    assert list(ours.patches) == [patch] and ours.get_legend_handles_labels()[1] == ["propulsion force"]
    assert patch.get_clip_box().bounds == ours.bbox.bounds and patch.get_zorder() == expected.get_zorder()


@pytest.mark.parametrize("case", ["single", "mac", "two-ap"])
def test_every_figure_fits_its_canvas(solved, case):
    """Figures are written as laid out, without ``bbox_inches="tight"`` (a second draw of each):
    nothing reaches past a figure's edges, the labels placed outside the layout included."""
    for name, figure in solved[case].plot().items():
        renderer = _renderer(figure)
        frame = figure.bbox.padded(0.5)
        boxes = [figure.get_tightbbox(renderer).transformed(figure.dpi_scale_trans)]
        boxes += [text.get_window_extent(renderer) for axis in figure.axes for text in axis.texts]
        for box in boxes:
            assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1, (name, box)


@pytest.fixture(scope="module")
def swarm_64():
    """The 64-node MAC on 40 intervals, solved by its method alone: these tests read its figures, and the
    pipeline's verification and grid-error bound (four fifths of a full solve here) tell them nothing."""
    from aerocomm_cli.methods import METHODS
    from aerocomm_cli.model.problem import build_problem
    from aerocomm_cli.model.solution import decoding_orders
    from aerocomm_cli.runs.solution import Solution

    problem = build_problem(api.load(SCENARIOS / "mac_64.yaml", ["solver.intervals=40"]))
    solved = METHODS["mac"].solve(problem)
    return Solution.of(solved, problem=problem, decoding=decoding_orders(problem, solved))


def test_a_mac_of_64_names_no_transmitter_in_legends_and_counts_them_instead(swarm_64, recwarn):
    """Instead of 64 names in three legends and 64 rank ticks, the figure says how many transmitters it
    shows, keeps the max-power legend, and ticks ranks sparsely; two transmitters are named."""
    solution = swarm_64
    figure = plots.draw(lambda: plots.mac_figure(solution, solution.problem, "AP"))
    FigureCanvasAgg(figure).draw()
    power_axis, rate_axis, order_axis = figure.axes
    assert [text.get_text() for text in power_axis.get_legend().get_texts()] == ["max power"]
    assert rate_axis.get_legend() is None and order_axis.get_legend() is None
    assert power_axis.get_title() == "(a) transmit powers to AP, 64 transmitters, colours by node"
    ranks = [tick for tick in order_axis.get_yticks() if order_axis.get_ylim()[0] <= tick <= order_axis.get_ylim()[1]]
    assert len(ranks) <= 12 and all(float(tick).is_integer() for tick in ranks)
    assert not [w for w in recwarn if "constrained_layout not applied" in str(w.message)]
    two = api.solve(api.load(SCENARIOS / "paper_two_node_mac.yaml", ["solver.intervals=40"]))
    named = plots.draw(lambda: plots.mac_figure(two, two.problem, "AP"))
    assert [t.get_text() for t in named.axes[0].get_legend().get_texts()] == ["U1", "U2", "max power"]


def test_the_geometry_of_64_nodes_counts_them_and_gives_the_snapshot_times_once(swarm_64):
    """Beyond GEOMETRY_NAMED_MOST nodes the legend counts them and says when the snapshots are, instead
    of a name per node and a time label per snapshot of each; a few nodes are named."""
    figure = plots.draw(lambda: plots.geometry_figure(swarm_64, swarm_64.problem))
    top, side = figure.axes[:2]
    legend = [text.get_text() for text in top.get_legend().get_texts()]
    assert legend == ["64 nodes flown, colours by node", "planned path", "at 0, 5, 10, 15, 20 min", "access point"]
    for axis in (top, side):  # the arrows are annotations without text
        assert [text.get_text() for text in axis.texts if text.get_text()] == ["AP"]
    few = api.solve(api.load(SCENARIOS / "relay_far_node.yaml", ["solver.intervals=40"]))
    named = plots.draw(lambda: plots.geometry_figure(few, few.problem))
    assert [text.get_text() for text in named.axes[0].get_legend().get_texts()][:2] == ["U1 (flown)", "U2 (flown)"]
    assert any(text.get_text().endswith(" min") for text in named.axes[0].texts)
