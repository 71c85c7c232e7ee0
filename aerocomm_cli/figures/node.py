"""Figures of each node and of all of them: the paper's Fig. 3 per node, the buffers, the energy per node."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from aerocomm_cli.core import physics
from aerocomm_cli.figures.base import (
    BOUND,
    SIZES,
    SMALL_FONT,
    PowerScale,
    carries_data,
    incoming_links,
    legend_outside,
    minutes_of,
    new_figure,
    node_color,
    outgoing_links,
    stairs,
)
from aerocomm_cli.figures.layout import fit_column
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution
from aerocomm_cli.core.units import BITS_PER_MB, BITS_PER_MBIT, KMH_PER_MPS

ENERGY_ROW_INCH = 0.4
"""Height of one node's row in the energy figure [inch]."""
ENERGY_LABEL_HEADROOM = 1.3
"""The energy axis reaches this multiple of the largest total: room for the totals' labels."""
ENERGY_SHOWN_REL = 1e-9
"""A part of the energy figure is drawn where some node's is above this fraction of the largest total."""
_LEGEND_HEADROOM = 0.3
"""Fraction of a panel's height added above its data for an in-panel legend."""
LINK_COLORS = ("tab:cyan", "tab:olive", "tab:pink", "tab:brown", "tab:gray", "gold")
"""Per-link curves in a node figure: none of the colours of its power, force, rate and speed."""
TWIN_BANDS = ((0.0, 0.46), (0.56, 1.0))
"""Fractions of a node panel's height (below its legend) for the quantity on the left axis
(power, rate) and for the one on its twin (force, speed), so that neither covers the other."""
TOTAL_UNDER_LINKS = {"linewidth": 3.2, "alpha": 0.45}
"""A node's total power and rate, drawn under its per-link curves."""
BUFFERS_NAMED_MOST = 12
"""The buffers figure names each node's lines in its legend up to this many nodes."""
BUFFER_CAPACITY_SHOWN = 1.5
"""The buffers figure draws a node's buffer capacity when it is below this multiple of the most data shown."""


DRAWN_HOVER_SHARE = 1e-3
"""A rotary node's interval is drawn as hover, then flight, where its hover share is at least this
(below, the solver's tolerance on a mean speed at the knot shows as needles)."""


def _link_style(index: int, received: bool = False) -> dict:
    """Line style of one link's curve in a node figure: its own colour; dash-dotted if received."""
    return {"color": LINK_COLORS[index % len(LINK_COLORS)], "linewidth": 1.1, "linestyle": "-." if received else "-"}


