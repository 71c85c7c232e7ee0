"""Physics functions: values by hand, and numpy and CasADi giving the same numbers."""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest

from aerocomm_cli.core import physics
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from conftest import PAPER_SINGLE, SCENARIOS


def test_channel_gain_of_the_paper_at_closest_approach():
    # 1000 m straight down, alpha = 1.5: eta = 1 / 1000^3.
    assert physics.channel_gain(1000.0**2, 1.0, 1.5) == pytest.approx(1e-9, rel=1e-12)


def test_shannon_rate_at_full_power_overhead():
    # SNR = 1e-9 * 100 W / 1e-10 W = 1000: B log2(1001).
    assert physics.shannon_rate_bps(100.0, 1e-9, 1e-10, 1e5) == pytest.approx(1e5 * math.log2(1001), rel=1e-12)


def test_bits_in_interval_is_rate_times_duration():
    assert physics.bits_in_interval(3.0, 60.0, 1e-9, 1e-10, 1e5) == pytest.approx(
        3.0 * physics.shannon_rate_bps(20.0, 1e-9, 1e-10, 1e5), rel=1e-12)


def test_drag_of_the_paper_at_65_kmh():
    v = 65 / 3.6
    assert physics.drag_force_N(v, 9.26e-4, 2250) == pytest.approx(9.26e-4 * v**2 + 2250 / v**2, rel=1e-15)
    assert physics.drag_power_W(v, 9.26e-4, 2250) == pytest.approx(130.066, rel=1e-5)
    assert physics.drag_energy_per_metre_J(1 / v, 9.26e-4, 2250) == pytest.approx(
        physics.drag_force_N(v, 9.26e-4, 2250), rel=1e-12)


def test_drag_coefficients_from_airframe_parameters():
    rho, cd0, area, e0, aspect, mass = 1.225, 0.02, 0.5, 0.8, 10.0, 3.0
    assert physics.parasitic_drag_coefficient(rho, cd0, area) == pytest.approx(1.225 * 0.02 * 0.5 / 2)
    weight = 3.0 * 9.80665
    assert physics.induced_drag_coefficient(mass, rho, area, e0, aspect) == pytest.approx(
        2 * weight**2 / (math.pi * 0.8 * 10.0 * 1.225 * 0.5))


def test_a_scenario_with_airframe_drag_gets_those_coefficients():
    drag = "{air_density: 1.225 kg/m^3, zero_lift_drag: 0.02, wing_area: 0.5 m^2, oswald_efficiency: 0.8, aspect_ratio: 10}"
    node = build_problem(load_scenario(PAPER_SINGLE, [f"nodes.U1.drag={drag}"])[0]).nodes[0]
    assert node.parasitic_drag == pytest.approx(physics.parasitic_drag_coefficient(1.225, 0.02, 0.5))
    assert node.induced_drag == pytest.approx(physics.induced_drag_coefficient(3.0, 1.225, 0.5, 0.8, 10.0))


def test_midpoint_gains_are_the_path_loss_between_the_ends_at_the_middle_of_each_interval():
    # G d^(-2 alpha), each node at the middle of its k-th of K equal stretches of path, relay links too.
    problem = build_problem(load_scenario(SCENARIOS / "relay_chain.yaml", ["solver.intervals=4"])[0])
    gains = midpoint_gains(problem, problem.links)
    assert gains.shape == (len(problem.links), 4)
    for row, (source, receiver) in enumerate(problem.links):
        for k in range(4):
            source_xyz = problem.node(source).coordinates(problem.node(source).path_length_m * (k + 0.5) / 4)
            receiver_xyz = problem.receiver_coordinates(receiver, 0.0 if problem.is_access_point(receiver)
                                                        else problem.node(receiver).path_length_m * (k + 0.5) / 4)
            squared_m2 = sum((a - b) ** 2 for a, b in zip(source_xyz, receiver_xyz, strict=True))
            assert gains[row, k] == pytest.approx(problem.channel.antenna_gain * squared_m2 ** -problem.channel.path_loss_exponent,
                                                  rel=1e-12)


def test_numpy_and_casadi_give_the_same_numbers():
    speeds = np.array([9.0, 18.0, 27.0])
    powers = np.array([0.0, 10.0, 100.0])
    gains = physics.channel_gain(np.array([1e6, 2e6, 5e6]), 1.0, 1.5)
    symbol = casadi.MX.sym("x", 3)
    for function, args in (
        (lambda x: physics.drag_power_W(x, 9.26e-4, 2250), speeds),
        (lambda x: physics.shannon_rate_bps(x, gains, 1e-10, 1e5), powers),
        (lambda x: physics.bits_in_interval(x, powers, gains, 1e-10, 1e5), speeds),
        (lambda x: physics.channel_gain(x, 1.0, 1.5), np.array([1e6, 2e6, 5e6])),
    ):
        evaluated = casadi.Function("f", [symbol], [function(symbol)])(args)
        np.testing.assert_allclose(np.asarray(evaluated).ravel(), function(args), rtol=1e-14)


