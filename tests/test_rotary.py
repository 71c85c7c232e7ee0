"""Rotary-wing nodes: the rotor's power model in scenarios, hover, the convex hull that keeps a given
path convex, and what a rotary node may not be given."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from aerocomm_cli import pipeline
from aerocomm_cli.cli import app
from aerocomm_cli.core import physics
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import dump_yaml, load_scenario, scenario_from_dict
from aerocomm_cli.verification.verify import verify
from conftest import SCENARIOS, one_error_line

from test_physics import ROTOR

HOVER = SCENARIOS / "quadrotor_sensor_hover.yaml"


def rotary_scenario(path_m: float = 6000.0, horizon_s: float = 900.0, data: str = "20 MB", **node) -> dict:
    """One rotary node of the reference aircraft on a straight path centred over the AP at 100 m."""
    return {
        "name": "rotary-single-node",
        "horizon": horizon_s,
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "antenna_gain": 1, "path_loss_exponent": 1.5},
        "access_point": {"position": [0, 0, 0]},
        "nodes": [{"id": "Q", "path": {"start": -path_m / 2, "end": path_m / 2}, "altitude": "100 m",
                   "speed": {"min": "0 m/s", "max": "30 m/s"}, "rotor": {}, "data": data, "max_power": "100 W",
                   "buffer": "1 GB", **node}],
        "solver": {"intervals": 200},
    }


def problem_from(raw: dict):
    return build_problem(scenario_from_dict(raw))


def brute_force_least_power_W(mean_speed_mps: float, high_mps: float) -> float:
    """The least power of any two speeds (time-shared) whose mean is ``mean_speed_mps``, on a 5 cm/s grid:
    the lower convex hull of ``P`` found without its knot."""
    speeds = np.arange(0.0, high_mps + 1e-9, 0.05)
    power = physics.rotary_power_W(speeds, **ROTOR)
    slow, fast = speeds[speeds <= mean_speed_mps], speeds[speeds >= mean_speed_mps]
    low_W, high_W = physics.rotary_power_W(slow, **ROTOR)[:, None], physics.rotary_power_W(fast, **ROTOR)[None, :]
    width = fast[None, :] - slow[:, None]
    share = np.divide(fast[None, :] - mean_speed_mps, width, out=np.ones_like(width), where=width > 0)
    return float(min(np.min(share * low_W + (1 - share) * high_W), power[np.argmin(np.abs(speeds - mean_speed_mps))]))


def test_rotor_defaults_are_the_reference_aircraft():
    """``rotor: {}`` is Zeng, Xu and Zhang's aircraft (IEEE TWC 2019, Table I), with no mass and no drag."""
    (node,) = problem_from(rotary_scenario()).nodes
    assert node.rotor.parameters == ROTOR
    assert node.rotor.hover_power_W == pytest.approx(168.49, abs=1e-9)
    assert node.mass_kg == 0 and node.parasitic_drag == 0 and node.induced_drag == 0


@pytest.mark.parametrize("path_m", [2000.0, 6000.0, 12000.0], ids=["hull-chord", "near-knot", "fast"])
def test_without_data_the_least_propulsion_is_the_horizon_times_the_hull_at_the_mean_speed(path_m):
    """With nothing to send, the least propulsion of flying L in T is ``T P_hull(L/T)`` (Jensen's inequality
    on the convex hull, attained by flying every cell at the mean speed): 2.22 m/s is on the hull's chord
    (hover and 6.30 m/s), 6.67 and 13.3 m/s on ``P``. The hull here is a brute-force search over pairs of
    speeds, independent of the tool's knot."""
    problem = problem_from(rotary_scenario(path_m, data="0 MB"))
    solution = pipeline.solve(problem)
    mean_mps = path_m / problem.horizon_s
    expected_J = problem.horizon_s * brute_force_least_power_W(mean_mps, 30.0)
    assert solution.method == "position" and solution.certified_global
    assert solution.nodes[0].propulsion_J == pytest.approx(expected_J, rel=2e-5)  # the 5 cm/s grid of the search
    assert solution.nodes[0].transmit_J == pytest.approx(0.0, abs=1e-3)  # Ipopt: interior to 1e-8 of the total


