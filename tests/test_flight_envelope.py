"""The closed-loop world flies inside each node's envelope, ends every flight at the end of its path
at T, and so keeps the clairvoyant optimum a lower bound on every policy that delivers everything.

Small grids and few runs keep each test within seconds; ``tests/bench_simulation.py`` runs the
shipped scenarios' 100 runs.
"""

from __future__ import annotations

import numpy as np
import pytest

import aerocomm_cli as ac
from aerocomm_cli.analysis.simulation import SHORT_FRACTION, simulate
from aerocomm_cli.analysis.simulation.envelope import (cell_speed_range_mps, cells_time_range_s, flown_speed_mps,
                                              step_speed_range_mps, steps_distance_range_m)
from aerocomm_cli.analysis.simulation.truth import draw
from aerocomm_cli.analysis.simulation.world import POLICIES

SPEED = "speed_error: {std: 0.5 m/s, correlation_time: 30 s}"
CHANNEL = ("gain_error: {std: 2 dB}, path_loss_exponent_error: {std: 0.03}, "
           "shadowing: {std: 4 dB, correlation_distance: 500 m}")
ERROR_SOURCES = {"speed error alone": "{" + SPEED + "}", "channel error alone": "{" + CHANNEL + "}",
                 "both": "{" + CHANNEL + ", " + SPEED + "}"}

END_TOLERANCE_S = 1e-9
"""Every flight ends at T by construction; what is left is the rounding of summing K durations
(about K x 1e-16 x T, 1e-11 s here), far inside one step (3 s)."""
SPEED_TOLERANCE_REL = 1e-9
"""The last step's speed is the length left over the time left, computed: equal to a bound to rounding."""
BOUND_TOLERANCE_REL = 1e-6
"""The clairvoyant's plan is optimal to the solver's tolerance; the policies' flights are feasible points."""


def _simulate(name: str, truth: str, *settings: str):
    return simulate(ac.load(f"scenarios/{name}.yaml", [f"simulation.truth={truth}", *settings]))


def _check_envelope_and_end(result) -> None:
    horizon_s = result.problem.horizon_s
    for run in result.runs:
        for policy in POLICIES:
            flight = run.flights[policy]
            assert flight.time_s[-1] == pytest.approx(horizon_s, abs=END_TOLERANCE_S), (run.run, policy)
            assert np.all(np.diff(flight.time_s) > 0), (run.run, policy)
            for node in result.problem.nodes:
                if node.static:
                    continue
                flown = flight.speed_mps[node.id][1:]
                assert flown.min() >= node.speed_min_mps * (1 - SPEED_TOLERANCE_REL), (run.run, policy, node.id)
                assert flown.max() <= node.speed_max_mps * (1 + SPEED_TOLERANCE_REL), (run.run, policy, node.id)
                assert flight.distance_m[node.id][-1] == pytest.approx(node.path_length_m, rel=1e-9), (run.run, policy)


def _check_clairvoyant_bound(result) -> int:
    """Assert the bound in every run where a policy and the clairvoyant deliver everything; the number of
    (run, policy) pairs checked."""
    checked = 0
    for run in result.runs:
        clairvoyant = run.flights["clairvoyant"]
        if clairvoyant.delivered_fraction < SHORT_FRACTION:
            continue
        for policy in ("open-loop", "closed-loop"):
            flight = run.flights[policy]
            if flight.delivered_fraction >= SHORT_FRACTION:
                assert clairvoyant.total_J <= flight.total_J * (1 + BOUND_TOLERANCE_REL), (run.run, policy)
                checked += 1
    return checked


# -- the envelope, as pure functions ---------------------------------------------------------


def test_any_speed_in_the_cell_range_keeps_the_end_reachable_and_the_last_cell_arrives_at_t():
    generator = np.random.default_rng(4)
    cell_m, cells, v_min, v_max = 50.0, 40, 8.0, 28.0
    for final in (None, 12.0):
        for _ in range(50):
            earliest_s, latest_s = cells_time_range_s(cell_m, cells, v_min, v_max, final)
            horizon_s = generator.uniform(earliest_s, latest_s)
            now_s = 0.0
            for left in range(cells, 0, -1):
                low, high = cell_speed_range_mps(cell_m, left, horizon_s - now_s, v_min, v_max, final)
                assert v_min * (1 - 1e-12) <= low <= high <= v_max * (1 + 1e-12)
                speed = flown_speed_mps(generator.uniform(0.0, 40.0), generator.normal(0.0, 2.0), low, high)
                now_s += cell_m / speed
            assert now_s == pytest.approx(horizon_s, abs=1e-9)
            if final is not None:
                assert speed == pytest.approx(final, rel=1e-9)


