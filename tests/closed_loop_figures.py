"""The figures README.md quotes for ``aerocomm simulate`` on the shipped closed-loop scenarios.

A simulation is deterministic for its seed, but the scenarios' full runs take minutes, too long
for the test suite. So ``results/closed_loop_runs.json`` records every run of both scenarios (each
policy's energy and delivered fraction, as :func:`record_of` takes them from a
:class:`~aerocomm_cli.analysis.simulation.SimulationResult`); ``tests/bench_simulation.py`` (``make bench``)
computes the runs and rewrites it. The README's figures are read from its section
``## Closed loop`` (:func:`quoted`) and compared with the same figures of the record
(:func:`disagreements`); tests/test_readme_closed_loop.py also flies a few recorded runs again.

Timings are not deterministic: the README quotes them as ``make bench`` measured them, and
nothing here reads them.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from aerocomm_cli.analysis.simulation import SHORT_FRACTION, SimulationResult
from aerocomm_cli.analysis.simulation.world import POLICIES

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RECORD = ROOT / "results" / "closed_loop_runs.json"
SINGLE, MAC = "closed_loop_single_node", "closed_loop_two_node_mac"
"""The scenarios of the README's section, by file stem (``scenarios/<stem>.yaml``)."""
SECTION = "## Closed loop: when the channel is not what the plan assumed"
STALE = ("results/closed_loop_runs.json is not what the program flies now: rewrite it with `.venv/bin/python "
         "tests/bench_simulation.py` (part of `make bench`), then quote what it prints in README.md")


def record_of(result: SimulationResult) -> dict[str, Any]:
    """What the record keeps of one simulation: its runs and seed, the nominal plan's energy, and per
    policy every run's energy [J] and delivered fraction."""
    return {
        "runs": len(result.runs),
        "seed": result.simulation.seed,
        "nominal_total_J": result.nominal.total_J,
        "policies": {policy: {"total_J": [run.flights[policy].total_J for run in result.runs],
                              "delivered_fraction": [run.flights[policy].delivered_fraction for run in result.runs]}
                     for policy in POLICIES},
    }


def write_record(results: dict[str, SimulationResult], path: Path = RECORD) -> None:
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps({name: record_of(result) for name, result in results.items()}, indent=1) + "\n",
                    encoding="utf-8")


def read_record(path: Path = RECORD) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8"))


