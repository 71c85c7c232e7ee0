"""Figures of a solution: the paper's Figures 3 and 4, and more.

Plotting reads only a :class:`~aerocomm_cli.solution.Solution` and the
:class:`~aerocomm_cli.problem.Problem` it solved (both restored from a result
file by :func:`aerocomm_cli.hdf5.read_solution`), never solver objects. It uses
matplotlib's object API (no pyplot), so it runs headless. Styling lives in
:data:`STYLE` and the colour helpers below, and nowhere else.

Units on the axes are the ones a reader of the paper expects: minutes, km/h,
MB, Mbit/s, kJ.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from aerocomm_cli import physics
from aerocomm_cli.files import atomic_path
from aerocomm_cli.problem import ACCESS_POINT, Problem
from aerocomm_cli.solution import Solution, received_snr
from aerocomm_cli.units import BITS_PER_MB, BITS_PER_MBIT, KMH_PER_MPS, S_PER_MIN

FORMATS = ("png", "pdf", "svg")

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
    "node": (7.5, 6.2), "buffers": (7.5, 3.8), "geometry": (8.5, 7.0), "energy": (6.5, 3.8), "mac": (7.5, 8.0),
    "capacity_region": (7.8, 5.4), "sweep": (8.5, 8.0),
}
"""Figure sizes [inch] by figure."""
SMALL_FONT = 7.5
"""Font size of annotations and of crowded legends [pt]."""
BOUND = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.8}
_LEGEND_HEADROOM = 0.3
"""Fraction of a panel's height added above its data for an in-panel legend."""
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")



_FIGURE_NAMES = re.compile(r"(node_.+|buffers|geometry|energy|mac_.+|capacity_region_.+)\.(png|pdf|svg)")


def figure_files(folder: str | Path) -> list[Path]:
    """The figures :func:`write_figures` may have written into ``folder`` (by their names)."""
    folder = Path(folder)
    return sorted(path for path in folder.glob("*") if _FIGURE_NAMES.fullmatch(path.name)) if folder.is_dir() else []


def _figure(kind: str) -> Figure:
    return Figure(figsize=SIZES[kind], layout="constrained")


def node_color(index: int) -> str:
    return COLORS[index % len(COLORS)]


