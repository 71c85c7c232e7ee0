"""Closed loop: the three policies on one world, the principle of optimality, gain maps.

Small grids and few runs keep this fast; the shipped scenarios' 100 runs are measured in ``make bench``.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.cli import app
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.analysis.simulation import SHORT_FRACTION, simulate
from aerocomm_cli.analysis.simulation.plans import exact_capacity
from aerocomm_cli.analysis.simulation.world import POLICIES
from conftest import result_folder

CHANNEL_ERRORS = ("simulation.truth={gain_error: {std: 2 dB}, path_loss_exponent_error: {std: 0.03}, "
                  "shadowing: {std: 4 dB, correlation_distance: 500 m}}")
ALL_ERRORS = ("simulation.truth={gain_error: {std: 2 dB}, path_loss_exponent_error: {std: 0.03}, "
              "shadowing: {std: 4 dB, correlation_distance: 500 m}, "
              "speed_error: {std: 0.5 m/s, correlation_time: 30 s}}")
NO_ERRORS = ("simulation.truth={}", "simulation.measurement_noise=0 dB")
"""A world equal to the model, measured exactly."""


def _load(name: str, *settings: str):
    return ac.load(f"scenarios/{name}.yaml", list(settings))


@pytest.mark.parametrize("name, intervals", [("closed_loop_single_node", 100), ("closed_loop_two_node_mac", 120),
                                             ("paper_single_node_fixed_speed", 80), ("relay_chain", 40),
                                             ("ground_sensors_ferry", 60), ("quadrotor_sensor_hover", 40)])
def test_a_world_equal_to_the_model_flies_every_policy_alike(name, intervals):
    settings = [f"solver.intervals={intervals}", "solver.tolerance=0.05", *NO_ERRORS, "simulation.runs=2"]
    if not name.startswith("closed_loop"):  # a scenario without a simulation section
        settings = ["simulation={replan_every: 120 s}", *settings]
    result = simulate(_load(name, *settings))
    nominal_J = result.nominal.total_J
    for run in result.runs:
        for policy in POLICIES:
            flight = run.flights[policy]
            assert flight.total_J == pytest.approx(nominal_J, rel=1e-6), policy
            assert flight.delivered_bits == pytest.approx(flight.data_bits, rel=1e-7), policy  # the plans: 1e-8
            assert flight.infeasible_replans == 0
        # a replan at each step boundary k that passes a multiple of replan_every (the first: k = 1), but
        # the last step of a network whose capacity is an NLP (the quadrotor's last cell is its hover at the AP)
        marks = np.floor(run.flights["closed-loop"].time_s[:-1] / result.simulation.replan_every * (1 + 1e-12))
        last = None if exact_capacity(result.problem) else -1
        assert run.flights["closed-loop"].replans == np.count_nonzero(np.diff(marks)[:last]) > 5


def test_replanning_at_every_boundary_of_a_nominal_world_flies_the_plan():
    """The principle of optimality: the rest of an optimal plan is the optimal plan of the rest."""
    scenario = _load("closed_loop_single_node", "solver.intervals=60", *NO_ERRORS, "simulation.runs=1",
                     "simulation.replan_every=0.001 s")
    result = simulate(scenario)
    nominal, flight = result.nominal, result.runs[0].flights["closed-loop"]
    assert flight.replans == 59
    np.testing.assert_allclose(flight.time_s, nominal.time_s, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(flight.speed_mps["U1"], nominal.nodes[0].speed_mps, rtol=1e-7)
    np.testing.assert_allclose(flight.power_W["U1->AP"], nominal.links[0].power_W, rtol=1e-6, atol=1e-9)


def test_the_mac_replanned_at_every_boundary_flies_the_plan():
    scenario = _load("closed_loop_two_node_mac", "solver.intervals=120", "solver.tolerance=0.01", *NO_ERRORS, "simulation.runs=1",
                     "simulation.replan_every=10 s")
    result = simulate(scenario)
    flight = result.runs[0].flights["closed-loop"]
    assert flight.replans == 119
    for link in result.nominal.links:
        np.testing.assert_allclose(flight.power_W[link.name], link.power_W, rtol=1e-5, atol=1e-6)


def _check_clairvoyant_bound_and_delivery(result):
    checked = 0
    for run in result.runs:
        closed, clairvoyant = run.flights["closed-loop"], run.flights["clairvoyant"]
        if closed.delivered_fraction >= SHORT_FRACTION and clairvoyant.delivered_fraction >= SHORT_FRACTION:
            assert clairvoyant.total_J <= closed.total_J * (1 + 1e-9), run.run
            checked += 1
        if clairvoyant.demand_over_capacity <= 0.95:
            assert closed.delivered_fraction >= SHORT_FRACTION, (run.run, clairvoyant.demand_over_capacity)
    return checked


def test_with_channel_errors_the_clairvoyant_bounds_the_closed_loop_and_slack_is_delivered():
    result = simulate(_load("closed_loop_single_node", "solver.intervals=60", CHANNEL_ERRORS,
                            "simulation.runs=8", "simulation.seed=3"))
    assert _check_clairvoyant_bound_and_delivery(result) >= 3
    slack = [run for run in result.runs if run.flights["clairvoyant"].demand_over_capacity <= 0.95]
    assert slack, "no run had slack: the test would check nothing"
    energies = {run.flights["closed-loop"].total_J for run in result.runs}
    assert len(energies) == len(result.runs)  # every run is a different world


def test_a_fixed_speed_node_flies_its_one_speed_whatever_its_speed_error():
    """A fixed speed is the whole envelope: the speed error cannot move the node off its trajectory."""
    result = simulate(_load("closed_loop_two_node_mac", "solver.intervals=60", "solver.tolerance=0.01", ALL_ERRORS,
                            "simulation.runs=2", "simulation.seed=2", "simulation.replan_every=60 s"))
    assert _check_clairvoyant_bound_and_delivery(result) >= 1
    for run in result.runs:
        for policy in POLICIES:
            for node in result.problem.nodes:
                flight = run.flights[policy]
                np.testing.assert_allclose(flight.speed_mps[node.id][1:], node.speed_min_mps, rtol=1e-12)
                assert flight.distance_m[node.id][-1] == pytest.approx(node.path_length_m, rel=1e-12)


def test_a_relaying_network_is_replanned_on_every_step_but_its_last():
    """Its capacity is an NLP, which needs two intervals: a rest of one step flies on with the plan in force."""
    scenario = _load("relay_chain", "simulation={replan_every: 1 s}", "solver.intervals=12", "solver.tolerance=0.05",
                     "simulation.truth={speed_error: {std: 1 m/s, correlation_time: 20 s}}", "simulation.runs=1",
                     "simulation.seed=11")
    flight = simulate(scenario).runs[0].flights["closed-loop"]
    assert flight.replans == 12 - 2 and flight.failed_replans == 0
    assert flight.delivered_fraction >= SHORT_FRACTION


def test_a_world_worse_than_any_plan_records_the_shortfall_and_never_raises():
    scenario = _load("closed_loop_single_node", "solver.intervals=60", "simulation.runs=1",
                     "simulation.truth={gain_error: {std: 0 dB}, shadowing: {std: 0.1 dB}}",
                     "radio.antenna_gain=1")
    worse = _load("closed_loop_single_node", "solver.intervals=60", "simulation.runs=2",
                  "simulation.truth={path_loss_exponent_error: {std: 0.2}}", "simulation.seed=5")
    for run in simulate(worse).runs:
        if run.flights["clairvoyant"].demand_over_capacity > 1:
            closed = run.flights["closed-loop"]
            assert closed.shortfall_bits > 0 and closed.infeasible_replans > 0
            break
    else:
        pytest.fail("no run of this seed was infeasible: pick another")
    assert simulate(scenario).runs  # a gentle world runs too


def test_the_same_seed_gives_the_same_runs_in_any_number_of_processes_and_on_dask():
    scenario = _load("closed_loop_single_node", "solver.intervals=50", "solver.tolerance=0.05", CHANNEL_ERRORS,
                     "simulation.runs=2")
    alone = simulate(scenario, jobs=1)
    for other in (simulate(scenario, jobs=2), simulate(scenario, jobs=2, executor="dask")):
        for first, second in zip(alone.runs, other.runs, strict=True):
            assert first.run == second.run
            for policy in POLICIES:
                assert first.flights[policy].total_J == second.flights[policy].total_J
                assert first.flights[policy].delivered_bits == second.flights[policy].delivered_bits
    other_seed = simulate(scenario, seed=99, jobs=1)
    assert other_seed.runs[0].flights["closed-loop"].total_J != alone.runs[0].flights["closed-loop"].total_J


def test_a_scenario_without_a_simulation_section_is_refused():
    with pytest.raises(ScenarioError, match="^simulation: the scenario has no simulation section"):
        simulate(ac.load("scenarios/paper_single_node.yaml"))


def test_the_simulation_section_is_validated_with_units():
    scenario = _load("closed_loop_single_node", "simulation.replan_every=0.5 min",
                     "simulation.truth.speed_error.std=3.6 km/h")
    assert scenario.simulation.replan_every == 30.0
    assert scenario.simulation.truth.speed_error.std == pytest.approx(1.0)
    for setting, key in (("simulation.replan_every=10 MB", "simulation.replan_every"),
                         ("simulation.truth.shadowing.std=-1 dB", "simulation.truth.shadowing.std"),
                         ("simulation.estimator=kalman", "simulation.estimator"),
                         ("simulation.truth.gain_eror={std: 1 dB}", "simulation.truth.gain_eror")):
        with pytest.raises(ScenarioError, match=f": {key.replace('.', '[.]')}: "):
            _load("closed_loop_single_node", setting)


def test_simulate_command_writes_its_files_and_prints_the_aggregates(tmp_path):
    out = tmp_path / "sim"
    result = CliRunner().invoke(app, ["simulate", "scenarios/closed_loop_single_node.yaml", "--runs", "2",
                                      "--set", "solver.intervals=60", "--json", "-o", str(out)])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["runs"] == 2 and summary["seed"] == 1 and summary["scenario"] == "closed-loop-single-node"
    assert set(summary["policies"]) == set(POLICIES)
    for policy in POLICIES:
        entry = summary["policies"][policy]
        assert set(entry["delivered_fraction"]) == {"min", "mean"}
        assert set(entry["energy_J"]) == {"mean", "p95"}
        assert set(entry["energy_above_clairvoyant_rel"]) == {"mean", "p95"}
        assert isinstance(entry["runs_short"], int)
    assert summary["policies"]["clairvoyant"]["energy_above_clairvoyant_rel"]["mean"] == 0.0
    assert set(summary["replan_latency_s"]) >= {"median", "p99", "max"}
    folder = result_folder(out, "closed-loop-single-node", "solver.intervals=60")
    assert json.loads((folder / "simulation.json").read_text()) == summary
    with h5py.File(folder / "simulation.h5") as handle:
        assert handle.attrs["format"] == "aerocomm-simulation"
        closed = handle["runs/000001/closed-loop"]
        assert closed["links/U1->AP/power"].attrs["units"] == "W"
        assert closed["nodes/U1/buffer"].attrs["units"] == "bit"
        assert len(closed["replan_latency"]) == closed.attrs["replans"] > 0
        assert closed.attrs["total_J"] == pytest.approx(closed.attrs["transmit_J"] + closed.attrs["propulsion_J"])
    for figure in ("simulation_fan.png", "simulation_energy.png", "simulation_delivered.png"):
        assert (folder / figure).stat().st_size > 10_000


def test_simulate_command_refuses_a_scenario_without_simulation_in_one_line(tmp_path):
    result = CliRunner().invoke(app, ["simulate", "scenarios/paper_single_node.yaml", "-o", str(tmp_path / "x")])
    assert result.exit_code == 1
    assert "simulation: the scenario has no simulation section" in result.output
    assert "Traceback" not in result.output and len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


# -- gain maps ---------------------------------------------------------------------------------


def _write_csv(path, header: str, rows) -> str:
    path.write_text(header + "\n" + "".join(",".join(repr(float(v)) if not isinstance(v, str) else v for v in row)
                                             + "\n" for row in rows))
    return str(path)


def test_a_map_equal_to_the_analytic_gain_gives_the_same_optimum(tmp_path):
    scenario = ac.load("scenarios/paper_single_node.yaml", ["solver.intervals=200"])
    problem = ac.api.build_problem(scenario)
    along = np.linspace(0.0, problem.nodes[0].path_length_m, 5001)
    gain_dB = 10 * np.log10(problem.link_gain("U1", "AP", along))
    csv = _write_csv(tmp_path / "map.csv", "distance [m],gain [dB]", zip(along, gain_dB, strict=True))
    mapped = ac.solve(ac.load("scenarios/paper_single_node.yaml", ["solver.intervals=200", f"radio.gain_map={csv}"]))
    assert mapped.total_J == pytest.approx(ac.solve(scenario).total_J, rel=1e-6)
    assert mapped.status == "optimal"


def test_a_uniform_three_decibel_correction_is_the_antenna_gain_doubled(tmp_path):
    doubling_dB = 10 * math.log10(2)
    csv = _write_csv(tmp_path / "plus3.csv", "link,distance [m],correction [dB]",
                     [("U1->AP", 0.0, doubling_dB), ("U2->AP", 0.0, doubling_dB),
                      ("U1->AP", 1e5, doubling_dB), ("U2->AP", 1e5, doubling_dB)])
    base = "scenarios/paper_two_node_mac.yaml"
    mapped = ac.solve(ac.load(base, ["solver.intervals=100", f"radio.gain_map={csv}"]))
    doubled = ac.solve(ac.load(base, ["solver.intervals=100", "radio.antenna_gain=2"]))
    assert mapped.total_J == pytest.approx(doubled.total_J, rel=1e-9)
    plain = ac.solve(ac.load(base, ["solver.intervals=100"]))
    assert mapped.total_J < plain.total_J * 0.9  # the map did change the channel


def test_an_xy_grid_map_in_hdf5_corrects_the_link_where_the_node_is(tmp_path):
    path = tmp_path / "grid.h5"
    with h5py.File(path, "w") as handle:
        handle["x_m"] = np.array([-2e4, 0.0, 2e4])
        handle["y_m"] = np.array([-1e3, 1e3])
        handle["correction_dB"] = np.full((2, 3), -3.0)
    problem = ac.api.build_problem(ac.load("scenarios/paper_single_node.yaml", [f"radio.gain_map={path}"]))
    plain = ac.api.build_problem(ac.load("scenarios/paper_single_node.yaml"))
    along = np.array([0.0, 5e3, 1e4])
    np.testing.assert_allclose(problem.link_gain("U1", "AP", along), plain.link_gain("U1", "AP", along)
                               * 10 ** -0.3, rtol=1e-12)


@pytest.mark.parametrize("content, message", [
    ("distance [m],loss\n0,1\n", "expected 'distance [m]'"),
    ("distance [m],gain [dB]\n0,x\n1,2\n", "column 'gain [dB]' must hold numbers"),
    ("distance [m],gain [dB]\n0,1\n", "at least two distinct distances"),
    ("link,distance [m],gain [dB]\nU9->AP,0,1\nU9->AP,1,1\n", "link 'U9->AP' of the gain map is not a link"),
    ("x [m],y [m],gain [dB]\n0,0,1\n1,0,1\n0,1,1\n", "full grid"),
])
def test_a_bad_gain_map_is_one_line_naming_the_key(tmp_path, content, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(ScenarioError) as error:
        ac.api.build_problem(ac.load("scenarios/paper_single_node.yaml", [f"radio.gain_map={path}"]))
    text = str(error.value)
    assert text.startswith("radio.gain_map:") and message.split("'")[0] in text and "\n" not in text


def test_a_relative_gain_map_is_found_beside_the_scenario(tmp_path):
    scenario_text = open("scenarios/paper_single_node.yaml").read().replace(
        "path_loss_exponent: 1.5}", "path_loss_exponent: 1.5, gain_map: maps/m.csv}")
    (tmp_path / "maps").mkdir()
    _write_csv(tmp_path / "maps" / "m.csv", "distance [m],correction [dB]", [(0.0, 0.0), (1.0, 0.0)])
    (tmp_path / "s.yaml").write_text(scenario_text)
    scenario = ac.load(tmp_path / "s.yaml")
    assert scenario.radio.gain_map == str((tmp_path / "maps" / "m.csv").resolve())
