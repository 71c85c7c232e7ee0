"""How far the optimum is from its grid limit (issue 17): ``verification.grid_error_rel``.

A free end speed makes the last cell both flown and the end speed, so the optimal energy drifts
with the grid; ``verify`` would see nothing of it (it re-checks the solution, not the optimum).
Every exact solve is repeated on half the grid.
"""

from __future__ import annotations

import json
from dataclasses import replace

import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.cli import app
from aerocomm_cli.methods import METHODS
from aerocomm_cli.problem import build_problem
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
CONVERGED_J = 253905.4
"""The energy at 6400 intervals (the issue's figure)."""


def test_an_optimum_that_drifts_with_the_grid_fails_verification_at_400_intervals():
    solution = ac.solve(ac.load(DRIFTING))
    assert solution.total_J == pytest.approx(255469.9, rel=1e-6)
    assert solution.status == "failed"
    assert solution.check["grid_error_rel"] > 2e-3  # 0.33 %: first order, a lower bound of the true 0.61 %
    assert any("the optimum moves with the grid" in failure for failure in solution.failures)
    assert solution.check["energy_error_rel"] < 1e-6  # the old checks saw nothing


def test_refine_doubles_the_grid_until_the_estimate_is_below_the_tolerance():
    solution = ac.solve(ac.load(DRIFTING + "\n", ["solver.refine=true"]))
    assert solution.status == "optimal"
    assert solution.stats.grids == (400, 800, 1600, 3200)
    assert solution.check["grid_error_rel"] <= 1e-3
    assert solution.total_J == pytest.approx(CONVERGED_J, rel=1e-3)


def test_the_estimate_is_the_distance_to_the_limit_at_first_order():
    """With the end speed fixed the kinetic term is a constant and the energy converges at first
    order: the half-grid difference is the distance to the limit (here to 6400 intervals)."""
    problem = build_problem(ac.load("scenarios/paper_single_node.yaml", ["nodes.U1.final_speed=initial"]))
    solution = ac.solve(ac.load("scenarios/paper_single_node.yaml", ["nodes.U1.final_speed=initial"]))
    fine_J = METHODS["dual"].solve(replace(problem, intervals=6400)).total_J
    distance_rel = (solution.total_J - fine_J) / solution.total_J
    assert 1.0 <= solution.check["grid_error_rel"] / distance_rel <= 1.15


def test_summary_and_verify_report_the_estimate_and_its_skip(tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["solve", "scenarios/paper_single_node.yaml", "--no-plots", "--json",
                                 "-o", str(tmp_path)])
    summary = json.loads(result.output)
    assert summary["verification"]["grid_error_rel"] == pytest.approx(6.36e-4, rel=0.01)
    shown = runner.invoke(app, ["verify", str(the_result(tmp_path, "paper-single-node") / "solution.h5")])
    assert shown.exit_code == 0, shown.output
    assert "grid_error_rel" in shown.output
    relay = runner.invoke(app, ["solve", "scenarios/relay_chain.yaml", "--set", "solver.intervals=40",
                                "--set", "solver.tolerance=0.05", "--no-plots", "--json", "-o", str(tmp_path)])
    assert json.loads(relay.output)["verification"]["grid_error_rel"] is None  # Ipopt: skipped

