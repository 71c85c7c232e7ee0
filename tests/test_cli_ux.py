"""What the command line tells the user: -v/--verbose, -q/--quiet, -h, completion, help texts, plot --at."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from aerocomm_cli.cli import app
from conftest import PAPER_SINGLE, SCENARIOS, result_folder, the_result

TWO_NODES = SCENARIOS / "paper_two_node_mac.yaml"
runner = CliRunner()


def _text(output: str) -> str:
    """Help text as words: rich's box characters and line wrapping removed."""
    return " ".join(output.replace("│", " ").split())


def test_verbose_transcription_solve_shows_the_ipopt_iterations_on_stderr(tmp_path):
    result = runner.invoke(app, ["solve", str(TWO_NODES), "--set", "solver.method=transcription", "--no-plots",
                                 "-o", str(tmp_path), "--verbose"])
    assert result.exit_code == 0, result.output
    assert "This is Ipopt version" in result.stderr
    assert "iter    objective" in result.stderr
    assert "EXIT: Optimal Solution Found." in result.stderr
    assert "method transcription: 400 intervals" in result.stderr  # the method's own progress
    assert "verification: passed" in result.stderr
    assert "Ipopt" not in result.stdout and "paper-two-node-mac: optimal" in result.stdout


def test_verbose_json_stays_pure_json(tmp_path):
    result = runner.invoke(app, ["solve", str(TWO_NODES), "--set", "solver.method=transcription", "--no-plots",
                                 "-o", str(tmp_path), "--json", "-v"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["method"] == "transcription"
    assert "iter    objective" in result.stderr


def test_quiet_prints_nothing_but_errors(tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--no-plots", "-o", str(tmp_path), "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.stdout == "" and result.stderr == ""
    assert (the_result(tmp_path, "paper-single-node") / "solution.h5").exists()
    failing = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "nodes.U1.data=\"500 MB\"", "--no-plots",
                                  "-o", str(tmp_path), "-q"])
    assert failing.exit_code == 2 and failing.stdout == ""
    assert failing.stderr.startswith("error: ") and len(failing.stderr.splitlines()) == 1


def test_quiet_and_verbose_together_are_refused():
    result = runner.invoke(app, ["validate", str(PAPER_SINGLE), "-q", "-v"])
    assert result.exit_code == 1 and "give at most one of --verbose and --quiet" in result.stderr


@pytest.mark.parametrize("command", ["validate", "schema", "solve", "compare", "show", "plot", "verify", "capacity",
                                     "sweep", "reproduce", "examples", "examples copy"])
def test_every_command_has_short_help_verbose_and_quiet(command):
    result = runner.invoke(app, [*command.split(), "-h"])
    assert result.exit_code == 0, result.output
    help_text = _text(result.stdout)
    assert "--verbose -v" in help_text and "--quiet -q" in help_text and "--help -h" in help_text
    assert "<bool>" not in help_text, "a flag takes no value"
    assert "list[" not in help_text, help_text


def test_completion_is_installable():
    result = runner.invoke(app, ["-h"])
    assert result.exit_code == 0
    assert "--install-completion" in result.stdout and "--show-completion" in result.stdout


def test_help_texts_show_what_they_say():
    plot_help = _text(runner.invoke(app, ["plot", "--help"]).stdout)
    assert 'An instant for the capacity-region figures, e.g. "10 min" or "90 s"; a bare number is in minutes' \
        in plot_help
    capacity_help = _text(runner.invoke(app, ["capacity", "--help"]).stdout)
    assert "for a network" in capacity_help and "Scenario file: one node, or a network." in capacity_help


def test_plot_at_takes_units(tmp_path):
    solved = runner.invoke(app, ["solve", str(TWO_NODES), "--no-plots", "-o", str(tmp_path), "-q"])
    assert solved.exit_code == 0, solved.output
    result_file = the_result(tmp_path, "paper-two-node-mac") / "solution.h5"
    figures = tmp_path / "figures"
    result = runner.invoke(app, ["plot", str(result_file), "-o", str(figures), "--at", "8 min", "--at", "600 s",
                                 "--at", "12", "--figures", "capacity_region"])
    assert result.exit_code == 0, result.output
    assert (figures / "capacity_region_AP.png").exists()
    outside = runner.invoke(app, ["plot", str(result_file), "-o", str(figures), "--at", "0.5 h"])
    assert outside.exit_code == 1 and "--at: expected instants within 0..20 min, got 30" in outside.stderr
    wrong = runner.invoke(app, ["plot", str(result_file), "-o", str(figures), "--at", "10 kg"])
    assert wrong.exit_code == 1 and wrong.stderr.startswith("error: --at: expected a duration")


def test_verify_prints_each_metrics_threshold_and_marks_the_failed_rows(tmp_path):
    from typer.testing import CliRunner

    from aerocomm_cli.cli import app
    from conftest import SCENARIOS

    runner = CliRunner()
    solved = runner.invoke(app, ["solve", str(SCENARIOS / "paper_two_node_mac.yaml"), "--set", "solver.intervals=120",
                                 "--no-plots", "-o", str(tmp_path), "-q"])
    assert solved.exit_code == 3  # 120 intervals: the discretization error is above 1e-3
    result = runner.invoke(app, ["verify", str(result_folder(tmp_path, "paper-two-node-mac", "solver.intervals=120") / "solution.h5")])
    assert result.exit_code == 3
    rows = {line.split("│")[1].strip(): [cell.strip() for cell in line.split("│")[2:-1]]
            for line in result.stdout.splitlines() if line.startswith("│")}
    assert rows["data_error_rel"][1:] == ["0.001", "FAIL"]
    assert rows["energy_error_rel"][1:] == ["0.001", "ok"]
    assert rows["face_violation_rel"][1:] == ["1e-06", "ok"]
    assert rows["fine_face_violation_rel"][1:] == ["", ""]  # for information: no threshold


def test_check_limits_prints_the_papers_published_figures():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parent / "check_limits.py"
    output = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True).stdout
    lines = {line.split("  ")[0]: line for line in output.splitlines()}
    assert " 78 " in lines["max data, 30..100 km/h [MB]"] and "78.10" in lines["max data, 30..100 km/h [MB]"]
    assert "about 56" in lines["max data, fixed 65 km/h [MB]"]


