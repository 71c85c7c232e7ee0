"""Figures of a whole network at a glance: every node, and every receiver of two or more transmitters.

A swarm of 16 relaying nodes has 16 node figures and 12 multiple-access figures, which take three
times its solve to draw and which nobody reads side by side. These two figures hold the same time
series as heat maps, one row per node or receiver, and cost what one figure costs.
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from aerocomm_cli.figures.base import SMALL_FONT, incoming_links, minutes_of
from aerocomm_cli.figures.mac import multiple_access, several_senders
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import SENDING_THRESHOLD_REL, Solution
from aerocomm_cli.core.units import BITS_PER_MB, BITS_PER_MBIT, KMH_PER_MPS

NETWORK_WIDTH_INCH = 7.5
ROW_INCH = 0.16
"""Height of one node's (or receiver's) row in a heat map [inch]."""
PANEL_INCH = (1.3, 4.0)
"""Smallest and largest height of a heat map [inch]."""
POWER_SPREAD_LOG = 0.01
"""The nodes' figure colours powers on a logarithmic scale where some node's peak is below this
fraction of the largest."""
POWER_DECADES = 2
"""How many decades below the weakest node's peak power that scale reaches."""
SAME_SPEED_KMH = 1e-6
"""Speeds within this of each other [km/h] are one speed (the nodes' figure says it, and draws no panel)."""
LABELLED_ROWS = 24
"""A heat map names every row up to this many; beyond, every few (their names would overlap)."""
HEAT = {"cmap": "viridis", "shading": "flat", "rasterized": True}
"""Heat maps: one cell per row and interval; rasterized in PDF and SVG, where thousands of cells
would each be a path."""


def _panel_height(rows: int) -> float:
    return float(np.clip(ROW_INCH * rows, *PANEL_INCH))


def _heat_map(figure: Figure, axis, minutes: np.ndarray, names: list[str], values: np.ndarray, label: str,
              **style) -> None:
    """``values`` (rows x intervals) as cells between the grid points ``minutes``, a row per name
    (the first on top), with a colour bar labelled ``label``."""
    mesh = axis.pcolormesh(minutes, np.arange(len(names) + 1) - 0.5, values, **{**HEAT, **style})
    if isinstance(mesh.norm, LogNorm):
        mesh.set_array(np.ma.masked_less_equal(values, 0.0))
    axis.set_ylim(len(names) - 0.5, -0.5)
    if len(names) <= LABELLED_ROWS:
        axis.set_yticks(range(len(names)), names, fontsize=SMALL_FONT)
    else:
        locator = MaxNLocator(nbins=LABELLED_ROWS, integer=True, min_n_ticks=2)
        ticks = [int(tick) for tick in locator.tick_values(0, len(names) - 1) if 0 <= tick < len(names)]
        axis.set_yticks(ticks, [names[tick] for tick in ticks], fontsize=SMALL_FONT)
    axis.grid(False)
    figure.colorbar(mesh, ax=axis, label=label, pad=0.01, fraction=0.05)


def _log_scale(peaks: np.ndarray) -> dict:
    """A logarithmic colour scale from :data:`POWER_DECADES` decades below the weakest node's peak
    (``peaks``, one per node) to the largest; powers below it take its lowest colour, zero is grey."""
    colors = matplotlib.colormaps[HEAT["cmap"]]
    colors = colors.with_extremes(bad="0.9", under=colors(0.0))
    weakest = float(np.min(peaks[peaks > 0]))
    return {"norm": LogNorm(vmin=weakest * 10.0 ** -POWER_DECADES, vmax=float(peaks.max())), "cmap": colors}