ROTOR = {"profile_power_W": 79.86, "induced_power_W": 88.63, "tip_speed_mps": 120.0, "induced_velocity_mps": 4.03,
         "fuselage_drag_ratio": 0.6, "air_density_kgpm3": 1.225, "solidity": 0.05, "disc_area_m2": 0.503}
"""The rotary-wing aircraft of Zeng, Xu and Zhang (IEEE TWC 2019), Table I."""


def test_rotary_power_of_the_reference_aircraft_at_hover_and_at_its_best_speeds():
    """Hover 168.49 W = P0 + Pi; least power about 126.0 W near 10.2 m/s (the maximum-endurance speed);
    least energy per metre about 8.83 J/m near 18.3 m/s (the maximum-range speed): Zeng, Xu and Zhang
    (TWC 2019), Fig. 2, found here on a 0.1 mm/s grid."""
    speeds = np.linspace(0.0, 40.0, 400_001)
    power = physics.rotary_power_W(speeds, **ROTOR)
    assert power[0] == pytest.approx(168.49, abs=1e-9)
    assert power.min() == pytest.approx(126.0, abs=0.05) and speeds[power.argmin()] == pytest.approx(10.2, abs=0.05)
    per_metre = power[1:] / speeds[1:]
    assert per_metre.min() == pytest.approx(8.83, abs=0.005)
    assert speeds[1:][per_metre.argmin()] == pytest.approx(18.3, abs=0.05)


def test_rotary_power_is_the_papers_formula_without_its_cancellation():
    """The induced term in its stable form equals the paper's ``(sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^(1/2)``
    where that is well conditioned, and keeps its asymptote ``v0 / V`` where the paper's form cancels."""
    v0 = ROTOR["induced_velocity_mps"]
    for speed in (0.0, 1.0, 5.0, 10.0, 20.0, 30.0):
        written = (ROTOR["profile_power_W"] * (1 + 3 * speed**2 / ROTOR["tip_speed_mps"] ** 2)
                   + ROTOR["induced_power_W"] * math.sqrt(math.sqrt(1 + speed**4 / (4 * v0**4)) - speed**2 / (2 * v0**2))
                   + 0.5 * 0.6 * 1.225 * 0.05 * 0.503 * speed**3)
        assert physics.rotary_power_W(speed, **ROTOR) == pytest.approx(written, rel=1e-12)
    fast = 1e5  # m/s: the term tends to Pi v0 / V; the paper's form is rounding noise here
    induced_only = {**ROTOR, "profile_power_W": 0.0, "fuselage_drag_ratio": 0.0}
    paper_form = math.sqrt(math.sqrt(1 + fast**4 / (4 * v0**4)) - fast**2 / (2 * v0**2))
    assert abs(paper_form - v0 / fast) > v0 / fast  # more than 100 % off
    assert physics.rotary_power_W(fast, **induced_only) == pytest.approx(ROTOR["induced_power_W"] * v0 / fast, rel=1e-9)


def test_rotary_power_takes_casadi_expressions():
    speed = casadi.SX.sym("v")
    expression = casadi.Function("p", [speed], [physics.rotary_power_W(speed, **ROTOR)])
    assert float(expression(12.5)) == pytest.approx(float(physics.rotary_power_W(12.5, **ROTOR)), rel=1e-14)


def test_the_rotary_hull_is_the_chord_from_hover_tangent_to_the_power_curve():
    """From hover the hull is the chord to the knot where it touches ``P`` with ``P``'s own slope
    (6.30 m/s, 135.77 W for the reference aircraft); above the knot the hull is ``P``; below ``P``
    everywhere; and the hull is convex (checked on a 1 cm/s grid by its second differences)."""
    knot = physics.rotary_hull_knot_mps(0.0, 30.0, **ROTOR)
    hover_W, knot_W = physics.rotary_power_W(0.0, **ROTOR), physics.rotary_power_W(knot, **ROTOR)
    assert (knot_W - hover_W) / knot == pytest.approx(physics.rotary_power_slope_W_per_mps(knot, **ROTOR), rel=1e-9)
    assert knot == pytest.approx(6.3034, abs=1e-3)
    speeds = np.linspace(0.0, 30.0, 3001)
    hull = physics.rotary_hull_power_W(speeds, 0.0, knot, **ROTOR)
    power = physics.rotary_power_W(speeds, **ROTOR)
    assert np.all(hull <= power + 1e-9)
    assert np.array_equal(hull[speeds >= knot], power[speeds >= knot])
    assert np.all(np.diff(hull, 2) >= -1e-9)
    assert np.any(np.diff(power, 2) < 0)  # P itself is not convex


def test_the_rotary_hull_from_a_speed_above_the_inflection_is_the_power_itself():
    assert physics.rotary_hull_knot_mps(5.0, 30.0, **ROTOR) == 5.0
    speeds = np.linspace(5.0, 30.0, 11)
    assert np.array_equal(physics.rotary_hull_power_W(speeds, 5.0, 5.0, **ROTOR), physics.rotary_power_W(speeds, **ROTOR))