def test_a_rotary_node_hovers_where_its_channel_pays_and_is_certified_global():
    """The shipped quadrotor hovers (5 min in all) near each sensor while it collects and near the AP while it
    forwards; its optimum is certified (position, convex with the hull) and verifies on a finer grid."""
    problem = build_problem(load_scenario(HOVER)[0])
    solution = pipeline.solve(problem)
    assert solution.method == "position" and solution.certified_global
    assert verify(problem, solution).passed
    spec, node = problem.node("Q"), solution.node("Q")
    durations_s = np.diff(solution.time_s)
    share = spec.hover_share(node.speed_mps[1:])
    assert float(np.sum(share * durations_s)) == pytest.approx(300.4, abs=2.0)
    hover_x = node.position_m[:-1, :2][share > 0.5]
    anchors = np.array([[1500.0, 0.0], [3000.0, 500.0], [0.0, 0.0]])  # S1, S2, AP
    nearest_m = np.min(np.linalg.norm(hover_x[:, None, :] - anchors[None], axis=2), axis=1)
    assert hover_x.size and np.max(nearest_m) < 150.0
    assert {int(np.argmin(np.linalg.norm(hover_x[:, None, :] - anchors[None], axis=2), axis=1)[i])
            for i in range(len(hover_x))} == {0, 1, 2}


def test_a_hover_over_the_access_point_delivers_the_data_exactly_and_verifies():
    """Hovering over the AP the last bits cost 0.2 J/MB: the optimum still delivers its 40 MB to 1e-9 (not the
    1e-5 too much Ipopt's tolerance leaves), so that its buffer ends empty and it verifies."""
    problem = problem_from(rotary_scenario(2000.0, data="40 MB"))
    solution = pipeline.solve(problem)
    assert solution.nodes[0].delivered_bits == pytest.approx(problem.nodes[0].data_bits, rel=1e-9)
    assert verify(problem, solution).passed


def test_the_time_domain_transcription_agrees_with_the_certified_position_optimum():
    """A second method on the same rotary node: the transcription (Ipopt in time, equal time steps, a local
    optimum) ends within 1e-5 of the position-domain optimum (equal cells, certified), 141.262 kJ; the two
    grids differ, so neither bounds the other exactly (measured: 1.9e-7 apart at 100 intervals)."""
    raw = rotary_scenario(2000.0, data="40 MB")
    raw["solver"] = {"intervals": 100}
    certified = pipeline.solve(problem_from(raw))
    raw["solver"]["method"] = "transcription"
    local = pipeline.solve(problem_from(raw))
    assert certified.certified_global and not local.certified_global
    assert certified.total_J == pytest.approx(141262.14, rel=1e-6)
    assert local.total_J == pytest.approx(certified.total_J, rel=1e-5)


def test_rotary_nodes_at_fixed_speeds_fly_the_power_curve_itself():
    """At a fixed speed a rotary node flies ``P(v)`` throughout (no time-sharing): its propulsion is exactly
    ``T P(v)``; two of them on one access point solve by the MAC method."""
    raw = rotary_scenario(9000.0)
    second = {**raw["nodes"][0], "id": "Q2", "lateral": 200.0, "data": "10 MB"}
    raw["nodes"] = [{**raw["nodes"][0], "speed": "cruise"}, {**second, "speed": "cruise"}]
    solution = pipeline.solve(problem_from(raw))
    assert solution.method == "mac" and solution.certified_global
    for node in solution.nodes:
        assert node.propulsion_J == pytest.approx(900.0 * float(physics.rotary_power_W(10.0, **ROTOR)), rel=1e-12)


