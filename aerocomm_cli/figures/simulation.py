"""A simulation's figures: the closed loop's fan chart, energy above the clairvoyant, data delivered.

* ``simulation_fan.png``: per node, transmit power, speed and buffer against time, the
  closed-loop runs as a median line inside 5-95 % and 25-75 % bands, the nominal plan on top;
* ``simulation_energy.png``: a histogram per policy of the energy above the clairvoyant optimum [%] of
  the runs that delivered all their data, and the runs that fell short apart, with what they delivered;
* ``simulation_delivered.png``: per policy, each run's fraction of the data delivered, with the
  number of runs that fell short.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from aerocomm_cli.figures.base import SMALL_FONT, PowerScale, node_color, save_figure
from aerocomm_cli.analysis.simulation import SHORT_FRACTION
from aerocomm_cli.analysis.simulation.world import POLICIES
from aerocomm_cli.core.units import BITS_PER_MB, KMH_PER_MPS, S_PER_MIN

if TYPE_CHECKING:
    from aerocomm_cli.analysis.simulation import SimulationResult

POLICY_COLORS = {"open-loop": "#d62728", "closed-loop": "#1f77b4", "clairvoyant": "#2ca02c"}
FAN = {
    "outer": {"alpha": 0.3, "linewidth": 0},
    "inner": {"alpha": 0.5, "linewidth": 0},
    "edge": {"linewidth": 0.5, "alpha": 0.6},
    "median": {"linewidth": 1.4},
}
"""The fan chart's bands (5-95 % over 25-75 %, both in the node's colour), the outer band's edges and
the median (the node's colour, darker: it shows on the inner band)."""
_GRID_POINTS = 400
"""The fan chart resamples every run on this many instants of the horizon."""
_END_ROUNDING_S = 1e-6
"""A flight that ends this close before an instant [s] still holds its last values there (flights end at T
to rounding)."""


def draw_figures(result: SimulationResult, folder: Path, format: str = "png") -> list[Path]:
    """Write the three figures into ``folder`` as ``format`` files (png, pdf or svg); returns their paths."""
    return [save_figure(lambda: fan_chart(result), folder / f"simulation_fan.{format}"),
            save_figure(lambda: energy_histogram(result), folder / f"simulation_energy.{format}"),
            save_figure(lambda: delivered_figure(result), folder / f"simulation_delivered.{format}")]


def fan_chart(result: SimulationResult) -> Figure:
    """Closed-loop power [W], speed [km/h] and buffer [MB] against time [min], per node (see the module)."""
    nominal = result.nominal
    node_ids = [node.id for node in nominal.nodes]
    figure = Figure(figsize=(7.5, 2.0 + 2.2 * len(node_ids)), layout="constrained")
    panels = np.atleast_2d(figure.subplots(len(node_ids), 3, squeeze=False))
    end_s = max(max(run.flights["closed-loop"].time_s[-1] for run in result.runs), nominal.time_s[-1])
    grid_s = np.linspace(0.0, end_s, _GRID_POINTS)
    quantities = (("power", "transmit power [W]", 1.0), ("speed", "speed [km/h]", KMH_PER_MPS),
                  ("buffer", "data held [MB]", 1 / BITS_PER_MB))
    for row, (index, node_id) in enumerate(zip(range(len(node_ids)), node_ids, strict=True)):
        plan = nominal.nodes[index]
        for column, (quantity, label, scale) in enumerate(quantities):
            axis = panels[row, column]
            samples = np.array([_sample(run.flights["closed-loop"], node_id, quantity, grid_s) * scale
                                for run in result.runs])
            if quantity == "power":  # in W, mW or µW, by the powers: a sensor's milliwatts are not a line at zero
                watts = PowerScale(max(float(np.nanmax(samples, initial=0.0)), float(np.max(plan.power_W))), 0.0)
                samples, scale, label = samples * watts.per_W, watts.per_W, watts.label
            color = node_color(index)
            low, q25, median, q75, high = np.nanpercentile(samples, [5, 25, 50, 75, 95], axis=0)
            minutes = grid_s / S_PER_MIN
            axis.fill_between(minutes, low, high, color=color, **FAN["outer"])
            axis.fill_between(minutes, q25, q75, color=color, **FAN["inner"])
            for edge in (low, high):  # the outer band's edges, where its fill is faint
                axis.plot(minutes, edge, color=color, **FAN["edge"])
            axis.plot(minutes, median, color=_darker(color), **FAN["median"])
            planned = {"power": (nominal.time_s, plan.power_W, "intervals"),
                       "speed": (nominal.time_s, plan.speed_mps, "points"),
                       "buffer": (nominal.time_s, plan.buffer_bits, "points")}[quantity]
            plan_minutes, plan_values = _steps(*planned)
            axis.plot(plan_minutes, plan_values * scale, color="black", linestyle="--", linewidth=1.0)
            axis.set_xlabel("time [min]")
            axis.set_ylabel(label)
            axis.set_title(f"{node_id}: {label.split(' [')[0]}", fontsize=10)
    # The legend in grey: the bands are each node's colour, in every panel of its row.
    handles = [Patch(color="gray", **FAN["outer"], label="closed loop 5-95 %"),
               Patch(color="gray", **FAN["inner"], label="closed loop 25-75 %"),
               Line2D([], [], color=_darker("gray"), **FAN["median"], label="closed loop median"),
               Line2D([], [], color="black", linestyle="--", linewidth=1.0, label="nominal plan")]
    figure.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=SMALL_FONT)
    figure.suptitle(f"{result.scenario_name}: closed loop over {len(result.runs)} runs, re-planning every "
                    f"{result.simulation.replan_every:g} s")
    return figure


