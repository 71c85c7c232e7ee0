"""Bad input, infeasible scenarios and failing runs, through the command line.

The contract (README, "Exit codes"): bad input exits 1 with exactly one line on
stderr, ``error: <file>: <key.path>: <what was expected>``, no traceback, and
nothing written; an infeasible scenario exits 2 with demand and capacity in its
one line, and nothing written either.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from aerocomm_cli.cli import app
from conftest import MAC, PAPER_FIXED, PAPER_SINGLE, SCENARIOS, one_error_line

GOOD = PAPER_SINGLE.read_text(encoding="utf-8")
FIXED = PAPER_FIXED.read_text(encoding="utf-8")
FOLDER = "paper-single-node"

runner = CliRunner()


# --------------------------------------------------------------------------- helpers


def invoke(*args: object):
    return runner.invoke(app, [str(arg) for arg in args])


def mutate(old: str, new: str, text: str = GOOD) -> str:
    """``text`` with its one occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def line_of(text: str, needle: str) -> int:
    """1-based number of the line of ``text`` that contains ``needle``."""
    return next(number for number, line in enumerate(text.splitlines(), 1) if needle in line)


def write(tmp_path: Path, text: str | bytes, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def sets(*overrides: str) -> list[str]:
    args: list[str] = []
    for override in overrides:
        args += ["--set", override]
    return args


def solve_fails(tmp_path: Path, scenario: Path, *overrides: str, exit_code: int = 1) -> str:
    """Run ``solve`` into ``tmp_path/out``: it must fail cleanly and write nothing."""
    out = tmp_path / "out"
    result = invoke("solve", scenario, "--output", out, *sets(*overrides))
    line = one_error_line(result, exit_code)
    assert result.stdout == "", result.stdout
    assert not out.exists(), f"a failing run wrote {sorted(out.rglob('*'))}"
    return line


def bad_file(tmp_path: Path, text: str | bytes, *overrides: str) -> tuple[str, Path]:
    """Write ``text`` to a scenario file; ``solve`` must reject it as bad input naming the file."""
    path = write(tmp_path, text)
    line = solve_fails(tmp_path, path, *overrides)
    assert line.startswith(f"error: {path}: "), line
    return line, path


def bad_override(tmp_path: Path, *overrides: str, scenario: Path = PAPER_SINGLE) -> str:
    """``solve`` of a shipped file with ``overrides`` must be bad input naming the file."""
    line = solve_fails(tmp_path, scenario, *overrides)
    assert line.startswith(f"error: {scenario}: "), line
    return line


def names_key(line: str, *key_paths: str) -> bool:
    """Does ``line`` name one of ``key_paths`` as its key path (``...: <key.path>: ...``)?"""
    return any(f": {key_path}: " in line for key_path in key_paths)


def infeasible(tmp_path: Path, scenario: Path, *overrides: str) -> str:
    return solve_fails(tmp_path, scenario, *overrides, exit_code=2)


# --------------------------------------------------------------------------- the file itself


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        pytest.param("horizon: 20 min", "\thorizon: 20 min", "\thorizon", id="tab-indent"),
        pytest.param("horizon: 20 min", "horizon: 20 min: x", "horizon: 20 min: x", id="colon-in-value"),
        pytest.param("nodes:\n", "nodes:\n  bad: : :\n", "bad: : :", id="stray-colons"),
    ],
)
def test_malformed_yaml_gives_the_line_number(tmp_path, old, new, needle):
    text = mutate(old, new)
    line, _ = bad_file(tmp_path, text)
    assert "YAML syntax error" in line
    assert f"line {line_of(text, needle)}, column " in line


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        pytest.param("data: 75 MB", 'data: "75 MB', 'data: "75 MB', id="unclosed-quote"),
        pytest.param("horizon: 20 min", "horizon: [20 min", "horizon: [20 min", id="unclosed-bracket"),
    ],
)
def test_malformed_yaml_names_the_line_where_the_mistake_starts(tmp_path, old, new, needle):
    text = mutate(old, new)
    line, _ = bad_file(tmp_path, text)
    assert "YAML syntax error" in line
    assert f"line {line_of(text, needle)}" in line


@pytest.mark.parametrize(
    "raw",
    [
        pytest.param(GOOD.replace("One UAV", "Gündüz's UAV").encode("latin-1"), id="latin-1"),
        pytest.param(GOOD.encode("utf-8").replace(b"One UAV", b"One \xff UAV"), id="stray-byte"),
        pytest.param(GOOD.encode("utf-16"), id="utf-16"),
    ],
)
def test_a_file_that_is_not_utf8(tmp_path, raw):
    line, _ = bad_file(tmp_path, raw)
    assert "not UTF-8" in line


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "---\n"], ids=["empty", "blank", "comment", "doc-marker"])
def test_an_empty_file(tmp_path, text):
    line, _ = bad_file(tmp_path, text)
    assert "empty" in line
    assert "expected a mapping" in line


@pytest.mark.parametrize(
    ("text", "kind"),
    [("- horizon: 20 min\n- nodes: []\n", "list"), ("hello\n", "string"), ("42\n", "number"), ("true\n", "boolean")],
    ids=["list", "string", "number", "boolean"],
)
def test_the_top_level_is_not_a_mapping(tmp_path, text, kind):
    line, _ = bad_file(tmp_path, text)
    assert f"expected a mapping of scenario keys, got a {kind}" in line


