"""Feasibility limits: the paper's 78 MB and 56 MB, checked two ways."""

from __future__ import annotations

import json

import casadi
import numpy as np
import pytest

import reference as ref
from aerocomm_cli import pipeline
from aerocomm_cli.core import physics
from aerocomm_cli.analysis.capacity import network_capacity, single_node_capacity
from aerocomm_cli.cli import app
from aerocomm_cli.errors import InfeasibleError
from conftest import MAC, PAPER_FIXED, PAPER_SINGLE, SCENARIOS, problem_of


@pytest.fixture(scope="module")
def paper_limits():
    return single_node_capacity(problem_of(PAPER_SINGLE))


def test_variable_speed_limit_is_the_papers_78_MB(paper_limits):
    assert paper_limits.variable_speed_bits == pytest.approx(ref.VARIABLE_SPEED_CAPACITY_BITS, rel=0.005)


def test_fixed_speed_limit_is_the_papers_56_MB_at_120_kJ(paper_limits):
    assert paper_limits.fixed_speed_mps == pytest.approx(65 / 3.6, rel=1e-12)
    assert paper_limits.fixed_speed_bits == pytest.approx(ref.FIXED_SPEED_CAPACITY_BITS, rel=0.002)
    assert paper_limits.fixed_speed_transmit_J == pytest.approx(ref.FIXED_SPEED_CAPACITY_TRANSMIT_J, rel=0.001)


def test_a_free_speed_profile_raises_the_limit_by_at_least_30_percent(paper_limits):
    assert paper_limits.gain_percent >= 30.0


def test_fixed_speed_limit_matches_a_closed_form_integral():
    """Independent: integrate B log2(1 + G P / (sigma^2 (a^2 + q^2)^alpha)) dq / v on a fine grid."""
    v = 65 / 3.6
    q = np.linspace(-600 * v, 600 * v, 200_001)
    rate = 1e5 * np.log2(1 + 100 / (1e-10 * (1000.0**2 + q**2) ** 1.5))
    bits = np.trapezoid(rate, q) / v
    limits = single_node_capacity(problem_of(PAPER_SINGLE))
    assert limits.fixed_speed_bits == pytest.approx(bits, rel=1e-5)


def test_variable_speed_limit_agrees_with_an_ipopt_maximization(paper_limits):
    """A second method: maximize the delivered bits in the position domain with Ipopt."""
    problem = problem_of(PAPER_SINGLE)
    node = problem.nodes[0]
    cells = problem.intervals
    cell_m = node.path_length_m / cells
    gain = problem.link_gain(node.id, "AP", node.cell_midpoints_m(cells))
    scale = problem.horizon_s / cells
    x = casadi.MX.sym("x", 2 * cells)
    tau, energy = x[:cells] * scale, x[cells:] * scale * node.max_power_W
    bits = physics.bits_in_interval(tau, energy, gain, problem.noise_power_W, problem.bandwidth_Hz)
    nlp = {"x": x, "f": -casadi.sum1(bits) / 8e6,
           "g": casadi.vertcat(casadi.sum1(tau) / problem.horizon_s, (energy - node.max_power_W * tau) / (scale * 100))}
    solver = casadi.nlpsol("max_data", "ipopt", nlp, {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}})
    lbx = np.concatenate((np.full(cells, cell_m / node.speed_max_mps / scale), np.zeros(cells)))
    ubx = np.concatenate((np.full(cells, cell_m / node.speed_min_mps / scale), np.full(cells, np.inf)))
    result = solver(x0=np.concatenate((np.ones(cells), 0.5 * np.ones(cells))), lbx=lbx, ubx=ubx,
                    lbg=np.concatenate(([1.0], np.full(cells, -np.inf))), ubg=np.concatenate(([1.0], np.zeros(cells))))
    assert solver.stats()["success"]
    assert -float(result["f"]) * 8e6 == pytest.approx(paper_limits.variable_speed_bits, rel=1e-5)


def test_limits_do_not_depend_on_the_grid(paper_limits):
    finer = single_node_capacity(problem_of(PAPER_SINGLE, "solver.intervals=800"))
    assert finer.variable_speed_bits == pytest.approx(paper_limits.variable_speed_bits, rel=0.002)
    assert finer.fixed_speed_bits == pytest.approx(paper_limits.fixed_speed_bits, rel=0.002)


