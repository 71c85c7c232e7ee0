"""``fly-hover-communicate``, the baseline of Zeng, Xu and Zhang (IEEE TWC 2019) for a rotary node:
its maximum-range speed, its energies against a computation written out from the definition, where
it applies, its infeasible cases, and the quadrotor example through the command line."""

from __future__ import annotations

import copy
import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

import aerocomm_cli as ac
from aerocomm_cli.analysis import compare
from aerocomm_cli.cli import app
from aerocomm_cli.core import physics
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import build_problem
from conftest import MAC, PAPER_SINGLE, SCENARIOS, problem_of, the_result

QUADROTOR = SCENARIOS / "quadrotor_sensor_hover.yaml"
NAME = "fly-hover-communicate"

# The reference aircraft (Zeng, Xu and Zhang 2019, Table I): P0, Pi, U_tip, v0, d0, rho, s, A
P0, PI, U_TIP, V0, D0, RHO, S, A = 79.86, 88.63, 120.0, 4.03, 0.6, 1.225, 0.05, 0.503

# The paper's single node, rotary: 6 km straight over the AP at 1000 m in 15 min, hovering allowed
ALTITUDE_M, HALF_PATH_M, HORIZON_S, INTERVALS = 1000.0, 3000.0, 900.0, 200
NOISE_W, BANDWIDTH_HZ, ALPHA, MAX_POWER_W = 1e-10, 1e5, 1.5, 100.0
SINGLE = {
    "name": "rotary-single-node",
    "horizon": "15 min",
    "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "antenna_gain": 1, "path_loss_exponent": 1.5},
    "access_point": {"position": ["0 m", "0 m", "0 m"]},
    "nodes": [{"id": "U1", "altitude": "1000 m", "lateral": "0 m", "path": {"start": "-3000 m", "end": "3000 m"},
               "speed": {"min": "0 m/s", "max": "30 m/s"}, "initial_speed": "0 m/s", "rotor": {},
               "data": "30 MB", "max_power": "100 W", "buffer": "1 GB"}],
    "relaying": False,
    "solver": {"method": "auto", "intervals": INTERVALS},
}


def single(**node) -> dict:
    raw = copy.deepcopy(SINGLE)
    raw["nodes"][0].update(node)
    return raw


def power_W(speed):
    """Zeng-Xu-Zhang eq. (12), written out (complex speeds too, for a complex-step derivative)."""
    return (P0 * (1 + 3 * speed**2 / U_TIP**2)
            + PI * np.sqrt(np.sqrt(1 + speed**4 / (4 * V0**4)) - speed**2 / (2 * V0**2))
            + 0.5 * D0 * RHO * S * A * speed**3)


def slope_W_per_mps(speed: float) -> float:
    step = 1e-30
    return float(np.imag(power_W(speed + 1j * step)) / step)


def max_range_speed_mps() -> float:
    """Where P(V) = V P'(V), P'(V) by complex step (exact to rounding)."""
    return brentq(lambda v: power_W(v) - v * slope_W_per_mps(v), 5.0, 30.0, xtol=1e-14, rtol=1e-15)


@pytest.fixture(scope="module")
def quadrotor():
    optimum = ac.solve(ac.load(QUADROTOR, ["solver.intervals=400"]))  # one grid: the policy is defined on any
    return compare.compare(optimum.problem, optimum)


# --------------------------------------------------------------------------- the maximum-range speed


