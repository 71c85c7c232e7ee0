"""Sweep files: their JSON Schema (``aerocomm schema --sweep``) agrees with what ``load_sweep`` accepts, and
ranges ``{from, to, steps, scale: log}`` give geometrically spaced points, refused with one line naming the key."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import pytest
import yaml

from aerocomm_cli.cli import app
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.runs.sweep import load_sweep, read_rows, run_sweep, sweep_json_schema
from conftest import PAPER_SINGLE, SCENARIOS

SHIPPED_SWEEPS = sorted((SCENARIOS / "sweeps").glob("*.yaml"))
Validator = jsonschema.Draft202012Validator


def sweep_file(tmp_path: Path, vary: str, extra: str = "") -> Path:
    path = tmp_path / "sweep.yaml"
    path.write_text(f"name: s\nbase: {PAPER_SINGLE}\nset: {{solver.intervals: 60}}\nvary:\n  {vary}\n{extra}")
    return path


@pytest.fixture(scope="module")
def validator():
    schema = sweep_json_schema()
    Validator.check_schema(schema)
    return Validator(schema)


# --------------------------------------------------------------------------- the JSON Schema


def test_aerocomm_schema_sweep_prints_a_draft_2020_12_schema_of_sweep_files(runner):
    result = runner.invoke(app, ["schema", "--sweep"])
    assert result.exit_code == 0, result.output
    printed = json.loads(result.stdout)
    assert printed == sweep_json_schema()
    assert printed["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert printed["title"] == "aerocomm sweep file"
    assert set(printed["required"]) == {"base", "vary"}
    assert printed["$defs"]["Range"]["properties"]["scale"]["enum"] == ["linear", "log"]
    Validator.check_schema(printed)


def test_schema_with_both_flags_is_one_line(runner):
    result = runner.invoke(app, ["schema", "--sweep", "--summary"])
    assert result.exit_code == 1
    assert result.stderr.strip() == "error: --sweep: prints another schema than --summary: give one of them"


def test_there_are_shipped_sweeps():
    assert len(SHIPPED_SWEEPS) >= 3


@pytest.mark.parametrize("path", SHIPPED_SWEEPS, ids=lambda path: path.stem)
def test_every_shipped_sweep_validates_against_the_schema(validator, path):
    assert list(validator.iter_errors(yaml.safe_load(path.read_text()))) == []


ACCEPTED = {
    "a log range": {"vary": {"nodes.U1.data": {"from": "10 MB", "to": "70 MB", "steps": 4, "scale": "log"}}},
    "a linear range": {"vary": {"nodes.U1.data": {"from": "10 MB", "to": "70 MB", "steps": 4, "scale": "linear"}}},
    "plain numbers": {"vary": {"nodes.U1.data": {"from": 8e7, "to": 5.6e8, "steps": 3}}},
    "a list": {"vary": {"nodes.U1.speed": [{"min": "30 km/h", "max": "100 km/h"}, "65 km/h"]}},
    "zip and outputs": {"vary": {"nodes.U1.data": ["10 MB", "20 MB"], "solver.intervals": [60, 80]},
                        "mode": "zip", "outputs": {"solutions": True, "compare": False}},
}


@pytest.mark.parametrize("case", ACCEPTED)
def test_files_the_schema_accepts_load(validator, tmp_path, case):
    raw = {"name": "s", "base": str(PAPER_SINGLE), **ACCEPTED[case]}
    assert list(validator.iter_errors(raw)) == []
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert load_sweep(path).points


REFUSED = {
    "unknown key": ({"nmae": "s"}, "nmae"),
    "no vary": ({"vary": None}, "vary"),
    "empty vary": ({"vary": {}}, "vary"),
    "empty list": ({"vary": {"nodes.U1.data": []}}, "vary.nodes.U1.data"),
    "unknown range key": ({"vary": {"nodes.U1.data": {"from": 1, "to": 2, "steps": 2, "base": 10}}},
                          "vary.nodes.U1.data.base"),
    "no steps": ({"vary": {"nodes.U1.data": {"from": "10 MB", "to": "70 MB"}}}, "vary.nodes.U1.data.steps"),
    "fractional steps": ({"vary": {"nodes.U1.data": {"from": "10 MB", "to": "70 MB", "steps": 2.5}}},
                         "vary.nodes.U1.data.steps"),
    "steps as text": ({"vary": {"nodes.U1.data": {"from": "10 MB", "to": "70 MB", "steps": "4"}}},
                      "vary.nodes.U1.data.steps"),
    "zero steps": ({"vary": {"nodes.U1.data": {"from": "10 MB", "to": "70 MB", "steps": 0}}},
                   "vary.nodes.U1.data.steps"),
    "unknown scale": ({"vary": {"nodes.U1.data": {"from": "10 MB", "to": "70 MB", "steps": 3, "scale": "ln"}}},
                      "vary.nodes.U1.data.scale"),
    "an end that is no number": ({"vary": {"nodes.U1.data": {"from": "lots", "to": "70 MB", "steps": 3}}},
                                 "vary.nodes.U1.data"),
    "unknown mode": ({"mode": "every"}, "mode"),
    "unknown output": ({"outputs": {"solution": True}}, "outputs.solution"),
}


@pytest.mark.parametrize("case", REFUSED)
def test_what_the_schema_refuses_load_sweep_refuses_too(validator, tmp_path, case):
    change, key_path = REFUSED[case]
    raw = {"name": "s", "base": str(PAPER_SINGLE), "vary": {"nodes.U1.data": ["10 MB"]}, **change}
    raw = {key: value for key, value in raw.items() if value is not None}
    assert list(validator.iter_errors(raw)), case
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ScenarioError) as raised:
        load_sweep(path)
    assert raised.value.key_path.startswith(key_path), (raised.value.key_path, str(raised.value))


# --------------------------------------------------------------------------- ranges with scale: log


def test_a_log_range_is_a_geometric_progression_in_the_unit_of_from(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, "radio.bandwidth: {from: 10 kHz, to: 1 MHz, steps: 5, scale: log}"))
    (axis,) = sweep.axes
    assert axis.column == "radio.bandwidth [kHz]"
    assert list(axis.shown) == [10.0, 31.6227766017, 100.0, 316.227766017, 1000.0]
    ratios = [later / earlier for earlier, later in zip(axis.shown, axis.shown[1:])]
    assert all(math.isclose(ratio, 10**0.5, rel_tol=1e-10) for ratio in ratios)
    assert [value for _, value in (point.settings[0] for point in sweep.points)] == list(axis.values)


def test_a_linear_range_is_the_default_and_evenly_spaced(tmp_path):
    linear = load_sweep(sweep_file(tmp_path, "nodes.U1.data: {from: 10 MB, to: 70 MB, steps: 4}")).axes[0]
    explicit = load_sweep(sweep_file(tmp_path, "nodes.U1.data: {from: 10 MB, to: 70 MB, steps: 4, scale: linear}"))
    assert list(linear.shown) == list(explicit.axes[0].shown) == [10.0, 30.0, 50.0, 70.0]


def test_a_log_range_runs_and_its_rows_have_the_values(tmp_path):
    path = sweep_file(tmp_path, "nodes.U1.data: {from: 8 MB, to: 72 MB, steps: 3, scale: log}")
    rows = read_rows(run_sweep(load_sweep(path), tmp_path / "out", jobs=1) / "sweep.csv")
    assert [float(row["nodes.U1.data [MB]"]) for row in rows] == [8.0, 24.0, 72.0]
    assert [row["status"] for row in rows] == ["optimal"] * 3
    energies = [float(row["total_energy [kJ]"]) for row in rows]
    assert energies == sorted(energies)  # more data, more energy


@pytest.mark.parametrize(("vary", "key_path", "message"), [
    ("nodes.U1.data: {from: 0 MB, to: 70 MB, steps: 4, scale: log}", "vary.nodes.U1.data.scale",
     "log spacing needs from and to above 0, got 0 MB and 70 MB"),
    ("nodes.U1.lateral: {from: -10 km, to: -1 km, steps: 3, scale: log}", "vary.nodes.U1.lateral.scale",
     "log spacing needs from and to above 0, got -10 km and -1 km"),
    ("nodes.U1.lateral: {from: -10 km, to: 1 km, steps: 3, scale: log}", "vary.nodes.U1.lateral.scale",
     "log spacing needs from and to above 0"),
    ("nodes.U1.data: {from: 10 MB, to: 70 km, steps: 4, scale: log}", "vary.nodes.U1.data.to",
     "'70 km' cannot be converted to MB"),
    ("nodes.U1.data: {from: 10 MB, to: 70, steps: 4, scale: log}", "vary.nodes.U1.data.to",
     "expected a value in MB, like the first one"),
    ("nodes.U1.data: {from: 10 MB, to: 70 MB, steps: 2.5, scale: log}", "vary.nodes.U1.data.steps",
     "expected a whole number of steps, like 10, got 2.5"),
    ("nodes.U1.data: {from: 10 MB, to: 70 MB, steps: '4'}", "vary.nodes.U1.data.steps",
     "expected a whole number of steps, like 10, got '4'"),
    ("nodes.U1.data: {from: 10 MB, to: 70 MB, steps: true}", "vary.nodes.U1.data.steps",
     "expected a whole number of steps, like 10, got True"),
    ("nodes.U1.data: {from: 10 MB, to: 70 MB, steps: 1, scale: log}", "vary.nodes.U1.data.steps",
     "1 step gives only 'from', never 'to'"),
    ("nodes.U1.data: {from: 10 MB, to: 70 MB, steps: 200000}", "vary.nodes.U1.data.steps",
     "expected at most 100000 steps"),
    ("nodes.U1.data: {from: 10 MB, to: 70 MB, steps: 4, scale: logarithmic}", "vary.nodes.U1.data.scale",
     "expected linear or log, got 'logarithmic'"),
])
def test_a_bad_range_is_one_line_naming_the_key(runner, tmp_path, vary, key_path, message):
    result = runner.invoke(app, ["sweep", str(sweep_file(tmp_path, vary)), "--dry-run"])
    assert result.exit_code == 1, result.output
    line = result.stderr.strip()
    assert len(line.splitlines()) == 1 and "Traceback" not in result.output
    assert line.startswith(f"error: {tmp_path / 'sweep.yaml'}: {key_path}: "), line
    assert message in line, line
