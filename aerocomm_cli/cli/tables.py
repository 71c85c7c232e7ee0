"""The command line's tables, built from the mappings the commands print with ``--json``.

Only the command line imports this module, in the commands that print a table (``import
aerocomm_cli.cli`` loads neither it nor the API: ``tests/test_startup.py``); it draws with rich,
imported by the first table drawn. Each table is
built from a JSON mapping (``summary.json``, ``comparison.json``, ``simulation.json``, the
``verify --json`` report), so ``show`` prints the same table from a file as the command
that wrote it.

Energies read in the unit each column's values read in (:func:`aerocomm_cli.api.energy_column`:
J, kJ or MJ, by the column's largest magnitude), and small values keep significant digits
(0.36 J in a kJ column is ``0.00036``, not ``0.000``); the header names the unit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from aerocomm_cli.api import (
    BITS_PER_MB,
    describe_data,
    energy_column,
    format_data,
    format_duration,
    format_speed,
    readable,
)

if TYPE_CHECKING:
    from rich.table import Table as RichTable

    from aerocomm_cli.api import NetworkCapacity, NodeCapacity, Problem


def Table(*args: Any, **kwargs: Any) -> RichTable:  # noqa: N802 - stands for rich's class, imported on first use
    """A :class:`rich.table.Table`; rich's table module is imported by the first command that draws one."""
    from rich.table import Table as RichTable

    return RichTable(*args, **kwargs)


def escape(text: str) -> str:
    """``text`` with rich markup escaped (:func:`rich.markup.escape`, imported on first use)."""
    from rich.markup import escape as escape_markup

    return escape_markup(text)


def megabytes(bits: float | None, decimals: int = 3, missing: str = "-") -> str:
    """Data in MB for tables, with significant digits where ``decimals`` would show 0."""
    return missing if bits is None else readable(bits / BITS_PER_MB, decimals)


def _energies(header: str, values_J: Sequence[float | None], decimals: int, missing: str = "") -> tuple[str, list[str]]:
    """``header`` with the unit of the column (``"transmit\\n[kJ]"``), and its cells."""
    unit, cells = energy_column(values_J, decimals, missing=missing)
    return f"{header}\n[{unit}]", cells


def optimality(certified_global: bool, duality_gap_J: float | None = None) -> str:
    """What a result claims: a certified global optimum (within its duality gap, where the method
    proves one) or a local one."""
    gap = f", duality gap {duality_gap_J:.2g} J" if duality_gap_J is not None else ""
    return ("certified global optimum" if certified_global else "local optimum") + gap


def prices_line(prices: Mapping[str, Any]) -> str:
    """The marginal prices of a summary (its ``prices`` mapping), in words."""
    data = describe_data(prices)
    horizon = prices["horizon_J_per_s"]
    return (f"marginal prices ({prices['source'] or 'none'}): one more MB of data: {data}; one more second of "
            f"horizon (paths fixed): {'-' if horizon is None else f'{horizon:.2f} J/s'}")


def _add_columns(table: RichTable, headers: Sequence[str], left: Sequence[str] = ()) -> None:
    for header in headers:
        table.add_column(escape(header), justify="left" if header in left else "right", overflow="fold")


def _grid_error_note(summary: dict[str, Any]) -> str:
    """``, grid error ...``: the bound on the optimum's distance to its grid limit, or that the method has none."""
    checks = summary.get("verification", {})
    if "grid_error_rel" not in checks:  # a failed solve's summary has no metrics
        return ""
    if checks["grid_error_rel"] is not None:
        return f", grid error at most {checks['grid_error_rel']:.2g}"
    change = checks.get("grid_change_rel")
    return f", grid error not bounded by {summary['method']}" + (
        f" (the optimum moved {change:.2g} from the coarser grid)" if change is not None else "")


