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

from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from aerocomm_cli import physics
from aerocomm_cli.files import atomic_path
from aerocomm_cli.problem import ACCESS_POINT, Problem
from aerocomm_cli.solution import Solution, received_snr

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
BOUND = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.8}
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")

MINUTES = 60.0
KMH = 3.6
MB = 8e6
MBIT = 1e6


def node_color(index: int) -> str:
    return COLORS[index % len(COLORS)]


def write_figures(solution: Solution, problem: Problem, folder: str | Path, fmt: str = "png") -> list[Path]:
    """Write every figure that applies to ``solution`` into ``folder``; returns the paths.

    Each file is written atomically.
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
    for order in solution.decoding:
        figures[f"mac_{order.receiver}"] = lambda receiver=order.receiver: mac_figure(solution, problem, receiver)
        if len(order.transmitters) == 2:
            figures[f"capacity_region_{order.receiver}"] = (
                lambda receiver=order.receiver: capacity_region_figure(solution, problem, receiver)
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


def _minutes(solution: Solution) -> np.ndarray:
    return solution.time_s / MINUTES


def node_figure(solution: Solution, problem: Problem, node_id: str) -> Figure:
    """The paper's Fig. 3 for one node: (a) power and thrust, (b) rate and speed, bounds dashed."""
    node = solution.node(node_id)
    spec = problem.node(node_id)
    minutes = _minutes(solution)
    figure = Figure(figsize=(7.5, 6.2), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True)
    force_axis = top.twinx()
    top.stairs(node.power_W, minutes, baseline=None, color="tab:blue", label="transmit power")
    top.axhline(spec.max_power_W, color="tab:blue", **BOUND, label="max power")
    force_axis.stairs(node.thrust_N, minutes, baseline=None, color="tab:red", label="propulsion force")
    for bound in (spec.thrust_min_N, spec.thrust_max_N):
        if np.isfinite(bound):
            force_axis.axhline(bound, color="tab:red", **BOUND, label="thrust bound")
    top.set_ylabel("transmit power [W]", color="tab:blue")
    force_axis.set_ylabel("propulsion force [N]", color="tab:red")
    top.set_title(f"(a) {node_id}: transmit power and propulsion force")
    _merged_legend(top, force_axis)

    speed_axis = bottom.twinx()
    bottom.stairs(node.rate_bps / MBIT, minutes, baseline=None, color="tab:green", label="data rate (all links)")
    speed_axis.stairs(node.speed_mps[1:] * KMH, minutes, baseline=None, color="tab:purple", label="speed")
    speed_axis.axhline(spec.speed_min_mps * KMH, color="tab:purple", **BOUND, label="speed bounds")
    speed_axis.axhline(spec.speed_max_mps * KMH, color="tab:purple", **BOUND)
    bottom.set_ylabel("data rate [Mbit/s]", color="tab:green")
    speed_axis.set_ylabel("speed [km/h]", color="tab:purple")
    bottom.set_xlabel("time [min]")
    bottom.set_title(f"(b) {node_id}: data rate and speed")
    _merged_legend(bottom, speed_axis)
    figure.suptitle(f"{solution.scenario}: {node_id} ({solution.method}, "
                    f"{'certified global' if solution.certified_global else 'local'} optimum)")
    return figure


def _merged_legend(axis, twin) -> None:
    handles, labels = axis.get_legend_handles_labels()
    more_handles, more_labels = twin.get_legend_handles_labels()
    axis.legend(handles + more_handles, labels + more_labels, loc="best", framealpha=0.9)


def buffers_figure(solution: Solution, problem: Problem) -> Figure:
    """Data held by every node over time; with relaying, what each has received from others."""
    figure = Figure(figsize=(7.5, 3.8), layout="constrained")
    axis = figure.subplots()
    minutes = _minutes(solution)
    dt = np.diff(solution.time_s)
    for index, node in enumerate(solution.nodes):
        color = node_color(index)
        axis.plot(minutes, node.buffer_bits / MB, color=color, label=f"{node.id}: in buffer")
        incoming = [link.rate_bps for link in solution.links if link.receiver == node.id]
        if incoming and node.relayed_bits > 1e-6 * max(node.data_bits, 1.0):
            received = np.concatenate(([0.0], np.cumsum(np.sum(incoming, axis=0) * dt)))
            axis.plot(minutes, received / MB, color=color, linestyle=":", label=f"{node.id}: received from others")
    axis.set_xlabel("time [min]")
    axis.set_ylabel("data [MB]")
    axis.set_title(f"{solution.scenario}: buffers")
    axis.legend(loc="upper right")
    return figure


