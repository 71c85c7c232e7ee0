"""Figures of a solution: the paper's Figures 3 and 4, and more.

Plotting reads only a :class:`~aerocomm_cli.solution.Solution` and the
:class:`~aerocomm_cli.problem.Problem` it solved (both restored from a result
file by :func:`aerocomm_cli.hdf5.read_solution`), never solver objects. It uses
matplotlib's object API (no pyplot), so it runs headless. Styling lives in
:data:`STYLE` and the colour helpers below, and nowhere else.

Units on the axes are the ones a reader of the paper expects: minutes, km, km/h,
MB, Mbit/s, kJ.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import StepPatch
from matplotlib.ticker import MaxNLocator

from aerocomm_cli import physics
from aerocomm_cli.drawing import died, start_drawing_process
from aerocomm_cli.figure_layout import LABEL_DIRECTIONS, Label, fit_column, place_labels
from aerocomm_cli.files import FIGURE_FORMATS, atomic_path, figure_files  # noqa: F401 - figure_files re-exported
from aerocomm_cli.problem import Problem
from aerocomm_cli.processes import FORKING
from aerocomm_cli.solution import SENDING_THRESHOLD_REL, LinkTrajectory, Solution, midpoints_m, received_snr
from aerocomm_cli.units import BITS_PER_MB, BITS_PER_MBIT, KMH_PER_MPS, S_PER_MIN

FORMATS = FIGURE_FORMATS

STYLE = {
    "figure.dpi": 110,
    "savefig.dpi": 110,
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.6,
    "axes.spines.top": False,
}
SIZES = {
    "node": (7.5, 7.0), "buffers": (7.5, 3.8), "geometry": (8.5, 8.0), "energy": (6.5, 2.4), "mac": (7.5, 8.0),
    "capacity_region": (7.8, 5.4), "sweep": (8.5, 8.0),
}
"""Figure sizes [inch] by figure; the geometry figure's height is its largest, the energy
figure's its smallest (both grow with what they show)."""
SMALL_FONT = 7.5
"""Font size of annotations and of crowded legends [pt]."""
ENERGY_ROW_INCH = 0.4
"""Height of one node's row in the energy figure [inch]."""
ENERGY_LABEL_HEADROOM = 1.3
"""The energy axis reaches this multiple of the largest total: room for the totals' labels."""
BOUND = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.8}
_LEGEND_HEADROOM = 0.3
"""Fraction of a panel's height added above its data for an in-panel legend."""
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")
LINK_COLORS = ("tab:cyan", "tab:olive", "tab:pink", "tab:brown", "tab:gray", "gold")
"""Per-link curves in a node figure: none of the colours of its power, force, rate and speed."""
TWIN_BANDS = ((0.0, 0.46), (0.56, 1.0))
"""Fractions of a node panel's height (below its legend) for the quantity on the left axis
(power, rate) and for the one on its twin (force, speed), so that neither covers the other."""
TOTAL_UNDER_LINKS = {"linewidth": 3.2, "alpha": 0.45}
"""A node's total power and rate, drawn under its per-link curves."""
BUFFER_CAPACITY_SHOWN = 1.5
"""The buffers figure draws a node's buffer capacity when it is below this multiple of the most data shown."""
REGION_MARKERS = {
    "R(1)": {"marker": "s", "markersize": 12, "markerfacecolor": "none", "markeredgewidth": 1.5, "zorder": 4},
    "R(2)": {"marker": "D", "markersize": 12, "markerfacecolor": "none", "markeredgewidth": 1.5, "zorder": 4},
    "operating point": {"marker": "*", "markersize": 8, "markeredgecolor": "black", "markeredgewidth": 0.5,
                        "zorder": 3},
    "full_power": {"linestyle": ":", "linewidth": 1.2},
}
"""Capacity-region figure: the corners hollow, larger than and over the operating point, which
often sits on one of them; the pentagon at full power dotted."""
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
MAC_NAMED_MOST = 12
"""A multiple-access figure names its transmitters in legends up to this many; beyond, a legend
of 64 would cover the figure, and the title says how many there are."""
GEOMETRY_NAMED_MOST = 12
"""The geometry figure names its nodes (legend, static nodes' ids) and labels each snapshot with
its time up to this many nodes; beyond, 300 labels would hide the paths: the legend counts the
nodes and gives the snapshots' times once."""
PNG_OPTIONS = {"compress_level": 3}
"""How PNGs are compressed: zlib level 3 writes them in about three quarters of the time of
the default (6), about 10 % larger; the pixels are the same."""



