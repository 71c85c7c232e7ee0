"""The geometry figure: top and side views of the paths, nodes, access points and links."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from aerocomm_cli.figures.base import SIZES, SMALL_FONT, legend_outside, node_color
from aerocomm_cli.figures.layout import LABEL_DIRECTIONS, Label, fit_column, place_labels
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution
from aerocomm_cli.core.units import BITS_PER_MBIT, S_PER_MIN

MARKERS = {
    "access_point": {"marker": "^", "markersize": 11, "color": "black"},
    "static": {"marker": "s", "markersize": 9, "markeredgecolor": "black"},
    "snapshot": {"marker": "o", "markersize": 5},
}
"""Markers of the geometry figure; ``markersize`` [pt] also keeps labels off them."""
PLANNED_PATH = {"linewidth": 6.0, "alpha": 0.25, "solid_capstyle": "round"}
"""A planned path, under the thin line of the flown trajectory."""
AP_LABEL_GAP_PT = 6.0
"""How far labels other than its id keep from an access point's marker [pt]: a time label is
read as the snapshot's, not the access point's."""
GEOMETRY_SIDE_VIEW_INCH = 2.2
"""Height of the side view [inch]."""
GEOMETRY_TOP_VIEW_INCH = (1.8, 3.2)
"""Smallest and largest height of the top view [inch]: its height follows the shape of what it
shows (at equal scale), between these, so a straight track is neither a thin band nor a strip
in an empty square. The figure's height is both views' and its titles' and colour bar's."""
GEOMETRY_DECORATION_WIDTH_INCH = 2.5
"""What the geometry figure's width holds beside its views [inch]: axis labels and the legend."""
GEOMETRY_COLORBAR_INCH = 0.18
"""Height of the geometry figure's colour bar [inch]."""
GEOMETRY_COLORBAR_SHRINK = 0.6
"""Width of the geometry figure's colour bar [fraction of the views' width]."""
GEOMETRY_COLORBAR_GAP_PT = 17.0
"""Room between the side view's axis label and the colour bar [pt]."""
GEOMETRY_MIN_ASPECT = 0.3
"""Smallest height : width of what the top view shows: room for labels beside a straight track."""
GEOMETRY_MIN_EXTENT_KM = 2.0
"""Smallest span of a geometry view [km], each way: a straight track is no thin band."""
GEOMETRY_MIN_HEIGHT_KM = 0.5
"""Smallest height of the side view [km], from the ground up."""
_SAME_SPOT_PT = 4.0
"""Snapshots of one node closer than this in the top view [pt] share one time label."""
_SHORTEST_ARROW = 0.01
"""Links shorter than this fraction of a geometry view's span are not drawn in it (the other view shows them)."""
GEOMETRY_NAMED_MOST = 12
"""The geometry figure names its nodes (legend, static nodes' ids) and labels each snapshot with
its time up to this many nodes; beyond, 300 labels would hide the paths: the legend counts the
nodes and gives the snapshots' times once."""

_KM = 1e3


def _format_minutes(minutes: list[float], horizon_min: float) -> str:
    digits = 0 if horizon_min >= 10 else 1
    return ", ".join(f"{value:.{digits}f}" for value in minutes) + " min"


