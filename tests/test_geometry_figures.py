"""Figures that follow the geometry: static nodes, relays, loiter circles, waypoints and two APs."""

from __future__ import annotations

import io
import textwrap

import numpy as np
import pytest

from aerocomm_cli.figures import layout as figure_layout, geometry as geometry_figures, plots
from aerocomm_cli.cli import app
from aerocomm_cli.io.hdf5 import load_result
from aerocomm_cli.core.units import BITS_PER_MB, BITS_PER_MBIT

COMMON = """\
horizon: 20 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}
node_defaults: {mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {parasitic: 9.26e-4, induced: 2250}}
solver: {method: auto, intervals: 100, tolerance: 5e-3}
"""
"""What every case shares: a coarse grid for figures (the circle's energy on it is 0.22 % above its limit)."""
SCENARIOS = {
    # A static sensor far from the AP; a UAV flies from above it to the AP and ferries its data.
    "ferry": """\
access_points: [{id: AP, position: [0 m, 0 m, 0 m]}]
nodes:
  - {id: S1, position: [-19.2 km, 0 m, 0 m], data: 10 MB, max_power: 100 W, buffer: 1 GB}
  - {id: R, path: {from: [-19.2 km, 0 m, 1 km], to: [0 m, 0 m, 1 km]}, speed: {min: 12 m/s, max: 27.78 m/s},
     initial_speed: 16 m/s, data: 0 MB, buffer: 15 MB}
links: [[S1, R], [R, AP]]
""",
    # Four turns of a loiter circle beside the AP.
    "circle": """\
access_points: [{id: AP, position: [0 m, 0 m, 0 m]}]
nodes:
  - {id: C, path: {circle: {center: [2 km, 1 km], radius: 1 km, altitude: 1 km, start_angle: 0 deg, turns: 4,
                            direction: ccw}},
     speed: {min: 12 m/s, max: 27.78 m/s}, initial_speed: 20 m/s, data: 20 MB}
""",
    # A UAV on waypoints that passes over both APs, and a static sensor between them.
    "two-ap": """\
access_points: [{id: AP, position: [0 m, 0 m, 0 m]}, {id: B, position: [10 km, 0 m, 0 m]}]
nodes:
  - {id: W, path: {waypoints: [[-5 km, 0 m, 1 km], [5 km, 2 km, 1 km], [15 km, 0 m, 1.5 km]]},
     speed: {min: 12 m/s, max: 27.78 m/s}, initial_speed: 17 m/s, data: 30 MB}
  - {id: S1, position: [5 km, -1 km, 0 m], data: 5 MB, max_power: 100 W, buffer: 1 GB}
""",
}
EXPECTED = {
    "ferry": {"node_S1", "node_R", "buffers", "geometry", "energy"},  # R hears one transmitter: no MAC
    "circle": {"node_C", "buffers", "geometry", "energy"},
    "two-ap": {"node_W", "node_S1", "buffers", "geometry", "energy"},
}
MAC_AT_TWO_APS = {"mac_AP", "mac_B", "capacity_region_AP", "capacity_region_B"}
"""What the two-AP case may add: where both of its nodes send to one AP at once."""


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """Each case solved once through the CLI, figures included: case -> result folder."""
    from typer.testing import CliRunner

    folder = tmp_path_factory.mktemp("geometry")
    results = {}
    for case, body in SCENARIOS.items():
        path = folder / f"{case}.yaml"
        path.write_text(f"name: {case}\ndescription: {case}\n{COMMON}{textwrap.dedent(body)}")
        result = CliRunner().invoke(app, ["solve", str(path), "--output", str(folder / "out")])
        assert result.exit_code == 0, result.output
        results[case] = folder / "out" / case
    return results


def _lines(axis) -> list[np.ndarray]:
    return [np.asarray(line.get_xydata(), dtype=float) for line in axis.get_lines()]


def _has_line(axis, expected: np.ndarray) -> bool:
    return any(data.shape == expected.shape and np.allclose(data, expected, rtol=0, atol=1e-9)
               for data in _lines(axis))


def _geometry(folder):
    solution, problem = load_result(folder / "solution.h5")
    figure = plots.geometry_figure(solution, problem)
    figure.savefig(io.BytesIO(), format="png")  # the final layout, as written
    top, side = (next(axis for axis in figure.axes if axis.get_title().startswith(prefix))
                 for prefix in ("(a) top view", "(b) side view"))
    return solution, problem, figure, top, side