def _figure(kind: str, layout: str | None = "constrained") -> Figure:
    return Figure(figsize=SIZES[kind], layout=layout)


def node_color(index: int) -> str:
    return COLORS[index % len(COLORS)]


def figure_makers(solution: Solution, problem: Problem,
                  region_minutes: tuple[float, ...] = ()) -> dict[str, Callable[[], Figure]]:
    """Every figure that applies to ``solution``, by name, as a function that draws it.

    ``region_minutes``: the instants [min] of the capacity-region figures (default: three
    in the first half of the time both transmit).
    """
    figures: dict[str, Callable[[], Figure]] = {}
    for node in solution.nodes:
        figures[f"node_{node.id}"] = lambda node_id=node.id: node_figure(solution, problem, node_id)
    figures["buffers"] = lambda: buffers_figure(solution, problem)
    figures["geometry"] = lambda: geometry_figure(solution, problem)
    figures["energy"] = lambda: energy_figure(solution, problem)
    with_region = capacity_region_receivers(solution)
    for order in _multiple_access(solution):
        figures[f"mac_{order.receiver}"] = lambda receiver=order.receiver: mac_figure(solution, problem, receiver)
        if order.receiver in with_region:
            figures[f"capacity_region_{order.receiver}"] = (
                lambda receiver=order.receiver: capacity_region_figure(solution, problem, receiver,
                                                                       minutes=region_minutes)
            )
    return figures


def draw(make: Callable[[], Figure]) -> Figure:
    """One figure of :func:`figure_makers`, drawn in the project's style."""
    with matplotlib.rc_context(STYLE):
        return make()


def write_figures(solution: Solution, problem: Problem, folder: str | Path, fmt: str = "png",
                  region_minutes: tuple[float, ...] = (), workers: int = 1) -> list[Path]:
    """Write every figure that applies to ``solution`` into ``folder`` (:func:`save_figure`).

    Parameters
    ----------
    solution, problem
        A solution and the problem it solved.
    folder
        Where the figures go, as ``<name>.<fmt>``.
    fmt
        ``png``, ``pdf`` or ``svg`` (:data:`FORMATS`).
    region_minutes
        The instants of the capacity-region figures [min], as in :func:`figure_makers`.
    workers
        Figures drawn at once: above 1, by processes forked from this one (matplotlib is loaded
        already), a figure per task, as drawing is most of what a short ``solve`` does. They die
        with this process, and at Ctrl-C. Where this process cannot fork (not Linux), or no pool
        of processes can be made, they are drawn here one after the other. Forking a process that
        runs threads (Jupyter, Dask) can deadlock the child: there, keep 1.

    Returns
    -------
    The paths written, in the order of :func:`figure_makers`.

    Raises
    ------
    OutputError
        If a figure cannot be written, or a drawing process dies.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    makers = figure_makers(solution, problem, region_minutes)
    targets = {name: Path(folder) / f"{name}.{fmt}" for name in makers}
    workers = min(workers, len(makers))
    pool = None
    if workers > 1 and FORKING:
        try:
            pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                       initializer=start_drawing_process, initargs=(os.getpid(),))
        except OSError:  # no semaphores for its queues (a container without /dev/shm)
            pass
    if pool is None:
        return [save_figure(make, targets[name]) for name, make in makers.items()]
    try:
        tasks = [pool.submit(_write_figure, solution, problem, region_minutes, name, target)
                 for name, target in targets.items()]
        return [task.result() for task in tasks]
    except BrokenProcessPool:
        raise died(folder) from None
    finally:  # after an error (or Ctrl-C), the figures not begun are not drawn
        pool.shutdown(cancel_futures=True)


def _write_figure(solution: Solution, problem: Problem, region_minutes: tuple[float, ...], name: str,
                  target: Path) -> Path:
    """One task of :func:`write_figures`: the figure ``name`` written to ``target``."""
    return save_figure(figure_makers(solution, problem, region_minutes)[name], target)


def _multiple_access(solution: Solution) -> list:
    """The decoding orders of receivers where two or more transmitters ever send."""
    return [order for order in solution.decoding if np.sum(np.any(np.isfinite(order.rank), axis=0)) >= 2]


def capacity_region_receivers(solution: Solution) -> list[str]:
    """Receivers with a capacity-region figure: exactly two transmitters, both sending at times."""
    return [order.receiver for order in _multiple_access(solution) if len(order.transmitters) == 2]


def _minutes(solution: Solution) -> np.ndarray:
    return solution.time_s / S_PER_MIN


def _outgoing(solution: Solution, node_id: str) -> list[LinkTrajectory]:
    return [link for link in solution.links if link.source == node_id]


def _incoming(solution: Solution, node_id: str) -> list[LinkTrajectory]:
    return [link for link in solution.links if link.receiver == node_id]


def _carries_data(problem: Problem, link: LinkTrajectory) -> bool:
    """True if the link ever sends (the threshold of the SIC order: solvers leave a few bit/s on idle links)."""
    return bool(np.any(link.rate_bps > SENDING_THRESHOLD_REL * problem.bandwidth_Hz))


def _link_style(index: int, received: bool = False) -> dict:
    """Line style of one link's curve in a node figure: its own colour; dash-dotted if received."""
    return {"color": LINK_COLORS[index % len(LINK_COLORS)], "linewidth": 1.1, "linestyle": "-." if received else "-"}