def geometry_figure(solution: Solution, problem: Problem, snapshots: int = 5) -> Figure:
    """Top view (x-y, equal scale) and side view (altitude against x, or against y when the
    paths extend further along y) [km].

    Every moving node's planned path (``path.polyline()``, wide and light) and flown
    trajectory (``position_m``, thin, arrowed at its end), static nodes (squares) and access
    points (triangles) with their ids, the moving nodes at ``snapshots`` instants (dots,
    with their times in the top view) and the links at those instants as arrows from the
    source to the receiver, coloured by rate. Views span at least
    :data:`GEOMETRY_MIN_EXTENT_KM`, so a straight track is no thin band; labels are placed
    where they cover no marker and no other label, in the figure's final layout (by hand, it
    has no layout engine).
    """
    access_points = {ap_id: np.asarray(point, dtype=float) / _KM for ap_id, point in problem.access_points}
    planned = {node.id: problem.node(node.id).path.polyline() / _KM for node in solution.nodes}
    flown = {node.id: node.position_m / _KM for node in solution.nodes}
    midpoint = {node_id: 0.5 * (track[1:] + track[:-1]) for node_id, track in flown.items()}
    static = {node.id: problem.node(node.id).static for node in solution.nodes}
    everything = np.vstack([*planned.values(), *flown.values(), *(point[None] for point in access_points.values())])
    spans = np.ptp(everything, axis=0)
    top_height = _top_view_height(spans[:2])
    width, height = SIZES["geometry"]
    figure = Figure(figsize=(width, height - GEOMETRY_TOP_VIEW_INCH[1] + top_height))
    top, side = figure.subplots(2, 1, height_ratios=(top_height, GEOMETRY_SIDE_VIEW_INCH))
    horizontal = 0 if spans[0] >= spans[1] else 1  # the side view's horizontal axis: x, or y
    times_min = 0.5 * (solution.time_s[1:] + solution.time_s[:-1]) / S_PER_MIN
    instants = np.unique(np.linspace(0, len(times_min) - 1, snapshots).round().astype(int))
    peak_bps = max((float(np.max(link.rate_bps)) for link in solution.links), default=0.0) or 1.0
    colormap = matplotlib.colormaps["viridis"]
    labels: dict = {top: [], side: []}  # Label requests
    markers: dict = {top: [], side: []}  # (point, radius [pt]): what labels must not cover
    lines: dict = {top: [], side: []}  # (start, end): segments that labels should not cover
    snapshots_at: dict = {}  # node id -> [(point in the top view, minute, heading, index of its marker)]
    named = len(solution.nodes) <= GEOMETRY_NAMED_MOST
    for axis, (i, j) in ((top, (0, 1)), (side, (horizontal, 2))):
        view = [i, j]
        shortest = _SHORTEST_ARROW * max(spans[i], spans[j], GEOMETRY_MIN_EXTENT_KM)
        for index, node in enumerate(solution.nodes):
            color = node_color(index)
            if static[node.id]:
                point = planned[node.id]
                axis.plot(point[:, i], point[:, j], linestyle="none", color=color, **MARKERS["static"])
                radius = MARKERS["static"]["markersize"] / 2
                if named:
                    labels[axis].append(Label(point[0, view], node.id, color, radius, owner=len(markers[axis])))
                markers[axis].append((point[0, view], radius))
                continue
            axis.plot(planned[node.id][:, i], planned[node.id][:, j], color=color, **PLANNED_PATH)
            axis.plot(flown[node.id][:, i], flown[node.id][:, j], color=color, linewidth=1.2)
            track = flown[node.id][:, view]
            lines[axis].extend(zip(track[:-1], track[1:], strict=True))
            _arrow(axis, track[-2], track[-1], {"arrowstyle": "-|>", "color": color, "shrinkA": 0, "shrinkB": 0},
                   shortest=0.0)
        for ap_id, point in access_points.items():
            axis.plot(point[i], point[j], linestyle="none", **MARKERS["access_point"])
            radius = MARKERS["access_point"]["markersize"] / 2
            labels[axis].insert(0, Label(point[view], ap_id, "black", radius, owner=len(markers[axis])))
            markers[axis].append((point[view], radius + AP_LABEL_GAP_PT))
        for k in instants:
            for link in solution.links:
                if link.rate_bps[k] <= 1e-3 * peak_bps:
                    continue
                end = access_points[link.receiver] if link.receiver in access_points else midpoint[link.receiver][k]
                lines[axis].append((midpoint[link.source][k][view], end[view]))
                _arrow(axis, midpoint[link.source][k][view], end[view], {
                    "arrowstyle": "-|>", "color": colormap(link.rate_bps[k] / peak_bps), "linewidth": 1.2,
                    "shrinkA": 0, "shrinkB": 5}, shortest)
            for index, node in enumerate(solution.nodes):
                if static[node.id]:
                    continue
                where = midpoint[node.id][k][view]
                axis.plot(*where, linestyle="none", color=node_color(index), **MARKERS["snapshot"])
                if axis is top:
                    heading = flown[node.id][k + 1, :2] - flown[node.id][k, :2]
                    snapshots_at.setdefault(node.id, []).append((where, times_min[k], heading, len(markers[axis])))
                markers[axis].append((where, MARKERS["snapshot"]["markersize"] / 2))
    _geometry_limits(top, everything[:, [0, 1]], ground=False)
    _geometry_limits(side, everything[:, [horizontal, 2]], ground=True)
    top.set_aspect("equal", adjustable="datalim")
    names = "xy"
    top.set_xlabel("x [km]")
    top.set_ylabel("y [km]")
    top.set_title(f"(a) top view, links at {len(instants)} instants")
    side.set_xlabel(f"{names[horizontal]} [km]")
    side.set_ylabel("altitude z [km]")
    side.set_title(f"(b) side view: altitude against {names[horizontal]}")
    horizon_min = solution.time_s[-1] / S_PER_MIN
    shown_at = None if named else _format_minutes([times_min[k] for k in instants], horizon_min)
    legend_outside(top, handles=_geometry_legend(solution, static, shown_at), fontsize=SMALL_FONT)
    scale = matplotlib.cm.ScalarMappable(norm=matplotlib.colors.Normalize(0, peak_bps / BITS_PER_MBIT), cmap=colormap)
    colorbar_axis = figure.add_axes((0.0, 0.0, 1.0, 1.0))  # placed by the layout below
    figure.colorbar(scale, cax=colorbar_axis, orientation="horizontal", label="link rate [Mbit/s]")
    colorbar_axis.grid(False)
    heading = figure.suptitle(f"{solution.scenario}: geometry")

    # Labels go where they cover nothing, which needs the final layout and limits: laid out
    # here, by hand (:func:`fit_column`), before they are placed.
    def lay_out() -> None:
        fit_column(figure, [top, side, colorbar_axis], heading=heading, legend_outside=True,
                    ratios=(top_height, GEOMETRY_SIDE_VIEW_INCH, 0.0),
                    fixed_pt={2: GEOMETRY_COLORBAR_INCH * 72.0}, widths={2: GEOMETRY_COLORBAR_SHRINK},
                    space_pt={2: GEOMETRY_COLORBAR_GAP_PT})
        top.apply_aspect()

    lay_out()
    if horizontal == 0 and side.get_xlim() != top.get_xlim():  # the same x scale in both views, so they line up
        side.set_xlim(top.get_xlim())
    lay_out()  # again with the limits of equal scale, which set the top view's tick labels
    renderer = figure.canvas.get_renderer()
    snapshot_radius = MARKERS["snapshot"]["markersize"] / 2
    for node_id, seen in snapshots_at.items() if named else ():
        color = node_color([node.id for node in solution.nodes].index(node_id))
        for (where, _, heading, owner), minutes in _merge_close(top, seen):
            labels[top].append(Label(where, _format_minutes(minutes, horizon_min), color, snapshot_radius, owner,
                                      _beside_path(where, heading, access_points.values())))
    for axis in (top, side):
        place_labels(axis, renderer, labels[axis], markers[axis], lines[axis], SMALL_FONT)
    return figure