def test_a_missing_file(tmp_path):
    missing = tmp_path / "no_such_scenario.yaml"
    line = solve_fails(tmp_path, missing)
    assert line == f"error: {missing}: no such file"


def test_a_directory_instead_of_a_file(tmp_path):
    folder = tmp_path / "folder.yaml"
    folder.mkdir()
    line = solve_fails(tmp_path, folder)
    assert line.startswith(f"error: {folder}: ")
    assert "is a directory" in line


# --------------------------------------------------------------------------- keys

@pytest.mark.parametrize(
    ("old", "new", "key_paths", "suggestion"),
    [
        pytest.param("horizon:", "horizn:", ("horizn",), "horizon", id="top-level"),
        pytest.param("lateral: 0 m", "laterl: 0 m", ("nodes.U1.laterl",), "lateral", id="node-optional-key"),
        pytest.param("altitude: 1000 m", "altitud: 1000 m", ("nodes.U1.altitud",), "altitude", id="node-required-key"),
        pytest.param("{min: 30 km/h", "{mn: 30 km/h", ("nodes.U1.speed.mn",), "min", id="node-speed"),
        pytest.param("antenna_gain:", "antena_gain:", ("radio.antena_gain",), "antenna_gain", id="radio-optional-key"),
        pytest.param("bandwidth:", "bandwith:", ("radio.bandwith",), "bandwidth", id="radio-required-key"),
        pytest.param("induced:", "inducd:", ("node_defaults.drag.inducd", "nodes.U1.drag.inducd"), "induced", id="drag"),
        pytest.param("position:", "positon:", ("access_point.positon",), "position", id="access-point"),
        pytest.param("intervals:", "interval:", ("solver.interval",), "intervals", id="solver-intervals"),
        pytest.param("method:", "methd:", ("solver.methd",), "method", id="solver-method"),
        pytest.param("max_power:", "max_powr:", ("node_defaults.max_powr",), "max_power", id="node-defaults"),
        pytest.param("buffer:", "bufer:", ("node_defaults.bufer",), "buffer", id="node-defaults-buffer"),
    ],
)
def test_a_misspelt_key_is_named_with_a_suggestion(tmp_path, old, new, key_paths, suggestion):
    line, _ = bad_file(tmp_path, mutate(old, new))
    assert names_key(line, *key_paths), line
    assert "unknown key" in line
    assert f"did you mean {suggestion!r}?" in line


def test_an_unknown_key_far_from_any_is_listed_without_a_suggestion(tmp_path):
    line, _ = bad_file(tmp_path, mutate("relaying: false", "relaying: false\ncolour: blue"))
    assert names_key(line, "colour")
    assert "unknown key (expected one of: name, description, horizon" in line
    assert "did you mean" not in line


def test_node_defaults_may_not_set_the_id(tmp_path):
    line, _ = bad_file(tmp_path, mutate("  mass: 3 kg\n", "  mass: 3 kg\n  id: U7\n"))
    assert names_key(line, "node_defaults.id")
    assert "unknown key" in line


@pytest.mark.parametrize(
    ("old", "new", "key_path"),
    [
        pytest.param("horizon: 20 min\n", "", "horizon", id="horizon"),
        pytest.param("    altitude: 1000 m\n", "", "nodes.U1.altitude", id="node-altitude"),
        pytest.param("    data: 75 MB", "    # no data", "nodes.U1.data", id="node-data"),
        pytest.param("    speed: {min: 30 km/h, max: 100 km/h}", "    # no speed", "nodes.U1.speed", id="node-speed"),
        pytest.param("{min: 30 km/h, max: 100 km/h}", "{max: 100 km/h}", "nodes.U1.speed.min", id="speed-min"),
        pytest.param("  mass: 3 kg\n", "", "nodes.U1.mass", id="mass-from-node-defaults"),
        pytest.param("  - id: U1\n    altitude", "  - altitude", "nodes[0].id", id="node-id"),
        pytest.param("noise_power: 1e-10 W, ", "", "radio.noise_power", id="radio-noise-power"),
        pytest.param("radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}\n",
                     "", "radio", id="radio"),
    ],
)
def test_a_missing_required_key(tmp_path, old, new, key_path):
    line, _ = bad_file(tmp_path, mutate(old, new))
    assert names_key(line, key_path), line
    assert line.endswith("required key is missing")


def test_a_scenario_without_nodes(tmp_path):
    text = GOOD.split("nodes:\n")[0] + "relaying: false\n"
    line, _ = bad_file(tmp_path, text)
    assert names_key(line, "nodes")
    assert "required key is missing" in line


