"""The command line's tables: as wide as they need where stdout is not a terminal, and energies in the
unit each column's values read in, never a nonzero value printed as 0."""

from __future__ import annotations

import json
import re

import pytest

from aerocomm_cli.cli import app
from aerocomm_cli.core.units import energy_column, energy_unit, format_energy, readable
from conftest import PAPER_SINGLE, SCENARIOS, the_result

FERRY = SCENARIOS / "ground_sensors_ferry.yaml"
NARROW = {"COLUMNS": "40"}
"""A terminal width no table fits in: where stdout is not a terminal it must not matter."""
UNIT_J = {"J": 1.0, "kJ": 1e3, "MJ": 1e6}


# --------------------------------------------------------------------------- the units of a column


@pytest.mark.parametrize(("values_J", "unit"), [
    ([0.36], "J"), ([0.36, 999.0], "J"), ([0.36, 1668.0, 211421.0], "kJ"), ([309572.16], "kJ"),
    ([3.2e6, 1.0], "MJ"), ([-48.7, 0.0], "J"), ([0.0, None], "kJ"),
])
def test_a_column_of_energies_reads_in_the_unit_of_its_largest_value(values_J, unit):
    assert energy_unit(values_J)[0] == unit


@pytest.mark.parametrize("value", [0.36e-3, 7.2e-5, 1e-6, 0.049, 0.5, 3.0, 123.456])
def test_a_small_nonzero_value_keeps_significant_digits(value):
    text = readable(value, 3)
    assert float(text) != 0 and float(text) == pytest.approx(value, rel=0.05), text


def test_round_off_of_zero_prints_as_zero_and_gaps_stay_empty():
    unit, cells = energy_column([1e-9, None, 2500.0], missing="-")
    assert (unit, cells) == ("kJ", ["0.000", "-", "2.500"])


def test_one_energy_is_written_in_the_unit_it_reads_in():
    assert (format_energy(309572.16), format_energy(0.36), format_energy(2.5e6)) == ("309.57 kJ", "0.36 J", "2.5 MJ")


# --------------------------------------------------------------------------- tables as printed


def _rows(output: str) -> dict[str, list[str]]:
    """The rows of a rich table by their first cell."""
    return {cells[0]: cells[1:] for line in output.splitlines() if line.startswith("│")
            for cells in [[cell.strip() for cell in line.split("│")[1:-1]]]}


def _headers(output: str) -> list[str]:
    """The column headers of a rich table, their lines joined."""
    lines = [line for line in output.splitlines() if line.startswith("┃")]
    columns = zip(*([cell.strip() for cell in line.split("┃")[1:-1]] for line in lines), strict=True)
    return [" ".join(part for part in column if part) for column in columns]


def test_the_papers_case_reads_in_kJ(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    assert _headers(result.stdout)[-4:] == ["transmit [kJ]", "propulsion [kJ]", "extra prop. [kJ]", "total [kJ]"]
    assert _rows(result.stdout)["U1"][-1] == "309.572"


def test_every_energy_a_solve_prints_is_the_summarys_in_the_column_unit(runner, tmp_path):
    """A ground sensor with 1 kB to send spends tenths of a joule beside a relay's hundreds of kJ: it does not
    print as 0.000."""
    result = runner.invoke(app, ["solve", str(FERRY), "--set", "nodes.S1.data=0.001 MB", "-o", str(tmp_path),
                                 "--no-plots"])
    assert result.exit_code == 0, result.output
    summary = json.loads((the_result(tmp_path, "ground-sensors-ferry") / "summary.json").read_text())
    headers, rows = _headers(result.stdout), _rows(result.stdout)
    keys = {"transmit": "transmit_J", "propulsion": "propulsion_J", "extra prop.": "extra_propulsion_J"}
    for column, header in enumerate(headers[1:]):
        name, unit = re.fullmatch(r"(.+) \[(\w+)\]", header).groups()
        if unit not in UNIT_J or name not in keys:
            continue
        for node_id, node in summary["nodes"].items():
            printed = float(rows[node_id][column]) * UNIT_J[unit]
            assert printed == pytest.approx(node[keys[name]], rel=5e-3, abs=1e-6), (node_id, header)
    assert 0 < float(rows["S1"][headers.index("transmit [kJ]") - 1]) < 1e-3


def test_the_comparison_prints_energies_in_units_that_keep_them(runner, tmp_path):
    result = runner.invoke(app, ["compare", str(FERRY), "--set", "nodes.S1.data=0.001 MB", "-o", str(tmp_path)],
                           env=NARROW)
    assert result.exit_code == 0, result.output
    comparison = json.loads((the_result(tmp_path, "ground-sensors-ferry") / "comparison.json").read_text())
    s1 = next(line for line in result.stdout.splitlines() if line.startswith("  S1"))
    transmit_J = comparison["policies"]["optimal"]["nodes"]["S1"]["transmit_J"]
    assert float(s1.split("│")[3]) == pytest.approx(transmit_J / 1e3, rel=5e-2)  # kJ, as its column


@pytest.mark.parametrize("command", [
    ["solve", str(FERRY), "--no-plots"],
    ["compare", str(SCENARIOS / "paper_two_node_mac.yaml")],
    ["simulate", str(SCENARIOS / "closed_loop_single_node.yaml"), "--runs", "2", "--jobs", "1", "--no-plots",
     "--set", "solver.intervals=100"],
], ids=["solve", "compare", "simulate"])
def test_tables_piped_take_the_width_they_need(runner, tmp_path, command):
    """Through a pipe (CliRunner's stdout is not a terminal), a terminal width of 40 columns cuts nothing."""
    result = runner.invoke(app, [*command, "-o", str(tmp_path)], env=NARROW)
    assert result.exit_code == 0, result.output
    assert "…" not in result.stdout
    widths = {len(line) for line in result.stdout.splitlines() if line.startswith(("┏", "│", "└", "━"))}
    assert max(widths) > 40


def test_the_simulation_table_heads_its_columns_in_full(runner, tmp_path):
    result = runner.invoke(app, ["simulate", str(SCENARIOS / "closed_loop_single_node.yaml"), "--runs", "2", "--jobs",
                                 "1", "--no-plots", "--set", "solver.intervals=100", "-o", str(tmp_path)], env=NARROW)
    assert result.exit_code == 0, result.output
    assert _headers(result.stdout) == ["policy", "delivered", "short", "energy [kJ]", "p95 [kJ]", "above",
                                       "above p95", "replans"]