def geometry_figure(solution: Solution, problem: Problem, snapshots: int = 5) -> Figure:
    """Top view: paths, the AP, node positions at a few times, links coloured by rate."""
    figure = Figure(figsize=(8.0, 4.6), layout="constrained")
    axis = figure.subplots()
    ap_along, ap_lateral, ap_altitude = problem.access_point_m
    axis.plot(ap_along / 1e3, ap_lateral / 1e3, marker="^", markersize=11, color="black", linestyle="none",
              label=f"access point (altitude {ap_altitude:g} m)")
    intervals = len(solution.time_s) - 1
    instants = np.linspace(0, intervals - 1, snapshots).round().astype(int)
    peak_bps = max(float(np.max(link.rate_bps)) for link in solution.links) or 1.0
    colormap = matplotlib.colormaps["viridis"]
    for index, node in enumerate(solution.nodes):
        spec = problem.node(node.id)
        lateral_km = spec.lateral_m / 1e3
        axis.plot(node.position_m / 1e3, np.full_like(node.position_m, lateral_km), color=node_color(index),
                  label=f"{node.id} path (altitude {spec.altitude_m:g} m)")
        axis.annotate("", xy=(node.position_m[-1] / 1e3, lateral_km), xytext=(node.position_m[-2] / 1e3, lateral_km),
                      arrowprops={"arrowstyle": "->", "color": node_color(index)})
    midpoint = {node.id: 0.5 * (node.position_m[1:] + node.position_m[:-1]) for node in solution.nodes}
    for k in instants:
        for link in solution.links:
            if link.rate_bps[k] <= 1e-3 * peak_bps:
                continue
            source = problem.node(link.source)
            start = (midpoint[link.source][k] / 1e3, source.lateral_m / 1e3)
            if link.receiver == ACCESS_POINT:
                end = (ap_along / 1e3, ap_lateral / 1e3)
            else:
                end = (midpoint[link.receiver][k] / 1e3, problem.node(link.receiver).lateral_m / 1e3)
            axis.plot([start[0], end[0]], [start[1], end[1]], color=colormap(link.rate_bps[k] / peak_bps),
                      linewidth=1.2, alpha=0.9)
        for index, node in enumerate(solution.nodes):
            spec = problem.node(node.id)
            axis.plot(midpoint[node.id][k] / 1e3, spec.lateral_m / 1e3, marker="o", color=node_color(index),
                      linestyle="none")
            axis.annotate(f"{solution.time_s[k] / MINUTES:.0f} min", (midpoint[node.id][k] / 1e3, spec.lateral_m / 1e3),
                          textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7)
    scale = matplotlib.cm.ScalarMappable(norm=matplotlib.colors.Normalize(0, peak_bps / MBIT), cmap=colormap)
    figure.colorbar(scale, ax=axis, label="link rate [Mbit/s]")
    axis.set_xlabel("along-track position [km]")
    axis.set_ylabel("lateral offset [km]")
    axis.set_title(f"{solution.scenario}: geometry (top view), links at {snapshots} instants")
    axis.legend(loc="best", fontsize=7.5)
    return figure


def energy_figure(solution: Solution, problem: Problem) -> Figure:
    """Energy per node: transmit, drag work and kinetic energy change, as stacked bars [kJ]."""
    figure = Figure(figsize=(6.5, 3.8), layout="constrained")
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
    axis.legend(loc="lower right")
    return figure


def mac_figure(solution: Solution, problem: Problem, receiver: str) -> Figure:
    """The paper's Fig. 4: powers and rates of every transmitter to one receiver, and the SIC priority."""
    (order,) = [order for order in solution.decoding if order.receiver == receiver]
    links = [link for link in solution.links if link.receiver == receiver]
    minutes = _minutes(solution)
    rows = 3
    figure = Figure(figsize=(7.5, 8.0), layout="constrained")
    power_axis, rate_axis, order_axis = figure.subplots(rows, 1, sharex=True)
    for index, link in enumerate(links):
        color = node_color([node.id for node in solution.nodes].index(link.source))
        power_axis.stairs(link.power_W, minutes, baseline=None, color=color, label=f"{link.source}")
        rate_axis.stairs(link.rate_bps / MBIT, minutes, baseline=None, color=color, label=f"{link.source}")
    power_axis.axhline(max(problem.node(link.source).max_power_W for link in links), color="gray", **BOUND,
                       label="max power")
    power_axis.set_ylabel("transmit power [W]")
    power_axis.set_title(f"(a) transmit powers to {receiver}")
    power_axis.legend(loc="upper right")
    rate_axis.set_ylabel("data rate [Mbit/s]")
    rate_axis.set_title(f"(b) data rates to {receiver}")
    rate_axis.legend(loc="upper right")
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
        order_axis.legend(loc="upper right")
    order_axis.set_xlabel("time [min]")
    figure.suptitle(f"{solution.scenario}: multiple-access channel at {receiver}")
    return figure