@pytest.mark.parametrize(("change", "key_path", "expected"), [
    ({"drag": {"parasitic": 9.26e-4, "induced": 2250}}, "nodes.Q.drag", "not both"),
    ({"mass": "3 kg"}, "nodes.Q.mass", "weight is in its rotor.induced_power"),
    ({"thrust": {"min": "0 N", "max": "10 N"}}, "nodes.Q.thrust", "fixed-wing"),
    ({"rotor": {"profile_power": "-5 W"}}, "nodes.Q.rotor.profile_power", "expected a positive power"),
    ({"rotor": {"blade_count": 4}}, "nodes.Q.rotor.blade_count", "blade_count"),
], ids=["drag-and-rotor", "mass", "thrust", "negative-power", "unknown-key"])
def test_bad_rotor_input_is_one_line_naming_the_key(tmp_path, change, key_path, expected):
    raw = rotary_scenario()
    raw["nodes"][0] = {**raw["nodes"][0], **change}
    line = _solve_fails(tmp_path, raw)
    assert f": {key_path}: " in line and expected in line, line


@pytest.mark.parametrize(("change", "key_path"), [
    ({"speed": {"min": "0 m/s", "max": "30 m/s"}}, "nodes.U.speed.min"),
    ({"initial_speed": "0 m/s"}, "nodes.U.initial_speed"),
], ids=["speed-min", "initial-speed"])
def test_a_fixed_wing_node_cannot_hover(tmp_path, change, key_path):
    raw = rotary_scenario()
    fixed_wing = {key: value for key, value in raw["nodes"][0].items() if key != "rotor"}
    raw["nodes"] = [{**fixed_wing, "id": "U", "mass": "3 kg", "drag": {"parasitic": 9.26e-4, "induced": 2250},
                     "speed": {"min": "5 m/s", "max": "30 m/s"}, **change}]
    line = _solve_fails(tmp_path, raw)
    assert f": {key_path}: " in line and "cannot hover" in line, line


def test_node_defaults_drag_and_mass_do_not_apply_to_a_rotary_node():
    """A fleet's fixed-wing defaults beside one rotary node: the rotary node takes none of them."""
    raw = rotary_scenario()
    raw["node_defaults"] = {"mass": "3 kg", "drag": {"parasitic": 9.26e-4, "induced": 2250}}
    (node,) = problem_from(raw).nodes
    assert node.rotor is not None and node.mass_kg == 0 and node.parasitic_drag == 0


def _solve_fails(tmp_path, raw: dict) -> str:
    path = tmp_path / "rotary.yaml"
    path.write_text(dump_yaml(raw), encoding="utf-8")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["solve", str(path), "--output", str(out)])
    line = one_error_line(result)
    assert not out.exists()
    return line


def test_the_most_a_hovering_node_delivers_is_the_linear_program_of_its_cell_times():
    """A node that may hover can spend all the time it does not need to fly on in its best cell: the most data
    is the optimum of the linear program max sum t_k r_k, sum t_k = T, dq / v_max <= t_k <= T, here solved by
    scipy's HiGHS, against the tool's closed form."""
    from scipy.optimize import linprog

    from aerocomm_cli import limits

    problem = problem_from(rotary_scenario(2000.0))
    (node,) = problem.nodes
    bits, _ = limits.max_data_bits(problem, node, node.speed_min_mps, node.speed_max_mps)
    rate_bps = limits.full_power_rate_bps(problem, node, node.cell_midpoints_m(problem.intervals))
    shortest_s = node.path_length_m / problem.intervals / node.speed_max_mps
    program = linprog(-rate_bps, A_eq=np.ones((1, rate_bps.size)), b_eq=[problem.horizon_s],
                      bounds=[(shortest_s, problem.horizon_s)] * rate_bps.size, method="highs")
    assert program.status == 0
    assert bits == pytest.approx(-program.fun, rel=1e-9)


