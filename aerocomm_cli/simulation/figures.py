"""A simulation's figures: the closed loop's fan chart, energy above the clairvoyant, data delivered.

* ``simulation_fan.png``: per node, transmit power, speed and buffer against time, the
  closed-loop runs as a median line inside 5-95 % and 25-75 % bands, the nominal plan on top;
* ``simulation_energy.png``: a histogram per policy of the energy above the clairvoyant optimum [%];
* ``simulation_delivered.png``: per policy, each run's fraction of the data delivered, with the
  number of runs that fell short.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from aerocomm_cli.figure_base import SMALL_FONT, node_color, save_figure
from aerocomm_cli.simulation.world import POLICIES
from aerocomm_cli.units import BITS_PER_MB, KMH_PER_MPS, S_PER_MIN

if TYPE_CHECKING:
    from aerocomm_cli.simulation import SimulationResult

POLICY_COLORS = {"open-loop": "#d62728", "closed-loop": "#1f77b4", "clairvoyant": "#2ca02c"}
_GRID_POINTS = 400
"""The fan chart resamples every run on this many instants of the horizon."""


def draw_figures(result: SimulationResult, folder: Path) -> list[Path]:
    """Write the three figures into ``folder``; returns their paths."""
    return [save_figure(lambda: fan_chart(result), folder / "simulation_fan.png"),
            save_figure(lambda: energy_histogram(result), folder / "simulation_energy.png"),
            save_figure(lambda: delivered_figure(result), folder / "simulation_delivered.png")]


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
            color = node_color(index)
            low, q25, median, q75, high = np.nanpercentile(samples, [5, 25, 50, 75, 95], axis=0)
            axis.fill_between(grid_s / S_PER_MIN, low, high, color=color, alpha=0.15, linewidth=0,
                              label="closed loop 5-95 %")
            axis.fill_between(grid_s / S_PER_MIN, q25, q75, color=color, alpha=0.3, linewidth=0,
                              label="closed loop 25-75 %")
            axis.plot(grid_s / S_PER_MIN, median, color=color, linewidth=1.2, label="closed loop median")
            planned = {"power": (nominal.time_s, plan.power_W, "intervals"),
                       "speed": (nominal.time_s, plan.speed_mps, "points"),
                       "buffer": (nominal.time_s, plan.buffer_bits, "points")}[quantity]
            plan_minutes, plan_values = _steps(*planned)
            axis.plot(plan_minutes, plan_values * scale, color="black", linestyle="--", linewidth=1.0,
                      label="nominal plan")
            axis.set_xlabel("time [min]")
            axis.set_ylabel(label)
            axis.set_title(f"{node_id}: {label.split(' [')[0]}", fontsize=10)
    handles, labels = panels[0, 0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=SMALL_FONT)
    figure.suptitle(f"{result.scenario_name}: closed loop over {len(result.runs)} runs, re-planning every "
                    f"{result.simulation.replan_every:g} s")
    return figure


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
    return np.where(grid_s <= time_s[-1], values, np.nan)


def _steps(time_s: np.ndarray, values: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """A plan's interval values (K) as a step line, or its point values (K+1) as they are, against minutes."""
    minutes = time_s / S_PER_MIN
    if kind == "intervals":
        return np.repeat(minutes, 2)[1:-1], np.repeat(values, 2)
    return minutes, values


def energy_histogram(result: SimulationResult) -> Figure:
    """Histogram of each policy's energy above the clairvoyant optimum [%], runs that delivered everything."""
    figure = Figure(figsize=(7.0, 3.6), layout="constrained")
    axis = figure.subplots()
    clairvoyant = np.array([run.flights["clairvoyant"].total_J for run in result.runs])
    above = {policy: 100 * (np.array([run.flights[policy].total_J for run in result.runs]) - clairvoyant)
             / clairvoyant for policy in POLICIES if policy != "clairvoyant"}
    values = np.concatenate(list(above.values()))
    edges = np.histogram_bin_edges(values, bins=min(30, max(5, len(result.runs) // 3)))
    for policy, excess in above.items():
        axis.hist(excess, bins=edges, alpha=0.55, color=POLICY_COLORS[policy],
                  label=f"{policy}: mean {np.mean(excess):+.2f} %, p95 {np.percentile(excess, 95):+.2f} %")
    axis.axvline(0.0, color=POLICY_COLORS["clairvoyant"], linestyle="--", linewidth=1.0, label="clairvoyant (0)")
    axis.set_xlabel("energy above the clairvoyant optimum [%]")
    axis.set_ylabel("runs")
    axis.legend(fontsize=SMALL_FONT)
    axis.set_title(f"{result.scenario_name}: total energy over {len(result.runs)} runs")
    return figure


def delivered_figure(result: SimulationResult) -> Figure:
    """Each run's fraction of the data delivered [%], per policy, with the runs short of it."""
    figure = Figure(figsize=(7.0, 3.4), layout="constrained")
    axis = figure.subplots()
    generator = np.random.default_rng(0)  # only spreads the dots sideways
    for position, policy in enumerate(POLICIES):
        fractions = 100 * np.array([run.flights[policy].delivered_fraction for run in result.runs])
        short = int(np.sum(fractions < 100 * (1 - 1e-6)))
        axis.boxplot(fractions, positions=[position], widths=0.5, showfliers=False)
        axis.scatter(position + generator.uniform(-0.15, 0.15, len(fractions)), fractions, s=10,
                     color=POLICY_COLORS[policy], alpha=0.7, zorder=3)
        axis.annotate(f"{short} of {len(fractions)} short", (position, 1.0), xycoords=("data", "axes fraction"),
                      xytext=(0, -2), textcoords="offset points", ha="center", va="top", fontsize=SMALL_FONT)
    axis.set_xticks(range(len(POLICIES)), POLICIES)
    axis.set_ylabel("data delivered [%]")
    axis.set_title(f"{result.scenario_name}: data delivered over {len(result.runs)} runs", pad=14)
    return figure