def test_a_missing_path_end(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.path.start=-10 km")
    assert names_key(line, "nodes.U1.path.end")
    assert "required key is missing" in line


# --------------------------------------------------------------------------- values


@pytest.mark.parametrize(
    ("override", "key_path", "expected", "got"),
    [
        pytest.param("nodes.U1.speed.min=3 kg", "nodes.U1.speed.min", "expected a speed", "[mass]", id="speed-in-kg"),
        pytest.param("nodes.U1.data=75 m", "nodes.U1.data", "expected a data amount", "[length]", id="data-in-metres"),
        pytest.param("nodes.U1.data=75 Hz", "nodes.U1.data", "expected a data amount", "[time]", id="data-in-hertz"),
        pytest.param("horizon=20 m", "horizon", "expected a duration", "[length]", id="horizon-in-metres"),
        pytest.param("horizon=20 km", "horizon", "expected a duration", "[length]", id="horizon-in-km"),
        pytest.param("nodes.U1.mass=3 W", "nodes.U1.mass", "expected a mass", "[time]", id="mass-in-watts"),
        pytest.param("radio.bandwidth=100 kg", "radio.bandwidth", "expected a bandwidth", "[mass]", id="bandwidth-in-kg"),
        pytest.param("nodes.U1.altitude=1 s", "nodes.U1.altitude", "expected a length", "[time]", id="altitude-in-s"),
        pytest.param("nodes.U1.altitude=10 furlongz", "nodes.U1.altitude", "expected a length", "unknown unit 'furlongz'",
                     id="unknown-unit"),
    ],
)
def test_wrong_units(tmp_path, override, key_path, expected, got):
    line = bad_override(tmp_path, override)
    assert names_key(line, key_path), line
    assert expected in line
    assert got in line
    assert repr(override.split("=", 1)[1]) in line  # the value as the user wrote it


def test_a_fixed_speed_in_wrong_units(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.speed=65 kg", scenario=PAPER_FIXED)
    assert names_key(line, "nodes.U1.speed")
    assert "expected a speed" in line
    assert "'65 kg'" in line


@pytest.mark.parametrize(
    ("override", "key_path", "expected"),
    [
        pytest.param("nodes.U1.altitude=abc", "nodes.U1.altitude", "expected a length", id="word"),
        pytest.param("nodes.U1.altitude=[1, 2]", "nodes.U1.altitude", "expected a length", id="list"),
        pytest.param("nodes.U1.altitude=true", "nodes.U1.altitude", "expected a length", id="boolean"),
        pytest.param("horizon={a: 1}", "horizon", "expected a duration", id="mapping"),
        pytest.param("radio.path_loss_exponent=abc", "radio.path_loss_exponent", "expected a dimensionless number",
                     id="dimensionless-word"),
        pytest.param("relaying=maybe", "relaying", "valid boolean", id="boolean-field"),
        pytest.param("access_point.position=abc", "access_point.position", "valid tuple", id="position-string"),
        pytest.param("access_point.position=[0, 0]", "access_point.position[2]", "required key is missing",
                     id="position-too-short"),
        pytest.param("nodes.U1.drag=5", "nodes.U1.drag", "valid dictionary", id="drag-scalar"),
        pytest.param("nodes=1", "nodes", "valid list", id="nodes-scalar"),
    ],
)
def test_not_a_number(tmp_path, override, key_path, expected):
    line = bad_override(tmp_path, override)
    assert names_key(line, key_path), line
    assert expected in line


@pytest.mark.parametrize(
    ("old", "new", "key_path", "shown"),
    [
        pytest.param("altitude: 1000 m", "altitude: .nan", "nodes.U1.altitude", "nan", id="yaml-nan"),
        pytest.param("altitude: 1000 m", 'altitude: "nan"', "nodes.U1.altitude", "'nan'", id="string-nan"),
        pytest.param("altitude: 1000 m", "altitude: nan", "nodes.U1.altitude", "'nan'", id="plain-nan"),
        pytest.param("horizon: 20 min", "horizon: .inf", "horizon", "inf", id="yaml-inf"),
        pytest.param("horizon: 20 min", "horizon: -.inf", "horizon", "-inf", id="yaml-minus-inf"),
        pytest.param("mass: 3 kg", 'mass: "inf"', "node_defaults.mass", "'inf'", id="string-inf"),
        pytest.param("altitude: 1000 m", "altitude: 1e400", "nodes.U1.altitude", "'1e400'", id="1e400"),
        pytest.param("altitude: 1000 m", "altitude: 1.0e+400", "nodes.U1.altitude", "inf", id="yaml-float-1e400"),
        pytest.param("altitude: 1000 m", "altitude: 1e400 m", "nodes.U1.altitude", "'1e400 m'", id="1e400-metres"),
        pytest.param("data: 75 MB", "data: 1e400 MB", "nodes.U1.data", "'1e400 MB'", id="1e400-megabytes"),
    ],
)
def test_nan_inf_and_overflowing_numbers(tmp_path, old, new, key_path, shown):
    line, _ = bad_file(tmp_path, mutate(old, new))
    assert names_key(line, key_path), line
    assert "expected a finite" in line
    assert line.removesuffix(" (merged into nodes.U1)").endswith(f"got {shown}")


def test_a_number_that_overflows_only_in_si_is_bounded(tmp_path):
    line, _ = bad_file(tmp_path, mutate("horizon: 20 min", "horizon: 1e299 min"))
    assert names_key(line, "horizon"), line
    assert line.endswith("expected a duration of at most 1e+08 s in magnitude, got '1e299 min'")


@pytest.mark.parametrize("override", ["nodes.U1.altitude=1e200", "nodes.U1.lateral=1e200 m", "nodes.U1.altitude=1e300"])
def test_a_huge_finite_distance_is_bad_input_not_a_traceback(tmp_path, override):
    line = bad_override(tmp_path, override)
    assert names_key(line, override.split("=")[0]), line


@pytest.mark.parametrize(
    ("override", "key_path", "expected"),
    [
        pytest.param("horizon=0", "horizon", "expected a positive duration", id="horizon-zero"),
        pytest.param("horizon=-5 min", "horizon", "expected a positive duration", id="horizon-negative"),
        pytest.param("nodes.U1.mass=0", "nodes.U1.mass", "expected a positive mass", id="mass-zero"),
        pytest.param("node_defaults.mass=-3 kg", "node_defaults.mass", "expected a positive mass", id="mass-negative"),
        pytest.param("nodes.U1.max_power=0 W", "nodes.U1.max_power", "expected a positive power", id="max-power-zero"),
        pytest.param("nodes.U1.max_power=-100 W", "nodes.U1.max_power", "expected a positive power",
                     id="max-power-negative"),
        pytest.param("radio.bandwidth=0", "radio.bandwidth", "expected a positive bandwidth", id="bandwidth-zero"),
        pytest.param("radio.bandwidth=-1 kHz", "radio.bandwidth", "expected a positive bandwidth",
                     id="bandwidth-negative"),
        pytest.param("radio.noise_power=0", "radio.noise_power", "expected a positive power", id="noise-zero"),
        pytest.param("radio.noise_power=-1e-10 W", "radio.noise_power", "expected a positive power",
                     id="noise-negative"),
        pytest.param("radio.antenna_gain=0", "radio.antenna_gain", "expected a positive dimensionless number",
                     id="gain-zero"),
        pytest.param("nodes.U1.buffer=0 MB", "nodes.U1.buffer", "expected a positive data amount", id="buffer-zero"),
        pytest.param("nodes.U1.buffer=-1 GB", "nodes.U1.buffer", "expected a positive data amount",
                     id="buffer-negative"),
        pytest.param("nodes.U1.speed.min=0 km/h", "nodes.U1.speed.min", "expected a positive speed", id="speed-min-zero"),
        pytest.param("nodes.U1.speed.max=-10 km/h", "nodes.U1.speed.max", "expected a positive speed",
                     id="speed-max-negative"),
        pytest.param("nodes.U1.initial_speed=0", "nodes.U1.initial_speed", "expected a positive speed",
                     id="initial-speed-zero"),
        pytest.param("nodes.U1.data=-1 MB", "nodes.U1.data", "expected a non-negative data amount", id="data-negative"),
        pytest.param("radio.path_loss_exponent=0.5", "radio.path_loss_exponent", "alpha >= 1", id="alpha-half"),
        pytest.param("radio.path_loss_exponent=0.999", "radio.path_loss_exponent", "alpha >= 1", id="alpha-0.999"),
        pytest.param("nodes.U1.drag.parasitic=-1e-4", "nodes.U1.drag.parasitic", "expected a non-negative parasitic",
                     id="drag-negative"),
    ],
)
def test_values_out_of_range(tmp_path, override, key_path, expected):
    line = bad_override(tmp_path, override)
    assert names_key(line, key_path), line
    assert expected in line


URBAN = SCENARIOS / "urban_single_node.yaml"
_LOS = "radio.channel={model: probabilistic-los, "


@pytest.mark.parametrize(
    ("scenario", "overrides", "key_path", "expected"),
    [
        pytest.param(PAPER_FIXED, ("radio.fading={rician_k: 10 dB, outage: 0}",), "radio.fading.outage",
                     "expected an outage probability in (0, 1), got 0", id="outage-zero"),
        pytest.param(PAPER_FIXED, ("radio.fading={rician_k: 10 dB, outage: 1}",), "radio.fading.outage",
                     "expected an outage probability in (0, 1), got 1", id="outage-one"),
        pytest.param(PAPER_FIXED, ("radio.fading={rician_k: 10 dB, outage: 1.5}",), "radio.fading.outage",
                     "in (0, 1), got 1.5", id="outage-above-one"),
        pytest.param(PAPER_FIXED, ("radio.fading={rician_k: 10 dB, outage: -0.01}",), "radio.fading.outage",
                     "in (0, 1), got -0.01", id="outage-negative"),
        pytest.param(PAPER_FIXED, ("radio.fading={rician_k: 10 dB}",), "radio.fading.outage",
                     "required key is missing", id="outage-missing"),
        pytest.param(PAPER_FIXED, ("radio.fading={rician_k: 50 dB, outage: 0.01}",), "radio.fading.rician_k",
                     "at most 40 dB", id="rician-k-too-large"),
        pytest.param(PAPER_FIXED, ("radio.fading={rician_k: 10 W, outage: 0.01}",), "radio.fading.rician_k",
                     "expected a level in decibels", id="rician-k-in-watts"),
        pytest.param(URBAN, ("radio.channel.environment=rural",), "radio.channel.environment",
                     "input should be 'suburban', 'urban', 'dense-urban' or 'highrise-urban', got 'rural'",
                     id="unknown-environment"),
        pytest.param(URBAN, ("radio.path_loss_exponent=1.5",), "radio.path_loss_exponent",
                     "belongs to free space, not to the probabilistic-los channel", id="exponent-with-los"),
        pytest.param(PAPER_FIXED, ("radio.path_loss_exponent=null",), "radio.path_loss_exponent",
                     "required key is missing: the free-space channel (the default) needs it",
                     id="exponent-missing-with-free-space"),
        pytest.param(URBAN, ("radio.channel.model=free-space",), "radio.channel.environment",
                     "unknown key (expected one of: model)", id="free-space-with-environment"),
        pytest.param(URBAN, ("radio.channel.model=two-ray",), "radio.channel.model",
                     "expected free-space or probabilistic-los, got two-ray", id="unknown-model"),
        pytest.param(URBAN, ("radio.channel.a=9.61",), "radio.channel",
                     "give environment or the four numbers a, b, los_loss and nlos_loss, not both", id="both"),
        pytest.param(URBAN, (_LOS + "a: 9.61, b: 0.16, carrier_frequency: 2 GHz}",), "radio.channel",
                     "(los_loss, nlos_loss missing)", id="numbers-missing"),
        pytest.param(URBAN, (_LOS + "environment: urban}",), "radio.channel.carrier_frequency",
                     "required key is missing", id="carrier-missing"),
        pytest.param(URBAN, ("radio.channel.carrier_frequency=2 km",), "radio.channel.carrier_frequency",
                     "expected a frequency", id="carrier-in-km"),
        pytest.param(URBAN, ("radio.channel.carrier_frequency=0",), "radio.channel.carrier_frequency",
                     "expected a positive frequency", id="carrier-zero"),
        pytest.param(URBAN, ("radio.channel.colour=red",), "radio.channel.colour",
                     "unknown key (expected one of: model, environment, a, b, los_loss, nlos_loss, carrier_frequency)",
                     id="channel-unknown-key"),
        pytest.param(URBAN, ("radio.channel=3",), "radio.channel", "expected a mapping such as {model: free-space}",
                     id="channel-not-a-mapping"),
        pytest.param(URBAN, ("simulation={replan_every: 60 s, truth: {los_correlation_distance: 0 m}}",),
                     "simulation.truth.los_correlation_distance", "expected a positive length", id="los-correlation-zero"),
    ],
)
def test_bad_channels_and_fading(tmp_path, scenario, overrides, key_path, expected):
    """radio.channel and radio.fading: one line naming the key, exit 1, nothing written."""
    line = bad_override(tmp_path, *overrides, scenario=scenario)
    assert names_key(line, key_path), line
    assert expected in line, line


def test_a_negative_fixed_speed(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.speed=-65 km/h", scenario=PAPER_FIXED)
    assert "nodes.U1.speed" in line
    assert "a positive speed or cruise" in line


def test_a_negative_fixed_speed_is_reported_as_written(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.speed=-65 km/h", scenario=PAPER_FIXED)
    assert names_key(line, "nodes.U1.speed"), line
    assert "-65 km/h" in line


@pytest.mark.parametrize(
    ("override", "key_path", "expected"),
    [
        pytest.param("nodes.U1.speed.min=120 km/h", "nodes.U1.speed",
                     "expected speed.min <= speed.max, got 120 km/h > 100 km/h", id="min-above-max"),
        pytest.param("nodes.U1.initial_speed=200 km/h", "nodes.U1",
                     "initial_speed 200 km/h is outside speed 30..100 km/h", id="initial-above-max"),
        pytest.param("nodes.U1.initial_speed=10 km/h", "nodes.U1",
                     "initial_speed 10 km/h is outside speed 30..100 km/h", id="initial-below-min"),
        pytest.param("nodes.U1.data=2 GB", "nodes.U1", "data 2000 MB exceeds buffer 1000 MB", id="data-above-buffer"),
    ],
)
def test_inconsistent_node_values(tmp_path, override, key_path, expected):
    line = bad_override(tmp_path, override)
    assert names_key(line, key_path), line
    assert expected in line


def test_a_zero_length_path(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.path.start=1 km", "nodes.U1.path.end=1000 m")
    assert names_key(line, "nodes.U1.path")
    assert "zero length" in line


DUPLICATE = mutate(
    "relaying:",
    "  - id: U1\n    altitude: 500 m\n    speed: {min: 30 km/h, max: 100 km/h}\n    data: 1 MB\nrelaying:",
)


def test_duplicate_node_ids(tmp_path):
    line, _ = bad_file(tmp_path, DUPLICATE)
    assert "duplicate id 'U1'" in line


def test_duplicate_node_ids_names_the_key_path(tmp_path):
    line, path = bad_file(tmp_path, DUPLICATE)
    assert re.match(rf"error: {re.escape(str(path))}: nodes(\.U1|\[1\])(\.id)?: ", line), line


THROUGH_AP = [
    pytest.param(["nodes.U1.altitude=0"], id="altitude-0"),
    pytest.param(["access_point.position=[0 m, 0 m, 1000 m]"], id="ap-at-flight-altitude"),
    pytest.param(["nodes.U1.altitude=0 m", "nodes.U1.lateral=0 km"], id="altitude-and-lateral-0"),
]


@pytest.mark.parametrize("overrides", THROUGH_AP)
def test_a_path_through_the_access_point(tmp_path, overrides):
    line = bad_override(tmp_path, *overrides)
    assert "node 'U1' comes to zero distance of 'AP'" in line and "infinite" in line


@pytest.mark.parametrize("overrides", THROUGH_AP)
def test_a_path_through_the_access_point_names_the_key_path(tmp_path, overrides):
    line = bad_override(tmp_path, *overrides)
    assert re.match(rf"error: {re.escape(str(PAPER_SINGLE))}: nodes\.U1(\.\w+)?: ", line), line


# --------------------------------------------------------------------------- solver


@pytest.mark.parametrize(
    ("override", "key_path", "expected"),
    [
        pytest.param("solver.method=simplex", "solver.method",
                     "input should be 'auto', 'waterfill', 'dual', 'mac', 'ferry', 'network', 'position' or 'transcription', got 'simplex'", id="method"),
        pytest.param("solver.intervals=2.5", "solver.intervals",
                     "expected auto or a whole number of intervals, got 2.5", id="intervals-2.5"),
        pytest.param("solver.intervals=many", "solver.intervals",
                     "expected auto or a whole number of intervals, got 'many'", id="intervals-word"),
        pytest.param("solver.intervals=true", "solver.intervals",
                     "expected auto or a whole number of intervals, got True", id="intervals-bool"),
        pytest.param("solver.intervals=1", "solver.intervals", "expected auto or 2 to 200000 intervals, got 1",
                     id="intervals-1"),
        pytest.param("solver.intervals=1000000000", "solver.intervals",
                     "expected auto or 2 to 200000 intervals, got 1000000000", id="intervals-huge"),
        pytest.param("solver.time_limit=0 s", "solver.time_limit", "expected a positive duration", id="time-limit-0"),
        pytest.param("solver.tolerance=2", "solver.tolerance", "less than 1", id="tolerance"),
    ],
)
def test_bad_solver_options(tmp_path, override, key_path, expected):
    line = bad_override(tmp_path, override)
    assert names_key(line, key_path), line
    assert expected in line


def test_a_method_that_cannot_solve_the_scenario(tmp_path):
    line = solve_fails(tmp_path, PAPER_SINGLE, "solver.method=waterfill")
    assert "solver.method: 'waterfill' cannot solve this scenario" in line
    assert "fixed speed" in line


def test_a_method_that_cannot_solve_the_scenario_names_the_file(tmp_path):
    line = solve_fails(tmp_path, PAPER_SINGLE, "solver.method=waterfill")
    assert line.startswith(f"error: {PAPER_SINGLE}: solver.method: "), line


# --------------------------------------------------------------------------- --set


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        pytest.param("foo=1", "error: --set: foo: unknown key (expected one of: name, description, horizon",
                     id="unknown-top-key"),
        pytest.param("horizn=20 min", "error: --set: horizn: unknown key; did you mean 'horizon'?", id="misspelt-top-key"),
        pytest.param("nodes.U9.data=1", "error: --set: nodes.U9: no node with id 'U9' (ids: U1)", id="unknown-node"),
        pytest.param("novalue", "error: --set: expected KEY=VALUE, got 'novalue'", id="no-equals"),
        pytest.param("=1", "error: --set: expected KEY=VALUE, got '=1'", id="no-key"),
        pytest.param("radio..bandwidth=1", "error: --set: radio..bandwidth: empty segment in key path",
                     id="empty-segment"),
        pytest.param("horizon.unit=s", "error: --set: horizon: is not a mapping", id="inside-a-scalar"),
        pytest.param("nodes.U1=1", "error: --set: nodes.U1: cannot replace a whole node", id="whole-node"),
    ],
)
def test_bad_overrides(tmp_path, override, expected):
    line = solve_fails(tmp_path, PAPER_SINGLE, override)
    assert line.startswith(expected), line


@pytest.mark.parametrize(
    ("override", "key_path", "expected"),
    [
        pytest.param("nodes.U1.altitud=1 km", "nodes.U1.altitud", "did you mean 'altitude'?", id="node-key"),
        pytest.param("radio.x=1", "radio.x", "unknown key (expected one of: noise_power", id="radio-key"),
        pytest.param("node_defaults.colour=red", "node_defaults.colour", "unknown key", id="node-defaults-key"),
    ],
)
def test_an_override_of_an_unknown_nested_key(tmp_path, override, key_path, expected):
    line = bad_override(tmp_path, override)
    assert names_key(line, key_path), line
    assert expected in line


def test_a_bad_override_is_reported_even_with_a_good_one_after_it(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.mass=0", "nodes.U1.data=60 MB")
    assert names_key(line, "nodes.U1.mass")


# --------------------------------------------------------------------------- infeasible (exit 2)


def test_fixed_speed_demand_above_capacity(tmp_path):
    line = infeasible(tmp_path, PAPER_FIXED, 'nodes.U1.data="75 MB"')
    assert "U1 must offload 75.00 MB" in line
    assert "at a fixed 65 km/h at most 55.97 MB can be offloaded in 20 min" in line


@pytest.mark.parametrize(("data", "shown"), [("80 MB", "80.00 MB"), ("0.2 GB", "200.00 MB")])
def test_variable_speed_demand_above_capacity(tmp_path, data, shown):
    line = infeasible(tmp_path, PAPER_SINGLE, f"nodes.U1.data={data}")
    assert f"U1 must offload {shown}" in line
    assert "with speeds 30 km/h..100 km/h at most 78.14 MB can be offloaded in 20 min" in line


def test_a_path_too_long_for_the_horizon(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.path.start=-30km", "nodes.U1.path.end=30km")
    assert names_key(line, "nodes.U1.path")
    assert "U1" in line
    assert "60.000 km path" in line
    assert "36.00 min at 100 km/h" in line
    assert "longer than the 20 min horizon" in line


def test_a_path_too_short_for_the_horizon(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.path.start=-1km", "nodes.U1.path.end=1km")
    assert names_key(line, "nodes.U1.path")
    assert "2.000 km path" in line
    assert "shorter than the 20 min horizon" in line
    assert "cannot hover" in line


def test_a_fixed_speed_whose_path_does_not_match_the_horizon(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.path.start=-5 km", "nodes.U1.path.end=5 km", scenario=PAPER_FIXED)
    assert names_key(line, "nodes.U1.speed")
    assert "at a fixed 65 km/h the 10 km path takes 9.23077 min, not the 20 min horizon" in line
    assert "the speed that flies it in the horizon is 30 km/h (8.333333333 m/s; speed: cruise names it)" in line


def test_a_fixed_speed_off_by_more_than_a_millionth_prints_digits_that_differ(tmp_path):
    # 21.66666 km in 20 min is 64.99998 km/h: 65.0002 km/h is 3.4e-6 too fast
    line = bad_override(tmp_path, "nodes.U1.path.start=-10.83333km", "nodes.U1.path.end=10.83333km",
                        "nodes.U1.speed=65.0002 km/h", scenario=PAPER_FIXED)
    assert names_key(line, "nodes.U1.speed"), line
    assert "at a fixed 65.0002 km/h the 21.6667 km path takes 19.9999 min, not the 20 min horizon" in line
    assert "is 65 km/h (18.05555 m/s; speed: cruise names it)" in line


def test_speed_cruise_needs_a_path_or_an_initial_speed(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.speed=cruise", scenario=PAPER_FIXED)
    assert names_key(line, "nodes.U1.speed"), line
    assert "give the node a path" in line


def test_an_initial_speed_other_than_the_cruise_speed_is_refused(tmp_path):
    line = bad_override(tmp_path, "nodes.U1.speed=cruise", "nodes.U1.path.start=-10km", "nodes.U1.path.end=10km",
                        "nodes.U1.initial_speed=65 km/h", scenario=PAPER_FIXED)
    assert names_key(line, "nodes.U1.initial_speed"), line
    assert "65 km/h differs from the cruise speed 60 km/h" in line


# --------------------------------------------------------------------------- validate


def test_validate_two_good_files():
    result = invoke("validate", PAPER_SINGLE, PAPER_FIXED)
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    assert f"# {PAPER_SINGLE}: valid" in result.stdout
    assert f"# {PAPER_FIXED}: valid" in result.stdout
    assert "name: paper-single-node\n" in result.stdout
    assert "name: paper-single-node-fixed-speed\n" in result.stdout
    assert "horizon: 1200.0" in result.stdout


@pytest.mark.parametrize(
    ("text", "key_path"),
    [
        pytest.param(mutate("horizon:", "horizn:"), "horizn", id="misspelt"),
        pytest.param(mutate("altitude: 1000 m", "altitude: 1 kg"), "nodes.U1.altitude", id="wrong-unit"),
        pytest.param(mutate("horizon: 20 min\n", ""), "horizon", id="missing"),
        pytest.param(mutate("{method: auto,", "{method: simplex,"), "solver.method", id="method"),
    ],
)
def test_validate_a_bad_file_gives_the_same_message_as_solve(tmp_path, text, key_path):
    path = write(tmp_path, text)
    line = one_error_line(invoke("validate", path), 1)
    assert line.startswith(f"error: {path}: {key_path}: "), line
    assert line == solve_fails(tmp_path, path)


def test_validate_a_good_and_a_bad_file(tmp_path):
    bad = write(tmp_path, mutate("data: 75 MB", "data: 75 m"))
    result = invoke("validate", PAPER_SINGLE, bad)
    line = one_error_line(result, 1)
    assert line.startswith(f"error: {bad}: nodes.U1.data: expected a data amount")


def test_validate_with_a_bad_override(tmp_path):
    line = one_error_line(invoke("validate", PAPER_SINGLE, "--set", "nodes.U1.speed.min=3 kg"), 1)
    assert line.startswith(f"error: {PAPER_SINGLE}: nodes.U1.speed.min: expected a speed")


def test_validate_a_missing_file(tmp_path):
    missing = tmp_path / "nope.yaml"
    assert one_error_line(invoke("validate", missing), 1) == f"error: {missing}: no such file"


# --------------------------------------------------------------------------- network size


def fleet(count: int) -> str:
    """``count`` nodes at a fixed 65 km/h on parallel tracks 300 m apart, all sending to the one AP."""
    nodes = "".join(f"  - {{id: U{i + 1}, lateral: {300 * i} m, data: 0.5 MB}}\n" for i in range(count))
    return ("horizon: 20 min\n"
            "radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}\n"
            "node_defaults: {mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {parasitic: 9.26e-4, induced: 2250},"
            " altitude: 1000 m, speed: 65 km/h}\n"
            f"nodes:\n{nodes}solver: {{method: auto, intervals: 50}}\n")


def test_more_than_64_nodes_are_refused_with_the_reason(tmp_path):
    line, path = bad_file(tmp_path, fleet(65))
    assert line == (f"error: {path}: nodes: at most 64 nodes are supported (the size the methods and the "
                    "verification are built and tested for), got 65")


def test_20_nodes_validate_and_the_transcription_refuses_their_2_to_the_20_faces(tmp_path):
    from aerocomm_cli import api, pipeline
    from aerocomm_cli.model.problem import build_problem

    path = write(tmp_path, fleet(20))
    result = invoke("validate", path)
    assert result.exit_code == 0, result.output
    assert f"# {path}: valid" in result.stdout and "id: U20" in result.stdout
    line = solve_fails(tmp_path, path, "solver.method=transcription")
    assert line == (f"error: {path}: solver.method: 'transcription' cannot solve this scenario: it enumerates "
                    "the 2^n - 1 capacity-region faces of each receiver at every interval: 2^20 - 1 for the 20 "
                    "transmitters at AP, at most 16 transmitters per receiver; use mac")
    relaying = solve_fails(tmp_path, path, "relaying=true", "solver.method=transcription")
    assert relaying.endswith("2^20 - 1 for the 20 transmitters at AP, at most 16 transmitters per receiver; use network")
    assert pipeline.choose(build_problem(api.load(path, ["relaying=true"]))).NAME == "network"  # auto


# --------------------------------------------------------------------------- existing results


@pytest.mark.parametrize(
    ("overrides", "exit_code"),
    [
        pytest.param(['nodes.U1.data="80 MB"'], 2, id="infeasible"),
        pytest.param(["nodes.U1.speed.min=3 kg"], 1, id="bad-input"),
        pytest.param(["solver.method=waterfill"], 1, id="unsuitable-method"),
    ],
)
def test_a_failing_run_leaves_an_existing_result_untouched(tmp_path, paper_solved_with_figures, overrides,
                                                           exit_code):
    out = tmp_path / "out"
    folder = Path(shutil.copytree(paper_solved_with_figures[1], out / FOLDER))  # what `solve` wrote there
    before = {path.name: (path.stat().st_mtime_ns, path.read_bytes()) for path in folder.iterdir()}
    assert {"solution.h5", "summary.json", "node_U1.png"} <= set(before)

    failed = invoke("solve", PAPER_SINGLE, "--output", out, *sets(*overrides))
    one_error_line(failed, exit_code)

    after = {path.name: (path.stat().st_mtime_ns, path.read_bytes()) for path in folder.iterdir()}
    assert after == before
    assert sorted(p.name for p in out.iterdir()) == [FOLDER]


# --------------------------------------------------------------------------- output folders


@pytest.mark.parametrize("command", ["solve", "sweep"])
def test_an_output_folder_blocked_by_a_file_is_reported_not_a_traceback(tmp_path, command):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file\n")
    source = PAPER_SINGLE if command == "solve" else PAPER_SINGLE.parent / "sweeps" / "data_load.yaml"
    line = one_error_line(invoke(command, source, "--output", blocker, "--jobs" if command == "sweep" else "--no-plots",
                                 *(["1"] if command == "sweep" else [])), 1)
    assert line.startswith(f"error: cannot create the output folder {blocker}/"), line
    assert line.endswith("Not a directory"), line
    assert blocker.read_text() == "a file\n"


def test_solve_json_of_an_infeasible_scenario_prints_its_status_and_numbers(tmp_path):
    import json

    out = tmp_path / "out"
    result = invoke("solve", PAPER_FIXED, "--output", out, "--json", *sets('nodes.U1.data="75 MB"'))
    assert result.exit_code == 2
    summary = json.loads(result.stdout)
    assert summary["status"] == "infeasible" and summary["demand_bits"] == 75 * 8e6
    assert summary["limit_bits"] / 8e6 == pytest.approx(55.97, abs=0.005)
    assert "at most 55.97 MB" in result.stderr
    assert not out.exists()


@pytest.mark.parametrize(
    ("old", "new", "key_path", "expected"),
    [
        pytest.param("  drag: {parasitic: 9.26e-4, induced: 2250}", "  drag: {parasitic: 9.26e-4, induce: 2250}",
                     "node_defaults.drag.induce", "unknown key; did you mean 'induced'?", id="misspelt"),
        pytest.param("  mass: 3 kg", "  mass: 3 km", "node_defaults.mass", "expected a mass", id="unit"),
    ],
)
def test_a_mistake_in_node_defaults_is_reported_where_it_was_written(tmp_path, old, new, key_path, expected):
    line, _ = bad_file(tmp_path, mutate(old, new))
    assert names_key(line, key_path), line
    assert expected in line and line.endswith("(merged into nodes.U1)"), line


def test_a_billion_laughs_is_refused_quickly(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 12)]
    line, _ = bad_file(tmp_path, "\n".join(lines) + "\n" + GOOD)
    assert "more than 100 aliases: a scenario needs only a few" in line
    assert "line " in line


@pytest.mark.parametrize(
    ("override", "key_path"),
    [
        ("nodes.U1.speed.max=100 km/h)", "nodes.U1.speed.max"),
        ("nodes.U1.data=(75 MB", "nodes.U1.data"),
        ("nodes.U1.data=1" + "0" * 400, "nodes.U1.data"),
        ("nodes.U1.data=75 MB MB", "nodes.U1.data"),
        ("radio.path_loss_exponent=1.5 B", "radio.path_loss_exponent"),
    ],
)
def test_unreadable_or_misdimensioned_numbers_are_bad_input(override, key_path):
    result = invoke("validate", PAPER_SINGLE, "--set", override)
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith(f"error: {PAPER_SINGLE}: {key_path}: expected "), result.stderr
    assert "Traceback" not in result.output


@pytest.mark.parametrize("args", [["solve", str(PAPER_SINGLE), "--jsn"], ["solve"], ["nosuch"],
                                  ["sweep", "x.yaml", "--jobs", "0"], ["plot", "x.h5", "--format", "jpg"]])
def test_command_line_usage_errors_exit_1_not_the_infeasible_code(args):
    result = invoke(*args)
    assert result.exit_code == 1, result.output


def test_a_replaced_node_list_is_blamed_for_its_own_mistakes():
    result = invoke("validate", MAC, "--set", "nodes=[{id: U1, speed: -5 km/h}]")
    assert result.exit_code == 1
    assert ": nodes.U1.speed: " in result.stderr and "node_defaults" not in result.stderr