def test_the_rotary_power_slope_is_the_derivative_of_the_power():
    for speed in (0.5, 3.0, 6.3, 10.2, 18.3, 40.0):
        step = 1e-5
        numeric = (physics.rotary_power_W(speed + step, **ROTOR) - physics.rotary_power_W(speed - step, **ROTOR)) / (2 * step)
        assert physics.rotary_power_slope_W_per_mps(speed, **ROTOR) == pytest.approx(numeric, rel=1e-7)


def test_the_rotary_hull_takes_casadi_expressions():
    knot = physics.rotary_hull_knot_mps(0.0, 30.0, **ROTOR)
    speed = casadi.SX.sym("v")
    hull = casadi.Function("h", [speed], [physics.rotary_hull_power_W(speed, 0.0, knot, **ROTOR)])
    for value in (0.0, 3.0, knot, 12.0):
        assert float(hull(value)) == pytest.approx(float(physics.rotary_hull_power_W(value, 0.0, knot, **ROTOR)), rel=1e-14)


def test_turning_flight_power_is_the_level_model_on_a_straight_path():
    """Acceleration along the velocity: drag power plus the rate of change of kinetic energy m a.v."""
    speed, acceleration = 20.0, 1.5
    heading = np.array([0.6, 0.8])
    power = physics.turning_flight_power_W(tuple(speed * heading), tuple(acceleration * heading), 9.26e-4, 2250.0, 10.0)
    assert power == pytest.approx(physics.drag_power_W(speed, 9.26e-4, 2250.0) + 10.0 * acceleration * speed, rel=1e-14)


def test_a_level_turn_multiplies_the_induced_power_by_the_load_factor_squared():
    """A coordinated level turn of radius R at speed V: centripetal acceleration V^2/R across the velocity, no
    change of speed, induced power times n^2 = 1 + (V^2 / (g R))^2 (Zeng and Zhang, TWC 2017, eq. 8)."""
    speed, radius = 25.0, 100.0
    centripetal = speed**2 / radius
    power = physics.turning_flight_power_W((speed, 0.0), (0.0, centripetal), 9.26e-4, 2250.0, 10.0)
    load_factor_squared = 1 + (speed**2 / (physics.STANDARD_GRAVITY_MPS2 * radius)) ** 2
    assert power == pytest.approx(9.26e-4 * speed**3 + 2250.0 / speed * load_factor_squared, rel=1e-14)
    vx, vy, ax, ay = (casadi.SX.sym(name) for name in ("vx", "vy", "ax", "ay"))
    symbolic = casadi.Function("p", [vx, vy, ax, ay],
                               [physics.turning_flight_power_W((vx, vy), (ax, ay), 9.26e-4, 2250.0, 10.0)])
    assert float(symbolic(speed, 0.0, 0.0, centripetal)) == pytest.approx(power, rel=1e-14)


@pytest.mark.parametrize(("changes", "low_mps", "high_mps"), [
    ({}, 0.0, 30.0), ({}, 2.0, 30.0), ({}, 0.0, 5.0), ({}, 4.0, 30.0), ({"induced_velocity_mps": 0.01}, 0.0, 200.0),
    ({"induced_velocity_mps": 12.0, "induced_power_W": 400.0}, 0.0, 40.0),
], ids=["hover", "from-2-m-per-s", "below-the-knot", "near-the-inflection", "tiny-induced-velocity", "heavy"])
def test_the_rotary_hull_is_the_brute_force_lower_hull(changes, low_mps, high_mps):
    """The hull against the lower convex envelope of ``P`` through 22002 sampled speeds, for rotors whose
    concave region is wide, narrow or tiny."""
    rotor = {**ROTOR, **changes}
    # 20001 speeds over the range, and 2001 more over its first thousandth (a concave region can be that narrow)
    speeds = np.unique(np.concatenate((np.linspace(low_mps, high_mps, 20001),
                                       np.linspace(low_mps, low_mps + 1e-3 * (high_mps - low_mps), 2001))))
    power = physics.rotary_power_W(speeds, **rotor)  # the lower hull through the samples (monotone chain):
    hull_points: list[int] = []
    for index in range(len(speeds)):
        while len(hull_points) >= 2:
            first, second = hull_points[-2], hull_points[-1]
            cross = ((speeds[second] - speeds[first]) * (power[index] - power[first])
                     - (power[second] - power[first]) * (speeds[index] - speeds[first]))
            if cross > 0:
                break
            hull_points.pop()
        hull_points.append(index)
    envelope = np.interp(speeds, speeds[hull_points], power[hull_points])
    knot = physics.rotary_hull_knot_mps(low_mps, high_mps, **rotor)
    hull = physics.rotary_hull_power_W(speeds, low_mps, knot, **rotor)
    assert np.max(np.abs(hull - envelope)) <= 1e-6 * np.max(power)
