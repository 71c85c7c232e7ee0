"""How far the optimum is from its grid limit: ``verification.grid_error_rel``.

A free end speed makes the last cell both flown and the end speed, so the optimal energy drifts
with the grid; ``verify`` would see nothing of it (it re-checks the solution, not the optimum).
Every exact solve bounds the distance to the limit from coarser grids; here the limit is found
independently, by Richardson extrapolation of the energy itself on fine grids.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.cli import app, tables
from aerocomm_cli.errors import AerocommError
from aerocomm_cli.methods import METHODS, SPECS
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.verification.grid_error import grid_error_rel
from conftest import result_folder, the_result

DRIFTING = """
name: s1-39-short
horizon: 1472.03
radio: {noise_power: 1e-10, bandwidth: 981922.7, antenna_gain: 1, path_loss_exponent: 1.0466}
node_defaults: {mass: 11.551, max_power: 1.48989, buffer: 1e12, drag: {parasitic: 0.00140316, induced: 3617.68}}
nodes:
  - {id: U1, altitude: 1806.01, lateral: 703.004, speed: {min: 13.5499, max: 43.0420}, initial_speed: 27.4423,
     path: {start: -27864.98, end: 29027.50}, data: 2039696694}
solver: {method: auto, intervals: 400}
"""
PAPER = "scenarios/paper_single_node.yaml"


def converged_J(problem, grids=(12800, 25600, 51200)) -> float:
    """The limit of the optimal energy [J] as the grid is refined, by ``problem.method``: first-order
    Richardson extrapolation from the two finest ``grids``, once the changes over the three halve
    (the last cell flown at its end speed: a drift of first order)."""
    energies_J = [METHODS[problem.method].solve(replace(problem, intervals=cells)).total_J for cells in grids]
    first, second = energies_J[0] - energies_J[1], energies_J[1] - energies_J[2]
    assert first / second == pytest.approx(2.0, rel=0.01), "the finest grids are not yet in their first-order range"
    return 2 * energies_J[2] - energies_J[1]


def _problem(source, *overrides, method: str):
    return build_problem(ac.load(source, [*overrides, f"solver.method={method}"]))


@pytest.fixture(scope="module")
def drifting_converged_J():
    return converged_J(_problem(DRIFTING, method="dual"), grids=(6400, 12800, 25600))


@pytest.mark.parametrize("source, overrides, method, reference_grids", [
    (PAPER, (), "dual", (12800, 25600, 51200)),  # the last cell at 30 km/h only from 12800 intervals
    ("scenarios/two_access_points.yaml", (), "dual", (6400, 12800, 25600)),
    ("scenarios/loiter_circle.yaml", (), "dual", (6400, 12800, 25600)),
    (PAPER, ("nodes.U1.final_speed=initial",), "dual", (6400, 12800, 25600)),
    (PAPER, ("nodes.U1.final_speed=80 km/h",), "dual", (6400, 12800, 25600)),
    ("scenarios/ground_sensors_ferry.yaml", (), "ferry", (1600, 3200, 6400)),
], ids=["paper-free", "two-access-points", "loiter-circle", "paper-initial", "paper-80-kmh", "ferry"])
def test_the_grid_error_at_400_intervals_bounds_the_distance_to_the_converged_energy(
        source, overrides, method, reference_grids):
    problem = _problem(source, *overrides, method=method)
    solution = METHODS[method].solve(problem)
    distance_rel = abs(solution.total_J - converged_J(problem, reference_grids)) / solution.total_J
    bound_rel = grid_error_rel(problem, solution)
    assert distance_rel <= bound_rel <= 1.05 * distance_rel + 1e-6  # a bound, and a close one


def test_the_grid_error_of_fixed_speeds_bounds_the_distance_to_the_converged_energy():
    """At fixed speeds there is no end speed to pay for: the energy converges at second order, and the
    bound is at least three times its change on twice the intervals (and the solves' precision)."""
    for source, method in (("scenarios/paper_single_node_fixed_speed.yaml", "waterfill"),
                           ("scenarios/paper_two_node_mac.yaml", "mac")):
        problem = _problem(source, method=method)
        solution = METHODS[method].solve(problem)
        fine_J = METHODS[method].solve(replace(problem, intervals=6400)).total_J
        assert abs(solution.total_J - fine_J) / solution.total_J <= grid_error_rel(problem, solution) <= 2e-6


def test_the_grid_error_holds_near_the_capacity_where_half_the_grid_cannot_hold_the_data():
    """78.135 MB of the 78.14 MB the paper's node can carry: 100 intervals cannot hold them, 200 can.
    So near its capacity the energy is still 0.05 % above its limit on 51200 intervals: the distance
    to it is a part of the distance to the limit."""
    problem = _problem(PAPER, "nodes.U1.data=78.135 MB", "solver.intervals=200", method="dual")
    with pytest.raises(AerocommError):
        METHODS["dual"].solve(replace(problem, intervals=100))
    solution = METHODS["dual"].solve(problem)
    finest_J = METHODS["dual"].solve(replace(problem, intervals=51200)).total_J
    assert (solution.total_J - finest_J) / solution.total_J <= grid_error_rel(problem, solution) <= 4e-3


def test_an_optimum_that_drifts_with_the_grid_is_optimal_with_a_warning_on_a_fixed_grid(drifting_converged_J):
    solution = ac.solve(ac.load(DRIFTING))
    assert solution.total_J == pytest.approx(255469.9, rel=1e-6)
    assert solution.status == "optimal" and solution.failures == ()
    distance_rel = (solution.total_J - drifting_converged_J) / solution.total_J  # 0.66 %
    assert distance_rel <= solution.check["grid_error_rel"] <= 1.01 * distance_rel
    (warning,) = solution.warnings
    assert warning.startswith("the optimum moves with the grid: grid_error_rel = 0.0066")
    assert "> tolerance 0.001" in warning
    assert solution.check["energy_error_rel"] < 1e-6  # the other checks see nothing


def test_auto_doubles_the_grid_until_the_energy_is_within_the_tolerance_of_the_converged_one(drifting_converged_J):
    solution = ac.solve(ac.load(DRIFTING + "\n", ["solver.intervals=auto"]))
    assert solution.status == "optimal" and solution.warnings == ()
    assert solution.stats.grids == (400, 800, 1600, 3200)
    assert abs(solution.total_J - drifting_converged_J) / solution.total_J <= solution.check["grid_error_rel"] <= 1e-3


def test_auto_on_the_paper_node_stops_within_the_tolerance_of_the_converged_energy():
    """The paper's node at the default tolerance: 0.21 % from its limit on 400 intervals, within
    0.1 % only from 3200 (the half-grid difference, 6.4e-4 at 400, stopped there)."""
    solution = ac.solve(ac.load(PAPER, ["solver.intervals=auto", "solver.tolerance=1e-3"]))
    assert solution.status == "optimal"
    assert solution.stats.grids == (400, 800, 1600, 3200)
    limit_J = converged_J(_problem(PAPER, method="dual"))
    assert abs(solution.total_J - limit_J) / solution.total_J <= solution.check["grid_error_rel"] <= 1e-3
    at_1600 = METHODS["dual"].solve(_problem(PAPER, "solver.intervals=1600", method="dual"))
    assert (at_1600.total_J - limit_J) / at_1600.total_J > 1e-3  # it could not have stopped earlier


PLAIN = """
name: plain-node
horizon: 15 min
radio: {noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 2}
node_defaults: {mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {parasitic: 9.26e-4, induced: 2250}}
nodes:
  - {id: U1, altitude: 100 m, lateral: 0 m, speed: {min: 40 km/h, max: 120 km/h}, data: 5 MB}
"""
"""A single node as a newcomer writes it: no solver section, the default tolerance 1e-3."""


def test_a_scenario_without_a_solver_section_is_solved_on_the_grid_its_tolerance_needs(tmp_path):
    scenario = tmp_path / "plain.yaml"
    scenario.write_text(PLAIN)
    runner = CliRunner()
    solved = runner.invoke(app, ["solve", str(scenario), "--no-plots", "--json", "-o", str(tmp_path)])
    assert solved.exit_code == 0, solved.output
    summary = json.loads(solved.stdout)
    assert summary["solver"]["grids"] == [400, 800, 1600] and summary["verification"]["warnings"] == []
    assert summary["verification"]["grid_error_rel"] <= 1e-3
    limit_J = converged_J(_problem(str(scenario), method="dual"), grids=(6400, 12800, 25600))
    assert abs(summary["energy_J"]["total"] - limit_J) / limit_J <= summary["verification"]["grid_error_rel"]
    fixed = runner.invoke(app, ["solve", str(scenario), "--no-plots", "-o", str(tmp_path), "--set",
                                "solver.intervals=400"])
    assert fixed.exit_code == 0, fixed.output  # less accurate than asked, not wrong: a warning
    assert "warning: the optimum moves with the grid: grid_error_rel = 0.00202 > tolerance 0.001" in fixed.stderr
    stored = json.loads((result_folder(tmp_path, "plain-node", "solver.intervals=400") / "summary.json").read_text())
    assert stored["status"] == "optimal" and stored["verification"]["passed"] is True
    assert stored["verification"]["warnings"] == [line[len("warning: "):] for line in fixed.stderr.splitlines()
                                                   if line.startswith("warning: ")]
    read = ac.read(result_folder(tmp_path, "plain-node", "solver.intervals=400") / "solution.h5")
    assert read.warnings == tuple(stored["verification"]["warnings"])


def test_auto_doubles_an_ipopt_method_once_and_reports_the_change():
    """``position`` bounds no grid error: auto solves 400 and 800 intervals and reports how much the
    optimum moved between them, measured here by solving 400 alone."""
    solution = ac.solve(ac.load(PLAIN, ["solver.method=position"]))
    assert solution.stats.grids == (400, 800)
    assert np.isnan(solution.check["grid_error_rel"])
    at_400 = ac.solve(ac.load(PLAIN, ["solver.method=position", "solver.intervals=400"]))
    assert at_400.stats.grids == (400,) and "grid_change_rel" not in at_400.check
    change = abs(solution.total_J - at_400.total_J) / solution.total_J
    assert solution.check["grid_change_rel"] == pytest.approx(change, rel=1e-6)
    assert 1e-4 < change < 1e-3 and solution.warnings == ()  # within the tolerance: no warning
    caption = tables.summary_table(solution.summary()).caption
    assert "800 intervals (grids 400, 800), grid error not bounded by position (the optimum moved 0.00075" in caption
    tighter = ac.solve(ac.load(PLAIN, ["solver.method=position", "solver.tolerance=1e-5"]))
    assert tighter.status == "optimal" and any(warning.startswith("the optimum moved with the grid")
                                               for warning in tighter.warnings)


def test_auto_stops_at_the_time_limit_with_a_warning_not_a_failure():
    solution = ac.solve(ac.load(PLAIN, ["solver.time_limit=1 ms"]))
    assert solution.stats.grids == (400,) and solution.status == "optimal" and solution.failures == ()
    stop = next(warning for warning in solution.warnings if warning.startswith("solver.intervals: auto stopped"))
    assert "at 400 intervals with a discretization error of 0.00202 > tolerance 0.001" in stop
    assert "beyond solver.time_limit (0.001 s)" in stop


def test_auto_stops_at_the_memory_budget_with_a_warning():
    """``network`` estimates its memory and bounds no grid error: a budget that holds 400 intervals but not
    800 stops auto before the second grid it would solve."""
    problem = build_problem(ac.load("scenarios/relay_chain.yaml", ["solver.method=network",
                                                                    "solver.intervals=400"]))
    at_400, at_800 = (SPECS["network"].memory(replace(problem, intervals=cells))[0] for cells in (400, 800))
    budget = f"{(at_400 + at_800) / 2:.0f}"
    solution = ac.solve(ac.load("scenarios/relay_chain.yaml", ["solver.method=network", "solver.intervals=auto",
                                                                f"solver.memory_limit={budget}"]))
    assert solution.stats.grids == (400,) and solution.status == "optimal"
    (warning,) = solution.warnings
    assert warning.startswith("solver.intervals: auto stopped at 400 intervals without a second grid (network "
                              "bounds no grid error): 800 intervals would need an estimated")
    assert "more than the memory budget" in warning


def test_the_refine_key_is_refused_with_what_replaced_it():
    with pytest.raises(AerocommError, match=r"solver\.refine: no longer a key: solver\.intervals: auto"):
        ac.load(PLAIN, ["solver.refine=true"])


def test_summary_and_verify_report_the_estimate_and_its_skip(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["solve", PAPER, "--no-plots", "--json", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["verification"]["grid_error_rel"] == pytest.approx(2.08e-3, rel=0.01)
    shown = runner.invoke(app, ["verify", str(the_result(tmp_path, "paper-single-node") / "solution.h5")])
    assert shown.exit_code == 0, shown.output
    assert "grid_error_rel" in shown.output
    relay = runner.invoke(app, ["solve", "scenarios/relay_chain.yaml", "--set", "solver.intervals=40",
                                "--set", "solver.tolerance=0.05", "--no-plots", "--json", "-o", str(tmp_path)])
    assert json.loads(relay.output)["verification"]["grid_error_rel"] is None  # Ipopt: skipped


def test_a_method_whose_warm_start_reads_only_prices_gives_the_grid_error_grids_the_same_optimum(mac_solution):
    """The grid-error bound starts ``mac``'s solves on other grids from the solution (``warm_start_any_grid``):
    on a coarser and a finer grid the energy is the cold start's to 1e-9 (the price search's tolerance, far
    below the bound's floor)."""
    assert SPECS["mac"].warm_start_any_grid
    problem = mac_solution.problem
    for cells in (problem.intervals // 2, 2 * problem.intervals):
        grid = replace(problem, intervals=cells)
        warm = METHODS["mac"].solve(grid, warm_start=mac_solution)
        cold = METHODS["mac"].solve(grid)
        assert warm.total_J == pytest.approx(cold.total_J, rel=1e-9)
