"""Reproduction of the paper's Section V: every published number next to ours.

:func:`reproduce` solves the paper's cases from the shipped scenarios, compares
each figure the paper prints with ours within a stated tolerance, and writes
``reproduction.md`` and the figures a reader of the paper would compare.
"""

from __future__ import annotations

import shutil
import tempfile
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aerocomm_cli import __version__
from aerocomm_cli.io import examples
from aerocomm_cli.analysis.capacity import single_node_capacity
from aerocomm_cli.errors import InfeasibleError
from aerocomm_cli.io.files import atomic_path, make_folder
from aerocomm_cli.figures.overview import write_comparison_figure
from aerocomm_cli.figures.plots import write_figures
from aerocomm_cli.model.prices import describe_data
from aerocomm_cli.pipeline import solve_scenario
from aerocomm_cli.scenario.sources import load
from aerocomm_cli.core.units import BITS_PER_MB, J_PER_KJ

@dataclass(frozen=True)
class Row:
    """One published number and ours.

    Attributes
    ----------
    case, quantity : str
    paper : str
        As the paper prints it.
    ours : str
    relative_difference : float or None
        ours / paper - 1, where both are numbers.
    tolerance : str
        What counts as reproduced.
    ok : bool
    """

    case: str
    quantity: str
    paper: str
    ours: str
    relative_difference: float | None
    tolerance: str
    ok: bool


def _compare(
    case: str, quantity: str, paper: float, ours: float, rtol: float, unit: str, digits: int = 2,
    paper_text: str | None = None,
) -> Row:
    difference = ours / paper - 1
    return Row(case, quantity, paper_text or f"{paper:.{digits}f} {unit}", f"{ours:.{digits}f} {unit}", difference,
               f"±{rtol:.1%}", abs(difference) <= rtol)


PAPER_SCENARIOS = ("paper_single_node", "paper_two_node_mac")
"""The examples :func:`reproduce` solves: the paper's single node and its two-node MAC."""


def reproduce(scenarios: Path | None, output: Path) -> list[Row]:
    """Solve the paper's cases; write ``output/reproduction.md`` and ``output/figures/``.

    ``scenarios`` is a folder holding :data:`PAPER_SCENARIOS` as ``.yaml`` files; ``None`` takes the
    ones shipped with the package (:mod:`aerocomm_cli.io.examples`), so it runs from any folder.
    """
    with ExitStack() as stack:
        if scenarios is None:
            single_path, mac_path = (stack.enter_context(examples.example_path(name)) for name in PAPER_SCENARIOS)
        else:
            single_path, mac_path = (Path(scenarios) / f"{name}.yaml" for name in PAPER_SCENARIOS)
        return _reproduce(single_path, mac_path, output)


