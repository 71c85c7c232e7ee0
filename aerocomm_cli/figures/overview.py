"""Figures over many results: a sweep's energy and savings curves, a comparison's bars.

The figures of one solution are in :mod:`aerocomm_cli.figures.plots`; the style and helpers of both in
:mod:`aerocomm_cli.figures.base`.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from aerocomm_cli.figures.base import SIZES, SMALL_FONT, legend_outside, new_figure, node_color, save_figure
from aerocomm_cli.core.units import BITS_PER_MB


LEGEND_COLUMNS = 3
"""Entries per row of a sweep figure's legend, which sits below the panels at their width."""


def write_sweep_figure(sweep, rows: list[dict[str, str]], target: str | Path) -> Path:
    """Draw :func:`sweep_figure` into ``target`` (its suffix the format), atomically."""
    return save_figure(lambda: sweep_figure(sweep, rows), target)


def sweep_figure(sweep, rows: list[dict[str, str]]) -> Figure:
    """Each energy [kJ] against the first swept key, in words and its unit ("data load [MB]"); one line per
    combination of the other keys' values, in the order the sweep file gives them ("speed 65 km/h").
    A first key whose values are not single numbers gets markers at its values, not lines. Points without
    values, infeasible (x, in their line's colour) or failed (a red X), are drawn in a strip of their own
    under the panels, not on an energy axis, where they would read as values; the legend is below.

    ``sweep`` is a :class:`aerocomm_cli.runs.sweep.Sweep`; ``rows`` the rows of its ``sweep.csv``, in any order.
    """
    first, others = sweep.axes[0], sweep.axes[1:]
    x_of, numeric = _x_of(first)
    groups = _groups(sweep, rows)
    known = _with_points(sweep, rows)
    statuses = [status for status in UNSOLVED if any(row["status"] == status for _, row in known)]
    solved_any = any(row["status"] == "optimal" for _, row in known) or not known
    figure = new_figure("sweep") if solved_any else Figure(figsize=(SIZES["sweep"][0], 2.6), layout="constrained")
    panels, strip = _panels_and_strip(figure, 3 if solved_any else 0, statuses)  # no empty energy panels
    quantities = (("total_energy [kJ]", "total energy [kJ]"), ("transmit_energy [kJ]", "transmit energy [kJ]"),
                  ("propulsion_energy [kJ]", "propulsion energy [kJ]"))
    handles = []
    for index, (group, members) in enumerate(groups.items()):
        color = node_color(index)
        name = ", ".join(sweep.value_label(axis, i) for axis, i in zip(others, group, strict=True)) or "solved"
        solved = sorted(((p, r) for p, r in members if r["status"] == "optimal"), key=lambda pr: x_of(pr[0]))
        line = {"marker": "o", "markersize": 3.5, "color": color, "linestyle": "-" if numeric else "none"}
        for (column, label), panel in zip(quantities, panels, strict=False):
            panel.plot([x_of(p) for p, _ in solved], [float(r[column]) for _, r in solved], **line,
                       label=name if solved else None)
            panel.set_ylabel(label)
        for row, status in enumerate(statuses):
            points = [x_of(p) for p, r in members if r["status"] == status]
            _strip_markers(strip, points, row, index, len(groups), UNSOLVED[status],
                           "red" if status == "failed" else color)
        # a combination none of whose points solved is only in the strip: its entry is its mark there
        handles.append(Line2D([], [], **line, label=name) if solved else
                       Line2D([], [], color=color, linestyle="none", **UNSOLVED["infeasible"],
                              label=f"{name}: none solved"))
    _legend_below(figure, handles)
    _label_x(strip or panels[-1], sweep, first, numeric)
    counts = {status: sum(row["status"] == status for _, row in _with_points(sweep, rows))
              for status in ("optimal", "infeasible", "failed")}
    figure.suptitle(f"energy against {sweep.axis_name(first)}: {counts['optimal']} solved, "
                    f"{counts['infeasible']} infeasible, {counts['failed']} failed")
    return figure


