"""The JSON Schemas: of scenario files (``aerocomm schema``) and of summary.json (``aerocomm schema --summary``).

Every shipped scenario validates against the scenario schema; files the tool rejects for a
structural reason (an unknown key, a wrong type) are rejected by the schema too, and files it
accepts are accepted. Every summary a solve produces validates against the summary schema.

Other tests can check a summary with :func:`aerocomm_cli.io.schemas.validate_summary`, or take the
``summary_validator`` fixture below.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.cli import app
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario import parse_yaml_mapping, read_yaml_mapping, scenario_json_schema
from aerocomm_cli.io.schemas import (
    METHOD_NAMES,
    SOLVER_FIELDS,
    VERIFICATION_METRICS,
    Summary,
    summary_json_schema,
    validate_summary,
)
from aerocomm_cli.model.solution import SolverStats
from conftest import PAPER_SINGLE, ROOT, SCENARIOS, once_per_run, the_result

SHIPPED = sorted(SCENARIOS.glob("*.yaml"))
"""The scenario files (not the sweeps in scenarios/sweeps/)."""

Validator = jsonschema.Draft202012Validator


@pytest.fixture(scope="module")
def scenario_validator() -> jsonschema.protocols.Validator:
    schema = scenario_json_schema()
    Validator.check_schema(schema)
    return Validator(schema)


@pytest.fixture(scope="session")
def summary_validator():
    """A function that checks a summary.json mapping against the summary schema (raises on a mismatch)."""
    Validator.check_schema(summary_json_schema())
    return validate_summary


def schema_errors(validator, raw: dict[str, Any]) -> list[str]:
    return [f"{'.'.join(map(str, error.absolute_path))}: {error.message}" for error in validator.iter_errors(raw)]


# --------------------------------------------------------------------------- the scenario schema


def test_the_scenario_schema_is_draft_2020_12_and_says_which_form_it_is() -> None:
    schema = scenario_json_schema()
    Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert "as written, before node_defaults is merged" in schema["description"]
    assert schema["$defs"]["Node"]["required"] == ["id"]
    assert "required" not in schema["$defs"]["NodeDefaults"]
    assert "id" not in schema["$defs"]["NodeDefaults"]["properties"]


def test_there_are_shipped_scenarios() -> None:
    assert len(SHIPPED) >= 10
    assert not any("sweeps" in path.parts for path in SHIPPED)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda path: path.stem)
def test_every_shipped_scenario_validates(scenario_validator, path: Path) -> None:
    raw = read_yaml_mapping(path)
    assert schema_errors(scenario_validator, raw) == []
    ac.load(path)  # and the tool accepts it


def test_the_readme_scenario_validates(scenario_validator) -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("```yaml\n", 1)[1].split("```", 1)[0]
    raw = parse_yaml_mapping(block, "README.md")
    assert schema_errors(scenario_validator, raw) == []
    ac.load(raw)


def test_aerocomm_schema_prints_it() -> None:
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == scenario_json_schema()


BASE = read_yaml_mapping(PAPER_SINGLE)
FERRY = read_yaml_mapping(SCENARIOS / "ground_sensors_ferry.yaml")


def changed(base: dict[str, Any], *changes: tuple[str, Any]) -> dict[str, Any]:
    """``base`` with ``(dotted.path, value)`` changes; ``nodes.0`` is the first node; the value ``...`` deletes."""
    raw = copy.deepcopy(base)
    for key_path, value in changes:
        *parents, last = key_path.split(".")
        cursor: Any = raw
        for part in parents:
            cursor = cursor[int(part)] if isinstance(cursor, list) else cursor.setdefault(part, {})
        if isinstance(cursor, list):
            cursor[int(last)] = value
        elif value is ...:
            del cursor[last]
        else:
            cursor[last] = value
    return raw


ACCEPTED = {
    "numeric id": changed(BASE, ("nodes.0.id", 7)),
    "numeric name": changed(BASE, ("name", 2024)),
    "fixed speed as a number": changed(BASE, ("nodes.0.speed", 18.0), ("nodes.0.initial_speed", ...)),
    "fixed speed with units": changed(BASE, ("nodes.0.speed", "65 km/h"), ("nodes.0.initial_speed", ...)),
    "final speed initial": changed(BASE, ("nodes.0.final_speed", "initial")),
    "final speed a speed": changed(BASE, ("nodes.0.final_speed", "60 km/h")),
    "final speed a number": changed(BASE, ("nodes.0.final_speed", 20)),
    "thrust bounds": changed(BASE, ("nodes.0.thrust", {"min": "-5 N", "max": 30})),
    "airframe drag": changed(BASE, ("node_defaults.drag", {"air_density": 1.225, "zero_lift_drag": 0.02,
                                                           "wing_area": "0.5 m^2", "oswald_efficiency": 0.9,
                                                           "aspect_ratio": 10})),
    "waypoints": changed(BASE, ("nodes.0.path", {"waypoints": [["-10 km", 0, "1 km"], [0, "1 km", "1 km"],
                                                               ["10 km", 0, "1 km"]]}),
                         ("nodes.0.altitude", ...), ("nodes.0.lateral", ...)),
    "circle with defaults": changed(BASE, ("nodes.0.path", {"circle": {"center": ["3 km", 0], "radius": "2 km",
                                                                       "altitude": "1 km"}}),
                                    ("nodes.0.altitude", ...), ("nodes.0.lateral", ...)),
    "tolerances as YAML reads 1e-3": changed(BASE, ("solver.tolerance", "1e-3"), ("solver.ipopt_tolerance", "1e-9")),
    "every solver option": changed(BASE, ("solver", {"method": "dual", "intervals": 100, "max_iterations": 50,
                                                     "tolerance": 0.01, "time_limit": "2 min", "ipopt_tolerance": 1e-8,
                                                     "multistart": 2, "subset_constraints": "lazy"})),
    "null node_defaults": changed(FERRY, ("node_defaults", None), *[
        (f"nodes.{index}.{key}", value) for index in range(3)
        for key, value in (("max_power", "100 W"), ("buffer", "15 MB"))
    ], ("nodes.2.mass", "3 kg"), ("nodes.2.drag", {"parasitic": 9.26e-4, "induced": 2250})),
    "null access_point beside access_points": changed(FERRY, ("access_point", None)),
    "links with relaying false": changed(FERRY, ("relaying", False)),
    "data in node_defaults": changed(BASE, ("node_defaults.data", "10 MB"), ("nodes.0.data", ...)),
}


@pytest.mark.parametrize("raw", ACCEPTED.values(), ids=ACCEPTED.keys())
def test_what_the_tool_accepts_the_schema_accepts(scenario_validator, raw: dict[str, Any]) -> None:
    ac.load(raw)
    assert schema_errors(scenario_validator, raw) == []


REJECTED = {
    "unknown top-level key": changed(BASE, ("horizn", "20 min")),
    "unknown node key": changed(BASE, ("nodes.0.sped", "65 km/h")),
    "unknown key in node_defaults": changed(BASE, ("node_defaults.colour", "red")),
    "id in node_defaults": changed(BASE, ("node_defaults.id", "U9")),
    "unknown key in a path": changed(BASE, ("nodes.0.path", {"start": "-10 km", "end": "10 km", "via": 0})),
    "two path forms at once": changed(BASE, ("nodes.0.path", {"start": "-10 km", "to": ["10 km", 0, "1 km"]})),
    "missing horizon": changed(BASE, ("horizon", ...)),
    "a speed that is not a quantity": changed(BASE, ("nodes.0.speed", "fast")),
    "a speed range without max": changed(BASE, ("nodes.0.speed", {"min": "30 km/h"})),
    "a negative number for a speed": changed(BASE, ("nodes.0.initial_speed", -3)),
    "nodes not a list": changed(BASE, ("nodes", {"id": "U1"})),
    "no nodes": changed(BASE, ("nodes", [])),
    "a node without id": changed(BASE, ("nodes.0.id", ...)),
    "radio not a mapping": changed(BASE, ("radio", "loud")),
    "intervals not a number": changed(BASE, ("solver.intervals", "many")),
    "unknown method": changed(BASE, ("solver.method", "newton")),
    "relaying not a boolean": changed(BASE, ("relaying", [1])),
    "a link of three ids": changed(FERRY, ("links", [["S1", "R", "AP"]])),
    "an id with a space": changed(BASE, ("nodes.0.id", "U 1")),
    "final speed neither free, initial nor a speed": changed(BASE, ("nodes.0.final_speed", "fastest")),
    "drag missing induced": changed(BASE, ("node_defaults.drag", {"parasitic": 9.26e-4})),
    "circle without altitude": changed(BASE, ("nodes.0.path", {"circle": {"center": [0, 0], "radius": "1 km"}}),
                                       ("nodes.0.altitude", ...), ("nodes.0.lateral", ...)),
    "a position of two coordinates": changed(FERRY, ("nodes.0.position", ["1 km", 0])),
    "a static node with a speed": changed(FERRY, ("nodes.0.speed", "10 m/s")),
    "a static node with a path": changed(FERRY, ("nodes.0.path", {"from": [0, 0, 0], "to": [1, 0, 0]})),
    "access_point and access_points": changed(FERRY, ("access_point", {"position": [0, 0, 0]})),
    "links and relaying": changed(FERRY, ("relaying", True)),
}


@pytest.mark.parametrize("raw", REJECTED.values(), ids=REJECTED.keys())
def test_what_the_tool_rejects_for_its_structure_the_schema_rejects(scenario_validator, raw: dict[str, Any]) -> None:
    with pytest.raises(ScenarioError):
        ac.load(raw)
    assert schema_errors(scenario_validator, raw) != []


# --------------------------------------------------------------------------- the summary schema

SLOW: set[str] = {"swarm_32_relaying", "mac_64"}
"""Shipped scenarios too slow to solve here (tens of seconds each: ``make bench`` solves them)."""

INTERVALS = 60


@pytest.fixture(scope="module")
def summaries(tmp_path_factory, worker_id) -> dict[str, dict[str, Any]]:
    """The summary of every shipped scenario, solved at 60 intervals (some fail verification there:
    a failed summary is a summary too), once per run."""
    return once_per_run(tmp_path_factory, worker_id, "test_schemas-summaries", lambda: {
        path.stem: ac.solve(ac.load(path), intervals=INTERVALS).summary() for path in SHIPPED if path.stem not in SLOW})


def test_the_summary_schema_is_draft_2020_12() -> None:
    schema = summary_json_schema()
    Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    expected = {"scenario", "status", "method", "certified_global", "energy_J", "nodes", "decoding", "solver",
                "verification", "aerocomm_version"}
    assert expected <= set(schema["required"])
    assert set(schema["properties"]) - expected <= {"prices"}


@pytest.mark.parametrize("stem", [path.stem for path in SHIPPED if path.stem not in SLOW])
def test_the_summary_of_every_shipped_scenario_validates(summaries, summary_validator, stem: str) -> None:
    summary = summaries[stem]
    summary_validator(summary)
    Summary.model_validate(summary)


def test_the_summaries_cover_every_method(summaries) -> None:
    used = {summary["method"] for summary in summaries.values()}
    assert used <= set(METHOD_NAMES)
    assert used >= {"waterfill", "dual", "mac", "ferry", "network"}  # transcription: only by name (test_outputs)


def test_every_solver_field_and_verification_metric_is_described(summaries) -> None:
    assert set(SOLVER_FIELDS) == {field.name for field in dataclasses.fields(SolverStats)}
    assert all(SOLVER_FIELDS.values())
    measured = set().union(*(summary["verification"] for summary in summaries.values())) - {"passed", "failures", "warnings"}
    assert measured <= set(VERIFICATION_METRICS), measured - set(VERIFICATION_METRICS)


def test_summary_json_written_by_solve_validates(tmp_path: Path, summary_validator) -> None:
    result = CliRunner().invoke(app, ["solve", str(SCENARIOS / "paper_two_node_mac.yaml"), "--output", str(tmp_path),
                                      "--no-plots", "--set", "solver.intervals=120"])
    assert result.exit_code in (0, 3), result.output
    written = json.loads((the_result(tmp_path, "paper-two-node-mac") / "summary.json").read_text(encoding="utf-8"))
    summary_validator(written)
    assert written["decoding"]["AP"]["transmitters"] == ["U1", "U2"]


def test_aerocomm_schema_summary_prints_it() -> None:
    result = CliRunner().invoke(app, ["schema", "--summary"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == summary_json_schema()


def test_the_summary_schema_rejects_what_is_not_a_summary(summaries) -> None:
    good = summaries["paper_two_node_mac"]
    for bad in (
        changed(good, ("energy_J", ...)),
        changed(good, ("energy_J.total", "309 kJ")),
        changed(good, ("nodes.U1.transmit_kJ", 1.0)),
        changed(good, ("status", "fine")),
        changed(good, ("method", "newton")),
        changed(good, ("verification.passed", "yes")),
        changed(good, ("verification.data_error_rel", "small")),
        changed(good, ("solver.grids", "60")),
        changed(good, ("decoding.AP.rho.median", 0.0)),
    ):
        with pytest.raises(jsonschema.ValidationError):
            validate_summary(bad)
