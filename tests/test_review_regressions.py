"""Regressions found by review: each a scenario that once gave a wrong answer or exit code."""

from __future__ import annotations

import json

import pytest

from aerocomm_cli import pipeline
from aerocomm_cli.analysis.capacity import network_capacity
from aerocomm_cli.cli import app
from aerocomm_cli.errors import InfeasibleError, ScenarioError
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from aerocomm_cli.runs.sweep import load_sweep, read_rows, run_sweep
from conftest import PAPER_SINGLE, SCENARIOS, the_result

MAC = SCENARIOS / "paper_two_node_mac.yaml"


def problem_of(path, *overrides):
    return build_problem(load_scenario(path, list(overrides))[0])


def test_capacity_with_thrust_bounds_is_not_the_unbounded_limit_and_not_certified(runner):
    result = runner.invoke(app, ["capacity", str(PAPER_SINGLE), "--json", "--set", "solver.intervals=200",
                                 "--set", "nodes.U1.thrust={min: 0 N, max: 10 N}"])
    assert result.exit_code == 0, result.output
    limits = json.loads(result.stdout)["nodes"]["U1"]
    assert limits["certified_global"] is False
    # Drag above 10 N below 54.6 km/h: the greedy fill with that minimum speed gives 62.94 MB.
    assert limits["variable_speed_bits"] / 8e6 == pytest.approx(62.94, rel=0.01)
    with pytest.raises(InfeasibleError, match=r"at most 6\d\.\d\d MB"):
        pipeline.solve(problem_of(PAPER_SINGLE, "solver.intervals=200", "nodes.U1.thrust={min: 0 N, max: 10 N}",
                                 "nodes.U1.data=70 MB"))


def test_network_capacity_respects_the_buffers():
    limits = network_capacity(problem_of(MAC, "node_defaults.buffer=30 MB", "solver.intervals=100"))
    assert limits.fixed_speed_scale * 25 == pytest.approx(30.0, rel=1e-6)  # 30 MB buffers, not 33.54 MB


@pytest.mark.parametrize("data", ["75 MB", "0"])
def test_a_thrust_bound_that_forbids_the_path_is_infeasible(runner, tmp_path, data):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--output", str(tmp_path), "--set",
                                 "nodes.U1.thrust={min: -5 N, max: 5 N}", "--set", "solver.intervals=50",
                                 "--set", f"nodes.U1.data={data}"])
    assert result.exit_code == 2, result.output
    assert "no feasible trajectory" in result.stderr or "at most" in result.stderr


def test_no_drag_with_thrust_bounds_solves_cleanly():
    solution = pipeline.solve(problem_of(PAPER_SINGLE, "nodes.U1.drag={parasitic: 0, induced: 0}",
                                        "nodes.U1.thrust={min: -5 N, max: 5 N}", "solver.intervals=100"))
    assert solution.status == "optimal" and not solution.failures


def test_no_drag_is_not_given_to_the_dual_method():
    solution = pipeline.solve(problem_of(PAPER_SINGLE, "nodes.U1.drag={parasitic: 0, induced: 0}"))
    assert solution.method == "ferry"  # the general position-domain methods have no trouble with it
    assert solution.total_J / 1e3 == pytest.approx(96.93, rel=1e-3)
    ipopt = pipeline.solve(problem_of(PAPER_SINGLE, "nodes.U1.drag={parasitic: 0, induced: 0}", "solver.method=position"))
    assert ipopt.total_J == pytest.approx(solution.total_J, rel=1e-6)


def test_a_network_without_data_verifies():
    solution = pipeline.solve(problem_of(MAC, "nodes.U1.data=0", "nodes.U2.data=0", "solver.intervals=50"))
    assert solution.status == "optimal", solution.failures


def test_a_changed_sweep_definition_is_not_mixed_into_old_rows(tmp_path):
    path = tmp_path / "sweep.yaml"
    text = f"name: sw\nbase: {PAPER_SINGLE}\nvary:\n  nodes.U1.data: {{from: 10 MB, to: 30 MB, steps: 3}}\n"
    path.write_text(text)
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    path.write_text(text.replace("from: 10 MB, to: 30 MB, steps: 3", "from: 40 MB, to: 50 MB, steps: 2"))
    with pytest.raises(ScenarioError, match="not in this sweep .* use --force"):
        run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    folder = run_sweep(load_sweep(path), tmp_path / "out", jobs=1, force=True)
    assert len(read_rows(folder / "sweep.csv")) == 2


def test_an_override_of_a_key_from_node_defaults_changes_that_node_only():
    problem = problem_of(MAC, "nodes.U1.drag.parasitic=0.5", "nodes.U2.speed=70 km/h")
    u1, u2 = problem.nodes
    assert (u1.parasitic_drag, u2.parasitic_drag) == (0.5, pytest.approx(9.26e-4))
    assert u1.speed_min_mps == pytest.approx(65 / 3.6, rel=1e-3) and u2.speed_min_mps == pytest.approx(70 / 3.6)


def test_a_new_node_list_gets_the_node_defaults():
    problem = problem_of(MAC, "nodes=[{id: A, lateral: 0 m}, {id: B, lateral: 500 m}]")
    assert [node.id for node in problem.nodes] == ["A", "B"]
    assert all(node.path.waypoints[0][2] == 1000 and node.max_power_W == 100 for node in problem.nodes)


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
def test_unreadable_or_misdimensioned_numbers_are_bad_input(runner, tmp_path, override, key_path):
    result = runner.invoke(app, ["validate", str(PAPER_SINGLE), "--set", override])
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith(f"error: {PAPER_SINGLE}: {key_path}: expected "), result.stderr
    assert "Traceback" not in result.output