@pytest.mark.parametrize("case", SCENARIOS)
def test_solve_writes_the_expected_figures(solved, case):
    pngs = {path.stem: path for path in solved[case].glob("*.png")}
    assert EXPECTED[case] <= set(pngs)
    assert set(pngs) - EXPECTED[case] <= (MAC_AT_TWO_APS if case == "two-ap" else set())
    for path in pngs.values():
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(data) > 15_000, path


@pytest.mark.parametrize("case", SCENARIOS)
def test_every_path_is_drawn_as_it_is(solved, case):
    """Top view: the planned path (x, y) and the flown trajectory; side view: x against altitude."""
    solution, problem, _, top, side = _geometry(solved[case])
    for node in solution.nodes:
        planned = problem.node(node.id).path.polyline() / 1e3
        assert _has_line(top, planned[:, :2]), node.id
        assert _has_line(side, planned[:, [0, 2]]), node.id
        if not problem.node(node.id).static:
            assert _has_line(top, node.position_m[:, :2] / 1e3), node.id
            assert _has_line(side, node.position_m[:, [0, 2]] / 1e3), node.id


@pytest.mark.parametrize("case", SCENARIOS)
def test_markers_and_ids_of_static_nodes_and_access_points(solved, case):
    solution, problem, _, top, side = _geometry(solved[case])
    for axis, view in ((top, [0, 1]), (side, [0, 2])):
        texts = [text.get_text() for text in axis.texts]
        for ap_id, point in problem.access_points:
            assert ap_id in texts
            triangles = [line for line in axis.get_lines() if line.get_marker() == "^"]
            assert any(np.allclose(line.get_xydata(), np.asarray(point)[view] / 1e3) for line in triangles)
        for node in solution.nodes:
            if problem.node(node.id).static:
                assert node.id in texts
                squares = [line for line in axis.get_lines() if line.get_marker() == "s"]
                assert any(np.allclose(line.get_xydata(), problem.node(node.id).path.polyline()[:, view] / 1e3)
                           for line in squares)


@pytest.mark.parametrize("case", SCENARIOS)
def test_labels_cover_no_access_point_and_no_other_label(solved, case):
    solution, problem, figure, top, side = _geometry(solved[case])
    renderer = figure.canvas.get_renderer()
    to_pixels = figure.dpi / 72
    for axis in (top, side):
        boxes = [text.get_window_extent(renderer) for text in axis.texts if text.get_text()]
        assert boxes
        for index, box in enumerate(boxes):
            assert not any(box.overlaps(other) for other in boxes[index + 1:]), (case, axis.get_title())
        half = geometry_figures.MARKERS["access_point"]["markersize"] / 2 * to_pixels
        for ap_id, point in problem.access_points:
            x, y = axis.transData.transform(np.asarray(point)[[0, 1] if axis is top else [0, 2]] / 1e3)
            for box in boxes:
                assert box.x1 < x - half or box.x0 > x + half or box.y1 < y - half or box.y0 > y + half, ap_id
    times = [text.get_text() for text in top.texts if text.get_text().endswith(" min")]
    moving = [node for node in solution.nodes if not problem.node(node.id).static]
    assert len(times) >= len(moving)


def test_a_straight_track_is_no_thin_band(solved):
    """The ferry flies along y = 0: the top view still spans the minimum extent, at equal scale."""
    _, problem, _, top, _ = _geometry(solved["ferry"])
    low, high = top.get_ylim()
    assert high - low >= geometry_figures.GEOMETRY_MIN_EXTENT_KM
    assert low < 0.0 < high
    assert top.get_aspect() == 1.0
    x_low, x_high = top.get_xlim()
    for _, point in problem.access_points:
        assert x_low < point[0] / 1e3 < x_high


def test_a_circle_is_drawn_round(solved):
    """The planned circle is the polyline of its path, every point at the radius from the centre."""
    _, problem, _, top, _ = _geometry(solved["circle"])
    circle = problem.node("C").path
    closest = [data for data in _lines(top) if len(data) == len(circle.polyline())]
    assert closest
    radii = np.hypot(closest[0][:, 0] - circle.center[0] / 1e3, closest[0][:, 1] - circle.center[1] / 1e3)
    np.testing.assert_allclose(radii, circle.radius_m / 1e3, rtol=1e-9)