def test_any_speed_in_the_step_range_keeps_the_end_reachable_and_the_last_step_arrives_at_t():
    generator = np.random.default_rng(5)
    step_s, steps, v_min, v_max = 3.0, 40, 8.0, 28.0
    for final in (None, 20.0):
        for _ in range(50):
            shortest_m, longest_m = steps_distance_range_m(step_s, steps, v_min, v_max, final)
            length_m = generator.uniform(shortest_m, longest_m)
            along_m = 0.0
            for left in range(steps, 0, -1):
                low, high = step_speed_range_mps(step_s, left, length_m - along_m, v_min, v_max, final)
                assert v_min * (1 - 1e-12) <= low <= high <= v_max * (1 + 1e-12)
                speed = flown_speed_mps(generator.uniform(0.0, 40.0), generator.normal(0.0, 2.0), low, high)
                along_m += speed * step_s
            assert along_m == pytest.approx(length_m, abs=1e-6)
            if final is not None:
                assert speed == pytest.approx(final, rel=1e-9)


def test_the_flown_speed_is_the_command_plus_the_error_inside_the_range():
    assert flown_speed_mps(20.0, 0.5, 8.0, 28.0) == 20.5
    assert flown_speed_mps(27.8, 0.5, 8.0, 28.0) == 28.0
    assert flown_speed_mps(8.2, -0.5, 8.0, 28.0) == 8.0


# -- the world -------------------------------------------------------------------------------


@pytest.mark.parametrize("source", list(ERROR_SOURCES))
def test_flights_stay_in_the_envelope_end_at_t_and_never_beat_the_clairvoyant(source):
    checked = 0
    for seed in (1, 7):
        result = _simulate("closed_loop_single_node", ERROR_SOURCES[source], "solver.intervals=60",
                           "nodes.U1.data=50 MB", "simulation.runs=2", f"simulation.seed={seed}",
                           "simulation.replan_every=60 s")
        _check_envelope_and_end(result)
        checked += _check_clairvoyant_bound(result)
    assert checked >= 5, "too few runs delivered everything: the bound was hardly checked"


def test_near_the_capacity_the_clairvoyant_still_bounds_every_run_that_delivers_everything():
    """At the shipped 75 MB most runs live near the capacity, where the plans sit on the speed bounds."""
    result = _simulate("closed_loop_single_node", ERROR_SOURCES["speed error alone"], "solver.intervals=60",
                       "simulation.runs=3", "simulation.seed=3", "simulation.replan_every=30 s")
    _check_envelope_and_end(result)
    assert _check_clairvoyant_bound(result) >= 3


def test_a_ferry_among_static_sensors_flies_its_envelope_and_ends_at_t():
    scenario = ac.load("scenarios/ground_sensors_ferry.yaml", [
        "simulation={replan_every: 300 s}", f"simulation.truth={ERROR_SOURCES['both']}", "solver.intervals=40",
        "solver.tolerance=0.05", "simulation.runs=1"])
    result = simulate(scenario)
    _check_envelope_and_end(result)
    _check_clairvoyant_bound(result)


def test_a_speed_error_that_would_make_the_plan_late_is_overridden_to_arrive_at_t():
    """A steady speed error (std 3 m/s): the plan's speeds plus it, clipped to the envelope alone, would end
    more than 5 s from T."""
    result = _simulate("closed_loop_single_node", "{speed_error: {std: 3 m/s, correlation_time: 100000 s}}",
                       "solver.intervals=60", "simulation.runs=2", "simulation.seed=2", "simulation.replan_every=60 s")
    _check_envelope_and_end(result)
    problem, node = result.problem, result.problem.nodes[0]
    cell_m = node.path_length_m / problem.intervals
    for run in result.runs:
        flight = run.flights["open-loop"]
        world = draw(problem, result.simulation.truth, result.simulation.seed, run.run)
        error_mps = np.array([world.speed_error(node.id, start_s) for start_s in flight.time_s[:-1]])
        in_envelope = np.clip(result.nominal.nodes[0].speed_mps[1:] + error_mps, node.speed_min_mps,
                              node.speed_max_mps)
        assert abs(float(np.sum(cell_m / in_envelope)) - problem.horizon_s) > 5.0, run.run


def test_free_speed_nodes_sharing_an_access_point_fly_their_envelope_in_time_and_end_at_t():
    """Two movers free to vary their speeds: the world is intervals of time, planned by transcription."""
    scenario = ac.load("scenarios/closed_loop_two_node_mac.yaml", [
        "node_defaults.speed={min: 30 km/h, max: 100 km/h}", "simulation.truth={gain_error: {std: 2 dB}, " + SPEED + "}",
        "solver.intervals=12", "solver.tolerance=0.05", "simulation.runs=1", "simulation.seed=3",
        "simulation.replan_every=600 s"])
    result = simulate(scenario)
    assert result.nominal.method == "transcription"
    _check_envelope_and_end(result)
    _check_clairvoyant_bound(result)