def _arrow(axis, start: np.ndarray, end: np.ndarray, style: dict, shortest: float) -> None:
    """An arrow from ``start`` to ``end`` (data coordinates), unless shorter than ``shortest``:
    ends that (nearly) coincide in this view, as a static node and a UAV above it."""
    if np.hypot(*(np.asarray(end) - np.asarray(start))) > shortest:
        axis.annotate("", xy=tuple(end), xytext=tuple(start), arrowprops=style)


def _top_view_height(spans_km: np.ndarray) -> float:
    """The top view's height [inch] for paths that span ``spans_km`` (x, y): at equal scale on
    the view's width, between :data:`GEOMETRY_TOP_VIEW_INCH`."""
    width_km, height_km = np.maximum(spans_km, GEOMETRY_MIN_EXTENT_KM)
    aspect = max(height_km / width_km, GEOMETRY_MIN_ASPECT)
    view_width_inch = SIZES["geometry"][0] - GEOMETRY_DECORATION_WIDTH_INCH
    return float(np.clip(aspect * view_width_inch, *GEOMETRY_TOP_VIEW_INCH))


def _geometry_limits(axis, points: np.ndarray, ground: bool) -> None:
    """Let a view span at least :data:`GEOMETRY_MIN_EXTENT_KM` each way (a side view's height at
    least :data:`GEOMETRY_MIN_HEIGHT_KM`, from the ground up)."""
    low, high = points.min(axis=0), points.max(axis=0)
    if ground:
        low[1] = min(low[1], 0.0)
    smallest = np.array([GEOMETRY_MIN_EXTENT_KM, GEOMETRY_MIN_HEIGHT_KM if ground else GEOMETRY_MIN_EXTENT_KM])
    middle, half = 0.5 * (low + high), 0.5 * np.maximum(high - low, smallest)
    if ground and low[1] >= 0.0:  # grow upwards from the ground, not below it
        middle[1], half[1] = low[1] + half[1], half[1]
    axis.update_datalim(np.array([middle - half, middle + half]))
    axis.autoscale_view()