def test_the_reference_aircraft_flies_farthest_per_joule_at_18_3_m_per_s():
    rotor = problem_of(QUADROTOR).node("Q").rotor
    speed = rotor.max_range_speed_mps(0.0, 30.0)
    assert speed == pytest.approx(18.3, abs=0.05)  # Zeng-Xu-Zhang 2019, Fig. 2
    assert float(rotor.power_W(speed)) / speed == pytest.approx(8.83, abs=0.005)  # [J/m]
    slope = physics.rotary_power_slope_W_per_mps(speed, **rotor.parameters)
    assert float(rotor.power_W(speed)) == pytest.approx(speed * slope, rel=1e-12)  # P = V P'
    assert speed == pytest.approx(max_range_speed_mps(), rel=1e-12)
    searched = minimize_scalar(lambda v: float(rotor.power_W(v)) / v, bounds=(1.0, 30.0), method="bounded",
                               options={"xatol": 1e-10})
    assert speed == pytest.approx(searched.x, rel=1e-6)  # and it is the least P/V
    assert rotor.max_range_speed_mps(0.0, 15.0) == 15.0  # P/V still falls at speed.max
    assert rotor.max_range_speed_mps(20.0, 30.0) == 20.0  # and already rises at speed.min


# --------------------------------------------------------------------------- one rotary node


def test_one_rotary_node_spends_what_the_definition_says_and_the_optimum_less():
    optimum = ac.solve(ac.load(single()))
    result = compare.compare(optimum.problem, optimum)
    assert result.names == ("optimal", "cruise-waterfill", "cruise-constant-power", "cruise-full-power", NAME)
    policy = result.policy(NAME)

    # the definition, from the gains at the cell midpoints
    length_m = 2 * HALF_PATH_M
    x_m = -HALF_PATH_M + length_m * (np.arange(INTERVALS) + 0.5) / INTERVALS
    gains = (x_m**2 + ALTITUDE_M**2) ** -ALPHA
    np.testing.assert_allclose(gains, midpoint_gains(optimum.problem, [("U1", "AP")])[0], rtol=1e-12)  # as methods
    gain = gains.max()
    data_bits = 30 * 8e6
    rate_bps = BANDWIDTH_HZ * np.log2(1 + gain * MAX_POWER_W / NOISE_W)
    speed = max_range_speed_mps()
    hover_s = HORIZON_S - length_m / speed
    assert data_bits / rate_bps < hover_s  # feasible
    power = (2 ** (data_bits / (BANDWIDTH_HZ * hover_s)) - 1) * NOISE_W / gain  # one stop: all of H
    assert policy.feasible and policy.note == ""
    assert policy.delivered_bits == pytest.approx(data_bits, rel=1e-12)
    assert policy.transmit_J["U1"] == pytest.approx(power * hover_s, rel=1e-9)
    assert policy.propulsion_J["U1"] == pytest.approx(length_m / speed * power_W(speed) + hover_s * (P0 + PI),
                                                      rel=1e-9)
    # a feasible point of the problem the optimum solves (up to the grid)
    assert result.policy("optimal").total_J <= policy.total_J * (1 + 1e-6)
    assert result.savings(policy)["total"] > 0


def test_its_stop_is_where_the_gain_is_largest():
    problem = build_problem(ac.load(single()))
    (stop,) = compare.fly_hover_plan(problem).stops
    assert (stop.transmitter, stop.receiver) == ("U1", "AP")
    assert stop.cell == INTERVALS // 2 - 1  # two cells tie over the AP: the first
    assert stop.distance_m == pytest.approx(HALF_PATH_M - HALF_PATH_M / INTERVALS)


def test_more_data_than_the_hover_can_carry_is_infeasible():
    problem = build_problem(ac.load(single(data="80 MB")))
    policy = compare.fly_hover_communicate(problem)
    plan = compare.fly_hover_plan(problem)
    speed = max_range_speed_mps()
    hover_s = HORIZON_S - 2 * HALF_PATH_M / speed
    gain = ((HALF_PATH_M / INTERVALS) ** 2 + ALTITUDE_M**2) ** -ALPHA
    needs_s = 80 * 8e6 / (BANDWIDTH_HZ * np.log2(1 + gain * MAX_POWER_W / NOISE_W))
    assert needs_s > hover_s
    assert plan.full_power_s == pytest.approx(needs_s, rel=1e-12)
    assert policy.feasible is False
    assert policy.delivered_bits == pytest.approx(80 * 8e6 * hover_s / needs_s, rel=1e-12)
    assert policy.transmit_J["U1"] == pytest.approx(MAX_POWER_W * hover_s, rel=1e-12)  # P_max over all of H
    assert "need" in policy.note and f"{hover_s / needs_s:.1%}" in policy.note