def write_figures(solution: Solution, problem: Problem, folder: str | Path, fmt: str = "png",
                  region_minutes: tuple[float, ...] = ()) -> list[Path]:
    """Write every figure that applies to ``solution`` into ``folder``; returns the paths.

    ``region_minutes``: the instants [min] of the capacity-region figures (default: three
    in the first half of the time both transmit). Each file is written atomically.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    folder = Path(folder)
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
    written = []
    with matplotlib.rc_context(STYLE):
        for name, make in figures.items():
            figure = make()
            target = folder / f"{name}.{fmt}"
            with atomic_path(target) as temporary:
                figure.savefig(temporary, format=fmt, bbox_inches="tight")
            written.append(target)
    return written


def _multiple_access(solution: Solution) -> list:
    """The decoding orders of receivers where two or more transmitters ever send."""
    return [order for order in solution.decoding if np.sum(np.any(np.isfinite(order.rank), axis=0)) >= 2]


def capacity_region_receivers(solution: Solution) -> list[str]:
    """Receivers with a capacity-region figure: exactly two transmitters, both sending at times."""
    return [order.receiver for order in _multiple_access(solution) if len(order.transmitters) == 2]


def _minutes(solution: Solution) -> np.ndarray:
    return solution.time_s / S_PER_MIN


def node_figure(solution: Solution, problem: Problem, node_id: str) -> Figure:
    """The paper's Fig. 3 for one node: (a) power and thrust, (b) rate and speed, bounds dashed."""
    node = solution.node(node_id)
    spec = problem.node(node_id)
    minutes = _minutes(solution)
    figure = _figure("node")
    top, bottom = figure.subplots(2, 1, sharex=True)
    force_axis = top.twinx()
    top.stairs(node.power_W, minutes, baseline=None, color="tab:blue", label="transmit power")
    top.axhline(spec.max_power_W, color="tab:blue", **BOUND, label="max power")
    force_axis.stairs(node.thrust_N, minutes, baseline=None, color="tab:red", label="propulsion force")
    bounds = [bound for bound in (spec.thrust_min_N, spec.thrust_max_N) if np.isfinite(bound)]
    for index, bound in enumerate(bounds):
        force_axis.axhline(bound, color="tab:red", **{**BOUND, "linestyle": ":"},
                           label="thrust bounds" if index == 0 else None)
    top.set_ylabel("transmit power [W]", color="tab:blue")
    force_axis.set_ylabel("propulsion force [N]", color="tab:red")
    top.set_title(f"(a) {node_id}: transmit power and propulsion force")
    top.set_ylim(0, spec.max_power_W * 1.05)
    force_axis.set_ylim(bottom=min(0.0, *force_axis.get_ylim()))
    _merged_legend(top, force_axis)

    speed_axis = bottom.twinx()
    bottom.stairs(node.rate_bps / BITS_PER_MBIT, minutes, baseline=None, color="tab:green", label="data rate (all links)")
    speed_axis.stairs(node.speed_mps[1:] * KMH_PER_MPS, minutes, baseline=None, color="tab:purple", label="speed")
    speed_axis.axhline(spec.speed_min_mps * KMH_PER_MPS, color="tab:purple", **BOUND, label="speed bounds")
    speed_axis.axhline(spec.speed_max_mps * KMH_PER_MPS, color="tab:purple", **BOUND)
    bottom.set_ylabel("data rate [Mbit/s]", color="tab:green")
    speed_axis.set_ylabel("speed [km/h]", color="tab:purple")
    bottom.set_xlabel("time [min]")
    bottom.set_title(f"(b) {node_id}: data rate and speed")
    bottom.set_ylim(bottom=0)
    speed_axis.set_ylim(0, spec.speed_max_mps * KMH_PER_MPS * 1.05)
    _merged_legend(bottom, speed_axis)
    figure.suptitle(f"{solution.scenario}: {node_id} ({solution.method}, "
                    f"{'certified global' if solution.certified_global else 'local'} optimum)")
    return figure


def _merged_legend(axis, twin) -> None:
    """One legend for an axis and its twin, in a band of headroom above the data, so it covers none."""
    handles, labels = axis.get_legend_handles_labels()
    more_handles, more_labels = twin.get_legend_handles_labels()
    for each in (axis, twin):
        low, high = each.get_ylim()
        each.set_ylim(low, high + _LEGEND_HEADROOM * (high - low))
    axis.legend(handles + more_handles, labels + more_labels, loc="upper center", ncols=3, framealpha=0.9)


def _legend_outside(axis, **options) -> None:
    """A legend to the right of the axes: it never covers data."""
    axis.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **options)


def buffers_figure(solution: Solution, problem: Problem) -> Figure:
    """Data held by every node over time; with relaying, what each has received from others."""
    figure = _figure("buffers")
    axis = figure.subplots()
    minutes = _minutes(solution)
    dt = np.diff(solution.time_s)
    for index, node in enumerate(solution.nodes):
        color = node_color(index)
        axis.plot(minutes, node.buffer_bits / BITS_PER_MB, color=color, label=f"{node.id}: in buffer")
        incoming = [link.rate_bps for link in solution.links if link.receiver == node.id]
        if incoming and node.relayed_bits > 1e-6 * max(node.data_bits, 1.0):
            received = np.concatenate(([0.0], np.cumsum(np.sum(incoming, axis=0) * dt)))
            axis.plot(minutes, received / BITS_PER_MB, color=color, linestyle=":", label=f"{node.id}: received from others")
    axis.set_xlabel("time [min]")
    axis.set_ylabel("data [MB]")
    axis.set_title(f"{solution.scenario}: buffers")
    axis.set_ylim(bottom=0)
    _legend_outside(axis)
    return figure


