"""How results show at a prompt and in a notebook: a few lines of text (``repr``) and an HTML table
(``_repr_html_``), no arrays.

Each is built from the JSON mapping the command line prints with ``--json`` (``summary.json``,
``comparison.json``, ``simulation.json``), so a notebook shows what ``aerocomm show`` shows; energies
read in the unit each column's values read in (:func:`aerocomm_cli.core.units.energy_column`). Plain HTML,
escaped: the library knows no rich (only the command line does).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from html import escape
from typing import TYPE_CHECKING, Any

from aerocomm_cli.core.units import BITS_PER_MB, energy_column, format_energy, readable

if TYPE_CHECKING:
    from aerocomm_cli.analysis.compare import Comparison
    from aerocomm_cli.scenario import Scenario
    from aerocomm_cli.analysis.simulation import SimulationResult
    from aerocomm_cli.model.solution import Solution

_NAMED_NODES = 4
"""A description names this many nodes, then counts the rest."""


def node_list(ids: Sequence[str]) -> str:
    """``1 node (U1)``, ``3 nodes (S1, S2, R)``, ``64 nodes (U1, U2, U3, U4, ... U64)``."""
    shown = list(ids) if len(ids) <= _NAMED_NODES + 1 else [*ids[:_NAMED_NODES], "...", ids[-1]]
    return f"{len(ids)} node{'s' if len(ids) != 1 else ''} ({', '.join(shown)})"


def _claim(certified_global: bool) -> str:
    return "certified global optimum" if certified_global else "local optimum"


def _verified(summary: Mapping[str, Any]) -> str:
    failures = summary["verification"]["failures"]
    return "verified" if not failures else f"fails {len(failures)} check{'s' if len(failures) != 1 else ''}: " + (
        "; ".join(failures)[:160])


def _count(number: int, thing: str) -> str:
    """``1 link``, ``2 links``."""
    return f"{number} {thing}{'s' if number != 1 else ''}"


def solution_text(solution: Solution) -> str:
    """A solution in a few lines: name, status, method, what it claims, energies, size, verification."""
    summary = solution.summary()
    energy = summary["energy_J"]
    return (f"<Solution {summary['scenario']}: {summary['status']}, method {summary['method']}, "
            f"{_claim(summary['certified_global'])}\n"
            f"  energy {format_energy(energy['total'])}: transmit {format_energy(energy['transmit'])}, "
            f"propulsion {format_energy(energy['propulsion'])}\n"
            f"  {node_list(list(summary['nodes']))}, {_count(len(solution.links), 'link')}, "
            f"{len(solution.time_s) - 1} intervals; {_verified(summary)}>")


def solution_html(solution: Solution) -> str:
    """The summary table of a solution (as ``aerocomm solve`` prints it), in HTML."""
    summary = solution.summary()
    nodes = summary["nodes"]
    rows = [[node_id, node] for node_id, node in nodes.items()]
    if len(rows) > 1:
        energy = summary["energy_J"]
        rows.append(["all", {"data_bits": sum(n["data_bits"] for n in nodes.values()),
                             "delivered_bits": sum(n["delivered_bits"] for n in nodes.values()),
                             "transmit_J": energy["transmit"], "propulsion_J": energy["propulsion"],
                             "extra_propulsion_J": sum(n["extra_propulsion_J"] for n in nodes.values())}])
    columns = {"node": [node_id for node_id, _ in rows],
               "data [MB]": [readable(node["data_bits"] / BITS_PER_MB) for _, node in rows],
               "delivered [MB]": [readable(node["delivered_bits"] / BITS_PER_MB) for _, node in rows]}
    for header, key in (("transmit", "transmit_J"), ("propulsion", "propulsion_J"),
                        ("extra propulsion", "extra_propulsion_J"), ("total", None)):
        unit, cells = energy_column([node[key] if key else node["transmit_J"] + node["propulsion_J"]
                                     for _, node in rows])
        columns[f"{header} [{unit}]"] = cells
    stats = summary["solver"]
    caption = (f"method {summary['method']} ({_claim(summary['certified_global'])}); {stats['solver']} "
               f"{stats['return_status']}, {stats['iterations']} iterations, {stats['intervals']} intervals; "
               f"{_verified(summary)}")
    return html_table(f"{summary['scenario']}: {summary['status']}", columns, caption)


def comparison_text(comparison: Comparison) -> str:
    """A comparison in a few lines: the optimum, and each policy's energy and what the optimum saves."""
    summary = comparison.summary()
    optimum = summary["optimum"]
    lines = [f"<Comparison {summary['scenario']}: the optimum (method {optimum['method']}, "
             f"{_claim(optimum['certified_global'])}, {optimum['intervals']} intervals) against "
             f"{len(summary['policies']) - 1} policies"]
    width = max(len(name) for name in summary["policies"])
    for name, entry in summary["policies"].items():
        total = entry["energy_J"]["total"]
        energy = "-" if total is None else format_energy(total)
        saves = entry["savings"]["total"]
        if entry["feasible"] is False:
            delivered = entry["delivered_bits"]
            outcome = "infeasible" + ("" if delivered is None else f": delivers {delivered / BITS_PER_MB:.2f} of "
                                      f"{summary['data_bits'] / BITS_PER_MB:.2f} MB")
        else:
            outcome = "" if name == "optimal" or saves is None else f"the optimum saves {saves:.1%}"
        lines.append(f"  {name:<{width}}  {energy:>10}  {outcome}".rstrip())
    return "\n".join(lines) + ">"