def test_sweep_dry_run_lists_and_validates_every_point_and_writes_nothing(tmp_path):
    from typer.testing import CliRunner

    from aerocomm_cli.cli import app
    from conftest import SCENARIOS

    runner = CliRunner()
    result = runner.invoke(app, ["sweep", str(SCENARIOS / "sweeps" / "data_load.yaml"), "--dry-run",
                                 "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert "36 points, every one valid; nothing solved or written" in result.stdout
    assert "nodes.U1.data [MB]" in result.stdout and "78.0" in result.stdout
    assert not (tmp_path / "out").exists()
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"base: {SCENARIOS / 'paper_single_node.yaml'}\nvary:\n  nodes.U1.data: [10 MB, lots]\n")
    refused = runner.invoke(app, ["sweep", str(bad), "--dry-run", "-o", str(tmp_path / "out")])
    assert refused.exit_code == 1 and "nodes.U1.data" in refused.stderr and not (tmp_path / "out").exists()


def test_validate_accepts_sweep_files_beside_scenarios():
    from typer.testing import CliRunner

    from aerocomm_cli.cli import app
    from conftest import PAPER_SINGLE, SCENARIOS

    result = CliRunner().invoke(app, ["validate", str(SCENARIOS / "sweeps" / "max_speed.yaml"), str(PAPER_SINGLE)])
    assert result.exit_code == 0, result.output
    assert "max_speed.yaml: a valid sweep of 27 points" in result.stdout
    assert f"# {PAPER_SINGLE}: valid" in result.stdout