def _stairs(axis, values: np.ndarray, edges: np.ndarray, **style) -> StepPatch:
    """``axis.stairs(values, edges, baseline=None, **style)``: ``values`` (n,) held between
    ``edges`` (n + 1,), both in the units of the axes, without the data limits that ``stairs``
    computes segment by segment (50 ms for 2000 steps); they are the box of the edges and values."""
    patch = axis.add_artist(StepPatch(values, edges, baseline=None, fill=False, **style))
    axis.update_datalim([(edges[0], np.min(values)), (edges[-1], np.max(values))])
    axis.autoscale_view()
    return patch


def node_figure(solution: Solution, problem: Problem, node_id: str) -> Figure:
    """The paper's Fig. 3 for one node: (a) power and thrust, (b) rate and speed, bounds dashed.

    A node with several outgoing links (a relay, a node that reaches two access points) also
    shows each link's power and rate, and a node with incoming links the rate it receives on
    each; links that never carry data are counted in the legend, not drawn. A static node has
    no propulsion force or speed to show.
    """
    node = solution.node(node_id)
    spec = problem.node(node_id)
    minutes = _minutes(solution)
    every_outgoing, every_incoming = _outgoing(solution, node_id), _incoming(solution, node_id)
    per_link = len(every_outgoing) > 1
    outgoing = [link for link in every_outgoing if _carries_data(problem, link)] if per_link else every_outgoing
    incoming = [link for link in every_incoming if _carries_data(problem, link)]
    figure = _figure("node", layout=None)
    top, bottom = figure.subplots(2, 1, sharex=True)
    total = TOTAL_UNDER_LINKS if per_link else {}
    _stairs(top, node.power_W, minutes, color="tab:blue", **total,
            label="transmit power (all links)" if per_link else "transmit power")
    for index, link in enumerate(outgoing if per_link else ()):
        _stairs(top, link.power_W, minutes, **_link_style(index), label=link.name)
    top.axhline(spec.max_power_W, color="tab:blue", **BOUND, label="max power (all links)" if per_link else "max power")
    top.set_ylabel("transmit power [W]", color="tab:blue")
    top.set_ylim(0, spec.max_power_W * 1.05)
    force_axis = None
    if not spec.static:
        force_axis = top.twinx()
        _stairs(force_axis, node.thrust_N, minutes, color="tab:red", label="propulsion force")
        bounds = [bound for bound in (spec.thrust_min_N, spec.thrust_max_N) if np.isfinite(bound)]
        for index, bound in enumerate(bounds):
            force_axis.axhline(bound, color="tab:red", **{**BOUND, "linestyle": ":"},
                               label="thrust bounds" if index == 0 else None)
        force_axis.set_ylabel("propulsion force [N]", color="tab:red")
        _share_height(top, force_axis)
    what = " per link" if per_link else ""
    top.set_title(f"(a) {node_id}: transmit power{what}" + ("" if spec.static else " and propulsion force"))
    _merged_legend(top, force_axis)

    single = f" ({outgoing[0].name})" if len(every_outgoing) == 1 else ""
    _stairs(bottom, node.rate_bps / BITS_PER_MBIT, minutes, color="tab:green", **total,
            label="data rate (all links)" if per_link else f"data rate{single}")
    for index, link in enumerate(outgoing if per_link else ()):
        _stairs(bottom, link.rate_bps / BITS_PER_MBIT, minutes, **_link_style(index), label=link.name)
    first = len(outgoing) if per_link else 0
    for index, link in enumerate(incoming, start=first):
        _stairs(bottom, link.rate_bps / BITS_PER_MBIT, minutes, **_link_style(index, received=True),
                label=f"{link.name} (received)")
    idle = len(every_outgoing) - len(outgoing) if per_link else 0
    idle += len(every_incoming) - len(incoming)
    if idle:
        bottom.plot([], [], linestyle="none", label=f"{idle} idle link{'s' if idle > 1 else ''} not drawn")
    bottom.set_ylabel("data rate [Mbit/s]", color="tab:green")
    bottom.set_xlabel("time [min]")
    bottom.set_ylim(bottom=0)
    speed_axis = None
    if not spec.static:
        speed_axis = bottom.twinx()
        _stairs(speed_axis, node.speed_mps[1:] * KMH_PER_MPS, minutes, color="tab:purple",
                label="speed (fixed)" if spec.fixed_speed else "speed")
        if not spec.fixed_speed:
            speed_axis.axhline(spec.speed_min_mps * KMH_PER_MPS, color="tab:purple", **BOUND, label="speed bounds")
            speed_axis.axhline(spec.speed_max_mps * KMH_PER_MPS, color="tab:purple", **BOUND)
        speed_axis.set_ylabel("speed [km/h]", color="tab:purple")
        _share_height(bottom, speed_axis)
    what = " per link" if per_link or incoming else ""
    bottom.set_title(f"(b) {node_id}: data rate{what}" + ("" if spec.static else " and speed"))
    _merged_legend(bottom, speed_axis)
    kind = "static node, " if spec.static else ""
    heading = figure.suptitle(f"{solution.scenario}: {node_id} ({kind}{solution.method}, "
                              f"{'certified global' if solution.certified_global else 'local'} optimum)")
    fit_column(figure, [top, bottom], [force_axis, speed_axis], heading)
    return figure