@pytest.mark.parametrize("args", [["solve", str(PAPER_SINGLE), "--jsn"], ["solve"], ["nosuch"],
                                  ["sweep", "x.yaml", "--jobs", "0"], ["plot", "x.h5", "--format", "jpg"]])
def test_command_line_usage_errors_exit_1_not_the_infeasible_code(runner, args):
    result = runner.invoke(app, args)
    assert result.exit_code == 1, result.output


def test_the_default_path_is_symmetric_about_the_access_point():
    node = problem_of(PAPER_SINGLE, "access_point.position=[5 km, 0 m, 0 m]").nodes[0]
    (start, end) = node.path.waypoints
    assert (start[0] + end[0]) / 2 == pytest.approx(5000.0)
    assert node.path_length_m == pytest.approx(1200 * 65 / 3.6)


def test_sweeping_the_top_speed_of_the_paper_case_keeps_its_path():
    slow, fast = (problem_of(PAPER_SINGLE, f"nodes.U1.speed.max={v} km/h").nodes[0] for v in (80, 120))
    assert slow.path == fast.path


def test_physical_drag_serializes_without_pydantic_warnings():
    import warnings

    scenario, _ = load_scenario(PAPER_SINGLE, ["node_defaults.drag={air_density: 1.225 kg/m^3, zero_lift_drag: "
                                               "0.02, wing_area: 0.5 m^2, oswald_efficiency: 0.8, aspect_ratio: 8}"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dumped = scenario.model_dump(mode="json")
    assert dumped["nodes"][0]["drag"]["wing_area"] == 0.5


def test_fixed_speed_nodes_together_are_judged_by_the_mission_not_a_coarse_grid(runner, tmp_path):
    long = ["--set", "horizon=200 min", "--set", "solver.intervals=10"]
    coarse = runner.invoke(app, ["solve", str(MAC), "-o", str(tmp_path), "--no-plots", *long])
    assert coarse.exit_code == 1, coarse.output
    assert "the 50.00 MB of U1 and U2 fit in the mission (at most 80.44 MB) but not on 10 intervals" in coarse.stderr
    refined = runner.invoke(app, ["solve", str(MAC), "-o", str(tmp_path), "--no-plots", "--json", *long,
                                  "--set", "solver.intervals=auto"])
    assert refined.exit_code == 0, refined.output
    assert json.loads(refined.stdout)["status"] == "optimal"
    limits = runner.invoke(app, ["capacity", str(MAC), "--json", *long])
    assert json.loads(limits.stdout)["network"]["fixed_speed_scale"] * 50 == pytest.approx(80.44, abs=0.01)


def test_resuming_a_sweep_that_keeps_solutions_does_not_solve_infeasible_points_again(tmp_path):
    from conftest import PAPER_FIXED

    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {PAPER_FIXED}\nset: {{solver.intervals: 100}}\nvary:\n  nodes.U1.data: [20 MB, 60 MB]\n"
                    "outputs: {solutions: true}\n")
    seen = []
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    run_sweep(load_sweep(path), tmp_path / "out", jobs=1, on_progress=lambda progress: seen.append(progress.done))
    assert seen == [0]  # nothing solved again: the infeasible 60 MB point has its row and no file, rightly
    assert len(read_rows(tmp_path / "out" / "sweep" / "sweep.csv")) == 2


def test_a_result_file_without_newer_solver_fields_is_still_read(runner, tmp_path):
    import h5py

    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    path = the_result(tmp_path, "paper-single-node") / "solution.h5"
    with h5py.File(path, "r+") as file:
        for name in ("face_constraints", "inner_iterations"):
            del file["solver"].attrs[name]
    shown = runner.invoke(app, ["show", str(path)])
    assert shown.exit_code == 0, shown.output


def test_a_replaced_node_list_is_blamed_for_its_own_mistakes(runner):
    result = runner.invoke(app, ["validate", str(MAC), "--set", "nodes=[{id: U1, speed: -5 km/h}]"])
    assert result.exit_code == 1
    assert ": nodes.U1.speed: " in result.stderr and "node_defaults" not in result.stderr


def test_plot_at_on_a_result_without_a_capacity_region_is_bad_input_and_writes_nothing(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0
    out = tmp_path / "figures"
    plotted = runner.invoke(app, ["plot", str(the_result(tmp_path, "paper-single-node") / "solution.h5"), "-o", str(out),
                                  "--at", "5"])
    assert plotted.exit_code == 1 and "no capacity-region figure" in plotted.stderr
    assert not out.exists()


def test_a_sweep_over_a_boolean_draws_its_figure(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {MAC}\nset: {{solver.intervals: 40}}\nvary:\n  relaying: [false, true]\n")
    folder = run_sweep(load_sweep(path), tmp_path / "out", jobs=1)
    assert (folder / "sweep.png").stat().st_size > 10_000


def test_overrides_of_list_elements_texts_and_numbers_as_names():
    problem = problem_of(PAPER_SINGLE, "access_point.position.0=1 km")
    assert problem.access_points == (("AP", (1000.0, 0.0, 0.0)),)
    scenario, _ = load_scenario(PAPER_SINGLE, ["description=# a note", "name=2024"])
    assert (scenario.description, scenario.name) == ("# a note", "2024")
    with pytest.raises(ScenarioError, match=r"access_point.position.5: expected an index 0..2 into the list"):
        problem_of(PAPER_SINGLE, "access_point.position.5=1 km")