def test_a_final_speed_equal_to_a_hovering_start_is_refused(tmp_path):
    """``final_speed: initial`` after ``initial_speed: 0`` would fly the last interval at 0 m/s."""
    raw = rotary_scenario()
    raw["nodes"][0] = {**raw["nodes"][0], "initial_speed": "0 m/s", "final_speed": "initial"}
    line = _solve_fails(tmp_path, raw)
    assert ": nodes.Q.final_speed: " in line and "positive speed" in line, line


def test_a_rotary_thrust_is_the_power_over_the_mean_speed_and_zero_in_a_whole_hover():
    (node,) = problem_from(rotary_scenario()).nodes
    thrust_N = node.thrust_N(np.array([0.0, 3.0, 12.0]), np.zeros(3), np.ones(3))
    assert thrust_N[0] == 0.0
    assert thrust_N[1:] == pytest.approx(node.propulsion_power_W(np.array([3.0, 12.0])) / [3.0, 12.0], rel=1e-15)


@pytest.mark.parametrize(("key", "text", "parameter", "si_value"), [
    ("profile_power", "0.1 kW", "profile_power_W", 100.0),
    ("induced_power", "90 W", "induced_power_W", 90.0),
    ("tip_speed", "432 km/h", "tip_speed_mps", 120.0),
    ("induced_velocity", "5 m/s", "induced_velocity_mps", 5.0),
    ("fuselage_drag_ratio", 0.5, "fuselage_drag_ratio", 0.5),
    ("air_density", "1.1 kg/m^3", "air_density_kgpm3", 1.1),
    ("solidity", 0.06, "solidity", 0.06),
    ("disc_area", "0.6 m^2", "disc_area_m2", 0.6),
])
def test_each_rotor_key_sets_its_parameter_in_si_and_the_rest_keep_the_reference(key, text, parameter, si_value):
    raw = rotary_scenario()
    raw["nodes"][0]["rotor"] = {key: text}
    (node,) = problem_from(raw).nodes
    assert node.rotor.parameters == {**ROTOR, parameter: pytest.approx(si_value, rel=1e-12)}
    expected_W = physics.rotary_power_W(12.0, **{**ROTOR, parameter: si_value})
    assert node.rotor.power_W(12.0) == pytest.approx(expected_W, rel=1e-12)


def test_a_given_final_speed_flies_the_last_interval_at_that_speed_on_the_power_curve():
    """``final_speed: 3 m/s`` (below the 6.30 m/s knot): the last interval is flown at 3 m/s throughout and costs
    P(3 m/s) = 157.56 W, not the hull's 152.92 W; the verification charges it the same."""
    raw = rotary_scenario(2000.0, final_speed="3 m/s")
    problem = problem_from(raw)
    solution = pipeline.solve(problem)
    (node,), (spec,) = solution.nodes, problem.nodes
    assert node.speed_mps[-1] == pytest.approx(3.0, rel=1e-12)
    last_W = float(physics.rotary_power_W(3.0, **ROTOR))
    assert last_W == pytest.approx(157.56, abs=0.01)
    assert spec.interval_power_W(node.speed_mps[1:])[-1] == last_W
    assert spec.interval_hover_share(node.speed_mps[1:])[-1] == 0.0
    assert verify(problem, solution).passed


def test_the_cruise_baselines_fly_a_rotary_node_at_its_cruise_speed_on_the_power_curve():
    """The quadrotor's cruise speed, 5.10 m/s, is below its knot: flying it costs T P(5.10 m/s) = 171.52 kJ, more
    than the time-shared hull (170.41 kJ) that only the optimum may use."""
    from aerocomm_cli.analysis.compare import cruise_propulsion_J

    problem = build_problem(load_scenario(HOVER)[0])
    node = problem.node("Q")
    cruise_mps = node.cruise_speed_mps(problem.horizon_s)
    expected_J = problem.horizon_s * float(physics.rotary_power_W(cruise_mps, **ROTOR))
    assert cruise_propulsion_J(problem)["Q"] == pytest.approx(expected_J, rel=1e-12)
    assert expected_J == pytest.approx(171.52e3, rel=1e-4)
