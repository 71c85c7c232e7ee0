"""``show`` and ``plot`` read every kind of result (solution.h5, summary.json, comparison.json,
simulation.h5, simulation.json); ``show``, ``verify`` and ``sweep`` print JSON with ``--json``."""

from __future__ import annotations

import json

import h5py
import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.cli import app
from conftest import MAC, PAPER_SINGLE, SCENARIOS, once_per_run, one_error_line, picklable, written_with

CLOSED_LOOP = SCENARIOS / "closed_loop_single_node.yaml"


def _table(output: str) -> str:
    """What a command printed up to its table's end (without the lines on the files it wrote)."""
    return "\n".join(line for line in output.splitlines() if not line.startswith(("wrote ", "replans: ")))


@pytest.fixture(scope="module")
def results(tmp_path_factory, worker_id):
    """A solve, a comparison and a simulation, written by the commands, with what each printed (once per run)."""
    def written():
        out = tmp_path_factory.mktemp("results")
        runner = CliRunner()
        printed = {
            "solve": runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(out), "--no-plots"]),
            "compare": runner.invoke(app, ["compare", str(MAC), "-o", str(out)]),
            "simulate": runner.invoke(app, ["simulate", str(written_with(out.parent / "in", CLOSED_LOOP,
                                                                          "solver.intervals=100")),
                                            "--runs", "2", "--jobs", "1", "-o", str(out)]),
        }
        for name, result in printed.items():
            assert result.exit_code == 0, (name, result.output)
        return out, {name: picklable(result) for name, result in printed.items()}

    return once_per_run(tmp_path_factory, worker_id, "test_show_and_plot-results", written)


def test_show_prints_a_solves_table_from_its_solution_h5_and_summary_json(results, runner):
    out, printed = results
    for file in ("solution.h5", "summary.json"):
        shown = runner.invoke(app, ["show", str(out / "paper-single-node" / file)])
        assert shown.exit_code == 0, shown.output
        assert shown.stdout.split("\nmethod ")[0] == printed["solve"].stdout.split("\nmethod ")[0]


def test_show_prints_the_comparison_compare_printed(results, runner):
    out, printed = results
    shown = runner.invoke(app, ["show", str(out / "paper-two-node-mac" / "comparison.json")])
    assert shown.exit_code == 0, shown.output
    assert _table(shown.stdout) == _table(printed["compare"].stdout)


@pytest.mark.parametrize("file", ["simulation.h5", "simulation.json"])
def test_show_prints_the_simulation_simulate_printed(results, runner, file):
    out, printed = results
    shown = runner.invoke(app, ["show", str(out / "closed-loop-single-node" / file)])
    assert shown.exit_code == 0, shown.output
    assert _table(shown.stdout) == _table(printed["simulate"].stdout)


@pytest.mark.parametrize(("folder", "file", "same_as"), [
    ("paper-single-node", "solution.h5", "summary.json"),
    ("paper-single-node", "summary.json", "summary.json"),
    ("paper-two-node-mac", "comparison.json", "comparison.json"),
    ("closed-loop-single-node", "simulation.h5", "simulation.json"),
    ("closed-loop-single-node", "simulation.json", "simulation.json"),
])
def test_show_json_prints_the_results_summary(results, runner, folder, file, same_as):
    out, _ = results
    shown = runner.invoke(app, ["show", str(out / folder / file), "--json"])
    assert shown.exit_code == 0, shown.output
    expected = json.loads((out / folder / same_as).read_text())
    found = json.loads(shown.stdout)
    if file == "solution.h5":  # the file stores what summary.json has, but for the version reading it
        found.pop("aerocomm_version"), expected.pop("aerocomm_version")
    assert found == expected


def test_plot_draws_a_simulations_figures_again_from_its_simulation_h5(results, runner, tmp_path):
    out, _ = results
    drawn = runner.invoke(app, ["plot", str(out / "closed-loop-single-node" / "simulation.h5"), "-o", str(tmp_path)])
    assert drawn.exit_code == 0, drawn.output
    names = ("simulation_fan.png", "simulation_energy.png", "simulation_delivered.png")
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(names)
    for name in names:  # the same pictures simulate drew from the runs it flew
        assert (tmp_path / name).read_bytes() == (out / "closed-loop-single-node" / name).read_bytes(), name