def node_figure(solution: Solution, problem: Problem, node_id: str) -> Figure:
    """The paper's Fig. 3 for one node: (a) power and thrust, (b) rate and speed, bounds dashed.

    A node with several outgoing links (a relay, a node that reaches two access points) also
    shows each link's power and rate, and a node with incoming links the rate it receives on
    each; links that never carry data are counted in the legend, not drawn. A static node has
    no propulsion force or speed to show.
    """
    node = solution.node(node_id)
    spec = problem.node(node_id)
    minutes = minutes_of(solution)
    every_outgoing, every_incoming = outgoing_links(solution, node_id), incoming_links(solution, node_id)
    per_link = len(every_outgoing) > 1
    outgoing = [link for link in every_outgoing if carries_data(problem, link)] if per_link else every_outgoing
    incoming = [link for link in every_incoming if carries_data(problem, link)]
    figure = new_figure("node", layout=None)
    top, bottom = figure.subplots(2, 1, sharex=True)
    total = TOTAL_UNDER_LINKS if per_link else {}
    power = PowerScale(float(np.max(node.power_W, initial=0.0)), spec.max_power_W)
    stairs(top, node.power_W * power.per_W, minutes, color="tab:blue", **total,
           label="transmit power (all links)" if per_link else "transmit power")
    for index, link in enumerate(outgoing if per_link else ()):
        stairs(top, link.power_W * power.per_W, minutes, **_link_style(index), label=link.name)
    power.draw_limit(top, "max power (all links)" if per_link else "max power", color="tab:blue")
    top.set_ylabel(power.label, color="tab:blue")
    top.set_ylim(0, 1.05 * max(top.dataLim.y1, 0.0) or 1.0)
    force_axis = None
    if spec.rotor is not None:  # no force balance along the path: its propulsion power
        force_axis = top.twinx()
        stairs(force_axis, spec.interval_power_W(node.speed_mps[1:]), minutes, color="tab:red",
               label="propulsion power")
        force_axis.axhline(spec.rotor.hover_power_W, color="tab:red", **{**BOUND, "linestyle": ":"},
                           label="hover power")
        force_axis.set_ylabel("propulsion power [W]", color="tab:red")
        _share_height(top, force_axis)
    elif not spec.static:
        force_axis = top.twinx()
        stairs(force_axis, node.thrust_N, minutes, color="tab:red", label="propulsion force")
        bounds = [bound for bound in (spec.thrust_min_N, spec.thrust_max_N) if np.isfinite(bound)]
        for index, bound in enumerate(bounds):
            force_axis.axhline(bound, color="tab:red", **{**BOUND, "linestyle": ":"},
                               label="thrust bounds" if index == 0 else None)
        force_axis.set_ylabel("propulsion force [N]", color="tab:red")
        _share_height(top, force_axis)
    what = " per link" if per_link else ""
    propulsion = "" if spec.static else " and propulsion power" if spec.rotor is not None else " and propulsion force"
    top.set_title(f"(a) {node_id}: transmit power{what}{propulsion}")
    _merged_legend(top, force_axis)

    single = f" ({outgoing[0].name})" if len(every_outgoing) == 1 else ""
    stairs(bottom, node.rate_bps / BITS_PER_MBIT, minutes, color="tab:green", **total,
           label="data rate (all links)" if per_link else f"data rate{single}")
    for index, link in enumerate(outgoing if per_link else ()):
        stairs(bottom, link.rate_bps / BITS_PER_MBIT, minutes, **_link_style(index), label=link.name)
    first = len(outgoing) if per_link else 0
    for index, link in enumerate(incoming, start=first):
        stairs(bottom, link.rate_bps / BITS_PER_MBIT, minutes, **_link_style(index, received=True),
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
        edges_min, flown_mps, hover_s = _flown_speeds(spec, solution.time_s, node.speed_mps[1:])
        label = "speed (fixed)" if spec.fixed_speed else "speed"
        if hover_s > 0:
            slowest = "hover" if spec.speed_min_mps == 0 else f"at {spec.speed_min_mps * KMH_PER_MPS:.3g} km/h"
            label = f"speed ({slowest} {hover_s / 60:.3g} min in all)"
        stairs(speed_axis, flown_mps * KMH_PER_MPS, edges_min, color="tab:purple", label=label)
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


def _flown_speeds(spec, time_s: np.ndarray, mean_mps: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The speeds a node flies, as steps: ``(edges [min], speeds [m/s], time at its slowest speed [s])``.

    A rotary node free to vary its speed flies an interval whose mean speed is below its hull's knot
    first at its slowest speed (hover where that is 0), then at the knot
    (:meth:`~aerocomm_cli.model.node.NodeSpec.interval_hover_share`): two steps per interval. Every other node
    flies each interval's speed.
    """
    share = spec.interval_hover_share(mean_mps)
    durations_s = np.diff(time_s)
    hover_s = float(np.sum(share * durations_s))
    share = np.where(share >= DRAWN_HOVER_SHARE, share, 0.0)
    if spec.static or not np.any(share > 0):
        return time_s / 60, mean_mps, hover_s
    split = share > 0
    steps = np.where(split, 2, 1)  # steps per interval: the slowest speed then the knot, or the mean speed
    first = np.concatenate(([0], np.cumsum(steps)[:-1]))
    edges_s = np.empty(int(np.sum(steps)) + 1)
    speeds_mps = np.empty(int(np.sum(steps)))
    edges_s[first], edges_s[-1] = time_s[:-1], time_s[-1]
    speeds_mps[first] = np.where(split, spec.speed_min_mps, mean_mps)
    edges_s[first[split] + 1] = time_s[:-1][split] + share[split] * durations_s[split]
    speeds_mps[first[split] + 1] = spec.hover_knot_mps
    return edges_s / 60, speeds_mps, hover_s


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


def buffers_figure(solution: Solution, problem: Problem) -> Figure:
    """Data held by every node over time, relays included (``NodeTrajectory.buffer_bits``); for a
    node that receives on some link also what it has received (dotted), and a buffer capacity
    that the data comes near (dashed). Beyond :data:`BUFFERS_NAMED_MOST` nodes the legend tells what
    each kind of line means instead of naming every node's."""
    figure = new_figure("buffers", layout=None)
    axis = figure.subplots()
    minutes = minutes_of(solution)
    dt = np.diff(solution.time_s)
    received, senders = {}, {}
    for node in solution.nodes:
        incoming = [link for link in incoming_links(solution, node.id) if carries_data(problem, link)]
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
    axis.set_ylim(bottom=0)
    if len(solution.nodes) <= BUFFERS_NAMED_MOST:
        axis.set_title(f"{solution.scenario}: buffers")
        legend_outside(axis)
    else:  # a legend of 40 entries ran off the figure: what each kind of line means, once
        axis.set_title(f"{solution.scenario}: buffers of {len(solution.nodes)} nodes, colours by node")
        kinds = [("-", "in buffer"), (":", "received from other nodes"), (BOUND["linestyle"], "buffer capacity")]
        drawn = {line.get_linestyle() for line in axis.get_lines()}
        legend_outside(axis, handles=[Line2D([], [], color="gray", linestyle=style, label=label)
                                      for style, label in kinds if style in drawn], fontsize=SMALL_FONT)
    fit_column(figure, [axis], legend_outside=True)
    return figure


def energy_figure(solution: Solution, problem: Problem) -> Figure:
    """Energy per node: transmit, drag work and kinetic energy change, as stacked horizontal bars
    [kJ], one row a node (the figure grows with their number), its total at the end of its bar.
    A part that is zero for every node (the kinetic energy change at fixed speeds, the drag work of
    static nodes) has no bars and no legend entry."""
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
    totals = transmit + drag + kinetic
    smallest = ENERGY_SHOWN_REL * float(np.max(np.abs(totals), initial=0.0))
    left = np.zeros(len(ids))
    rotary = any(problem.node(node.id).rotor is not None for node in solution.nodes)
    drag_label = "propulsion: drag work" + (" (rotary nodes: rotor power)" if rotary else "")
    for part, color, label in ((transmit, "tab:blue", "transmit"), (drag, "tab:red", drag_label),
                               (kinetic, "tab:orange", "propulsion: kinetic energy change")):
        if np.any(np.abs(part) > smallest):  # no bars, and no legend entry, of a part that is zero throughout
            axis.barh(ids, part, left=left, color=color, label=label)
        left = left + part
    for row, total in enumerate(totals):
        axis.annotate(f"{total:.1f} kJ", (total, row), textcoords="offset points", xytext=(3, 0), va="center")
    axis.set_xlim(right=float(np.max(totals)) * ENERGY_LABEL_HEADROOM)
    axis.invert_yaxis()  # the first node on top
    axis.set_axisbelow(True)
    axis.set_xlabel("energy [kJ]")
    axis.set_title(f"{solution.scenario}: energy per node (total {solution.total_J / 1e3:.1f} kJ)")
    legend_outside(axis)
    fit_column(figure, [axis], legend_outside=True)
    return figure