def nodes_figure(solution: Solution, problem: Problem) -> Figure:
    """Every node at a glance: (a) transmit power [W], (b) data rate sent [Mbit/s], (c) speed [km/h]
    (where a node flies), (d) data held [MB] (at the middle of each interval), against time, one row
    per node. Where a node's powers peak below :data:`POWER_SPREAD_LOG` of the largest (a sensor's
    milliwatts among UAVs' watts), the powers' colours are on a logarithmic scale: on a linear one
    that node's row would be one colour, as if it never sent."""
    minutes = minutes_of(solution)
    names = [node.id for node in solution.nodes]
    flying = [index for index, node in enumerate(solution.nodes) if not problem.node(node.id).static]
    powers = np.array([node.power_W for node in solution.nodes])
    peaks = powers.max(axis=1, initial=0.0)
    decades = peaks.max() > 0 and np.min(peaks[peaks > 0]) < POWER_SPREAD_LOG * peaks.max()
    panels = [("transmit power", "transmit power [W]", powers, _log_scale(peaks) if decades else {}),
              ("data rate", "data rate sent [Mbit/s]", np.array([node.rate_bps for node in solution.nodes])
               / BITS_PER_MBIT, {})]
    speeds = np.array([solution.nodes[index].speed_mps[1:] * KMH_PER_MPS if index in flying
                       else np.full(len(minutes) - 1, np.nan) for index in range(len(names))])
    one_speed = bool(flying) and np.nanmax(speeds) - np.nanmin(speeds) <= SAME_SPEED_KMH
    if flying and not one_speed:  # one speed for all is a note, not a panel of one colour
        panels.append(("speed", "speed [km/h]", speeds, {}))
    held = np.array([0.5 * (node.buffer_bits[1:] + node.buffer_bits[:-1]) for node in solution.nodes])
    panels.append(("data held", "data held [MB]", held / BITS_PER_MB, {}))
    height = _panel_height(len(names))
    figure = Figure(figsize=(NETWORK_WIDTH_INCH, 0.9 + len(panels) * (height + 0.35)), layout="constrained")
    axes = figure.subplots(len(panels), 1, sharex=True)
    for letter, axis, (title, label, values, scale) in zip("abcd", np.atleast_1d(axes), panels, strict=False):
        _heat_map(figure, axis, minutes, names, values, label, **scale)
        note = (" (static nodes blank)" if title == "speed" and len(flying) < len(names)
                else ", colours on a log scale" + (" (grey: none)" if np.any(values <= 0) else "") if scale else "")
        axis.set_title(f"({letter}) {title} of each node{note}", fontsize=10)
    np.atleast_1d(axes)[-1].set_xlabel("time [min]")
    speed = f", {'every' if len(flying) == len(names) else 'each flying'} node at {np.nanmax(speeds):.4g} km/h" \
        if one_speed else ""
    figure.suptitle(f"{solution.scenario}: {len(names)} nodes at a glance ({solution.method}, "
                    f"{'certified global' if solution.certified_global else 'local'} optimum{speed})\n"
                    "a figure per node: aerocomm plot solution.h5 --figures node", fontsize=10)
    return figure


def multiple_access_figure(solution: Solution, problem: Problem) -> Figure:
    """Every receiver of two or more transmitters at a glance: (a) the rate it receives [Mbit/s] and
    (b) how many transmitters send to it at once, against time, one row per receiver."""
    minutes = minutes_of(solution)
    orders = multiple_access(solution)
    names = [order.receiver for order in orders]
    received = np.array([np.sum([link.rate_bps for link in incoming_links(solution, name)], axis=0)
                         for name in names]) / BITS_PER_MBIT
    threshold = SENDING_THRESHOLD_REL * problem.bandwidth_Hz
    at_once = np.array([np.sum([link.rate_bps > threshold for link in incoming_links(solution, name)], axis=0)
                        for name in names])
    most = max(int(at_once.max(initial=0)), 1)
    levels = matplotlib.colormaps["magma_r"].resampled(most + 1)  # one colour per count
    height = _panel_height(len(names))
    figure = Figure(figsize=(NETWORK_WIDTH_INCH, 0.9 + 2 * (height + 0.35)), layout="constrained")
    rate_axis, count_axis = figure.subplots(2, 1, sharex=True)
    _heat_map(figure, rate_axis, minutes, names, received, "data rate received [Mbit/s]")
    rate_axis.set_title("(a) data rate each receiver receives", fontsize=10)
    _heat_map(figure, count_axis, minutes, names, at_once, "transmitters sending at once",
              cmap=levels, vmin=-0.5, vmax=most + 0.5)
    count_axis.collections[0].colorbar.set_ticks(range(most + 1))
    count_axis.set_title("(b) transmitters sending to it at once", fontsize=10)
    count_axis.set_xlabel("time [min]")
    shared = sum(int(np.any(several_senders(order))) for order in orders)
    figure.suptitle(f"{solution.scenario}: {len(names)} receivers of two or more transmitters at a glance "
                    f"({shared} decode two or more at once, by SIC)\n"
                    "a figure per receiver: aerocomm plot solution.h5 --figures mac,capacity_region", fontsize=10)
    return figure
