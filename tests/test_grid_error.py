"""How far the optimum is from its grid limit: ``verification.grid_error_rel``.

A free end speed makes the last cell both flown and the end speed, so the optimal energy drifts
with the grid; ``verify`` would see nothing of it (it re-checks the solution, not the optimum).
Every exact solve bounds the distance to the limit from coarser grids; here the limit is found
independently, by Richardson extrapolation of the energy itself on fine grids.
"""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.cli import app
from aerocomm_cli.errors import AerocommError
from aerocomm_cli.methods import METHODS, grid_error_rel
from aerocomm_cli.model.problem import build_problem
from conftest import the_result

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


def test_an_optimum_that_drifts_with_the_grid_fails_verification_at_400_intervals(drifting_converged_J):
    solution = ac.solve(ac.load(DRIFTING))
    assert solution.total_J == pytest.approx(255469.9, rel=1e-6)
    assert solution.status == "failed"
    distance_rel = (solution.total_J - drifting_converged_J) / solution.total_J  # 0.66 %
    assert distance_rel <= solution.check["grid_error_rel"] <= 1.01 * distance_rel
    assert any("the optimum moves with the grid" in failure for failure in solution.failures)
    assert solution.check["energy_error_rel"] < 1e-6  # the other checks see nothing


def test_refine_doubles_the_grid_until_the_energy_is_within_the_tolerance_of_the_converged_one(drifting_converged_J):
    solution = ac.solve(ac.load(DRIFTING + "\n", ["solver.refine=true"]))
    assert solution.status == "optimal"
    assert solution.stats.grids == (400, 800, 1600, 3200)
    assert abs(solution.total_J - drifting_converged_J) / solution.total_J <= solution.check["grid_error_rel"] <= 1e-3


def test_refine_on_the_paper_node_stops_within_the_tolerance_of_the_converged_energy():
    """The paper's node at the default tolerance: 0.21 % from its limit on 400 intervals, within
    0.1 % only from 3200 (the half-grid difference, 6.4e-4 at 400, stopped there)."""
    solution = ac.solve(ac.load(PAPER, ["solver.refine=true", "solver.tolerance=1e-3"]))
    assert solution.status == "optimal"
    assert solution.stats.grids == (400, 800, 1600, 3200)
    limit_J = converged_J(_problem(PAPER, method="dual"))
    assert abs(solution.total_J - limit_J) / solution.total_J <= solution.check["grid_error_rel"] <= 1e-3
    at_1600 = METHODS["dual"].solve(_problem(PAPER, "solver.intervals=1600", method="dual"))
    assert (at_1600.total_J - limit_J) / at_1600.total_J > 1e-3  # it could not have stopped earlier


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
