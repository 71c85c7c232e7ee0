"""One result folder per scenario text: variants, names that fold alike, edited files and ``--force``."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from aerocomm_cli.cli import app
from aerocomm_cli.io.result_folders import result_folder, safe_name
from conftest import PAPER_FIXED, one_error_line

runner = CliRunner()


def scenario_file(folder: Path, data: str = "50 MB", name: str = "paper-single-node-fixed-speed") -> Path:
    """The paper's fixed-speed node at 100 intervals with ``data`` and ``name``, as a file in ``folder``."""
    text = PAPER_FIXED.read_text(encoding="utf-8").replace("data: 50 MB", f"data: {data}")
    text = text.replace("intervals: 400", "intervals: 100").replace("name: paper-single-node-fixed-speed",
                                                                    f"name: {name}")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "scenario_in.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def run(*arguments: object):
    return runner.invoke(app, [str(argument) for argument in arguments])


def snapshot(folder: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir())}


def test_a_variant_set_on_the_command_line_gets_its_own_folder(tmp_path):
    source = scenario_file(tmp_path / "in")
    output = tmp_path / "out"
    assert run("solve", source, "--set", "nodes.U1.data=40 MB", "--no-plots", "-o", output, "-q").exit_code == 0
    assert run("compare", source, "-o", output, "-q").exit_code == 0
    variant = result_folder(output, "paper-single-node-fixed-speed", ["nodes.U1.data=40 MB"])
    plain = output / "paper-single-node-fixed-speed"
    assert variant != plain and variant.name.startswith("paper-single-node-fixed-speed-set-")
    assert sorted(path.name for path in variant.iterdir()) == ["scenario.yaml", "solution.h5", "summary.json"]
    assert sorted(path.name for path in plain.iterdir()) == ["comparison.json", "comparison.png", "scenario.yaml"]
    assert "data: 40 MB" in (variant / "scenario.yaml").read_text()
    assert "data: 50 MB" in (plain / "scenario.yaml").read_text()


def test_names_that_fold_alike_get_folders_of_their_own(tmp_path):
    names = ["my run", "my_run", "my/run", "ünïcode", "üñícode"]
    assert len({safe_name(name) for name in names}) == len(names)
    assert safe_name("my_run") == "my_run" and safe_name("paper-single-node") == "paper-single-node"
    output = tmp_path / "out"
    for number, name in enumerate(names[:3]):
        source = scenario_file(tmp_path / f"in{number}", name=f"'{name}'")
        assert run("solve", source, "--no-plots", "-o", output, "-q").exit_code == 0
    assert len(list(output.iterdir())) == 3


def test_an_edited_file_does_not_write_next_to_another_commands_results_of_the_old_text(tmp_path):
    source = scenario_file(tmp_path / "in")
    output = tmp_path / "out"
    folder = output / "paper-single-node-fixed-speed"
    assert run("compare", source, "-o", output, "-q").exit_code == 0
    (folder / "notes.txt").write_text("mine")
    before = snapshot(folder)
    scenario_file(tmp_path / "in", data="40 MB")  # the same file, edited
    line = one_error_line(run("solve", source, "--no-plots", "-o", output))
    assert f"{folder} holds results of another scenario text" in line
    assert "comparison.json among them" in line and "--force" in line
    assert snapshot(folder) == before
    assert run("solve", source, "--no-plots", "-o", output, "--force", "-q").exit_code == 0
    assert sorted(snapshot(folder)) == ["notes.txt", "scenario.yaml", "solution.h5", "summary.json"]
    assert "data: 40 MB" in (folder / "scenario.yaml").read_text()


def test_a_command_replaces_its_own_results_of_an_older_text(tmp_path):
    source = scenario_file(tmp_path / "in")
    output = tmp_path / "out"
    assert run("solve", source, "--no-plots", "-o", output, "-q").exit_code == 0
    scenario_file(tmp_path / "in", data="40 MB")
    assert run("solve", source, "--no-plots", "-o", output, "-q").exit_code == 0
    assert "data: 40 MB" in (output / "paper-single-node-fixed-speed" / "scenario.yaml").read_text()


@pytest.mark.parametrize("stray", ["comparison.json", "simulation.h5"])
def test_results_that_do_not_say_their_scenario_are_not_written_beside(tmp_path, stray):
    source = scenario_file(tmp_path / "in")
    folder = tmp_path / "out" / "paper-single-node-fixed-speed"
    folder.mkdir(parents=True)
    (folder / stray).write_text("{}")
    line = one_error_line(run("solve", source, "--no-plots", "-o", tmp_path / "out"))
    assert "do not say which scenario they are of (no scenario.yaml)" in line
    assert sorted(path.name for path in folder.iterdir()) == [stray]
