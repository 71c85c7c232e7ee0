"""No traceback from any input (markup in names, hostile YAML, malformed result files): each ends in
one ``error:`` line or a clean result."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from aerocomm_cli.cli import app
from conftest import PAPER_FIXED, PAPER_SINGLE, one_error_line

FAST = ("--set", "solver.intervals=20")


def invoke(*args: object):
    """Run the CLI; the result, asserting that it raised nothing (a traceback) and exited 0..3."""
    result = CliRunner().invoke(app, [str(arg) for arg in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{type(result.exception).__name__}: {result.exception}")
    assert "Traceback" not in result.output, result.output
    assert result.exit_code in (0, 1, 2, 3), result.output
    return result


def scenario(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


GOOD = PAPER_SINGLE.read_text(encoding="utf-8")


# ---- rich markup in user text -------------------------------------------------------------------------------

def test_a_closing_tag_in_the_name_does_not_crash_solve(tmp_path):
    result = invoke("solve", PAPER_FIXED, *FAST, "--set", "name=x[/]", "--no-plots", "-o", tmp_path)
    assert result.exit_code in (0, 3), result.output
    assert "x[/]" in result.stdout


def test_a_style_tag_in_the_name_is_printed_as_written(tmp_path):
    result = invoke("solve", PAPER_FIXED, *FAST, "--set", "name=[bold red]x", "--no-plots", "-o", tmp_path)
    assert "[bold red]x" in result.stdout


def test_markup_in_a_name_is_printed_as_written_by_capacity(tmp_path):
    result = invoke("capacity", PAPER_SINGLE, "--set", "name=[bold red]x[/]")
    assert result.exit_code == 0 and "[bold red]x[/]" in result.stdout


def test_markup_in_a_verified_path_is_printed_as_written(tmp_path):
    invoke("solve", PAPER_FIXED, *FAST, "--no-plots", "-o", tmp_path / "out")
    (source,) = (tmp_path / "out").glob("*/solution.h5")
    folder = tmp_path / "[bold]x"
    folder.mkdir()
    shutil.copy(source, folder / "solution.h5")
    result = invoke("verify", folder / "solution.h5")
    assert "[bold]x" in result.stdout, result.output


def test_markup_in_a_sweep_name_is_printed_as_written(tmp_path):
    sweep = tmp_path / "sweeps" / "sweep.yaml"
    sweep.parent.mkdir()
    shutil.copy(PAPER_SINGLE, tmp_path / "base.yaml")
    sweep.write_text("name: '[/]x'\nbase: ../base.yaml\nvary:\n  nodes.U1.data: [40 MB, 60 MB]\n", encoding="utf-8")
    result = invoke("validate", sweep)
    assert result.exit_code == 0, result.output
    assert "[/]x" in result.stdout


# ---- hostile YAML -------------------------------------------------------------------------------------------

def test_yaml_nested_ten_thousand_deep_is_one_line(tmp_path):
    path = scenario(tmp_path, GOOD.replace("description: One", "notes: " + "[" * 10000 + "]" * 10000 + "\nx: One"))
    result = invoke("validate", path)
    assert result.exit_code == 1
    line = one_error_line(result)
    assert "nested more than 64 levels deep" in line and "line 7" in line


def test_yaml_nested_deep_in_block_style_is_one_line(tmp_path):
    deep = "".join(f"{'  ' * level}k:\n" for level in range(200))
    result = invoke("validate", scenario(tmp_path, deep))
    assert result.exit_code == 1 and "nested more than" in one_error_line(result)


def test_a_complex_key_is_one_line_naming_the_key_path(tmp_path):
    path = scenario(tmp_path, GOOD.replace("    speed: {min: 30 km/h, max: 100 km/h}",
                                           "    speed: {min: 30 km/h, max: 100 km/h, ? [a, b] : 1}"))
    result = invoke("validate", path)
    assert result.exit_code == 1
    line = one_error_line(result)
    assert "nodes.U1.speed: the key '[a, b]'" in line and "is a sequence, expected a plain name" in line


def test_a_complex_key_at_the_top_is_one_line(tmp_path):
    result = invoke("validate", scenario(tmp_path, GOOD + "? {a: 1}\n: 2\n"))
    assert result.exit_code == 1 and "is a mapping, expected a plain name" in one_error_line(result)


def test_a_merge_key_is_supported(tmp_path):
    merged = GOOD.replace("    altitude: 1000 m\n    lateral: 0 m\n", "    <<: {altitude: 1200 m, lateral: 5 m}\n"
                          "    lateral: 0 m\n")
    result = invoke("validate", scenario(tmp_path, merged))
    assert result.exit_code == 0, result.output
    # the path is flown at the merged altitude, with the node's own lateral offset (not the merged 5 m)
    assert "    - 0.0\n    - 1200.0\n" in result.stdout and "- 5.0" not in result.stdout


def test_a_merge_key_from_an_anchor_is_supported(tmp_path):
    text = GOOD.replace("node_defaults:\n  mass: 3 kg\n", "node_defaults: &defaults\n  mass: 3 kg\n")
    text = text.replace("nodes:\n  - id: U1\n", "nodes:\n  - <<: *defaults\n    id: U1\n")
    result = invoke("validate", scenario(tmp_path, text))
    assert result.exit_code == 0, result.output


def bomb(levels: int = 9, width: int = 8) -> str:
    """A YAML flow sequence of ``levels`` anchors, each ``width`` aliases of the one before: width ** levels."""
    items = ["&a0 [" + ", ".join(["x"] * width) + "]"]
    items += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


def test_an_alias_bomb_in_the_description_is_refused_before_it_expands(tmp_path):
    path = scenario(tmp_path, GOOD.replace(
        "description: One UAV offloads 75 MB while free to vary its speed (paper, Section V-A)",
        f"description: {bomb()}"))
    started = time.monotonic()
    result = invoke("validate", path)
    assert time.monotonic() - started < 10
    assert result.exit_code == 1
    line = one_error_line(result)
    assert "description" in line and "expands to more than" in line and len(line) < 300


def test_an_alias_bomb_in_a_set_value_is_refused(tmp_path):
    started = time.monotonic()
    result = invoke("validate", PAPER_SINGLE, "--set", f"description={bomb()}")
    assert time.monotonic() - started < 10
    assert result.exit_code == 1
    line = one_error_line(result)
    assert "--set: description" in line and "expands to more than" in line


def test_a_set_value_nested_deep_is_one_line(tmp_path):
    result = invoke("validate", PAPER_SINGLE, "--set", "description=" + "[" * 5000 + "]" * 5000)
    assert result.exit_code == 1 and "--set: description" in one_error_line(result)


def test_a_set_value_with_too_many_aliases_is_refused(tmp_path):
    value = "[&a x, " + ", ".join(["*a"] * 150) + "]"
    result = invoke("validate", PAPER_SINGLE, "--set", f"description={value}")
    assert result.exit_code == 1 and "aliases" in one_error_line(result)


def test_a_recursive_alias_is_one_line(tmp_path):
    result = invoke("validate", scenario(tmp_path, GOOD + "notes: &n [x, *n]\n"))
    assert result.exit_code == 1 and "recursive alias" in one_error_line(result)


def test_an_integer_of_five_thousand_digits_is_one_line(tmp_path):
    result = invoke("validate", PAPER_SINGLE, "--set", "nodes.U1.data=" + "9" * 5000)
    assert result.exit_code == 1
    one_error_line(result)
    result = invoke("validate", scenario(tmp_path, GOOD.replace("data: 75 MB", "data: " + "9" * 5000)))
    assert result.exit_code == 1 and "line " in one_error_line(result)


def test_a_file_larger_than_the_bound_is_refused_unread(tmp_path):
    path = scenario(tmp_path, GOOD + "# " + "x" * (5 * 1024 * 1024) + "\n")
    result = invoke("validate", path)
    assert result.exit_code == 1 and "larger than 4 MiB" in one_error_line(result)


# ---- malformed result files ---------------------------------------------------------------------------------

def _replace(file: h5py.File, name: str, data: object) -> None:
    del file[name]
    file.create_dataset(name, data=data)


def _set_row(name: str, row: int, value: float):
    def edit(file: h5py.File) -> None:
        values = file[name][()]
        values[row] = value
        file[name][...] = values
    return edit


TAMPERING = {
    "speed one short": ("/speed", lambda f: _replace(f, "speed", f["speed"][:, :-1])),
    "power one long": ("/power", lambda f: _replace(f, "power", np.c_[f["power"][()], np.zeros(2)])),
    "position flat": ("/position", lambda f: _replace(f, "position", f["position"][()].ravel())),
    "time two-d": ("/time", lambda f: _replace(f, "time", f["time"][()][:, None])),
    "time short": ("/interval", lambda f: _replace(f, "time", f["time"][()][:-1])),
    "rate as text": ("/link_rate", lambda f: _replace(f, "link_rate",
                                                      np.array([["a"] * 20] * 2, dtype=object).astype("S1"))),
    "rate with NaN": ("/link_rate (link U2->AP)", _set_row("link_rate", 1, np.nan)),
    "speed with NaN": ("/speed (node U2)", _set_row("speed", 1, np.nan)),
    "rank one column": ("/decoding_rank", lambda f: _replace(f, "decoding_rank", f["decoding_rank"][:, :1])),
    "data as text": ("/data", lambda f: _replace(f, "data", np.array(["lots", "lots"], dtype=object).astype("S4"))),
    "node ids numbers": ("/node", lambda f: _replace(f, "node", np.zeros(2))),
    "sources one short": ("/source", lambda f: _replace(f, "source", f["source"][:1])),
    "link not its source and receiver": ("/link", lambda f: f["link"].__setitem__(
        Ellipsis, np.array(["U1->AP", "U2->U1"], dtype=object))),
    "decoding at a one-link receiver": ("/@decoding_receivers",
                                        lambda f: f.attrs.__setitem__("decoding_receivers", ["U1"])),
    "status missing": ("/@status", lambda f: f.attrs.__delitem__("status")),
    "thrust missing": ("/thrust", lambda f: f.__delitem__("thrust")),
    "scenario_yaml numbers": ("/scenario_yaml", lambda f: _replace(f, "scenario_yaml", np.zeros(3))),
    "iterations text": ("/solver@iterations", lambda f: f["solver"].attrs.__setitem__("iterations", "many")),
}


@pytest.mark.parametrize("case", TAMPERING, ids=lambda case: case.replace(" ", "-"))
@pytest.mark.parametrize("command", ["verify", "show", "plot"])
def test_a_malformed_result_file_is_one_line_naming_the_dataset(mac_coarse_h5, tmp_path, command, case):
    where, edit = TAMPERING[case]
    path = tmp_path / "solution.h5"
    shutil.copy(mac_coarse_h5, path)
    with h5py.File(path, "r+") as file:
        edit(file)
    result = invoke(command, path, *(("-o", tmp_path / "figures") if command == "plot" else ()))
    assert result.exit_code == 1, result.output
    line = one_error_line(result)
    assert line.startswith(f"error: {path}: {where}: "), line


def test_a_result_whose_nodes_are_not_its_scenarios_is_one_line(mac_coarse_h5, tmp_path):
    path = tmp_path / "solution.h5"
    shutil.copy(mac_coarse_h5, path)
    with h5py.File(path, "r+") as file:
        file["node"][...] = np.array(["U1", "U3"], dtype=object)
    result = invoke("verify", path)
    assert result.exit_code == 1, result.output
    assert "/node: expected the stored scenario's nodes ['U1', 'U2'], got ['U1', 'U3']" in one_error_line(result)


def test_an_untouched_result_still_reads(mac_coarse_h5):
    assert invoke("show", mac_coarse_h5).exit_code == 0


def test_a_nul_character_in_a_name_is_one_line(tmp_path):
    """h5py cannot store a NUL in a string attribute: a name with one is bad input."""
    result = invoke("solve", PAPER_FIXED, *FAST, "--set", 'name="x\\0"', "--no-plots", "-o", tmp_path)
    assert result.exit_code == 1 and "NUL character" in one_error_line(result)