def _share_height(axis, twin) -> None:
    """Give ``axis`` (from zero up) and its ``twin`` each a band of the height, :data:`TWIN_BANDS`,
    with ticks and spine over the band alone: no curve or bound of one lies on the other's.

    A quantity that does not change (the force at a fixed speed) sits in the middle of its band,
    with its value as the one tick.
    """
    for each, band, side in ((axis, TWIN_BANDS[0], "left"), (twin, TWIN_BANDS[1], "right")):
        low, high = each.dataLim.intervaly
        low = min(low, 0.0) if each is axis else low
        if high - low > 1e-9 * max(abs(high), 1.0):
            tolerance = 1e-9 * (high - low)  # data limits carry rounding: 100.00000000000003 for 100 W
            ticks = MaxNLocator(nbins=4).tick_values(low + tolerance, high - tolerance)
            ticks = ticks[(ticks >= low - tolerance) & (ticks <= high + tolerance)]
        else:
            ticks, margin = [high], 0.1 * max(abs(high), 1.0)
            low, high = high - margin, high + margin
        scale = (high - low) / (band[1] - band[0])
        each.set_ylim(low - band[0] * scale, high + (1.0 - band[1]) * scale)
        each.set_yticks(ticks)
        each.spines[side].set_bounds(low, high)
    axis.spines["right"].set_visible(False)
    twin.spines["left"].set_visible(False)


def _merged_legend(axis, twin=None, columns: int = 3) -> None:
    """One legend for an axis and its twin, in a band of headroom above the data, so it covers none."""
    handles, labels = axis.get_legend_handles_labels()
    if twin is not None:
        more_handles, more_labels = twin.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    rows = -(-len(labels) // columns)
    headroom = _LEGEND_HEADROOM * max(1.0, rows / 2)  # two rows fit in the basic headroom
    for each in (axis,) if twin is None else (axis, twin):
        low, high = each.get_ylim()
        each.set_ylim(low, high + headroom * (high - low))
    axis.legend(handles, labels, loc="upper center", ncols=columns, framealpha=0.9)


def _legend_outside(axis, **options) -> None:
    """A legend to the right of the axes: it never covers data."""
    axis.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **options)


