"""Figures over many results: a sweep's energy and savings curves, a comparison's bars.

The figures of one solution are in :mod:`aerocomm_cli.plots`, whose style and helpers these share.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Patch

from aerocomm_cli.plots import SMALL_FONT, _figure, _legend_outside, node_color, save_figure
from aerocomm_cli.units import BITS_PER_MB


def write_sweep_figure(axes, rows: list[dict[str, str]], target: str | Path) -> Path:
    """Each energy against the first swept key, one line per value of the second; infeasible
    points marked with x, failed ones with a red X, along the bottom of each panel."""
    return save_figure(lambda: sweep_figure(axes, rows), target)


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


COMPARISON_SIZE = (3.0, 1.35, 4.8)
"""The comparison figure's width [inch]: the first plus the second per policy; its height."""
INFEASIBLE_BAR = {"alpha": 0.35, "hatch": "//", "edgecolor": "black", "linewidth": 0.5}
"""A policy that cannot deliver the data: what it spends trying, hatched."""


def comparison_figure(comparison: dict) -> Figure:
    """The optimum against each baseline (a ``comparison.json`` mapping, :mod:`aerocomm_cli.compare`):
    transmit and propulsion energy stacked per policy [kJ]; over each feasible baseline what the optimum
    saves of its total; infeasible ones hatched, with the data they would deliver."""
    names = list(comparison["policies"])
    base_in, per_policy_in, height_in = COMPARISON_SIZE
    figure = Figure(figsize=(base_in + per_policy_in * len(names), height_in), layout="constrained")
    axis = figure.subplots()
    data_MB = comparison["data_bits"] / BITS_PER_MB
    tops = []
    for x, name in enumerate(names):
        policy = comparison["policies"][name]
        energy = policy["energy_J"]
        transmit = (energy["transmit"] or 0.0) / 1e3
        propulsion = (energy["propulsion"] or 0.0) / 1e3
        style = {} if policy["feasible"] else INFEASIBLE_BAR
        axis.bar(x, propulsion, color="tab:red", label="propulsion" if x == 0 else None, **style)
        axis.bar(x, transmit, bottom=propulsion, color="tab:blue", label="transmit" if x == 0 else None, **style)
        top = transmit + propulsion
        tops.append(top)
        if policy["feasible"]:
            saving, transmit_saving = policy["savings"]["total"], policy["savings"]["transmit"]
            text = f"{top:.1f} kJ" + (f"\noptimum saves {saving:.1%}\n(transmit: {transmit_saving:.1%})"
                                      if saving is not None and name != "optimal" else "")
        elif policy["feasible"] is None:
            text = "not evaluated"
        else:
            delivered = policy["delivered_bits"]
            shown = "?" if delivered is None else f"{delivered / BITS_PER_MB:.2f}"
            text = f"infeasible:\ndelivers {shown}\nof {data_MB:.2f} MB"
            if energy["transmit"] is None:
                text += "\n(transmit energy\nnot computed)"
        axis.annotate(text, (x, top), textcoords="offset points", xytext=(0, 3), ha="center", va="bottom",
                      fontsize=SMALL_FONT)
    handles, labels = axis.get_legend_handles_labels()
    handles.append(Patch(facecolor="lightgray", label="infeasible: what it spends trying", **INFEASIBLE_BAR))
    axis.set_xticks(range(len(names)), names, rotation=15)
    axis.set_ylim(top=max(tops, default=1.0) * 1.3 or 1.0)
    axis.set_axisbelow(True)
    axis.set_ylabel("energy [kJ]")
    axis.set_title(f"{comparison['scenario']}: the optimum against today's policies ({data_MB:.2f} MB)")
    _legend_outside(axis, handles=handles)
    return figure


def write_comparison_figure(comparison: dict, target: str | Path) -> Path:
    """Draw :func:`comparison_figure` into ``target`` (its suffix the format), atomically."""
    return save_figure(lambda: comparison_figure(comparison), target)


def write_sweep_savings_figure(axes, rows: list[dict[str, str]], target: str | Path) -> Path:
    """Draw :func:`sweep_savings_figure` into ``target``, atomically."""
    return save_figure(lambda: sweep_savings_figure(axes, rows), target)


def sweep_savings_figure(axes, rows: list[dict[str, str]]) -> Figure:
    """What the optimum saves against each baseline (``outputs: {compare: true}``), of its total and of its
    transmit energy [%], against the first swept key; one line per baseline and combination of the other
    keys; a baseline that is infeasible at a point has no marker there (an x along the bottom)."""
    first, others = axes[0], axes[1:]
    numeric = all(isinstance(value, (int, float)) and not isinstance(value, bool) for value in first.shown)
    position = {str(value): index for index, value in enumerate(first.shown)}

    def x_of(row: dict[str, str]) -> float:
        return float(row[first.column]) if numeric else float(position[row[first.column]])

    policies = list(dict.fromkeys(column.removesuffix("_saves_total") for column in (rows[0] if rows else {})
                                  if column.endswith("_saves_total")))
    groups: dict[tuple[int, ...], list[dict[str, str]]] = {}
    for row in rows:
        groups.setdefault(tuple(_value_index(axis, row[axis.column]) for axis in others), []).append(row)
    figure = _figure("sweep")
    panels = figure.subplots(2, 1, sharex=True)
    styles = ("-", "--", ":", "-.")
    for (kind, label), panel in zip((("total", "optimum saves, of the total [%]"),
                                     ("transmit", "optimum saves, of the transmit energy [%]")), panels, strict=True):
        for p, policy in enumerate(policies):
            for g, (group, members) in enumerate(groups.items()):
                column = f"{policy}_saves_{kind}"
                shown = sorted((r for r in members if r["status"] == "optimal" and r.get(column)), key=x_of)
                if not shown and not any(r.get(f"{policy}_feasible") == "False" for r in members):
                    continue  # the baseline does not apply here
                name = policy + "".join(f", {axis.key} = {_shown_with_unit(axis, i)}"
                                        for axis, i in zip(others, group, strict=True))
                panel.plot([x_of(r) for r in shown], [100 * float(r[column]) for r in shown], marker="o",
                           markersize=3, color=node_color(p), linestyle=styles[g % len(styles)] if numeric else "none",
                           label=name if kind == "total" else None)
                infeasible = [x_of(r) for r in members if r.get(f"{policy}_feasible") == "False"]
                panel.plot(infeasible, [0.03 + 0.03 * p] * len(infeasible), marker="x", linestyle="none",
                           color=node_color(p), transform=panel.get_xaxis_transform())
        panel.set_ylabel(label)
    panels[0].plot([], [], marker="x", linestyle="none", color="gray", label="baseline infeasible (along the bottom)")
    _legend_outside(panels[0])
    panels[-1].set_xlabel(first.column)
    if not numeric:
        panels[-1].set_xticks(range(len(first.shown)), [str(v) for v in first.shown], rotation=20)
    figure.suptitle(f"sweep over {first.key}: the optimum against today's policies")
    return figure
