"""The paper's single-node results (Section V-A), through the library API."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import reference as ref
from aerocomm_cli.errors import InfeasibleError
from conftest import PAPER_FIXED, PAPER_SINGLE, solve


@pytest.fixture
def paper(paper_solution):
    return paper_solution


def test_auto_uses_the_exact_dual_method_and_certifies_it(paper):
    assert paper.method == "dual"
    assert paper.certified_global
    assert paper.status == "optimal"


def test_total_energy_matches_the_paper(paper):
    assert paper.total_J == pytest.approx(ref.PAPER_TOTAL_J, rel=ref.TOTAL_RTOL)


def test_transmit_and_propulsion_match_the_paper(paper):
    assert paper.transmit_J == pytest.approx(ref.PAPER_TRANSMIT_J, rel=ref.PARTS_RTOL)
    assert paper.propulsion_J == pytest.approx(ref.PAPER_PROPULSION_J, rel=ref.PARTS_RTOL)


def test_extra_propulsion_over_constant_speed_matches_the_paper(paper):
    node = paper.node("U1")
    assert node.extra_propulsion_J == pytest.approx(ref.PAPER_EXTRA_PROPULSION_J, rel=ref.EXTRA_RTOL)
    # Independent: constant 65 km/h over the path, v * Omega(v) * T, by hand.
    v = 65 / 3.6
    cruise_J = 1200 * (9.26e-4 * v**3 + 2250 / v)
    assert node.propulsion_J - node.extra_propulsion_J == pytest.approx(cruise_J, rel=1e-12)


def test_all_data_is_delivered_within_the_horizon(paper):
    node = paper.node("U1")
    assert node.delivered_bits == pytest.approx(75 * ref.MB, rel=1e-6)
    assert node.buffer_bits[0] == 75 * ref.MB
    assert node.buffer_bits[-1] == pytest.approx(0.0, abs=1e-6 * 75 * ref.MB)
    assert paper.time_s[-1] == pytest.approx(1200.0, rel=1e-8)
    assert node.position_m[-1, 0] == pytest.approx(1200 * 65 / 3.6 / 2, rel=1e-8)
    assert node.distance_m[-1] == pytest.approx(1200 * 65 / 3.6, rel=1e-8)


def test_speed_stays_in_range_and_slows_near_the_access_point(paper):
    node = paper.node("U1")
    assert node.speed_mps.min() >= 30 / 3.6 * (1 - 1e-9)
    assert node.speed_mps.max() <= 100 / 3.6 * (1 + 1e-9)
    nearest = np.argmin(np.abs(node.position_m[1:, 0]))
    assert node.speed_mps[1 + nearest] == pytest.approx(30 / 3.6, rel=1e-3)
    assert node.speed_mps[1] == pytest.approx(100 / 3.6, rel=1e-3)


def test_the_dual_method_agrees_with_ipopt_on_the_position_form(paper):
    ipopt = solve(PAPER_SINGLE, "solver.method=position")
    assert ipopt.method == "position" and ipopt.certified_global
    assert paper.total_J == pytest.approx(ipopt.total_J, rel=5e-4)
    assert paper.transmit_J == pytest.approx(ipopt.transmit_J, rel=5e-4)
    np.testing.assert_allclose(paper.node("U1").speed_mps, ipopt.node("U1").speed_mps, rtol=1e-3)


@pytest.mark.parametrize("overrides", [
    ("nodes.U1.data=10 MB",), ("nodes.U1.data=78 MB",), ("nodes.U1.data=0",),
    ("nodes.U1.altitude=300 m", "nodes.U1.data=40 MB"),
    ("nodes.U1.speed.max=150 km/h", "nodes.U1.initial_speed=65 km/h"),
    ("nodes.U1.max_power=20 W", "nodes.U1.data=30 MB"), ("solver.intervals=2000",),
])
def test_the_dual_method_agrees_with_ipopt_across_scenarios(overrides):
    exact = solve(PAPER_SINGLE, *overrides)
    ipopt = solve(PAPER_SINGLE, *overrides, "solver.method=position")
    assert exact.method == "dual"
    assert exact.total_J == pytest.approx(ipopt.total_J, rel=5e-4)
    assert exact.node("U1").delivered_bits == pytest.approx(ipopt.node("U1").delivered_bits, rel=1e-6, abs=1e3)


def test_transcription_agrees_with_position(paper):
    transcribed = solve(PAPER_SINGLE, "solver.method=transcription")
    assert transcribed.method == "transcription"
    assert not transcribed.certified_global
    assert transcribed.total_J == pytest.approx(paper.total_J, rel=0.005)
    assert transcribed.transmit_J == pytest.approx(paper.transmit_J, rel=0.005)
    assert transcribed.propulsion_J == pytest.approx(paper.propulsion_J, rel=0.005)


def test_doubling_the_grid_changes_the_total_by_less_than_a_tenth_of_a_percent(paper):
    finer = solve(PAPER_SINGLE, "solver.intervals=800")
    assert abs(finer.total_J / paper.total_J - 1) < 1e-3


def test_fixed_speed_75_MB_is_infeasible_with_the_capacity_in_the_message():
    with pytest.raises(InfeasibleError, match=r"75\.00 MB .* fixed 65 km/h at most 55\.97 MB .* 20 min"):
        solve(PAPER_FIXED, "nodes.U1.data=75 MB")


def test_waterfilling_just_below_the_fixed_speed_limit_uses_just_under_120_kJ():
    result = solve(PAPER_FIXED, "nodes.U1.data=55.9 MB")
    assert result.method == "waterfill"
    assert result.certified_global
    assert result.transmit_J < ref.FIXED_SPEED_CAPACITY_TRANSMIT_J
    assert result.transmit_J == pytest.approx(ref.FIXED_SPEED_CAPACITY_TRANSMIT_J, rel=0.01)
    assert result.node("U1").delivered_bits == pytest.approx(55.9 * ref.MB, rel=1e-9)


def test_waterfilling_agrees_with_transcription_at_fixed_speed():
    exact = solve(PAPER_FIXED)
    transcribed = solve(PAPER_FIXED, "solver.method=transcription")
    assert exact.method == "waterfill" and transcribed.method == "transcription"
    assert transcribed.certified_global  # fixed speed: positions are data, the problem is convex
    assert transcribed.total_J == pytest.approx(exact.total_J, rel=0.002)
    assert transcribed.transmit_J == pytest.approx(exact.transmit_J, rel=0.002)


def test_waterfilling_satisfies_its_optimality_conditions():
    """Independent check: where 0 < p < P_max, p + sigma^2/eta is one constant water level."""
    result = solve(PAPER_FIXED)
    node = result.node("U1")
    midpoint = 0.5 * (node.position_m[1:, 0] + node.position_m[:-1, 0])
    noise_over_gain = 1e-10 * (1000.0**2 + midpoint**2) ** 1.5
    interior = (node.power_W > 1e-6) & (node.power_W < 100 - 1e-6)
    levels = node.power_W[interior] + noise_over_gain[interior]
    assert interior.sum() > 50
    assert np.ptp(levels) < 1e-9 * levels.mean()
    off = node.power_W <= 1e-12
    assert np.all(noise_over_gain[off] >= levels.mean() * (1 - 1e-9))


def test_rates_are_at_the_link_capacity_rechecked_independently(paper):
    """Recompute the Shannon rate from positions integrated here, not by the solver."""
    node = paper.node("U1")
    dt = np.diff(paper.time_s)
    positions = -1200 * 65 / 3.6 / 2 + np.concatenate(([0], np.cumsum(node.speed_mps[1:] * dt)))
    midpoint = 0.5 * (positions[1:] + positions[:-1])
    gain = (1000.0**2 + midpoint**2) ** -1.5
    capacity = 1e5 * np.log2(1 + gain * node.power_W / 1e-10)
    assert np.max(np.abs(node.rate_bps - capacity)) < 1e-6 * capacity.max()
    assert paper.check["face_violation_rel"] < 1e-9


def test_energies_are_recomputed_from_the_trajectory(paper):
    node = paper.node("U1")
    dt = np.diff(paper.time_s)
    v = node.speed_mps[1:]
    drag_J = np.sum((9.26e-4 * v**3 + 2250 / v) * dt)
    kinetic_J = 0.5 * 3 * (node.speed_mps[-1] ** 2 - (65 / 3.6) ** 2)
    assert node.propulsion_J == pytest.approx(drag_J + kinetic_J, rel=1e-12)
    assert np.sum(node.thrust_N * v * dt) == pytest.approx(node.propulsion_J, rel=1e-9)
    assert node.transmit_J == pytest.approx(np.sum(node.power_W * dt), rel=1e-12)


def test_a_problem_solved_twice_gives_the_same_answer(paper):
    again = solve(PAPER_SINGLE)
    assert again.total_J == pytest.approx(paper.total_J, rel=1e-9)
    assert dataclasses.asdict(again.stats)["intervals"] == 400


@pytest.mark.parametrize("data", ["75 MB", "0"])
def test_a_thrust_bound_that_forbids_the_path_is_infeasible(runner, tmp_path, data):
    from aerocomm_cli.cli import app

    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--output", str(tmp_path), "--set",
                                 "nodes.U1.thrust={min: -5 N, max: 5 N}", "--set", "solver.intervals=50",
                                 "--set", f"nodes.U1.data={data}"])
    assert result.exit_code == 2, result.output
    assert "no feasible trajectory" in result.stderr or "at most" in result.stderr


def test_no_drag_with_thrust_bounds_solves_cleanly():
    solution = solve(PAPER_SINGLE, "nodes.U1.drag={parasitic: 0, induced: 0}", "nodes.U1.thrust={min: -5 N, max: 5 N}",
                     "solver.intervals=100")
    assert solution.status == "optimal" and not solution.failures


def test_no_drag_is_not_given_to_the_dual_method():
    solution = solve(PAPER_SINGLE, "nodes.U1.drag={parasitic: 0, induced: 0}")
    assert solution.method == "ferry"  # the general position-domain methods have no trouble with it
    assert solution.total_J / 1e3 == pytest.approx(96.93, rel=1e-3)
    ipopt = solve(PAPER_SINGLE, "nodes.U1.drag={parasitic: 0, induced: 0}", "solver.method=position")
    assert ipopt.total_J == pytest.approx(solution.total_J, rel=1e-6)