def buffers_figure(solution: Solution, problem: Problem) -> Figure:
    """Data held by every node over time, relays included (``NodeTrajectory.buffer_bits``); for a
    node that receives on some link also what it has received (dotted), and a buffer capacity
    that the data comes near (dashed)."""
    figure = _figure("buffers", layout=None)
    axis = figure.subplots()
    minutes = _minutes(solution)
    dt = np.diff(solution.time_s)
    received, senders = {}, {}
    for node in solution.nodes:
        incoming = [link for link in _incoming(solution, node.id) if _carries_data(problem, link)]
        if incoming:
            received[node.id] = np.concatenate(([0.0], np.cumsum(np.sum([link.rate_bps for link in incoming], axis=0)
                                                                 * dt)))
            senders[node.id] = [link.source for link in incoming]
    peak_bits = max(max(float(np.max(node.buffer_bits)) for node in solution.nodes),
                    max((float(received_bits[-1]) for received_bits in received.values()), default=0.0))
    for index, node in enumerate(solution.nodes):
        color = node_color(index)
        axis.plot(minutes, node.buffer_bits / BITS_PER_MB, color=color, label=f"{node.id}: in buffer")
        if node.id in received:
            origin = ", ".join(senders[node.id]) if len(senders[node.id]) <= 3 else "other nodes"
            axis.plot(minutes, received[node.id] / BITS_PER_MB, color=color, linestyle=":",
                      label=f"{node.id}: received from {origin}")
        capacity = problem.node(node.id).buffer_bits
        if capacity <= BUFFER_CAPACITY_SHOWN * peak_bits:
            axis.axhline(capacity / BITS_PER_MB, color=color, **BOUND, label=f"{node.id}: buffer capacity")
    axis.set_xlabel("time [min]")
    axis.set_ylabel("data [MB]")
    axis.set_title(f"{solution.scenario}: buffers")
    axis.set_ylim(bottom=0)
    _legend_outside(axis)
    fit_column(figure, [axis], legend_outside=True)
    return figure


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
    _legend_outside(top, handles=_geometry_legend(solution, static, shown_at), fontsize=SMALL_FONT)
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


def energy_figure(solution: Solution, problem: Problem) -> Figure:
    """Energy per node: transmit, drag work and kinetic energy change, as stacked horizontal bars
    [kJ], one row a node (the figure grows with their number), its total at the end of its bar."""
    width, height = SIZES["energy"]
    figure = Figure(figsize=(width, max(height, ENERGY_ROW_INCH * (len(solution.nodes) + 4))))
    axis = figure.subplots()
    ids = [node.id for node in solution.nodes]
    transmit = np.array([node.transmit_J for node in solution.nodes]) / 1e3
    kinetic = np.array([
        (physics.kinetic_energy_J(problem.node(node.id).mass_kg, node.speed_mps[-1])
         - physics.kinetic_energy_J(problem.node(node.id).mass_kg, node.speed_mps[0])) / 1e3
        for node in solution.nodes
    ])
    drag = np.array([node.propulsion_J for node in solution.nodes]) / 1e3 - kinetic
    axis.barh(ids, transmit, color="tab:blue", label="transmit")
    axis.barh(ids, drag, left=transmit, color="tab:red", label="propulsion: drag work")
    axis.barh(ids, kinetic, left=transmit + drag, color="tab:orange", label="propulsion: kinetic energy change")
    totals = transmit + drag + kinetic
    for row, total in enumerate(totals):
        axis.annotate(f"{total:.1f} kJ", (total, row), textcoords="offset points", xytext=(3, 0), va="center")
    axis.set_xlim(right=float(np.max(totals)) * ENERGY_LABEL_HEADROOM)
    axis.invert_yaxis()  # the first node on top
    axis.set_axisbelow(True)
    axis.set_xlabel("energy [kJ]")
    axis.set_title(f"{solution.scenario}: energy per node (total {solution.total_J / 1e3:.1f} kJ)")
    _legend_outside(axis)
    fit_column(figure, [axis], legend_outside=True)
    return figure