def _reproduce(single_path: Path, mac_path: Path, output: Path) -> list[Row]:
    rows: list[Row] = []

    single = solve_scenario(load(single_path))
    node = single.node("U1")
    case = "one node, 75 MB, 30..100 km/h"
    rows += [
        _compare(case, "total energy", 309.50, single.total_J / J_PER_KJ, 0.005, "kJ"),
        _compare(case, "transmit energy", 105.05, single.transmit_J / J_PER_KJ, 0.01, "kJ"),
        _compare(case, "propulsion energy", 204.51, single.propulsion_J / J_PER_KJ, 0.01, "kJ"),
        _compare(case, "extra propulsion over 65 km/h cruise", 48.01, node.extra_propulsion_J / J_PER_KJ, 0.03, "kJ"),
    ]
    try:
        solve_scenario(load(single_path, ["nodes.U1.speed=65 km/h"]))
        rows.append(Row("one node, 75 MB, fixed 65 km/h", "feasibility", "infeasible", "solved", None, "exact", False))
    except InfeasibleError as error:
        rows.append(Row("one node, 75 MB, fixed 65 km/h", "feasibility", "infeasible",
                        f"infeasible (at most {error.limit_bits / BITS_PER_MB:.2f} MB)", None, "exact",
                        error.limit_bits is not None))

    limits = single_node_capacity(single.problem)
    rows += [
        _compare("most data, 30..100 km/h", "data", 78, limits.variable_speed_bits / BITS_PER_MB, 0.005, "MB",
                 paper_text="78 MB"),
        _compare("most data, fixed 65 km/h", "data", 56, limits.fixed_speed_bits / BITS_PER_MB, 0.005, "MB",
                 paper_text="approximately 56 MB"),
        _compare("most data, fixed 65 km/h", "transmit energy used", 120.00, limits.fixed_speed_transmit_J / J_PER_KJ,
                 0.001, "kJ"),
        Row("most data", "gain of a free speed profile", "at least 30%", f"{limits.gain_percent:.1f}%", None,
            ">= 30%", limits.gain_percent >= 30),
    ]

    mac = solve_scenario(load(mac_path))
    case = "two nodes, 25 MB each, fixed 65 km/h"
    rows += [
        _compare(case, "U1 transmit energy", 52.707, mac.node("U1").transmit_J / J_PER_KJ, 0.005, "kJ", 3),
        _compare(case, "U2 transmit energy", 26.77, mac.node("U2").transmit_J / J_PER_KJ, 0.005, "kJ", 2),
    ]
    rho = mac.decoding[0].rho
    largest_rho = float(np.nanmax(np.abs(rho)))
    rows.append(Row(case, "SIC priority ρ(t) while both transmit", "0", f"at most {largest_rho:.1e}", None,
                    "≤ 0.01", largest_rho <= 0.01))
    mac_ipopt = solve_scenario(load(mac_path), method="transcription")
    rows.append(Row(case, "Ipopt iterations", "42", str(mac_ipopt.stats.iterations), None, "(for information)", True))
    for case, solution in (("one node, 75 MB, 30..100 km/h", single), ("two nodes, 25 MB each, fixed 65 km/h", mac),
                           ("two nodes, by transcription", mac_ipopt)):
        rows.append(Row(case, "independent verification (aerocomm's own)", "", _verdict(solution), None,
                        "passes, certified global", solution.status == "optimal" and solution.certified_global))

    comparisons = [(f"one node, {mb} MB, 30..100 km/h", f"comparison_single_node_{mb}MB.png",
                    _compared(solve_scenario(load(single_path, [f"nodes.U1.data={mb} MB"])))) for mb in (30, 50)]
    comparisons.append(("two nodes, 25 MB each, fixed 65 km/h", "comparison_two_node_mac.png", _compared(mac)))
    _write(output, rows, single, mac, mac_ipopt, comparisons)
    return rows


def _compared(solution):
    """The optimum against today's policies (:mod:`aerocomm_cli.analysis.compare`), as ``comparison.json``'s mapping."""
    from aerocomm_cli.analysis.compare import compare

    return compare(solution.problem, solution).summary()


def _verdict(solution) -> str:
    if solution.status != "optimal":
        return "failed: " + "; ".join(solution.failures)
    optimum = "certified global" if solution.certified_global else "local"
    return f"passed, {optimum}, data error {solution.check['data_error_rel']:.1e}"


def _how(solution) -> str:
    """How a solution was computed, from the solution itself; no timings, so that the committed
    report changes only when a result does (``make bench`` measures time)."""
    optimum = "certified global optimum" if solution.certified_global else "local optimum"
    stats = solution.stats
    return (f"method `{solution.method}` ({optimum}; {stats.solver}, {stats.iterations} iterations), "
            f"{stats.intervals} intervals")


def _write(output: Path, rows: list[Row], single, mac, mac_ipopt, comparisons=()) -> None:
    figures = output / "figures"
    with tempfile.TemporaryDirectory() as scratch:
        written = {}
        for solution in (single, mac):
            for figure in write_figures(solution, solution.problem, Path(scratch) / solution.scenario):
                written[solution.scenario, figure.stem] = figure
        chosen = {
            "fig3_single_node.png": written[single.scenario, "node_U1"],
            "single_node_energy.png": written[single.scenario, "energy"],
            "fig4_two_node_mac.png": written[mac.scenario, "mac_AP"],
            "two_node_capacity_region.png": written[mac.scenario, "capacity_region_AP"],
        }
        make_folder(figures)
        for name, source in chosen.items():
            with atomic_path(figures / name) as temporary:
                shutil.copyfile(source, temporary)
    for _, name, summary in comparisons:
        write_comparison_figure(summary, figures / name)
    with atomic_path(output / "reproduction.md") as temporary:
        temporary.write_text(markdown(rows, single, mac, mac_ipopt, list(chosen), comparisons), encoding="utf-8")


