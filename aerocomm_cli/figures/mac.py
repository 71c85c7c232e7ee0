"""Figures of a receiver that hears several transmitters: the paper's Fig. 4 and its capacity region (Fig. 2)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from aerocomm_cli.figures.base import (
    COLORS,
    SIZES,
    SMALL_FONT,
    PowerScale,
    legend_outside,
    minutes_of,
    new_figure,
    node_color,
    stairs,
)
from aerocomm_cli.figures.layout import Label, fit_column, place_labels
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import DecodingOrder, Solution, midpoints_m, received_snr
from aerocomm_cli.core.units import BITS_PER_MBIT, S_PER_MIN

REGION_MARKERS = {
    "R(1)": {"marker": "s", "markersize": 12, "markerfacecolor": "none", "markeredgewidth": 1.5, "zorder": 4},
    "R(2)": {"marker": "D", "markersize": 12, "markerfacecolor": "none", "markeredgewidth": 1.5, "zorder": 4},
    "operating point": {"marker": "*", "markersize": 8, "markeredgecolor": "black", "markeredgewidth": 0.5,
                        "zorder": 3},
    "full_power": {"linestyle": ":", "linewidth": 1.2},
}
"""Capacity-region figure: the corners hollow, larger than and over the operating point, which
often sits on one of them; the pentagon at full power dotted."""
MAC_NAMED_MOST = 12
"""A multiple-access figure names its transmitters in legends up to this many; beyond, a legend
of 64 would cover the figure, and the title says how many there are."""


def multiple_access(solution: Solution) -> list[DecodingOrder]:
    """The decoding orders of receivers where two or more transmitters ever send (not necessarily at once)."""
    return [order for order in solution.decoding if np.sum(np.any(np.isfinite(order.rank), axis=0)) >= 2]


def several_senders(order: DecodingOrder) -> np.ndarray:
    """Per interval (K), whether two or more transmitters send to the receiver at once: where a
    decoding order exists (``DecodingOrder.rank`` is finite for every transmitter that sends)."""
    return np.sum(np.isfinite(order.rank), axis=1) >= 2


def capacity_region_receivers(solution: Solution) -> list[str]:
    """Receivers with a capacity-region figure: exactly two transmitters that send at once at some
    instant (where they never do, the figure would hold no region of both)."""
    return [order.receiver for order in multiple_access(solution)
            if len(order.transmitters) == 2 and np.any(several_senders(order))]


def mac_figure(solution: Solution, problem: Problem, receiver: str) -> Figure:
    """The paper's Fig. 4: powers and rates of every transmitter to one receiver, and (c) the SIC
    priority where two or more send at once. Where they never do, there is no decoding order to
    show: the figure has panels (a) and (b) only, and says so."""
    (order,) = [order for order in solution.decoding if order.receiver == receiver]
    links = [link for link in solution.links if link.receiver == receiver]
    minutes = minutes_of(solution)
    at_once = several_senders(order)
    rows = 3 if at_once.any() else 2
    width, height = SIZES["mac"]
    figure = Figure(figsize=(width, height * rows / 3), layout="constrained")
    power_axis, rate_axis, *order_axes = figure.subplots(rows, 1, sharex=True)
    ids = [node.id for node in solution.nodes]
    power = PowerScale(max(float(np.max(link.power_W, initial=0.0)) for link in links),
                       max(problem.node(link.source).max_power_W for link in links))
    for link in links:
        color = node_color(ids.index(link.source))
        stairs(power_axis, link.power_W * power.per_W, minutes, color=color, label=f"{link.source}")
        stairs(rate_axis, link.rate_bps / BITS_PER_MBIT, minutes, color=color, label=f"{link.source}")
    power.draw_limit(power_axis, "max power", color="gray")
    named = len(links) <= MAC_NAMED_MOST
    crowd = "" if named else f", {len(links)} transmitters, colours by node"
    power_axis.set_ylabel(power.label)
    power_axis.set_title(f"(a) transmit powers to {receiver}{crowd}")
    legend_outside(power_axis, **({} if named else {"handles": power_axis.get_lines()[-1:]}))
    rate_axis.set_ylabel("data rate [Mbit/s]")
    rate_axis.set_title(f"(b) data rates to {receiver}{crowd}"
                        + ("" if order_axes else ": never two at once, so no decoding order"))
    if named:
        legend_outside(rate_axis)
    if not order_axes:
        rate_axis.set_xlabel("time [min]")
    elif order.rho is not None:
        (order_axis,) = order_axes
        order_axis.plot(minutes[:-1], order.rho, marker=".", markersize=3, linestyle="none", color="black")
        order_axis.set_ylim(-0.05, 1.05)
        order_axis.set_ylabel("SIC priority ρ")
        first, second = order.transmitters
        order_axis.set_title(f"(c) ρ(t): 1 = {first} decoded last, 0 = {second} decoded last "
                             "(shown where both transmit)")
    else:
        (order_axis,) = order_axes
        for index, source in enumerate(order.transmitters):
            order_axis.plot(minutes[:-1], np.where(at_once, order.rank[:, index], np.nan), marker=".",
                            markersize=3, linestyle="none", color=node_color(ids.index(source)), label=source)
        order_axis.set_ylabel("decoding rank")
        order_axis.set_title("(c) SIC decoding order: 0 = decoded first (most interference), "
                             "shown where two or more transmit")
        if named:
            order_axis.set_yticks(range(len(order.transmitters)))
            legend_outside(order_axis)
        else:
            order_axis.yaxis.set_major_locator(MaxNLocator(integer=True))
    if order_axes:
        order_axes[0].set_xlabel("time [min]")
    figure.suptitle(f"{solution.scenario}: multiple-access channel at {receiver}")
    return figure


def capacity_region_figure(solution: Solution, problem: Problem, receiver: str, instants: int = 3,
                           minutes: tuple[float, ...] = ()) -> Figure:
    """The paper's Fig. 2 at a few instants: the pentagon at the planned powers, its corners R(1),
    R(2) and the operating point, labelled with its time, and (dotted) the pentagon at both
    transmitters' full power.

    The planned pentagon is a segment when a transmitter is silent (early on, before a node
    comes near enough to send); the full-power one still shows what the channel allows then.
    The corners are hollow and drawn over the operating point, which often sits on one of them.

    ``minutes``: the instants to draw [min] (one each interval); by default ``instants`` distinct
    intervals where both transmitters send (:func:`region_instants`).
    """
    incoming, snr = received_snr(problem, solution, receiver)
    first, second = (link.source for link in incoming)
    (order,) = [order for order in solution.decoding if order.receiver == receiver]
    along = midpoints_m(solution)
    full_power_snr = np.array([
        problem.link_gain(link.source, receiver, along[link.source], along.get(receiver, 0.0))
        * problem.node(link.source).max_power_W / problem.noise_power_W
        for link in incoming
    ])
    rates = np.array([link.rate_bps for link in incoming]) / BITS_PER_MBIT
    if minutes:
        asked = np.clip(np.searchsorted(solution.time_s, np.asarray(minutes) * S_PER_MIN, side="right") - 1,
                        0, rates.shape[1] - 1)
        chosen = list(dict.fromkeys(asked.tolist()))  # one pentagon per interval, in the order asked
    else:
        chosen = region_instants(several_senders(order), instants)
    times = _distinct_minutes(solution.time_s[chosen] / S_PER_MIN)
    figure = new_figure("capacity_region", layout=None)
    axis = figure.subplots()
    bandwidth = problem.bandwidth_Hz / BITS_PER_MBIT
    drawn = [np.zeros((1, 2))]
    markers, labels, lines = [], [], []
    for index, (k, time) in enumerate(zip(chosen, times, strict=True)):
        color = COLORS[index % len(COLORS)]
        planned, corner_1, corner_2 = _pentagon(bandwidth, snr[:, k])
        full_power, _, _ = _pentagon(bandwidth, full_power_snr[:, k])
        axis.plot(*full_power.T, color=color, **REGION_MARKERS["full_power"])
        axis.plot(*planned.T, color=color, label=f"t = {time}")
        axis.plot(*corner_1, color=color, linestyle="none", **REGION_MARKERS["R(1)"])
        axis.plot(*corner_2, color=color, linestyle="none", **REGION_MARKERS["R(2)"])
        point = np.array([rates[0, k], rates[1, k]])
        axis.plot(*point, color=color, linestyle="none", **REGION_MARKERS["operating point"])
        corner_radius = REGION_MARKERS["R(1)"]["markersize"] / 2
        markers += [(np.asarray(corner_1), corner_radius), (np.asarray(corner_2), corner_radius)]
        labels.append(Label(point, time, color, corner_radius, owner=len(markers)))
        markers.append((point, REGION_MARKERS["operating point"]["markersize"] / 2))
        lines += [segment for outline in (planned, full_power) for segment in zip(outline[:-1], outline[1:])]
        drawn += [planned, full_power]
    axis.plot([], [], color="gray", **REGION_MARKERS["full_power"], label="at full power")
    axis.plot([], [], linestyle="none", color="gray", **REGION_MARKERS["R(1)"], label=f"R(1): {first} decoded last")
    axis.plot([], [], linestyle="none", color="gray", **REGION_MARKERS["R(2)"], label=f"R(2): {second} decoded last")
    axis.plot([], [], linestyle="none", color="gray", **REGION_MARKERS["operating point"], label="operating point")
    axis.set_xlabel(f"rate of {first} [Mbit/s]")
    axis.set_ylabel(f"rate of {second} [Mbit/s]")
    axis.set_title(f"{solution.scenario}: capacity region at {receiver}")
    legend_outside(axis)
    # From a small margin below zero (the region's edges along the axes stay clear of them) to
    # the largest rate drawn; a silent transmitter's axis takes the other's range.
    highest = np.max(np.vstack(drawn), axis=0)
    highest = np.where(highest > 0, highest, np.max(highest) or 1.0)
    axis.set_xlim(-0.02 * highest[0], 1.05 * highest[0])
    axis.set_ylim(-0.02 * highest[1], 1.05 * highest[1])
    fit_column(figure, [axis], legend_outside=True)  # the final layout, where the labels are placed
    place_labels(axis, figure.canvas.get_renderer(), labels, markers, lines, SMALL_FONT)
    return figure


def region_instants(both_send: np.ndarray, instants: int) -> list[int]:
    """The default intervals of a capacity-region figure: ``instants`` distinct ones where both
    transmitters send (``both_send``, K), spread over the first half of that time (a path symmetric
    about the receiver mirrors the second half, and mirrored pentagons would hide each other); where
    the first half has too few, over all of it; all of them where there are no more."""
    both = np.flatnonzero(both_send)
    if not both.size:
        return []
    chosen = np.unique(both[np.round(np.linspace(0.1, 0.5, instants) * (len(both) - 1)).astype(int)])
    if len(chosen) < min(instants, len(both)):  # spaced at least one apart: distinct
        chosen = both[np.round(np.linspace(0, len(both) - 1, min(instants, len(both)))).astype(int)]
    return chosen.tolist()


def _distinct_minutes(minutes: np.ndarray) -> list[str]:
    """The instants as text ("4.5 min"), with as many decimals as tell them apart."""
    for digits in range(1, 5):
        texts = [f"{minute:.{digits}f} min" for minute in minutes]
        if len(set(texts)) == len(texts):
            return texts
    return texts


def _pentagon(bandwidth: float, snr: np.ndarray) -> tuple[np.ndarray, tuple[float, float], tuple[float, float]]:
    """The two-user capacity region [Mbit/s] at received SNRs ``snr`` (2,) and ``bandwidth``
    [MHz]: its closed outline and its corners R(1) (the first decoded last) and R(2) (the second
    decoded last)."""
    alone_1, alone_2 = bandwidth * np.log2(1 + snr)
    total = bandwidth * np.log2(1 + np.sum(snr))
    corner_1 = (alone_1, total - alone_1)
    corner_2 = (total - alone_2, alone_2)
    return np.array([(0, 0), (alone_1, 0), corner_1, corner_2, (0, alone_2), (0, 0)]), corner_1, corner_2