def geometry_figure(solution: Solution, problem: Problem, snapshots: int = 5) -> Figure:
    """Top and side views: paths, the AP, node positions at a few times, links as arrows coloured by rate.

    The side view (along-track position against altitude) shows the links of nodes whose
    path passes over the AP, which the top view draws on the path itself.
    """
    figure = _figure("geometry")
    top, side = figure.subplots(2, 1, sharex=True)
    ap_along, ap_lateral, ap_altitude = (value / 1e3 for value in problem.access_point_m)
    intervals = len(solution.time_s) - 1
    instants = np.unique(np.linspace(0, intervals - 1, snapshots).round().astype(int))
    peak_bps = max(float(np.max(link.rate_bps)) for link in solution.links) or 1.0
    colormap = matplotlib.colormaps["viridis"]
    midpoint = {node.id: 0.5 * (node.position_m[1:] + node.position_m[:-1]) / 1e3 for node in solution.nodes}
    for axis, height_of, ap_height in ((top, lambda spec: spec.lateral_m / 1e3, ap_lateral),
                                       (side, lambda spec: spec.altitude_m / 1e3, ap_altitude)):
        axis.plot(ap_along, ap_height, marker="^", markersize=11, color="black", linestyle="none",
                  label="access point")
        for index, node in enumerate(solution.nodes):
            height = height_of(problem.node(node.id))
            axis.plot(node.position_m / 1e3, np.full_like(node.position_m, height), color=node_color(index),
                      label=f"{node.id} path")
            axis.annotate("", xy=(node.position_m[-1] / 1e3, height), xytext=(node.position_m[-2] / 1e3, height),
                          arrowprops={"arrowstyle": "-|>", "color": node_color(index)})
        for k in instants:
            for link in solution.links:
                if link.rate_bps[k] <= 1e-3 * peak_bps:
                    continue
                start = (midpoint[link.source][k], height_of(problem.node(link.source)))
                end = (ap_along, ap_height) if link.receiver == ACCESS_POINT else (
                    midpoint[link.receiver][k], height_of(problem.node(link.receiver)))
                axis.annotate("", xy=end, xytext=start, arrowprops={
                    "arrowstyle": "-|>", "color": colormap(link.rate_bps[k] / peak_bps), "linewidth": 1.2,
                    "shrinkA": 0, "shrinkB": 5})
            for index, node in enumerate(solution.nodes):
                where = (midpoint[node.id][k], height_of(problem.node(node.id)))
                axis.plot(*where, marker="o", color=node_color(index), linestyle="none")
                if axis is top:
                    axis.annotate(f"{solution.time_s[k] / S_PER_MIN:.0f} min", where, textcoords="offset points",
                                  xytext=(0, 6), ha="center", fontsize=SMALL_FONT)
        _legend_outside(axis, fontsize=SMALL_FONT)
    scale = matplotlib.cm.ScalarMappable(norm=matplotlib.colors.Normalize(0, peak_bps / BITS_PER_MBIT), cmap=colormap)
    figure.colorbar(scale, ax=[top, side], label="link rate [Mbit/s]", location="bottom", shrink=0.6)
    top.set_ylabel("lateral offset [km]")
    top.set_title(f"(a) top view, links at {len(instants)} instants")
    side.set_ylabel("altitude [km]")
    side.set_xlabel("along-track position [km]")
    side.set_title("(b) side view")
    side.set_ylim(bottom=min(0.0, ap_altitude) - 0.05)
    figure.suptitle(f"{solution.scenario}: geometry")
    return figure