def summary_table(summary: Mapping[str, Any], relaying: bool | None = None) -> RichTable:
    """A solve's table (the ``summary.json`` mapping): one row per node, and the network's totals.

    Parameters
    ----------
    summary
        The ``summary.json`` mapping (:func:`aerocomm_cli.model.solution.summary`).
    relaying
        Whether nodes may receive (a relayed and a to-APs column); default: whether any node relayed.
    """
    stats = summary["solver"]
    nodes = summary["nodes"]
    grids = stats.get("grids") or []
    caption = (f"method {summary['method']} ({optimality(summary['certified_global'], stats.get('duality_gap_J'))}); "
               f"{stats['solver']} {stats['return_status']}, {stats['iterations']} iterations, "
               f"{stats['solve_time_s']:.3f} s solve, {stats['intervals']} intervals"
               + (f" (grids {', '.join(str(grid) for grid in grids)})" if len(grids) > 1 else "")
               + _grid_error_note(summary) + "\n" + prices_line(summary["prices"]))
    table = Table(title=escape(f"{summary['scenario']}: {summary['status']}"), caption=escape(caption))
    if relaying is None:
        relaying = any(node["relayed_bits"] > 0 for node in nodes.values())
    rows = [(node_id, node) for node_id, node in nodes.items()]
    several = len(rows) > 1
    if several:
        energy = summary["energy_J"]
        rows.append(("all", {"data_bits": sum(n["data_bits"] for n in nodes.values()), "relayed_bits": None,
                             "delivered_bits": sum(n["delivered_bits"] for n in nodes.values()),
                             "transmit_J": energy["transmit"], "propulsion_J": energy["propulsion"],
                             "extra_propulsion_J": sum(n["extra_propulsion_J"] for n in nodes.values())}))
    columns: dict[str, list[str]] = {
        "node": [node_id for node_id, _ in rows],
        "data\n[MB]": [megabytes(node["data_bits"]) for _, node in rows],
        "relayed\n[MB]": [megabytes(node["relayed_bits"], missing="") for _, node in rows],
        "to APs\n[MB]" if relaying else "delivered\n[MB]": [megabytes(node["delivered_bits"]) for _, node in rows],
    }
    if not relaying:
        del columns["relayed\n[MB]"]
    for header, key in (("transmit", "transmit_J"), ("propulsion", "propulsion_J"),
                        ("extra\nprop.", "extra_propulsion_J"), ("total", None)):
        values = [node[key] if key else node["transmit_J"] + node["propulsion_J"] for _, node in rows]
        titled, cells = _energies(header, values, 3)
        columns[titled] = cells
    _add_columns(table, list(columns), left=("node",))
    for index in range(len(rows)):
        if several and index == len(rows) - 1:
            table.add_section()
        table.add_row(*(escape(cells[index]) for cells in columns.values()))
    return table