UNSOLVED = {"infeasible": {"marker": "x", "markersize": 6}, "failed": {"marker": "X", "markersize": 7}}
"""How a sweep figure marks points without values, by status, in the strip under its panels."""
STRIP_HEIGHT = 0.12
"""Height of that strip, per row [fraction of a panel's]."""


def _panels_and_strip(figure: Figure, count: int, rows: list[str]) -> tuple[list, object]:
    """``count`` panels stacked, sharing their horizontal axis, and under them (where ``rows``, the
    strip's row labels, are any) a strip with one row for each, on the same axis; else None."""
    if not rows:
        return list(figure.subplots(count, 1, sharex=True)), None
    if not count:
        panels, strip = [], figure.subplots()
    else:
        *panels, strip = figure.subplots(count + 1, 1, sharex=True,
                                         height_ratios=[1.0] * count + [STRIP_HEIGHT * (len(rows) + 1)])
    strip.set_yticks(range(len(rows)), rows)
    strip.set_ylim(-0.6, len(rows) - 0.4)
    strip.invert_yaxis()
    strip.grid(False, axis="y")
    strip.tick_params(axis="y", length=0)
    return panels, strip


def _strip_markers(strip, points: list[float], row: int, group: int, groups: int, style: dict, color: str) -> None:
    """Mark ``points`` in ``row`` of the strip, the ``group``-th of ``groups`` a little apart from the others."""
    if points:
        spread = 0.6 * (group - (groups - 1) / 2) / max(groups - 1, 1)
        strip.plot(points, [row + spread] * len(points), linestyle="none", color=color, **style)


def _x_of(axis):
    """Where a point stands on the horizontal axis: its number on a numeric first key, else the index
    of its value; and whether the key is numeric (one number per value)."""
    numeric = axis.numeric and len(axis.columns) == 1
    if numeric:
        return (lambda point: float(axis.cells[point.value_indices[0]][0])), True
    return (lambda point: float(point.value_indices[0])), False


def _with_points(sweep, rows: list[dict[str, str]]) -> list[tuple]:
    """Each row with its point (a row of a key not in ``sweep`` is left out)."""
    by_key = {point.key: point for point in sweep.points}
    return [(by_key[row["key"]], row) for row in rows if row.get("key") in by_key]


def _groups(sweep, rows: list[dict[str, str]]) -> dict[tuple[int, ...], list[tuple]]:
    """The (point, row) pairs by the value indices of every key but the first, in the sweep file's order."""
    groups: dict[tuple[int, ...], list[tuple]] = {}
    for point, row in sorted(_with_points(sweep, rows), key=lambda pair: pair[0].value_indices[1:]):
        groups.setdefault(point.value_indices[1:], []).append((point, row))
    return groups


def _label_x(panel, sweep, axis, numeric: bool) -> None:
    """The first key in words with its unit; a key that is not one number per value gets its values as ticks."""
    panel.set_xlabel(sweep.axis_label(axis))
    if not numeric:
        panel.set_xticks(range(len(axis.shown)), [axis.value_text(i) for i in range(len(axis.shown))], rotation=20)


def _legend_below(figure: Figure, handles: list) -> None:
    """A legend of ``handles`` below the panels, at most :data:`LEGEND_COLUMNS` entries a row: the panels
    keep the figure's width. None without handles."""
    if handles:
        figure.legend(handles=handles, loc="outside lower center", ncols=min(LEGEND_COLUMNS, len(handles)),
                      frameon=False)


COMPARISON_SIZE = (3.0, 1.35, 4.8)
"""The comparison figure's width [inch]: the first plus the second per policy; its height."""
INFEASIBLE_BAR = {"alpha": 0.35, "hatch": "//", "edgecolor": "black", "linewidth": 0.5}
"""A policy that cannot deliver the data: what it spends trying, hatched."""