def energy_figure(solution: Solution, problem: Problem) -> Figure:
    """Energy per node: transmit, drag work and kinetic energy change, as stacked bars [kJ]."""
    figure = _figure("energy")
    axis = figure.subplots()
    ids = [node.id for node in solution.nodes]
    transmit = np.array([node.transmit_J for node in solution.nodes]) / 1e3
    kinetic = np.array([
        (physics.kinetic_energy_J(problem.node(node.id).mass_kg, node.speed_mps[-1])
         - physics.kinetic_energy_J(problem.node(node.id).mass_kg, node.speed_mps[0])) / 1e3
        for node in solution.nodes
    ])
    drag = np.array([node.propulsion_J for node in solution.nodes]) / 1e3 - kinetic
    axis.bar(ids, transmit, color="tab:blue", label="transmit")
    axis.bar(ids, drag, bottom=transmit, color="tab:red", label="propulsion: drag work")
    axis.bar(ids, kinetic, bottom=transmit + drag, color="tab:orange", label="propulsion: kinetic energy change")
    totals = transmit + drag + kinetic
    for x, total in enumerate(totals):
        axis.annotate(f"{total:.2f} kJ", (x, total), textcoords="offset points", xytext=(0, 3), ha="center")
    axis.set_ylim(top=float(np.max(totals)) * 1.15)
    axis.set_axisbelow(True)
    axis.set_ylabel("energy [kJ]")
    axis.set_title(f"{solution.scenario}: energy per node (total {solution.total_J / 1e3:.2f} kJ)")
    _legend_outside(axis)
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
        power_axis.stairs(link.power_W, minutes, baseline=None, color=color, label=f"{link.source}")
        rate_axis.stairs(link.rate_bps / BITS_PER_MBIT, minutes, baseline=None, color=color, label=f"{link.source}")
    power_axis.axhline(max(problem.node(link.source).max_power_W for link in links), color="gray", **BOUND,
                       label="max power")
    power_axis.set_ylabel("transmit power [W]")
    power_axis.set_title(f"(a) transmit powers to {receiver}")
    _legend_outside(power_axis)
    rate_axis.set_ylabel("data rate [Mbit/s]")
    rate_axis.set_title(f"(b) data rates to {receiver}")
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
        order_axis.set_yticks(range(len(order.transmitters)))
        order_axis.set_title("(c) SIC decoding order: 0 = decoded first (most interference)")
        _legend_outside(order_axis)
    order_axis.set_xlabel("time [min]")
    figure.suptitle(f"{solution.scenario}: multiple-access channel at {receiver}")
    return figure


def capacity_region_figure(solution: Solution, problem: Problem, receiver: str, instants: int = 3,
                           minutes: tuple[float, ...] = ()) -> Figure:
    """The paper's Fig. 2 at a few instants: the pentagon, its corners R(1), R(2), the operating point.

    ``minutes``: the instants to draw [min]; by default ``instants`` of them in the first half
    of the time both transmitters send.
    """
    incoming, snr = received_snr(problem, solution, receiver)
    first, second = (link.source for link in incoming)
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
    for index, k in enumerate(chosen):
        color = COLORS[index % len(COLORS)]
        x1, x2 = snr[0, k], snr[1, k]
        alone_1, alone_2 = bandwidth * np.log2(1 + x1), bandwidth * np.log2(1 + x2)
        total = bandwidth * np.log2(1 + x1 + x2)
        corner_1 = (alone_1, total - alone_1)  # R(1): first decoded last
        corner_2 = (total - alone_2, alone_2)  # R(2): second decoded last
        outline = np.array([(0, 0), (alone_1, 0), corner_1, corner_2, (0, alone_2), (0, 0)])
        minute = solution.time_s[k] / S_PER_MIN
        axis.plot(outline[:, 0], outline[:, 1], color=color, label=f"t = {minute:.1f} min")
        axis.plot(*corner_1, marker="s", color=color, linestyle="none")
        axis.plot(*corner_2, marker="D", color=color, linestyle="none")
        axis.plot(rates[0, k], rates[1, k], marker="*", markersize=12, color=color, linestyle="none",
                  markeredgecolor="black")
    axis.plot([], [], marker="s", linestyle="none", color="gray", label=f"R(1): {first} decoded last")
    axis.plot([], [], marker="D", linestyle="none", color="gray", label=f"R(2): {second} decoded last")
    axis.plot([], [], marker="*", markersize=10, linestyle="none", color="gray", markeredgecolor="black",
              label="operating point")
    axis.set_xlabel(f"rate of {first} [Mbit/s]")
    axis.set_ylabel(f"rate of {second} [Mbit/s]")
    axis.set_title(f"{solution.scenario}: capacity region at {receiver}")
    _legend_outside(axis)
    # A small margin below zero, so the region's edges along the axes are not hidden by them.
    axis.set_xlim(left=-0.02 * axis.get_xlim()[1])
    axis.set_ylim(bottom=-0.02 * axis.get_ylim()[1])
    return figure