@pytest.mark.parametrize("path", [PAPER_SINGLE, PAPER_FIXED], ids=["variable-speed", "fixed-speed"])
def test_just_below_the_limit_solves_and_just_above_is_infeasible(path):
    problem = problem_of(path)
    node = problem.nodes[0]
    limits = single_node_capacity(problem)
    limit = limits.fixed_speed_bits if node.fixed_speed else limits.variable_speed_bits
    below = pipeline.solve(problem_of(path, f"nodes.U1.data={0.995 * limit}"))
    assert below.status == "optimal"
    assert below.node("U1").delivered_bits == pytest.approx(0.995 * limit, rel=1e-6)
    assert below.transmit_J <= node.max_power_W * problem.horizon_s * (1 + 1e-8)
    with pytest.raises(InfeasibleError) as raised:
        pipeline.solve(problem_of(path, f"nodes.U1.data={1.005 * limit}"))
    assert f"at most {limit / 8e6:.2f} MB" in str(raised.value)


def test_solve_reports_the_variable_speed_limit_when_asked_for_80_MB(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--set", "nodes.U1.data=80 MB", "--output", str(tmp_path)])
    assert result.exit_code == 2
    assert "U1 must offload 80.00 MB but with speeds 30 km/h..100 km/h at most 78.14 MB" in result.stderr
    assert not any(tmp_path.iterdir())


def test_capacity_cli_json_has_the_documented_shape(runner):
    result = runner.invoke(app, ["capacity", str(PAPER_SINGLE), "--json"])
    assert result.exit_code == 0
    limits = json.loads(result.stdout)["nodes"]["U1"]
    assert limits["variable_speed_bits"] == pytest.approx(ref.VARIABLE_SPEED_CAPACITY_BITS, rel=0.005)
    assert limits["fixed_speed_bits"] == pytest.approx(ref.FIXED_SPEED_CAPACITY_BITS, rel=0.002)
    assert limits["variable_speed_transmit_J"] == pytest.approx(120e3, rel=1e-12)
    assert limits["fixed_speed_transmit_J"] == pytest.approx(120e3, rel=1e-12)
    assert limits["certified_global"] is True


def test_capacity_cli_table(runner):
    result = runner.invoke(app, ["capacity", str(SCENARIOS / "paper_capacity_limits.yaml")])
    assert result.exit_code == 0, result.output
    assert "78.14" in result.stdout and "55.97" in result.stdout and "120.00" in result.stdout
    assert "39.6% more" in result.stdout


def test_a_long_mission_is_limited_by_the_mission_not_by_a_coarse_grid(runner, tmp_path):
    """100 h at 400 intervals: cells of 16 km average the channel's peak away (79.59 MB on that
    grid); the mission itself holds 137.40 MB (the greedy limit converged under refinement)."""
    long = ["--set", "horizon=100 h", "--set", "nodes.U1.data=100 MB"]
    result = runner.invoke(app, ["capacity", str(PAPER_SINGLE), "--json", *long])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["nodes"]["U1"]["variable_speed_bits"] / 8e6 == pytest.approx(137.40, abs=0.01)
    coarse = runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(tmp_path), *long])
    assert coarse.exit_code == 1, coarse.output
    assert "solver.intervals: U1's 100.00 MB fit in the mission (at most 137.40 MB) but not on 400 intervals " \
           "(at most 79.59 MB): use at least 800 intervals" in coarse.stderr
    refined = runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(tmp_path), "--json", "--no-plots", *long,
                                  "--set", "solver.intervals=auto"])
    assert refined.exit_code == 0, refined.output
    assert json.loads(refined.stdout)["solver"]["grids"][0] == 800
    beyond = runner.invoke(app, ["solve", str(PAPER_SINGLE), "-o", str(tmp_path), *long[:2], "--set",
                                 "nodes.U1.data=140 MB"])
    assert beyond.exit_code == 2 and "at most 137.40 MB can be offloaded in 100 h" in beyond.stderr, beyond.output


def test_capacity_with_thrust_bounds_that_forbid_the_path_is_infeasible_not_a_solver_failure(runner):
    result = runner.invoke(app, ["capacity", str(PAPER_SINGLE), "--set", "nodes.U1.thrust={min: 0 N, max: 5 N}",
                                 "--set", "solver.intervals=100"])
    assert result.exit_code == 2, result.output
    assert "no trajectory within thrust 0..5 N was found" in result.stderr and "not a proof" in result.stderr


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
