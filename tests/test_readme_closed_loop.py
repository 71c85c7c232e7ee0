"""README.md's closed-loop figures are what ``aerocomm simulate`` computes for the shipped scenarios.

The scenarios' full runs take minutes; results/closed_loop_runs.json records every one of them
(``make bench`` rewrites it). The README is checked against the whole record, and the record against
the program by flying some of its runs again (tests/closed_loop_figures.py).
"""

from __future__ import annotations

import pytest

import aerocomm_cli as ac
from aerocomm_cli import pipeline
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.analysis.simulation import SimulationResult, aggregate, run_once
from aerocomm_cli.analysis.simulation.world import POLICIES
from closed_loop_figures import MAC, README, ROOT, SINGLE, STALE, disagreements, quoted, read_record, summarize

FLOWN_AGAIN = {SINGLE: (0, 2, 97), MAC: (3,)}
"""Runs flown again, by scenario: on the single node one where only the clairvoyant delivers
everything (0), one where no policy does (2) and the one that delivers least in the open and the
closed loop (97, the table's least); on the MAC the open loop's least (3)."""


def test_the_readme_quotes_the_figures_of_the_recorded_runs():
    found = disagreements(README.read_text(encoding="utf-8"), read_record())
    assert not found, "\n".join(found)


@pytest.mark.parametrize(("before", "after"), [("| 51 |", "| 50 |"), ("+10.5 % (mean)", "+10.2 % (mean)"),
                                               ("100 runs of seed 1", "100 runs of seed 2"),
                                               ("the closed loop in none", "the closed loop in 1")])
def test_a_figure_edited_in_the_readme_alone_disagrees(before, after):
    readme = README.read_text(encoding="utf-8")
    assert readme.count(before) == 1
    found = disagreements(readme.replace(before, after), read_record())
    assert len(found) == 1, found


def test_every_figure_of_the_table_and_the_text_is_read():
    figures = quoted(README.read_text(encoding="utf-8"))
    assert len([name for name in figures if name.startswith("single: ") and " runs short" in name]) == 4
    assert {name for name in figures if name.startswith("mac: ")} == {
        "mac: runs", "mac: seed", "mac: open-loop runs short", "mac: open-loop delivered least",
        "mac: closed-loop runs short", "mac: closed-loop above clairvoyant mean",
        "mac: closed-loop above clairvoyant p95"}


@pytest.mark.parametrize("name", [SINGLE, MAC])
def test_the_recorded_runs_are_what_the_program_flies(name):
    scenario = ac.load(ROOT / "scenarios" / f"{name}.yaml")
    recorded = read_record()[name]
    problem = build_problem(scenario)
    nominal = pipeline.solve(problem)
    assert nominal.total_J == pytest.approx(recorded["nominal_total_J"], rel=1e-9), STALE
    flown = [run_once(problem, nominal, scenario.simulation, run) for run in FLOWN_AGAIN[name]]
    for result in flown:
        for policy in POLICIES:
            flight, entry = result.flights[policy], recorded["policies"][policy]
            assert (flight.total_J, flight.delivered_fraction) == pytest.approx(
                (entry["total_J"][result.run], entry["delivered_fraction"][result.run]), rel=1e-7), \
                f"run {result.run}, {policy}: {STALE}"
    # The README's figures of these runs, from the record, are the ones the program aggregates of them.
    program = aggregate(SimulationResult(problem.name, scenario.simulation, nominal, flown, problem=problem))
    subset = {policy: {key: [values[run] for run in FLOWN_AGAIN[name]] for key, values in entry.items()}
              for policy, entry in recorded["policies"].items()}
    for policy, figures in summarize({"policies": subset}).items():
        theirs = program["policies"][policy]
        assert figures == pytest.approx({
            "delivered_min": theirs["delivered_fraction"]["min"],
            "delivered_mean": theirs["delivered_fraction"]["mean"],
            "runs_short": theirs["runs_short"], "energy_mean_J": theirs["energy_J"]["mean"],
            "above_mean": theirs["energy_above_clairvoyant_rel"]["mean"],
            "above_p95": theirs["energy_above_clairvoyant_rel"]["p95"]}, rel=1e-7, abs=1e-12), policy