def summarize(entry: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Per policy the figures of :func:`aerocomm_cli.analysis.simulation.aggregate` that the README quotes, from a
    record's runs: delivered fraction (min, mean), runs short, energy mean [J], energy above the
    clairvoyant's (mean, p95)."""
    clairvoyant = np.array(entry["policies"]["clairvoyant"]["total_J"])
    figures = {}
    for policy, runs in entry["policies"].items():
        energy, delivered = np.array(runs["total_J"]), np.array(runs["delivered_fraction"])
        above = (energy - clairvoyant) / clairvoyant
        figures[policy] = {"delivered_min": float(delivered.min()), "delivered_mean": float(delivered.mean()),
                           "runs_short": int(np.count_nonzero(delivered < SHORT_FRACTION)),
                           "energy_mean_J": float(energy.mean()), "above_mean": float(above.mean()),
                           "above_p95": float(np.quantile(above, 0.95))}
    return figures


def percent(fraction: float, sign: bool = False) -> str:
    """As the README writes a fraction: one decimal and a space before ``%`` (``+10.5 %``)."""
    return f"{100 * fraction:{'+' if sign else ''}.1f} %"


def section(readme: str) -> str:
    """The README's closed-loop section, its lines joined by single spaces."""
    start = readme.index(SECTION)
    end = readme.find("\n## ", start + len(SECTION))
    return " ".join(readme[start:end if end >= 0 else None].split())


def _one(pattern: str, text: str, what: str) -> tuple[str, ...]:
    found = re.findall(pattern, text)
    if len(found) != 1:
        raise AssertionError(f"README.md's closed-loop section quotes {what} {len(found)} times, expected once "
                             f"(looked for /{pattern}/)")
    return found[0] if isinstance(found[0], tuple) else (found[0],)


def quoted(readme: str) -> dict[str, str]:
    """Every deterministic figure the README's closed-loop section quotes, by name, as it writes it."""
    text = section(readme)
    figures = {}
    (figures["single: data"], figures["single: share of the nominal capacity"], figures["single: runs"],
     figures["single: seed"], figures["single: errors"]) = _one(
        r"whose ([\d.]+ MB) are (\d+ %) of what the nominal channel carries; (\d+) runs of seed (\d+), ([^)]*)\)",
        text, "the single node's set-up")
    rows = re.findall(r"\| (open-loop|closed-loop|clairvoyant) \| (.*?) / (.*?) \| (\d+) \| ([\d.]+) \| (.*?) \|",
                      text)
    if sorted(row[0] for row in rows) != sorted(POLICIES):
        raise AssertionError(f"README.md's closed-loop table has rows for {[row[0] for row in rows]}, expected one "
                             f"per policy {POLICIES}")
    for policy, least, mean, short, energy, above in rows:
        figures[f"single: {policy} delivered least"], figures[f"single: {policy} delivered mean"] = least, mean
        figures[f"single: {policy} runs short"], figures[f"single: {policy} energy mean [kJ]"] = short, energy
        figures[f"single: {policy} above clairvoyant"] = above
    figures["single: clairvoyant runs short (text)"], figures["single: runs (text)"], figures["single: data (text)"] \
        = _one(r"In (\d+) of the (\d+) worlds not even the clairvoyant can carry the ([\d.]+ MB)", text,
               "the clairvoyant's shortfalls")
    figures["mac: runs"], figures["mac: seed"] = _one(r"\(`closed_loop_two_node_mac\.yaml`, (\d+) runs of seed (\d+)",
                                                      text, "the MAC's runs")
    (figures["mac: open-loop runs short"], figures["mac: open-loop delivered least"],
     figures["mac: closed-loop runs short"], figures["mac: closed-loop above clairvoyant mean"],
     figures["mac: closed-loop above clairvoyant p95"]) = _one(
        r"falls short in (\d+) runs \(([\d.]+ %) of the data at worst\), the closed loop in (\w+), at "
        r"([+-][\d.]+ %) \(mean\) and ([+-][\d.]+ %) \(p95\) above the clairvoyant", text, "the MAC's figures")
    return figures


def computed(record: dict[str, Any], simulations: dict[str, Any], single_capacity_bits: float,
             single_data_bits: float) -> dict[str, str]:
    """The figures :func:`quoted` reads, as the README would write them for ``record`` and the scenarios'
    ``simulation`` sections (``simulations``, by stem) and the single node's capacity and data."""
    single, mac = summarize(record[SINGLE]), summarize(record[MAC])
    settings = simulations[SINGLE]
    truth = settings.truth
    data = f"{single_data_bits / 8e6:g} MB"
    figures = {"single: data": data, "single: data (text)": data,
               "single: share of the nominal capacity": f"{100 * single_data_bits / single_capacity_bits:.0f} %",
               "single: runs": str(settings.runs), "single: seed": str(settings.seed),
               "single: errors": f"{truth.gain_error.std:g} dB gain error, {truth.path_loss_exponent_error.std:g} "
                                 f"exponent error, {truth.shadowing.std:g} dB shadowing over "
                                 f"{truth.shadowing.correlation_distance:g} m, {truth.speed_error.std:g} m/s speed "
                                 f"error, {settings.measurement_noise:g} dB measurement noise"}
    for policy, entry in single.items():
        figures[f"single: {policy} delivered least"] = percent(entry["delivered_min"])
        figures[f"single: {policy} delivered mean"] = percent(entry["delivered_mean"])
        figures[f"single: {policy} runs short"] = str(entry["runs_short"])
        figures[f"single: {policy} energy mean [kJ]"] = f"{entry['energy_mean_J'] / 1e3:.1f}"
        figures[f"single: {policy} above clairvoyant"] = ("0" if policy == "clairvoyant" else
                                                          f"{percent(entry['above_mean'], True)} / "
                                                          f"{percent(entry['above_p95'], True)}")
    figures["single: clairvoyant runs short (text)"] = str(single["clairvoyant"]["runs_short"])
    figures["single: runs (text)"] = str(record[SINGLE]["runs"])
    figures["mac: runs"], figures["mac: seed"] = str(simulations[MAC].runs), str(simulations[MAC].seed)
    figures["mac: open-loop runs short"] = str(mac["open-loop"]["runs_short"])
    figures["mac: open-loop delivered least"] = percent(mac["open-loop"]["delivered_min"])
    figures["mac: closed-loop runs short"] = str(mac["closed-loop"]["runs_short"] or "none")
    figures["mac: closed-loop above clairvoyant mean"] = percent(mac["closed-loop"]["above_mean"], True)
    figures["mac: closed-loop above clairvoyant p95"] = percent(mac["closed-loop"]["above_p95"], True)
    return figures


def disagreements(readme: str, record: dict[str, Any]) -> list[str]:
    """Each figure the README quotes otherwise than the program computes it for ``record`` and the shipped
    scenarios, as ``name: README says x, the program y``; and each way the record is not of the scenarios
    as they are (its runs and seed)."""
    import aerocomm_cli as ac
    from aerocomm_cli.api import capacity

    scenarios = {name: ac.load(ROOT / "scenarios" / f"{name}.yaml") for name in (SINGLE, MAC)}
    simulations = {name: scenario.simulation for name, scenario in scenarios.items()}
    (node,) = scenarios[SINGLE].nodes
    single_capacity_bits = capacity(scenarios[SINGLE]).variable_speed_bits
    found = []
    for name in (SINGLE, MAC):
        settings, entry = simulations[name], record[name]
        if (entry["runs"], entry["seed"]) != (settings.runs, settings.seed):
            found.append(f"{name} has {entry['runs']} runs of seed {entry['seed']} in the record, "
                         f"{settings.runs} of seed {settings.seed} in the scenario; {STALE}")
    says, program = quoted(readme), computed(record, simulations, single_capacity_bits, node.data)
    found += [f"{name}: README says {says[name]!r}, the program {program[name]!r}" for name in program
              if says[name] != program[name]]
    return found