def comparison_html(comparison: Comparison) -> str:
    """One row per policy: feasible, delivered data, energies, what the optimum saves; in HTML."""
    summary = comparison.summary()
    policies = summary["policies"]
    columns: dict[str, list[str]] = {
        "policy": list(policies),
        "delivers": [{True: "yes", False: "no", None: "n/a"}[entry["feasible"]] for entry in policies.values()],
        "data [MB]": ["-" if entry["delivered_bits"] is None else readable(entry["delivered_bits"] / BITS_PER_MB, 2)
                      for entry in policies.values()],
    }
    for header, key in (("transmit", "transmit"), ("propulsion", "propulsion"), ("total", "total")):
        unit, cells = energy_column([entry["energy_J"][key] for entry in policies.values()], 1, missing="-")
        columns[f"{header} [{unit}]"] = cells
    for key in ("transmit", "total"):
        columns[f"saves, {key}"] = ["" if name == "optimal" or entry["savings"][key] is None
                                    else f"{entry['savings'][key]:.1%}" for name, entry in policies.items()]
    optimum = summary["optimum"]
    return html_table(f"{summary['scenario']}: the optimum against today's policies", columns,
                      f"optimal: method {optimum['method']} ({_claim(optimum['certified_global'])}), "
                      f"{optimum['intervals']} intervals; the policies on the same grid")


def simulation_text(result: SimulationResult) -> str:
    """A simulation in a few lines: its runs, and per policy the data delivered and the energy."""
    summary = result.summary()
    lines = [f"<SimulationResult {summary['scenario']}: {summary['runs']} runs, seed {summary['seed']}, re-planning "
             f"every {summary['replan_every_s']:g} s ({summary['estimator']}); nominal plan "
             f"{summary['nominal']['method']}, {format_energy(summary['nominal']['total_J'])}"]
    for policy, entry in summary["policies"].items():
        lines.append(f"  {policy:<11}  delivered {entry['delivered_fraction']['mean']:.1%} on average "
                     f"({_count(entry['runs_short'], 'run')} short), energy {format_energy(entry['energy_J']['mean'])} "
                     f"on average, {entry['energy_above_clairvoyant_rel']['mean']:+.1%} above the clairvoyant")
    return "\n".join(lines) + ">"


def simulation_html(result: SimulationResult) -> str:
    """One row per policy of a simulation (as ``aerocomm simulate`` prints it), in HTML."""
    summary = result.summary()
    policies = summary["policies"]
    unit, cells = energy_column([entry["energy_J"][key] for key in ("mean", "p95") for entry in policies.values()], 1)
    columns = {
        "policy": list(policies),
        "delivered (least-mean)": [f"{entry['delivered_fraction']['min']:.1%}-{entry['delivered_fraction']['mean']:.1%}"
                                   for entry in policies.values()],
        "runs short": [str(entry["runs_short"]) for entry in policies.values()],
        f"energy [{unit}]": cells[:len(policies)],
        f"energy p95 [{unit}]": cells[len(policies):],
        "above clairvoyant": [f"{entry['energy_above_clairvoyant_rel']['mean']:+.1%}" for entry in policies.values()],
        "replans": [f"{entry['replans']['mean']:.0f}" for entry in policies.values()],
    }
    return html_table(f"{summary['scenario']}: {summary['runs']} runs, seed {summary['seed']}", columns,
                      f"re-planning every {summary['replan_every_s']:g} s ({summary['estimator']}); energy: total, "
                      "mean and 95th percentile over runs")


def scenario_text(scenario: Scenario) -> str:
    """A scenario in a few lines: name, nodes, access points, horizon, solver."""
    from aerocomm_cli.core.units import format_duration

    points = scenario.access_point_list()
    return (f"<Scenario {scenario.name}: {node_list([node.id for node in scenario.nodes])}, "
            f"{len(points)} access point{'s' if len(points) != 1 else ''}, horizon "
            f"{format_duration(scenario.horizon)}\n  solver: method {scenario.solver.method}, "
            f"{scenario.solver.intervals} intervals>")


def html_table(title: str, columns: Mapping[str, Sequence[str]], caption: str = "") -> str:
    """A plain HTML table: ``columns`` maps each header to its cells (the first column left-aligned,
    the others right-aligned); every text escaped."""
    headers = list(columns)
    count = len(next(iter(columns.values()), []))
    head = "".join(f"<th>{escape(header)}</th>" for header in headers)
    body = "".join(
        "<tr>" + "".join(f'<td style="text-align:{"left" if index == 0 else "right"}">'
                         f"{escape(str(columns[header][row]))}</td>" for index, header in enumerate(headers)) + "</tr>"
        for row in range(count))
    note = f'<p style="font-size:smaller">{escape(caption)}</p>' if caption else ""
    return (f"<div><table><caption><b>{escape(title)}</b></caption><thead><tr>{head}</tr></thead>"
            f"<tbody>{body}</tbody></table>{note}</div>")