def test_plot_draws_a_comparisons_figure_again_from_its_comparison_json(results, runner, tmp_path):
    out, _ = results
    drawn = runner.invoke(app, ["plot", str(out / "paper-two-node-mac" / "comparison.json"), "-o", str(tmp_path)])
    assert drawn.exit_code == 0, drawn.output
    assert (tmp_path / "comparison.png").read_bytes() == (out / "paper-two-node-mac" / "comparison.png").read_bytes()
    svg = runner.invoke(app, ["plot", str(out / "paper-two-node-mac" / "comparison.json"), "-o", str(tmp_path),
                              "--format", "svg"])
    assert svg.exit_code == 0 and (tmp_path / "comparison.svg").stat().st_size > 0


@pytest.mark.parametrize(("arguments", "says"), [
    (["plot", "{out}/paper-single-node/summary.json"], "plot the solution.h5 beside it"),
    (["plot", "{out}/paper-two-node-mac/comparison.json", "--at", "3"], "--at"),
    (["plot", "{out}/closed-loop-single-node/simulation.json"], "plot the simulation.h5 beside it"),
])
def test_plot_says_what_a_result_it_cannot_draw_lacks(results, runner, arguments, says):
    out, _ = results
    line = one_error_line(runner.invoke(app, [argument.format(out=out) for argument in arguments]))
    assert says in line


def _unknown_json(folder):
    (folder / "other.json").write_text('{"policies": {}, "a": 1}')
    return folder / "other.json"


def _text_file(folder):
    (folder / "notes.h5").write_text("not a result")
    return folder / "notes.h5"


def _foreign_hdf5(folder):
    with h5py.File(folder / "foreign.h5", "w") as file:
        file.attrs["format"] = "someone-else"
    return folder / "foreign.h5"


def _edited_comparison(folder):
    (folder / "comparison.json").write_text(json.dumps({"scenario": "x", "data_bits": 1, "policies": 3,
                                                        "optimum": {}, "prices": {}}))
    return folder / "comparison.json"


def _comparison_without_energies(folder):
    (folder / "comparison.json").write_text(json.dumps({
        "scenario": "x", "data_bits": 1, "optimum": {"method": "dual", "certified_global": True, "intervals": 4},
        "prices": {"data_J_per_MB": {}, "horizon_J_per_s": None, "source": None},
        "policies": {"optimal": {"feasible": True, "delivered_bits": 1, "nodes": {}}}}))
    return folder / "comparison.json"


def _edited_simulation(folder):
    with h5py.File(folder / "simulation.h5", "w") as file:
        file.attrs["format"] = "aerocomm-simulation"
        file.attrs["summary"] = "[1, 2]"
    return folder / "simulation.h5"


@pytest.mark.parametrize("command", ["show", "plot"])
@pytest.mark.parametrize("make", [_unknown_json, _text_file, _foreign_hdf5, _edited_comparison,
                                  _comparison_without_energies, _edited_simulation],
                         ids=lambda make: make.__name__.strip("_"))
def test_a_file_that_is_no_result_is_one_error_line(runner, tmp_path, command, make):
    path = make(tmp_path)
    line = one_error_line(runner.invoke(app, [command, str(path)]))
    assert str(path) in line


@pytest.mark.parametrize(("folder", "file"), [("paper-single-node", "summary.json"),
                                             ("closed-loop-single-node", "simulation.h5"),
                                             ("paper-two-node-mac", "comparison.json")])
def test_verify_names_the_kind_of_a_result_it_does_not_re_check(results, runner, folder, file):
    out, _ = results
    line = one_error_line(runner.invoke(app, ["verify", str(out / folder / file), "--json"]))
    assert line.endswith(f"expected a solution.h5 to re-check, got a {file}")


def test_reading_a_simulation_as_a_solution_says_what_it_is(results):
    import aerocomm_cli as ac
    from aerocomm_cli.errors import ScenarioError
    from aerocomm_cli.io.simulation_file import read_result

    path = results[0] / "closed-loop-single-node" / "simulation.h5"
    with pytest.raises(ScenarioError, match="expected a solution.h5, got a simulation.h5"):
        ac.read(path)
    again = read_result(path)
    assert again.summary() == json.loads(path.with_suffix(".json").read_text())