def test_more_data_than_the_hover_can_carry_is_reported_beside_a_feasible_optimum():
    optimum = ac.solve(ac.load(single(data="75 MB")))  # the optimum sends while it flies, too
    result = compare.compare(optimum.problem, optimum)
    policy = result.policy(NAME)
    assert optimum.status == "optimal" and policy.feasible is False
    assert 0 < policy.delivered_bits < policy.data_bits
    assert result.summary()["notes"][NAME] == policy.note


def test_a_path_it_cannot_fly_at_the_maximum_range_speed_in_the_horizon_is_infeasible():
    raw = single()
    raw["horizon"] = "5 min"  # 6 km at 20 m/s: within speed.max, above V_mr
    problem = build_problem(ac.load(raw))
    policy = compare.fly_hover_communicate(problem)
    speed = max_range_speed_mps()
    assert 2 * HALF_PATH_M / speed > 300
    assert policy.feasible is False and policy.delivered_bits == 0.0
    assert "cannot fly its path" in policy.note
    assert policy.transmit_J == {"U1": 0.0}
    assert policy.propulsion_J["U1"] == pytest.approx(300 * power_W(speed), rel=1e-9)


# --------------------------------------------------------------------------- where it applies


@pytest.mark.parametrize(("raw", "why"), [
    (single(speed={"min": "1 m/s", "max": "30 m/s"}, initial_speed="1 m/s"), "speed.min > 0: no hover"),
    (single(speed="6.6666666666666667 m/s", initial_speed="6.6666666666666667 m/s"), "a fixed speed"),
])
def test_it_is_left_out_for_a_rotary_node_that_cannot_hover(raw, why):
    assert compare.fly_hover_node(build_problem(ac.load(raw))) is None, why


@pytest.mark.parametrize("path", [PAPER_SINGLE, MAC, SCENARIOS / "ground_sensors_ferry.yaml"])
def test_it_is_left_out_for_fixed_wing_scenarios(path):
    assert compare.fly_hover_node(problem_of(path)) is None


def test_the_paper_s_comparison_keeps_today_s_policies():
    optimum = ac.solve(ac.load(PAPER_SINGLE, ["nodes.U1.data=50 MB"]))
    assert compare.compare(optimum.problem, optimum).names == (
        "optimal", "cruise-waterfill", "cruise-constant-power", "cruise-full-power")


def test_it_is_left_out_where_a_sensor_reaches_the_access_point_itself():
    problem = problem_of(QUADROTOR)
    assert compare.fly_hover_node(problem).id == "Q"
    assert compare.fly_hover_node(replace(problem, links=problem.links + (("S1", "AP"),))) is None


# --------------------------------------------------------------------------- the quadrotor


def independent_energies(problem):
    """The definition written out on a collector's problem: (transmit per node, Q's propulsion, stops)."""
    q = problem.node("Q")
    K = problem.intervals
    along_m = q.path_length_m * (np.arange(K) + 0.5) / K
    stops = []  # (transmitter, cell, gain, data)
    for sensor in ("S1", "S2"):
        gains = np.array([float(problem.link_gain(sensor, "Q", 0.0, s)) for s in along_m])
        stops.append((sensor, int(np.argmax(gains)), gains.max(), problem.node(sensor).data_bits))
    last = max(cell for _, cell, _, _ in stops)
    to_ap = np.array([float(problem.link_gain("Q", "AP", s)) for s in along_m])
    cell = last + int(np.argmax(to_ap[last:]))
    stops.append(("Q", cell, to_ap[cell], q.data_bits + sum(data for *_, data in stops)))
    speed = max_range_speed_mps()
    hover_s = problem.horizon_s - q.path_length_m / speed
    needs = [data / (problem.bandwidth_Hz * np.log2(1 + gain * problem.node(who).max_power_W
                                                    / problem.noise_power_W)) for who, _, gain, data in stops]
    transmit = {"S1": 0.0, "S2": 0.0, "Q": 0.0}
    for (who, _, gain, data), t in zip(stops, needs, strict=True):
        h = hover_s * t / sum(needs)
        transmit[who] += (2 ** (data / (problem.bandwidth_Hz * h)) - 1) * problem.noise_power_W / gain * h
    return transmit, q.path_length_m / speed * power_W(speed) + hover_s * (P0 + PI), stops