def write_sweep_figure(axes, rows: list[dict[str, str]], target: str | Path) -> Path:
    """Each energy against the first swept key, one line per value of the second; infeasible
    points marked with x, failed ones with a red X, along the bottom of each panel."""
    with matplotlib.rc_context(STYLE):
        figure = sweep_figure(axes, rows)
        with atomic_path(target) as temporary:
            figure.savefig(temporary, format=Path(target).suffix.lstrip(".") or "png", bbox_inches="tight")
    return Path(target)


def sweep_figure(axes, rows: list[dict[str, str]]) -> Figure:
    """Each energy against the first swept key; one line per combination of the other keys, in the
    order the sweep file gives their values. A categorical first key gets markers, not lines."""
    first, others = axes[0], axes[1:]
    numeric = all(isinstance(value, (int, float)) and not isinstance(value, bool) for value in first.shown)
    position = {str(value): index for index, value in enumerate(first.shown)}

    def x_of(row: dict[str, str]) -> float:
        return float(row[first.column]) if numeric else float(position[row[first.column]])

    def group_of(row: dict[str, str]) -> tuple[int, ...]:
        return tuple(_value_index(axis, row[axis.column]) for axis in others)

    groups: dict[tuple[int, ...], list[dict[str, str]]] = {}
    for row in sorted(rows, key=group_of):
        groups.setdefault(group_of(row), []).append(row)
    figure = _figure("sweep")
    panels = figure.subplots(3, 1, sharex=True)
    quantities = (("total_energy_kJ", "total energy [kJ]"), ("transmit_energy_kJ", "transmit energy [kJ]"),
                  ("propulsion_energy_kJ", "propulsion energy [kJ]"))
    for (column, label), panel in zip(quantities, panels, strict=True):
        for index, (group, members) in enumerate(groups.items()):
            color = node_color(index)
            name = ", ".join(f"{axis.key} = {_shown_with_unit(axis, i)}" for axis, i in zip(others, group,
                                                                                             strict=True))
            solved = sorted((r for r in members if r["status"] == "optimal"), key=x_of)
            panel.plot([x_of(r) for r in solved], [float(r[column]) for r in solved], marker="o", markersize=3.5,
                       color=color, linestyle="-" if numeric else "none", label=name or "solved")
            infeasible = [x_of(r) for r in members if r["status"] == "infeasible"]
            failed = [x_of(r) for r in members if r["status"] == "failed"]
            panel.plot(infeasible, [0.03] * len(infeasible), marker="x", linestyle="none", color=color,
                       transform=panel.get_xaxis_transform())
            panel.plot(failed, [0.06] * len(failed), marker="X", linestyle="none", color="red",
                       transform=panel.get_xaxis_transform())
        panel.set_ylabel(label)
    panels[0].plot([], [], marker="x", linestyle="none", color="gray", label="infeasible (along the bottom)")
    if any(row["status"] == "failed" for row in rows):
        panels[0].plot([], [], marker="X", linestyle="none", color="red", label="solver failed")
    _legend_outside(panels[0])
    panels[-1].set_xlabel(first.column)
    if not numeric:
        panels[-1].set_xticks(range(len(first.shown)), [str(v) for v in first.shown], rotation=20)
    counts = {status: sum(r["status"] == status for r in rows) for status in ("optimal", "infeasible", "failed")}
    figure.suptitle(f"sweep over {first.key}: {counts['optimal']} solved, {counts['infeasible']} infeasible, "
                    f"{counts['failed']} failed")
    return figure


def _value_index(axis, cell: str) -> int:
    """Where a CSV cell's value stands in the axis's values as the sweep file lists them."""
    for index, value in enumerate(axis.shown):
        if str(value) == cell or (isinstance(value, float) and _is_number(cell) and float(cell) == value):
            return index
    return len(axis.shown)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _shown_with_unit(axis, index: int) -> str:
    value = axis.shown[index] if index < len(axis.shown) else "?"
    if isinstance(value, float):
        value = f"{value:g}"
    return f"{value} {axis.unit}".strip()