def mac_figure(solution: Solution, problem: Problem, receiver: str) -> Figure:
    """The paper's Fig. 4: powers and rates of every transmitter to one receiver, and the SIC priority."""
    (order,) = [order for order in solution.decoding if order.receiver == receiver]
    links = [link for link in solution.links if link.receiver == receiver]
    minutes = _minutes(solution)
    rows = 3
    figure = _figure("mac")
    power_axis, rate_axis, order_axis = figure.subplots(rows, 1, sharex=True)
    for index, link in enumerate(links):
        color = node_color([node.id for node in solution.nodes].index(link.source))
        _stairs(power_axis, link.power_W, minutes, color=color, label=f"{link.source}")
        _stairs(rate_axis, link.rate_bps / BITS_PER_MBIT, minutes, color=color, label=f"{link.source}")
    power_axis.axhline(max(problem.node(link.source).max_power_W for link in links), color="gray", **BOUND,
                       label="max power")
    named = len(links) <= MAC_NAMED_MOST
    crowd = "" if named else f", {len(links)} transmitters, colours by node"
    power_axis.set_ylabel("transmit power [W]")
    power_axis.set_title(f"(a) transmit powers to {receiver}{crowd}")
    _legend_outside(power_axis, **({} if named else {"handles": power_axis.get_lines()[-1:]}))
    rate_axis.set_ylabel("data rate [Mbit/s]")
    rate_axis.set_title(f"(b) data rates to {receiver}{crowd}")
    if named:
        _legend_outside(rate_axis)
    if order.rho is not None:
        order_axis.plot(minutes[:-1], order.rho, marker=".", markersize=3, linestyle="none", color="black")
        order_axis.set_ylim(-0.05, 1.05)
        order_axis.set_ylabel("SIC priority rho")
        first, second = order.transmitters
        order_axis.set_title(f"(c) rho(t): 1 = {first} decoded last, 0 = {second} decoded last "
                             "(shown where both transmit)")
    else:
        for index, source in enumerate(order.transmitters):
            order_axis.plot(minutes[:-1], order.rank[:, index], marker=".", markersize=3, linestyle="none",
                            label=source)
        order_axis.set_ylabel("decoding rank")
        order_axis.set_title("(c) SIC decoding order: 0 = decoded first (most interference)")
        if named:
            order_axis.set_yticks(range(len(order.transmitters)))
            _legend_outside(order_axis)
        else:
            order_axis.yaxis.set_major_locator(MaxNLocator(integer=True))
    order_axis.set_xlabel("time [min]")
    figure.suptitle(f"{solution.scenario}: multiple-access channel at {receiver}")
    return figure