def comparison_figure(comparison: dict) -> Figure:
    """The optimum against each baseline (a ``comparison.json`` mapping, :mod:`aerocomm_cli.analysis.compare`):
    transmit and propulsion energy stacked per policy [kJ]; over each feasible baseline what the optimum
    saves of its total; infeasible ones hatched, with the data they would deliver (and the legend
    tells what hatching means where a bar is)."""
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
    if not all(policy["feasible"] for policy in comparison["policies"].values()):
        handles.append(Patch(facecolor="lightgray", label="infeasible: what it spends trying", **INFEASIBLE_BAR))
    axis.set_xticks(range(len(names)), names, rotation=15)
    axis.set_ylim(top=max(tops, default=1.0) * 1.3 or 1.0)
    axis.set_axisbelow(True)
    axis.set_ylabel("energy [kJ]")
    axis.set_title(f"{comparison['scenario']}: the optimum against today's policies ({data_MB:.2f} MB)")
    legend_outside(axis, handles=handles)
    return figure


def write_comparison_figure(comparison: dict, target: str | Path) -> Path:
    """Draw :func:`comparison_figure` into ``target`` (its suffix the format), atomically."""
    return save_figure(lambda: comparison_figure(comparison), target)


def write_sweep_savings_figure(sweep, rows: list[dict[str, str]], target: str | Path) -> Path:
    """Draw :func:`sweep_savings_figure` into ``target``, atomically."""
    return save_figure(lambda: sweep_savings_figure(sweep, rows), target)


def sweep_savings_figure(sweep, rows: list[dict[str, str]]) -> Figure:
    """What the optimum saves against each baseline (``outputs: {compare: true}``), of its total and of its
    transmit energy [%], against the first swept key in words and its unit; one line per baseline and
    combination of the other keys; where a baseline is infeasible it has no value, and an x in its colour
    in a strip under the panels. The legend is below the panels."""
    first, others = sweep.axes[0], sweep.axes[1:]
    x_of, numeric = _x_of(first)
    policies = list(dict.fromkeys(column.removesuffix("_saves_total") for column in (rows[0] if rows else {})
                                  if column.endswith("_saves_total")))
    groups = _groups(sweep, rows)
    infeasible = {policy: [(g, [x_of(q) for q, r in members if r.get(f"{policy}_feasible") == "False"])
                           for g, members in enumerate(groups.values())] for policy in policies}
    any_infeasible = any(points for policy in policies for _, points in infeasible[policy])
    figure = new_figure("sweep")
    panels, strip = _panels_and_strip(figure, 2, ["baseline infeasible"] if any_infeasible else [])
    styles = ("-", "--", ":", "-.")
    handles = []
    for p, policy in enumerate(policies):
        for g, (group, members) in enumerate(groups.items()):
            saved = [(q, r) for q, r in members if r["status"] == "optimal" and r.get(f"{policy}_saves_total")]
            if not saved and not infeasible[policy][g][1]:
                continue  # the baseline does not apply here
            name = ", ".join([policy, *(sweep.value_label(axis, i) for axis, i in zip(others, group, strict=True))])
            line = {"marker": "o", "markersize": 3, "color": node_color(p),
                    "linestyle": styles[g % len(styles)] if numeric else "none"}
            for kind, panel in zip(("total", "transmit"), panels, strict=True):
                shown = sorted(((q, r) for q, r in saved if r.get(f"{policy}_saves_{kind}")),
                               key=lambda pair: x_of(pair[0]))
                panel.plot([x_of(q) for q, _ in shown], [100 * float(r[f"{policy}_saves_{kind}"]) for _, r in shown],
                           **line)
            handles.append(Line2D([], [], **line, label=name) if saved else
                           Line2D([], [], color=node_color(p), linestyle="none", **UNSOLVED["infeasible"],
                                  label=f"{name}: infeasible throughout"))
    panels[0].set_ylabel("optimum saves, of the total [%]")
    panels[1].set_ylabel("optimum saves, of the transmit energy [%]")
    for p, policy in enumerate(policies):
        for g, points in infeasible[policy]:
            _strip_markers(strip, points, 0, p * len(groups) + g, len(policies) * len(groups), UNSOLVED["infeasible"],
                           node_color(p))
    _legend_below(figure, handles)
    _label_x(strip or panels[-1], sweep, first, numeric)
    figure.suptitle(f"the optimum against today's policies, over {sweep.axis_name(first)}")
    return figure