def _legend_labels(axis) -> list[str]:
    legend = axis.get_legend()
    return [text.get_text() for text in legend.get_texts()] if legend else []


def test_a_node_with_two_access_points_shows_each_link(solved):
    solution, problem = load_result(solved["two-ap"] / "solution.h5")
    figure = plots.node_figure(solution, problem, "W")
    power, rate = (axis for axis in figure.axes if axis.get_title().startswith(("(a)", "(b)")))
    for axis in (power, rate):
        labels = _legend_labels(axis)
        assert {"W->AP", "W->B"} <= set(labels), labels
    stairs = {patch.get_label(): patch for patch in rate.patches}
    np.testing.assert_allclose(stairs["W->B"].get_data().values, solution.link("W", "B").rate_bps / BITS_PER_MBIT)


def test_the_relay_shows_what_it_receives_and_its_buffer(solved):
    solution, problem = load_result(solved["ferry"] / "solution.h5")
    relay = plots.node_figure(solution, problem, "R")
    rate = next(axis for axis in relay.axes if axis.get_title().startswith("(b)"))
    assert "S1->R (received)" in _legend_labels(rate)
    assert "data rate (R->AP)" in _legend_labels(rate)
    buffers = plots.buffers_figure(solution, problem)
    (axis,) = buffers.axes
    labels = _legend_labels(axis)
    assert {"S1: in buffer", "R: in buffer", "R: received from S1", "R: buffer capacity"} <= set(labels)
    lines = {line.get_label(): line for line in axis.get_lines()}
    np.testing.assert_allclose(lines["R: in buffer"].get_ydata(), solution.node("R").buffer_bits / BITS_PER_MB)
    received = lines["R: received from S1"].get_ydata()
    assert received[-1] == pytest.approx(10.0, rel=1e-3)  # all of S1's 10 MB


def test_a_static_node_has_no_speed_or_force_axes(solved):
    solution, problem = load_result(solved["ferry"] / "solution.h5")
    static = plots.node_figure(solution, problem, "S1")
    moving = plots.node_figure(solution, problem, "R")
    assert len(static.axes) == 2
    assert len(moving.axes) == 4
    assert not any("speed" in axis.get_ylabel() or "force" in axis.get_ylabel() for axis in static.axes)



def _passes_through(start, end, box, margin) -> bool:
    """Whether the segment start-end meets the box (x0, y0, x1, y1) grown by ``margin``: an end inside
    it, or a crossing of one of its edges (orientation tests, not clipping)."""
    x0, y0, x1, y1 = box[0] - margin, box[1] - margin, box[2] + margin, box[3] + margin
    if any(x0 <= x <= x1 and y0 <= y <= y1 for x, y in (start, end)):
        return True

    def turn(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    for a, b in zip(corners, corners[1:] + corners[:1]):
        if turn(start, end, a) * turn(start, end, b) <= 0 and turn(a, b, start) * turn(a, b, end) <= 0:
            return True
    return False


@pytest.mark.parametrize("margin", [0.0, 2.5])
def test_the_lines_a_label_would_cover_are_counted_as_a_second_method_counts_them(margin):
    """figure_layout.crossings (clipping of every segment against every spot at once, after a cull by the
    spots' span) against orientation tests of each segment and box."""
    rng = np.random.default_rng(7)
    segments = rng.uniform(0, 100, size=(300, 2, 2))
    segments[:40, 1] = segments[:40, 0] + rng.uniform(-3, 3, size=(40, 2))  # short ones
    segments[40:60, 1, 1] = segments[40:60, 0, 1]  # horizontal
    segments[60:80, 1, 0] = segments[60:80, 0, 0]  # vertical
    corner = rng.uniform(0, 90, size=(24, 2))
    boxes = np.column_stack((corner, corner + rng.uniform(1, 10, size=(24, 2))))
    counted = figure_layout.crossings(segments, boxes, margin)
    expected = [sum(_passes_through(s, e, box, margin) for s, e in segments) for box in boxes]
    assert counted.tolist() == expected
    assert figure_layout.crossings(np.zeros((0, 2, 2)), boxes, margin).tolist() == [0] * 24