def capacity_region_figure(solution: Solution, problem: Problem, receiver: str, instants: int = 3) -> Figure:
    """The paper's Fig. 2 at a few instants: the pentagon, its corners R(1), R(2), the operating point."""
    incoming, snr = received_snr(problem, solution, receiver)
    first, second = (link.source for link in incoming)
    rates = np.array([link.rate_bps for link in incoming]) / MBIT
    both = np.flatnonzero((rates[0] > 1e-3) & (rates[1] > 1e-3))
    quantiles = np.arange(1, instants + 1) / (instants + 1)  # inside the shared window, not at its edges
    chosen = both[np.round(quantiles * (len(both) - 1)).astype(int)] if both.size else np.array([], int)
    figure = Figure(figsize=(5.8, 5.2), layout="constrained")
    axis = figure.subplots()
    bandwidth = problem.bandwidth_Hz / MBIT
    for index, k in enumerate(chosen):
        color = COLORS[index % len(COLORS)]
        x1, x2 = snr[0, k], snr[1, k]
        alone_1, alone_2 = bandwidth * np.log2(1 + x1), bandwidth * np.log2(1 + x2)
        total = bandwidth * np.log2(1 + x1 + x2)
        corner_1 = (alone_1, total - alone_1)  # R(1): first decoded last
        corner_2 = (total - alone_2, alone_2)  # R(2): second decoded last
        outline = np.array([(0, 0), (alone_1, 0), corner_1, corner_2, (0, alone_2), (0, 0)])
        minute = solution.time_s[k] / MINUTES
        axis.plot(outline[:, 0], outline[:, 1], color=color, label=f"t = {minute:.1f} min")
        axis.plot(*corner_1, marker="s", color=color, linestyle="none")
        axis.plot(*corner_2, marker="D", color=color, linestyle="none")
        axis.annotate("R(1)", corner_1, textcoords="offset points", xytext=(4, 2), fontsize=8)
        axis.annotate("R(2)", corner_2, textcoords="offset points", xytext=(4, 2), fontsize=8)
        axis.plot(rates[0, k], rates[1, k], marker="*", markersize=12, color=color, linestyle="none",
                  markeredgecolor="black")
    axis.plot([], [], marker="*", linestyle="none", color="gray", markeredgecolor="black", label="operating point")
    axis.set_xlabel(f"rate of {first} [Mbit/s]")
    axis.set_ylabel(f"rate of {second} [Mbit/s]")
    axis.set_title(f"{solution.scenario}: capacity region at {receiver}")
    axis.legend(loc="upper right")
    axis.set_xlim(left=0)
    axis.set_ylim(bottom=0)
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
    first = axes[0]
    second = axes[1] if len(axes) > 1 else None
    numeric = all(isinstance(value, (int, float)) for value in first.shown)
    order = {str(value): index for index, value in enumerate(first.shown)}

    def x_of(row: dict[str, str]) -> float:
        return float(row[first.column]) if numeric else float(order[row[first.column]])

    groups: dict[str, list[dict[str, str]]] = {}
    for row in rows:
        groups.setdefault(row[second.column] if second else "", []).append(row)
    figure = Figure(figsize=(7.5, 8.0), layout="constrained")
    panels = figure.subplots(3, 1, sharex=True)
    quantities = (("total_energy_kJ", "total energy [kJ]"), ("transmit_energy_kJ", "transmit energy [kJ]"),
                  ("propulsion_energy_kJ", "propulsion energy [kJ]"))
    for (column, label), panel in zip(quantities, panels, strict=True):
        for index, (group, members) in enumerate(groups.items()):
            color = node_color(index)
            solved = sorted((r for r in members if r["status"] == "optimal"), key=x_of)
            name = f"{second.column} = {group}" if second else None
            panel.plot([x_of(r) for r in solved], [float(r[column]) for r in solved], marker="o", markersize=3.5,
                       color=color, label=name)
            infeasible = [x_of(r) for r in members if r["status"] == "infeasible"]
            failed = [x_of(r) for r in members if r["status"] == "failed"]
            if infeasible:
                panel.plot(infeasible, [0.03] * len(infeasible), marker="x", linestyle="none", color=color,
                           transform=panel.get_xaxis_transform(),
                           label=f"infeasible ({group})" if second else "infeasible")
            if failed:
                panel.plot(failed, [0.06] * len(failed), marker="X", linestyle="none", color="red",
                           transform=panel.get_xaxis_transform(), label=f"solver failed ({group})" if second
                           else "solver failed")
        panel.set_ylabel(label)
        if any(panel.get_legend_handles_labels()[1]):
            panel.legend(loc="best", fontsize=7.5)
    panels[-1].set_xlabel(first.column)
    if not numeric:
        panels[-1].set_xticks(range(len(first.shown)), [str(v) for v in first.shown], rotation=20)
    counts = {status: sum(r["status"] == status for r in rows) for status in ("optimal", "infeasible", "failed")}
    figure.suptitle(f"sweep over {first.column}: {counts['optimal']} solved, {counts['infeasible']} infeasible, "
                    f"{counts['failed']} failed")
    return figure