def capacity_region_figure(solution: Solution, problem: Problem, receiver: str, instants: int = 3,
                           minutes: tuple[float, ...] = ()) -> Figure:
    """The paper's Fig. 2 at a few instants: the pentagon at the planned powers, its corners R(1),
    R(2) and the operating point, and (dotted) the pentagon at both transmitters' full power.

    The planned pentagon is a segment when a transmitter is silent (early on, before a node
    comes near enough to send); the full-power one still shows what the channel allows then.
    The corners are hollow and drawn over the operating point, which often sits on one of them.

    ``minutes``: the instants to draw [min]; by default ``instants`` of them in the first half
    of the time both transmitters send.
    """
    incoming, snr = received_snr(problem, solution, receiver)
    first, second = (link.source for link in incoming)
    along = midpoints_m(solution)
    full_power_snr = np.array([
        problem.link_gain(link.source, receiver, along[link.source], along.get(receiver, 0.0))
        * problem.node(link.source).max_power_W / problem.noise_power_W
        for link in incoming
    ])
    rates = np.array([link.rate_bps for link in incoming]) / BITS_PER_MBIT
    both = np.flatnonzero((rates[0] > 1e-3) & (rates[1] > 1e-3))
    # Instants in the first half of the shared window: a path symmetric about the AP mirrors
    # the second half, and mirrored pentagons would hide each other.
    quantiles = np.linspace(0.1, 0.5, instants)
    chosen = np.unique(both[np.round(quantiles * (len(both) - 1)).astype(int)]) if both.size else np.array([], int)
    if minutes:
        chosen = np.clip(np.searchsorted(solution.time_s, np.asarray(minutes) * S_PER_MIN, side="right") - 1,
                         0, rates.shape[1] - 1)
    figure = _figure("capacity_region")
    axis = figure.subplots()
    bandwidth = problem.bandwidth_Hz / BITS_PER_MBIT
    drawn = [np.zeros((1, 2))]
    for index, k in enumerate(chosen):
        color = COLORS[index % len(COLORS)]
        minute = solution.time_s[k] / S_PER_MIN
        planned, corner_1, corner_2 = _pentagon(bandwidth, snr[:, k])
        full_power, _, _ = _pentagon(bandwidth, full_power_snr[:, k])
        axis.plot(*full_power.T, color=color, **REGION_MARKERS["full_power"])
        axis.plot(*planned.T, color=color, label=f"t = {minute:.1f} min")
        axis.plot(*corner_1, color=color, linestyle="none", **REGION_MARKERS["R(1)"])
        axis.plot(*corner_2, color=color, linestyle="none", **REGION_MARKERS["R(2)"])
        axis.plot(rates[0, k], rates[1, k], color=color, linestyle="none", **REGION_MARKERS["operating point"])
        drawn += [planned, full_power]
    axis.plot([], [], color="gray", **REGION_MARKERS["full_power"], label="at full power")
    axis.plot([], [], linestyle="none", color="gray", **REGION_MARKERS["R(1)"], label=f"R(1): {first} decoded last")
    axis.plot([], [], linestyle="none", color="gray", **REGION_MARKERS["R(2)"], label=f"R(2): {second} decoded last")
    axis.plot([], [], linestyle="none", color="gray", **REGION_MARKERS["operating point"], label="operating point")
    axis.set_xlabel(f"rate of {first} [Mbit/s]")
    axis.set_ylabel(f"rate of {second} [Mbit/s]")
    axis.set_title(f"{solution.scenario}: capacity region at {receiver}")
    _legend_outside(axis)
    # From a small margin below zero (the region's edges along the axes stay clear of them) to
    # the largest rate drawn; a silent transmitter's axis takes the other's range.
    highest = np.max(np.vstack(drawn), axis=0)
    highest = np.where(highest > 0, highest, np.max(highest) or 1.0)
    axis.set_xlim(-0.02 * highest[0], 1.05 * highest[0])
    axis.set_ylim(-0.02 * highest[1], 1.05 * highest[1])
    return figure


def _pentagon(bandwidth: float, snr: np.ndarray) -> tuple[np.ndarray, tuple[float, float], tuple[float, float]]:
    """The two-user capacity region [Mbit/s] at received SNRs ``snr`` (2,) and ``bandwidth``
    [MHz]: its closed outline and its corners R(1) (the first decoded last) and R(2) (the second
    decoded last)."""
    alone_1, alone_2 = bandwidth * np.log2(1 + snr)
    total = bandwidth * np.log2(1 + np.sum(snr))
    corner_1 = (alone_1, total - alone_1)
    corner_2 = (total - alone_2, alone_2)
    return np.array([(0, 0), (alone_1, 0), corner_1, corner_2, (0, alone_2), (0, 0)]), corner_1, corner_2


def save_figure(make: Callable[[], Figure], target: str | Path) -> Path:
    """Draw a figure in the project's style and write it to ``target`` (its suffix the format), atomically.

    A PNG is drawn once, which lays the figure out (``savefig`` lays it out in a draw of its
    own first), and compressed with :data:`PNG_OPTIONS`. Its layout (constrained, or by hand,
    :func:`fit_column`) already fits everything in it: no ``bbox_inches="tight"``, which
    measures the figure in one more draw.
    """
    fmt = Path(target).suffix.lstrip(".") or "png"
    with matplotlib.rc_context(STYLE):
        figure = make()
        with atomic_path(target) as temporary:
            if fmt == "png":
                # The canvas that laid the figure out, if any: its renderer holds the texts measured.
                canvas = figure.canvas if isinstance(figure.canvas, FigureCanvasAgg) else FigureCanvasAgg(figure)
                canvas.print_png(temporary, pil_kwargs=PNG_OPTIONS)
            else:
                figure.savefig(temporary, format=fmt)
    return Path(target)