def comparison_table(comparison: Mapping[str, Any]) -> RichTable:
    """One row per policy (and per node of a network) of a ``comparison.json`` mapping: feasibility,
    data, energies, the optimum's savings."""
    optimum = comparison["optimum"]
    policies = comparison["policies"]
    caption = [f"optimal: method {optimum['method']} "
               f"({optimality(optimum['certified_global'], optimum.get('duality_gap_J'))}), {optimum['intervals']} "
               "intervals; the baselines on the same grid. ok: delivers every node's data; data: delivered to "
               "access points; tx: transmit; prop: propulsion; saves: what the optimum saves, of the policy's energy",
               prices_line(comparison["prices"])]
    if optimum.get("above_baselines"):
        caption.append(f"the (local) optimum spends more than {', '.join(optimum['above_baselines'])}")
    caption += [f"{name}: {note}" for name, note in comparison.get("notes", {}).items()
                if note and name in ("fly-hover-communicate", "orthogonal", "no-relaying")]
    table = Table(title=escape(f"{comparison['scenario']}: the optimum against today's policies"),
                  caption=escape("\n".join(caption)), show_edge=False, pad_edge=False)
    several = any(len(entry["nodes"]) > 1 for entry in policies.values())
    rows: list[tuple[str, Mapping[str, Any], dict[str, Any]]] = []  # (label, policy entry, energies)
    for name, entry in policies.items():
        energy = entry["energy_J"]
        rows.append((name, entry, {"tx": energy["transmit"], "prop": energy["propulsion"], "total": energy["total"]}))
        if several:
            for node_id, node in entry["nodes"].items():
                total = None if node["transmit_J"] is None or node["propulsion_J"] is None else (
                    node["transmit_J"] + node["propulsion_J"])
                rows.append((f"  {node_id}", {}, {"tx": node["transmit_J"], "prop": node["propulsion_J"],
                                                  "total": total}))
    energy_cells = {}
    for header in ("tx", "prop", "total"):
        titled, cells = _energies(header, [energies[header] for _, _, energies in rows], 1, missing="-")
        energy_cells[titled] = cells
    headers = ["policy", "ok", "data\n[MB]", *energy_cells, "saves\ntx", "saves\ntotal"]
    _add_columns(table, headers, left=("policy", "ok"))

    def share(value: float | None) -> str:
        return "" if value is None else f"{value:.1%}"

    for index, (label, entry, _) in enumerate(rows):
        if not entry:  # a node's row under its policy
            table.add_row(escape(label), "", "", *(cells[index] for cells in energy_cells.values()), "", "")
            continue
        if several and index:
            table.add_section()
        feasible = {True: "yes", False: "[bold red]no[/]", None: "n/a"}[entry["feasible"]]
        savings = entry.get("savings") or {}
        optimal = label == "optimal"
        table.add_row(escape(label), feasible, megabytes(entry["delivered_bits"], 2),
                      *(cells[index] for cells in energy_cells.values()),
                      "" if optimal else share(savings.get("transmit")), "" if optimal else share(savings.get("total")))
    return table


def simulation_table(summary: Mapping[str, Any]) -> RichTable:
    """One row per policy of a ``simulation.json`` mapping: data delivered, runs short, energy, energy
    above the clairvoyant optimum, replans."""
    policies = summary["policies"]
    estimator = summary["estimator"]
    if estimator == "measured-gain" and summary.get("measurement_noise_dB") is not None:
        estimator += f", {summary['measurement_noise_dB']:g} dB measurement noise"
    table = Table(title=f"{escape(summary['scenario'])}: {summary['runs']} runs, seed {summary['seed']}, re-planning "
                        f"every {summary['replan_every_s']:g} s ({escape(estimator)})",
                  caption=escape("delivered: fraction of the data, least-mean over runs; energy: total, mean and 95th "
                                 "percentile over runs; above: energy above the clairvoyant optimum of the same run"))
    energies = [entry["energy_J"][key] for key in ("mean", "p95") for entry in policies.values()]
    unit, cells = energy_column(energies, 1)  # one unit for both: a mean and its 95th percentile side by side
    means, p95s = cells[:len(policies)], cells[len(policies):]
    energy_header, p95_header = f"energy\n[{unit}]", f"p95\n[{unit}]"
    _add_columns(table, ("policy", "delivered", "short", energy_header, p95_header, "above", "above\np95", "replans"),
                 left=("policy",))
    for index, (policy, entry) in enumerate(policies.items()):
        above = entry["energy_above_clairvoyant_rel"]
        table.add_row(escape(str(policy)),
                      f"{entry['delivered_fraction']['min']:.1%}-{entry['delivered_fraction']['mean']:.1%}",
                      str(entry["runs_short"]), means[index], p95s[index], f"{above['mean']:+.1%}",
                      f"{above['p95']:+.1%}", f"{entry['replans']['mean']:.0f}")
    return table


