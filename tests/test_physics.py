"""Physics functions: values by hand, and numpy and CasADi giving the same numbers."""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest

from aerocomm_cli.core import physics
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from conftest import PAPER_SINGLE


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