def comparison_markdown(comparisons) -> list[str]:
    """The section on today's policies: per case, each policy's energies and what the optimum saves."""
    lines = [
        "",
        "## Against today's policies",
        "",
        "`aerocomm compare` on the paper's cases: every baseline on the optimum's grid, exactly (the definitions "
        "are in the README, *Comparing with today's policies*). Savings: what the optimum saves, as a share of the "
        "policy's energy.",
    ]
    for case, figure, summary in comparisons:
        lines += ["", f"**{case}** (optimum: method `{summary['optimum']['method']}`)", "",
                  "| policy | delivers | transmit | propulsion | total | optimum saves (transmit) | "
                  "optimum saves (total) |", "|---|---|---|---|---|---|---|"]
        for name, policy in summary["policies"].items():
            energy, savings = policy["energy_J"], policy["savings"]
            delivered = policy["delivered_bits"]
            shown = "?" if delivered is None else f"{delivered / BITS_PER_MB:.2f} MB"
            lines.append(
                f"| {name} | {shown if policy['feasible'] else f'no: {shown}'} | {_kJ(energy['transmit'])} | "
                f"{_kJ(energy['propulsion'])} | {_kJ(energy['total'])} | "
                f"{_share(savings['transmit']) if name != 'optimal' else ''} | "
                f"{_share(savings['total']) if name != 'optimal' else ''} |")
        prices = summary["prices"]
        data = describe_data(prices)
        horizon = prices["horizon_J_per_s"]
        lines += ["", f"Marginal prices of the optimum: {data}"
                  + (f"; {horizon:.2f} J per second of horizon." if horizon is not None else "."), "",
                  f"![{case}: the optimum against today's policies](figures/{figure})"]
    return lines


def _kJ(energy_J: float | None) -> str:
    return "" if energy_J is None else f"{energy_J / J_PER_KJ:.2f} kJ"


def _share(fraction: float | None) -> str:
    return "" if fraction is None else f"{fraction:.1%}"


def markdown(rows: list[Row], single, mac, mac_ipopt, figures: list[str], comparisons=()) -> str:
    """The report as Markdown."""
    lines = [
        "# Reproduction of Faqir, Kerrigan and Gündüz (CDC 2017), Section V",
        "",
        f"Generated by `aerocomm reproduce` (aerocomm {__version__}; `make reproduce` writes it into `results/`). "
        "Every number the paper prints, next to ours.",
        "",
        "| case | quantity | paper | aerocomm | rel. diff. | tolerance | |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        difference = f"{row.relative_difference:+.2%}" if row.relative_difference is not None else ""
        lines.append(f"| {row.case} | {row.quantity} | {row.paper} | {row.ours} | {difference} | {row.tolerance} | "
                     f"{'ok' if row.ok else '**off**'} |")
    lines += [
        "",
        "How they were computed:",
        f"- one node: {_how(single)}. Refining the grid lowers the total towards its limit, 308.93 kJ: the "
        "last interval's speed sets the kinetic term, and it falls to 30 km/h as that interval shrinks.",
        "- fixed 65 km/h and the limits: decided in closed form before any solver runs (full power throughout, "
        "the time spent where the channel is best; refined until the limit converges).",
        f"- two nodes: {_how(mac)}; by transcription: {_how(mac_ipopt)}. The paper's 42 Ipopt iterations compare "
        f"with the transcription's {mac_ipopt.stats.iterations}.",
        "",
        "Figures (in `figures/` beside this report):",
        "",
    ]
    captions = {
        "fig3_single_node.png": "Fig. 3: the single node's transmit power and propulsion force; data rate and speed",
        "single_node_energy.png": "the single node's energy: transmit, drag work, kinetic energy change",
        "fig4_two_node_mac.png": "Fig. 4: the two-node MAC's transmit powers and rates, and the SIC priority ρ(t)",
        "two_node_capacity_region.png": "Fig. 2 at three instants: the pentagon, R(1), R(2) and the operating point",
    }
    for name in figures:
        lines += [f"![{captions[name]}](figures/{name})", "", f"*{captions[name]}*", ""]
    if comparisons:
        lines += comparison_markdown(comparisons) + [""]
    return "\n".join(lines)