def test_verify_json_gives_every_metric_with_its_threshold(results, runner):
    out, _ = results
    checked = runner.invoke(app, ["verify", str(out / "paper-single-node" / "solution.h5"), "--json"])
    assert checked.exit_code == 0, checked.output
    report = json.loads(checked.stdout)
    assert report["passed"] is True and report["failures"] == [] and report["notes"] == []
    tolerance = ac.load(PAPER_SINGLE).solver.tolerance  # the scenario's, not a default
    assert report["metrics"]["data_error_rel"]["threshold"] == tolerance
    assert 0 < report["metrics"]["data_error_rel"]["value"] < tolerance
    assert report["metrics"]["refinement"] == {"value": 10.0, "threshold": None, "failed": False}
    assert report["metrics"]["digest_mismatch"] == {"value": 0.0, "threshold": 0.0, "failed": False}


def test_verify_json_of_a_failing_result_still_prints_and_exits_3(results, runner):
    out, _ = results
    checked = runner.invoke(app, ["verify", str(out / "paper-single-node" / "solution.h5"), "--json",
                                  "--tolerance", "1e-9"])
    assert checked.exit_code == 3
    report = json.loads(checked.stdout)
    assert report["passed"] is False and report["metrics"]["data_error_rel"]["failed"] is True
    assert report["failures"] and checked.stderr.splitlines()[-1].startswith("error: ")


def test_a_check_verify_skips_is_not_marked_failed(results, runner, tmp_path):
    """Without a summary.json beside it, the comparison with it is skipped: no threshold, no FAIL."""
    (tmp_path / "solution.h5").write_bytes((results[0] / "paper-single-node" / "solution.h5").read_bytes())
    checked = runner.invoke(app, ["verify", str(tmp_path / "solution.h5"), "--json"])
    assert checked.exit_code == 0, checked.output
    report = json.loads(checked.stdout)
    assert report["metrics"]["summary_mismatch"] == {"value": None, "threshold": None, "failed": False}
    assert any("summary.json" in note for note in report["notes"])
    table = runner.invoke(app, ["verify", str(tmp_path / "solution.h5")])
    row = next(line for line in table.stdout.splitlines() if "summary_mismatch" in line)
    assert "skipped" in row and "FAIL" not in row


@pytest.fixture
def sweep_file(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(f"name: tiny\nbase: {PAPER_SINGLE}\nset: {{solver.intervals: 100}}\n"
                    "vary:\n  nodes.U1.data: [40 MB, 90 MB]\n")
    return path


def test_sweep_json_prints_the_outcome_and_every_row_typed(runner, tmp_path, sweep_file):
    result = runner.invoke(app, ["sweep", str(sweep_file), "-o", str(tmp_path / "out"), "--jobs", "1", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert (report["sweep"], report["points"], report["solved"], report["infeasible"], report["failed"]) == (
        "tiny", 2, 1, 1, 0)
    assert report["table"].endswith("tiny/sweep.csv") and report["figures"][0].endswith("sweep.png")
    solved, infeasible = report["rows"]
    assert solved["point"] == 0 and solved["nodes.U1.data [MB]"] == 40.0 and solved["certified_global"] is True
    assert solved["status"] == "optimal" and solved["total_energy [kJ]"] > 100 and solved["message"] == ""
    assert infeasible["status"] == "infeasible" and infeasible["total_energy [kJ]"] is None
    assert "90.00 MB" in infeasible["message"]


def test_sweep_dry_run_json_lists_the_points(runner, tmp_path, sweep_file):
    result = runner.invoke(app, ["sweep", str(sweep_file), "-o", str(tmp_path / "out"), "--dry-run", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert [point["values"] for point in report["points"]] == [{"nodes.U1.data [MB]": 40.0},
                                                               {"nodes.U1.data [MB]": 90.0}]
    assert not (tmp_path / "out").exists()


def test_a_result_file_without_newer_solver_fields_is_still_read(runner, tmp_path, paper_solved_with_figures):
    _, folder = paper_solved_with_figures
    path = tmp_path / "solution.h5"
    path.write_bytes((folder / "solution.h5").read_bytes())
    with h5py.File(path, "r+") as file:
        for name in ("face_constraints", "inner_iterations"):
            del file["solver"].attrs[name]
    shown = runner.invoke(app, ["show", str(path)])
    assert shown.exit_code == 0, shown.output
