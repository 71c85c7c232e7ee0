"""A bare number in ``--set`` for a key with units is SI, and the command says on stderr what it was read as."""

from __future__ import annotations

import json

import pytest

from aerocomm_cli.cli import app
from aerocomm_cli.scenario.bare_numbers import bare_number_notes, unit_of
from conftest import PAPER_SINGLE, one_error_line


@pytest.mark.parametrize(("override", "note"), [
    ("nodes.U1.data=60", 'note: nodes.U1.data=60 read as 60 bit (SI) = 7.5e-06 MB; write nodes.U1.data="60 MB" '
                         "for megabytes"),
    ("nodes.U1.speed.max=30", "note: nodes.U1.speed.max=30 read as 30 m/s (SI) = 108 km/h; write "
                              'nodes.U1.speed.max="30 km/h" for kilometres per hour'),
    ("nodes.U1.speed=20", "note: nodes.U1.speed=20 read as 20 m/s (SI)"),
    ("horizon=1200", "note: horizon=1200 read as 1200 s (SI) = 20 min"),
    ("radio.bandwidth=1e5", "note: radio.bandwidth=1e5 read as 1e5 Hz (SI)"),  # YAML reads 1e5 as text
    ("nodes.U1.mass=3", "note: nodes.U1.mass=3 read as 3 kg (SI)"),
    ("node_defaults.buffer=8e9", "note: node_defaults.buffer=8e9 read as 8e9 bit (SI)"),
    ("access_point.position=[0, 0, 100]", "note: access_point.position=[0, 0, 100] read as [0, 0, 100] m (SI)"),
    ("access_point.position.2=100", "note: access_point.position.2=100 read as 100 m (SI)"),
    ("nodes.U1.final_speed=10", "note: nodes.U1.final_speed=10 read as 10 m/s (SI)"),
    ("solver.memory_limit=4000000000", "note: solver.memory_limit=4000000000 read as 4000000000 bytes;"),
    ('nodes.U1.data="60"', "note: nodes.U1.data=60 read as 60 bit (SI)"),
])
def test_a_bare_number_for_a_key_with_units_is_noted_as_read(override, note):
    notes = bare_number_notes([override])
    assert len(notes) == 1 and notes[0].startswith(note), notes


@pytest.mark.parametrize("override", [
    "nodes.U1.data=60 MB", 'nodes.U1.data="60 MB"', "solver.intervals=800", "radio.path_loss_exponent=1.5",
    "nodes.U1.data=true", "nodes.U1.id=7", "solver.method=dual", "no.such.key=3", "nodes.U1.data=", "nodes.U1.data",
    "solver.tolerance=1e-3", "nodes.U1.speed.max=nan",
])
def test_no_note_for_a_value_with_units_a_unitless_key_or_a_malformed_override(override):
    assert bare_number_notes([override]) == []


def test_each_bare_number_of_a_mapping_is_noted_with_its_unit():
    assert bare_number_notes(["nodes.U1.speed={min: 30, max: 100 km/h}"]) == [
        "note: nodes.U1.speed={min: 30, max: 100 km/h} read as min 30 m/s (a bare number is in SI)"]
    circle = bare_number_notes(["nodes.U1.path={circle: {center: [0, 0], radius: 500, turns: 1}}"])
    assert circle == ["note: nodes.U1.path={circle: {center: [0, 0], radius: 500, turns: 1}} read as circle.center "
                      "[0, 0] m, circle.radius 500 m (a bare number is in SI)"]
    assert bare_number_notes(["nodes.U1.speed={min: 30 km/h, max: 100 km/h}", "solver={intervals: 100}"]) == []


def test_the_unit_is_the_schemas_for_every_form_of_a_key():
    assert unit_of("nodes.S1.position.0") == ("m", "km")
    assert unit_of("access_points.AP.position", listed=True) == ("m", "km")
    assert unit_of("nodes.U1.path.circle.start_angle") == ("radian", "deg")
    assert unit_of("simulation.truth.gain_error.std") == ("dB", "dB")
    assert unit_of("solver.intervals") is None and unit_of("radio.path_loss_exponent") is None


def test_solve_says_on_stderr_what_a_bare_number_was_read_as(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "nodes.U1.data=60000000", "--set",
                                 "solver.intervals=100", "--json", "-o", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    assert result.stderr.splitlines() == [
        'note: nodes.U1.data=60000000 read as 60000000 bit (SI) = 7.5 MB; write nodes.U1.data="60000000 MB" for '
        "megabytes"]
    assert json.loads(result.stdout)["nodes"]["U1"]["data_bits"] == 6e7  # stdout stays pure JSON


@pytest.mark.parametrize("command", [["validate"], ["capacity"], ["compare"]])
def test_every_command_that_takes_set_says_it(runner, tmp_path, command):
    arguments = [*command, str(PAPER_SINGLE), "--set", "nodes.U1.data=6e8"]
    if command == ["compare"]:
        arguments += ["-o", str(tmp_path)]
    result = runner.invoke(app, arguments)
    assert result.exit_code == 0, result.output
    assert "note: nodes.U1.data=6e8 read as 6e8 bit (SI)" in result.stderr


def test_quiet_says_nothing_and_units_need_no_note(runner, tmp_path):
    quiet = runner.invoke(app, ["validate", str(PAPER_SINGLE), "--set", "nodes.U1.data=6e8", "-q"])
    with_units = runner.invoke(app, ["validate", str(PAPER_SINGLE), "--set", "nodes.U1.data=75 MB"])
    assert quiet.exit_code == with_units.exit_code == 0
    assert quiet.stderr == with_units.stderr == ""


@pytest.mark.parametrize(("arguments", "exit_code"), [
    (["validate", str(PAPER_SINGLE), "--set", "nodes.U9.data=60"], 1),  # no such node
    (["validate", str(PAPER_SINGLE), "--set", "nodes.U1.altitude=0"], 1),  # loads, but flies through the AP
    (["solve", str(PAPER_SINGLE), "--set", "nodes.U1.data=6e9", "--no-plots"], 2),  # 750 MB: infeasible
])
def test_a_command_that_fails_says_only_its_error(runner, tmp_path, arguments, exit_code):
    one_error_line(runner.invoke(app, [*arguments, "-o", str(tmp_path)] if arguments[0] == "solve" else arguments),
                   exit_code)