def test_the_quadrotor_hovers_over_both_sensors_then_delivers(quadrotor):
    grid = replace(quadrotor.optimum.problem, intervals=len(quadrotor.optimum.time_s) - 1, refine=False)
    plan = compare.fly_hover_plan(grid)
    assert [(stop.transmitter, stop.receiver) for stop in plan.stops] == [("S1", "Q"), ("S2", "Q"), ("Q", "AP")]
    assert plan.stops[0].cell < plan.stops[1].cell <= plan.stops[2].cell
    assert plan.feasible and sum(stop.hover_s for stop in plan.stops) == pytest.approx(plan.hover_s, rel=1e-12)
    assert all(0 < stop.power_W < grid.node(stop.transmitter).max_power_W for stop in plan.stops)

    transmit, propulsion, stops = independent_energies(grid)
    assert [stop.cell for stop in plan.stops] == [cell for _, cell, _, _ in stops]
    policy = quadrotor.policy(NAME)
    for node_id, energy in transmit.items():
        assert policy.transmit_J[node_id] == pytest.approx(energy, rel=1e-9), node_id
    assert policy.propulsion_J == pytest.approx({"S1": 0.0, "S2": 0.0, "Q": propulsion}, rel=1e-9)

    best = quadrotor.policy("optimal")
    assert policy.feasible and policy.delivered_bits == pytest.approx(policy.data_bits, rel=1e-12)
    assert best.total_J <= policy.total_J * (1 + 1e-6)
    saving = quadrotor.savings(policy)["total"]
    assert saving > 0.1
    print(f"\nquadrotor: optimal {best.total_J / 1e3:.2f} kJ, {NAME} {policy.total_J / 1e3:.2f} kJ "
          f"(optimum saves {saving:.1%}); " + ", ".join(
              f"{p.name} {'-' if p.total_J is None else f'{p.total_J / 1e3:.2f} kJ'}"
              f"{'' if p.feasible else ' (infeasible)'}" for p in quadrotor.policies if p.name.startswith("cruise")))


def test_the_quadrotor_s_comparison_lists_it_after_the_cruise_policies(quadrotor):
    assert quadrotor.names == ("optimal", "cruise-waterfill", "cruise-constant-power", "cruise-full-power", NAME,
                               "no-relaying")
    assert list(quadrotor.summary()["policies"]) == list(quadrotor.names)


def test_aerocomm_compare_shows_the_row(runner, tmp_path):
    result = runner.invoke(app, ["compare", str(QUADROTOR), "--set", "solver.intervals=200", "--set", "solver.tolerance=0.01",
                                   "--output", str(tmp_path)])
    assert result.exit_code == 0, result.output
    row = next(line for line in result.stdout.splitlines() if line.startswith(NAME))
    assert "yes" in row and "60.00" in row
    data = json.loads((the_result(tmp_path, "quadrotor-sensor-hover") / "comparison.json").read_text())
    entry = data["policies"][NAME]
    assert entry["feasible"] is True and set(entry["nodes"]) == {"S1", "S2", "Q"}
    assert entry["savings"]["total"] > 0.1
    assert list(data["policies"]).index(NAME) == list(data["policies"]).index("cruise-full-power") + 1