def _geometry_legend(solution: Solution, static: dict[str, bool], shown_at: str | None = None) -> list:
    """The geometry figure's legend: each node by name, or (``shown_at``, the snapshots' times,
    given for a crowd of nodes) how many are flown and static, and when the snapshots are."""
    if shown_at is None:
        handles = [Line2D([], [], color=node_color(index), linestyle="none", **MARKERS["static"],
                          label=f"{node.id} (static)") if static[node.id]
                   else Line2D([], [], color=node_color(index), linewidth=1.2, label=f"{node.id} (flown)")
                   for index, node in enumerate(solution.nodes)]
    else:
        flying, standing = sum(not value for value in static.values()), sum(static.values())
        handles = [Line2D([], [], color="gray", linewidth=1.2, label=f"{flying} nodes flown, colours by node")]
        handles += [Line2D([], [], color="gray", linestyle="none", **MARKERS["static"],
                           label=f"{standing} static nodes")] if standing else []
    if not all(static.values()):
        handles.append(Line2D([], [], color="gray", **PLANNED_PATH, label="planned path"))
        handles.append(Line2D([], [], color="gray", linestyle="none", **MARKERS["snapshot"],
                              label="at the labelled times" if shown_at is None else f"at {shown_at}"))
    handles.append(Line2D([], [], linestyle="none", **MARKERS["access_point"], label="access point"))
    return handles


def _merge_close(axis, seen: list[tuple]) -> list[tuple[tuple, list[float]]]:
    """One label for a node's snapshots ``(point, minute, ...)`` that fall on the same spot of the
    view (a loiter circle): the first snapshot of each spot, and the minutes of all."""
    groups: list[tuple[tuple, np.ndarray, list[float]]] = []
    for snapshot in seen:
        pixels = axis.transData.transform(snapshot[0])
        for _, anchor_pixels, minutes in groups:
            if np.hypot(*(pixels - anchor_pixels)) < _SAME_SPOT_PT * axis.figure.dpi / 72:
                minutes.append(snapshot[1])
                break
        else:
            groups.append((snapshot, pixels, [snapshot[1]]))
    return [(first, minutes) for first, _, minutes in groups]


def _beside_path(point: np.ndarray, heading: np.ndarray, access_points) -> tuple[tuple[float, float], ...]:
    """Directions for a time label at ``point`` on a path flown along ``heading`` (top view, equal
    scale), in the order tried: across the path, first on the side away from the nearest access
    point; then the diagonals, then along the path."""
    if not np.hypot(*heading):  # hovering: no side of the path to prefer
        return LABEL_DIRECTIONS
    along = heading / np.hypot(*heading)
    across = np.array([-along[1], along[0]])
    nearest = min(access_points, key=lambda ap: np.hypot(*(ap[:2] - point)), default=None)
    if nearest is not None and np.dot(point - nearest[:2], across) < 0:
        across = -across
    diagonals = [np.sqrt(0.5) * (side * across + forward * along) for side in (1, -1) for forward in (1, -1)]
    return tuple(tuple(direction) for direction in (across, -across, *diagonals, along, -along))
