"""The closed loop with a rotary node that may hover (speed.min 0): no longest time, the speed error errs
its flight and not its hover, and the world pays the plans' hull (docs/simulation.md, Rotary nodes).

Small grids and few runs keep each test within seconds.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from aerocomm_cli.analysis.simulation import SHORT_FRACTION, simulate
from aerocomm_cli.analysis.simulation.envelope import cell_speed_range_mps, cells_time_range_s, flown_speed_mps
from aerocomm_cli.analysis.simulation.plans import make_up_plan
from aerocomm_cli.analysis.simulation.world import POLICIES, _hovering_with_error
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.model.solution import propulsion_J
from aerocomm_cli.scenario import scenario_from_dict
from test_flight_envelope import BOUND_TOLERANCE_REL, END_TOLERANCE_S, SPEED_TOLERANCE_REL
from test_rotary import brute_force_least_power_W, rotary_scenario

ERRORS = {"gain_error": {"std": "2 dB"}, "speed_error": {"std": "0.5 m/s", "correlation_time": "30 s"}}


def _rotary(truth: dict, runs: int, intervals: int = 200, **simulation) -> dict:
    """2 km in 15 min (2.2 m/s on average, below the 6.30 m/s knot: the plan hovers near the AP), 40 MB;
    a coarser grid than 200 intervals verifies to the tests' 5% tolerance."""
    raw = rotary_scenario(2000.0, data="40 MB")
    raw["solver"] = {"intervals": intervals} if intervals >= 200 else {"intervals": intervals, "tolerance": 0.05}
    raw["simulation"] = {"runs": runs, "replan_every": "60 s", "seed": 1, "truth": truth, **simulation}
    return raw


# -- the envelope and the world's speeds, as pure functions ------------------------------------------


def test_a_node_that_may_hover_has_no_longest_time_and_can_always_wait():
    assert cells_time_range_s(10.0, 5, 0.0, 30.0) == (5 * 10.0 / 30.0, np.inf)
    assert cells_time_range_s(10.0, 5, 0.0, 30.0, 2.0)[1] == np.inf
    # with all the time in the world the next cell may be flown as fast as the envelope allows, and
    # as slowly as leaves the other cells their shortest time (never 0: the cell ends)
    low, high = cell_speed_range_mps(10.0, 5, 600.0, 0.0, 30.0)
    assert high == 30.0 and low == pytest.approx(10.0 / (600.0 - 4 * 10.0 / 30.0), rel=1e-12) and low > 0


def test_any_speed_in_the_cell_range_of_a_hovering_node_ends_the_path_at_t():
    generator = np.random.default_rng(6)
    cell_m, cells = 10.0, 40
    for _ in range(50):
        horizon_s = generator.uniform(cells * cell_m / 30.0, 3000.0)
        now_s = 0.0
        for left in range(cells, 0, -1):
            low, high = cell_speed_range_mps(cell_m, left, horizon_s - now_s, 0.0, 30.0)
            assert 0 < low <= high <= 30.0 * (1 + 1e-12)
            now_s += cell_m / flown_speed_mps(generator.uniform(0.0, 10.0), generator.normal(0.0, 2.0), low, high)
        assert now_s == pytest.approx(horizon_s, abs=1e-9)


def test_a_hovering_node_holds_its_position_and_the_speed_error_errs_its_flight_at_the_knot():
    (node,) = build_problem(scenario_from_dict(_rotary({}, 1))).nodes
    knot, cell_m, error = node.hover_knot_mps, 10.0, -0.5
    mean = 0.2 * knot
    hover_share = float(node.hover_share(mean))
    # a step of time: the hover stays put, the rest flies the knot plus the error
    assert _hovering_with_error(node, mean, error, in_cells=False) == (pytest.approx((1 - hover_share) * (knot + error),
                                                                                     rel=1e-12), 0.0)
    assert _hovering_with_error(node, 0.0, error, in_cells=False) == (0.0, 0.0)
    # a cell of path: its planned hover, then the cell at the knot plus the error
    flown, rest = _hovering_with_error(node, mean, error, in_cells=True)
    planned_s = cell_m / mean
    assert rest == 0.0 and cell_m / flown == pytest.approx(hover_share * planned_s + cell_m / (knot + error), rel=1e-12)
    # above the knot, without an error, or a fixed-wing node: the error as it is
    assert _hovering_with_error(node, knot + 1.0, error, in_cells=True) == (knot + 1.0, error)
    assert _hovering_with_error(node, mean, 0.0, in_cells=True) == (mean, 0.0)
    assert _hovering_with_error(replace(node, rotor=None), mean, error, in_cells=True) == (mean, error)
    assert _hovering_with_error(node, mean, -2 * knot, in_cells=True) == (0.0, 0.0)  # the envelope lifts it


def test_a_hovering_node_flies_its_envelope_ends_at_t_and_the_closed_loop_delivers():
    result = simulate(scenario_from_dict(_rotary(ERRORS, 4)))
    assert result.nominal.method == "position"
    (node,) = result.problem.nodes
    assert node.speed_min_mps == 0 and node.hover_knot_mps is not None
    for run in result.runs:
        clairvoyant = run.flights["clairvoyant"]
        for policy in POLICIES:
            flight = run.flights[policy]
            flown = flight.speed_mps[node.id][1:]
            assert flight.time_s[-1] == pytest.approx(result.problem.horizon_s, abs=END_TOLERANCE_S), (run.run, policy)
            assert np.all(np.diff(flight.time_s) > 0), (run.run, policy)
            assert flight.distance_m[node.id][-1] == pytest.approx(node.path_length_m, rel=1e-9), (run.run, policy)
            assert flown.min() >= 0 and flown.max() <= node.speed_max_mps * (1 + SPEED_TOLERANCE_REL), (run.run, policy)
            # the plans' hull, with no kinetic term
            assert flight.propulsion_J == pytest.approx(propulsion_J(node, np.diff(flight.time_s), flight.speed_mps[
                node.id]), rel=1e-12)
            if flight.delivered_fraction >= SHORT_FRACTION and clairvoyant.delivered_fraction >= SHORT_FRACTION:
                assert clairvoyant.total_J <= flight.total_J * (1 + BOUND_TOLERANCE_REL), (run.run, policy)
        closed = run.flights["closed-loop"]
        assert closed.delivered_fraction >= SHORT_FRACTION and closed.failed_replans == 0, run.run
        assert closed.replans > 5
    # the loops pay for the errors: within 4% of the clairvoyant in every run (3.0 % measured: with its data
    # out early, the last replan period still flies the most-data plan, a dash after the hover)
    for run in result.runs:
        assert run.flights["closed-loop"].total_J <= run.flights["clairvoyant"].total_J * 1.04, run.run


def test_a_world_equal_to_the_model_flies_every_policy_of_a_hovering_node_alike():
    """The same energy; not quite the same cell times: below the knot the hull is linear, so the propulsion
    does not care where the hover is, and the replans move milliseconds of it that the channel barely tells apart."""
    result = simulate(scenario_from_dict(_rotary({}, 1, intervals=100, measurement_noise="0 dB")))
    nominal_J = result.nominal.total_J
    for run in result.runs:
        for policy in POLICIES:
            flight = run.flights[policy]
            assert flight.total_J == pytest.approx(nominal_J, rel=1e-6), policy
            assert flight.delivered_bits == pytest.approx(flight.data_bits, rel=1e-7), policy
            assert flight.infeasible_replans == 0
        assert run.flights["closed-loop"].replans > 5