def verification_table(report: Mapping[str, Any]) -> RichTable:
    """Every metric of a ``verify --json`` report with its threshold; failed rows marked."""
    table = Table(title=escape(f"{report['file']}: {'verified' if report['passed'] else 'FAILS verification'}"))
    table.add_column("check")
    table.add_column("value", justify="right")
    table.add_column("threshold", justify="right")
    table.add_column("")
    for key, metric in report["metrics"].items():
        value, limit = metric["value"], metric["threshold"]
        table.add_row(escape(str(key)), "skipped" if value is None else f"{value:.3g}",
                      "" if limit is None else f"{limit:.3g}",
                      "FAIL" if metric["failed"] else ("ok" if limit is not None else ""))
    return table


def points_table(definition: Any) -> RichTable:
    """The points of a sweep (:class:`aerocomm_cli.runs.sweep.Sweep`), one row each, with the swept values as
    the sweep file writes them."""
    table = Table(title=escape(f"{definition.name}: {len(definition.points)} points"))
    table.add_column("point", justify="right")
    for axis in definition.axes:
        table.add_column(escape(axis.column), justify="right")
    for point in definition.points:
        table.add_row(str(point.index), *(escape(str(value)) for value in point.shown))
    return table


def node_capacity_table(problem: Problem, limits: NodeCapacity) -> RichTable:
    """One node's limits: with its speed range and at the fixed speed that flies its path in the horizon."""
    table = Table(
        title=escape(f"{problem.name}: feasibility limits in {format_duration(problem.horizon_s)}"),
        caption=("both limits are exact (certified global): full power all the way, time spent where the channel "
                 "is best" if limits.variable_speed_certified_global else "with thrust bounds the variable-speed "
                 "limit is a local optimum of the transcription; the fixed-speed limit is exact"),
    )
    unit, energies = energy_column([limits.variable_speed_transmit_J, limits.fixed_speed_transmit_J], 2)
    for header in ("node", "speed", "max data [MB]", f"transmit energy [{unit}]"):
        table.add_column(escape(header), justify="left" if header in ("node", "speed") else "right")
    node = problem.nodes[0]
    speeds = f"fixed {format_speed(node.speed_min_mps)}" if node.fixed_speed else (
        f"{format_speed(node.speed_min_mps)}..{format_speed(node.speed_max_mps)}")
    table.add_row(escape(str(limits.node_id)), speeds, megabytes(limits.variable_speed_bits, 2), energies[0])
    table.add_row("", f"fixed {format_speed(limits.fixed_speed_mps)}", megabytes(limits.fixed_speed_bits, 2),
                  energies[1])
    return table


def network_capacity_table(problem: Problem, limits: NetworkCapacity) -> RichTable:
    """A network's largest feasible scale of all data loads, with the speed ranges and at cruise speeds."""
    table = Table(
        title=escape(f"{problem.name}: largest feasible scale of all data loads in "
                     f"{format_duration(problem.horizon_s)}"),
        caption="at fixed (cruise) speeds the problem is convex: certified global",
    )
    for header in ("speeds", "scale", "optimum"):
        table.add_column(header, justify="right" if header == "scale" else "left")
    for label, scale, certified in (
        ("scenario's ranges", limits.variable_speed_scale, limits.variable_speed_certified_global),
        ("fixed cruise speeds", limits.fixed_speed_scale, True),
    ):
        table.add_row(label, f"{scale:.4f}", "certified global" if certified else "local")
    for node in problem.nodes:
        table.add_row(escape(f"  {node.id}: {format_data(node.data_bits)}"),
                      format_data(node.data_bits * limits.variable_speed_scale), "")
    return table


TABLE_OF_KIND: dict[str, Callable[[Mapping[str, Any]], RichTable]] = {
    "solution": summary_table,
    "summary": summary_table,
    "comparison": comparison_table,
    "simulation": simulation_table,
    "simulation-summary": simulation_table,
}
"""The table ``aerocomm show`` prints for each kind of result (:func:`aerocomm_cli.api.read_mapping`)."""