def _darker(color: str, share: float = 0.45) -> tuple[float, float, float]:
    """``color`` mixed with ``share`` black."""
    return tuple((1 - share) * channel for channel in to_rgb(color))


def _sample(flight, node_id: str, quantity: str, grid_s: np.ndarray) -> np.ndarray:
    """A flight's ``quantity`` of ``node_id`` at the instants ``grid_s`` (NaN after it ended)."""
    time_s = flight.time_s
    if quantity == "power":
        power = sum(values for name, values in flight.power_W.items() if name.split("->")[0] == node_id)
        index = np.clip(np.searchsorted(time_s, grid_s, side="right") - 1, 0, len(time_s) - 2)
        values = np.asarray(power, dtype=float)[index] if np.ndim(power) else np.zeros(len(grid_s))
    elif quantity == "speed":
        index = np.clip(np.searchsorted(time_s, grid_s, side="right"), 1, len(time_s) - 1)
        values = flight.speed_mps[node_id][index]
    else:
        values = np.interp(grid_s, time_s, flight.buffer_bits[node_id])
    return np.where(grid_s <= time_s[-1] + _END_ROUNDING_S, values, np.nan)


def _steps(time_s: np.ndarray, values: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """A plan's interval values (K) as a step line, or its point values (K+1) as they are, against minutes."""
    minutes = time_s / S_PER_MIN
    if kind == "intervals":
        return np.repeat(minutes, 2)[1:-1], np.repeat(values, 2)
    return minutes, values


def energy_histogram(result: SimulationResult) -> Figure:
    """Each policy's energy above the clairvoyant optimum of the same run [%]: a histogram of the runs
    that delivered all their data, and under it, apart, the runs that fell short, each at its energy
    and the data it delivered (they spent less because they delivered less: among the others they
    would read as the cheapest runs)."""
    clairvoyant = np.array([run.flights["clairvoyant"].total_J for run in result.runs])
    above = {policy: 100 * (np.array([run.flights[policy].total_J for run in result.runs]) - clairvoyant)
             / clairvoyant for policy in POLICIES if policy != "clairvoyant"}
    delivered = {policy: np.array([run.flights[policy].delivered_fraction for run in result.runs])
                 for policy in above}
    full = {policy: delivered[policy] >= SHORT_FRACTION for policy in above}
    short = sum(int(np.sum(~complete)) for complete in full.values())
    shown = np.concatenate([above[policy][full[policy]] for policy in above])
    heights = ([3.6] if shown.size else []) + ([SHORT_RUNS_INCH] if short else [])
    figure = Figure(figsize=(7.0, sum(heights) + (0.0 if shown.size else 1.2)), layout="constrained")
    axes = list(figure.subplots(len(heights), 1, sharex=True, squeeze=False, height_ratios=heights)[:, 0])
    title = f"{result.scenario_name}: total energy over {len(result.runs)} runs"
    if shown.size:  # no empty histogram where no run delivered everything
        axis = axes[0]
        edges = np.histogram_bin_edges(shown, bins=min(30, max(5, len(result.runs) // 3)))
        for policy, excess in above.items():
            complete = excess[full[policy]]
            if complete.size:  # a policy none of whose runs delivered everything has no histogram, and no entry
                axis.hist(complete, bins=edges, alpha=0.55, color=POLICY_COLORS[policy],
                          label=f"{policy}: mean {np.mean(complete):+.2f} %, p95 {np.percentile(complete, 95):+.2f} % "
                                f"({complete.size} runs)")
        axis.axvline(0.0, color=POLICY_COLORS["clairvoyant"], linestyle="--", linewidth=1.0, label="clairvoyant (0)")
        axis.set_ylabel("runs that delivered all")
        axis.legend(fontsize=SMALL_FONT)
        axis.set_title(title + (", the short ones apart" if short else ""))
    if short:
        below = axes[-1]
        for policy, excess in above.items():
            missing = ~full[policy]
            if np.any(missing):
                below.plot(excess[missing], 100 * delivered[policy][missing], linestyle="none", marker="o",
                           markersize=4, color=POLICY_COLORS[policy], alpha=0.8,
                           label=f"{policy}: {int(np.sum(missing))} short")
        below.set_ylabel("delivered [%]")
        below.set_title("runs that delivered less, and spent less for it" if shown.size
                        else title + ": no run delivered all its data", fontsize=9 if shown.size else None)
        below.legend(fontsize=SMALL_FONT)
    axes[-1].set_xlabel("energy above the clairvoyant optimum [%]")
    return figure


SHORT_RUNS_INCH = 1.8
"""Height of the energy figure's panel of short runs [inch]."""


def delivered_figure(result: SimulationResult) -> Figure:
    """Each run's fraction of the data delivered [%], per policy, with the runs short of it."""
    figure = Figure(figsize=(7.0, 3.4), layout="constrained")
    axis = figure.subplots()
    generator = np.random.default_rng(0)  # only spreads the dots sideways
    names = []
    for position, policy in enumerate(POLICIES):
        fractions = 100 * np.array([run.flights[policy].delivered_fraction for run in result.runs])
        short = int(np.sum(fractions < 100 * SHORT_FRACTION))
        axis.boxplot(fractions, positions=[position], widths=0.5, showfliers=False)
        axis.scatter(position + generator.uniform(-0.15, 0.15, len(fractions)), fractions, s=10,
                     color=POLICY_COLORS[policy], alpha=0.7, zorder=3)
        names.append(f"{policy}\n{short} of {len(fractions)} short")  # under its box, off the 100 % line
    axis.set_xticks(range(len(POLICIES)), names)
    axis.set_ylabel("data delivered [%]")
    axis.set_title(f"{result.scenario_name}: data delivered over {len(result.runs)} runs")
    return figure
