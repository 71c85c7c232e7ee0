"""The measured-gain estimator measures each link's gain with noise of its own, and only on the steps
on which the link sent: exact with no noise, spread by ``measurement_noise``, silent links unmeasured.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.cli import app
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.analysis.simulation import simulate
from aerocomm_cli.analysis.simulation.estimator import GainEstimator, corrected_offset_dB
from aerocomm_cli.analysis.simulation.truth import draw
from conftest import one_error_line

CHANNEL = ("simulation.truth={gain_error: {std: 2 dB}, path_loss_exponent_error: {std: 0.03}, "
           "shadowing: {std: 4 dB, correlation_distance: 500 m}}")


def _closed_loop(*settings: str):
    """One run of the single node whose 20 MB leave it silent far from the access point."""
    result = simulate(ac.load("scenarios/closed_loop_single_node.yaml", [
        "solver.intervals=80", "nodes.U1.data=20 MB", CHANNEL, "simulation.runs=1", "simulation.seed=4",
        "simulation.replan_every=60 s", *settings]))
    return result, result.runs[0].flights["closed-loop"]


def _exact_offsets_dB(result, flight) -> np.ndarray:
    """The true gain over the model's [dB] on every step, where the flight was (the step's middle)."""
    problem = result.problem
    truth = draw(problem, result.simulation.truth, result.simulation.seed, 0).true_problem(problem)
    along = flight.distance_m["U1"]
    middle = 0.5 * (along[1:] + along[:-1])
    return 10 * np.log10(truth.link_gain("U1", "AP", middle) / problem.link_gain("U1", "AP", middle))


def test_with_no_measurement_noise_the_measurements_are_the_exact_gain_offsets():
    result, flight = _closed_loop("simulation.measurement_noise=0 dB")
    measured = flight.measured_offset_dB["U1->AP"]
    sent = flight.rate_bps["U1->AP"] > 0
    np.testing.assert_allclose(measured[sent], _exact_offsets_dB(result, flight)[sent], rtol=0, atol=1e-9)


def test_measurement_noise_spreads_the_measurements_by_its_standard_deviation():
    """Over the measured steps of a run, measured minus exact has mean 0 and the given std: within four
    standard errors of each (the mean's sigma / sqrt(n), the std's about sigma / sqrt(2 n))."""
    noise_dB = 2.0
    result, flight = _closed_loop(f"simulation.measurement_noise={noise_dB} dB", "solver.intervals=200")
    sent = flight.rate_bps["U1->AP"] > 0
    deviation = (flight.measured_offset_dB["U1->AP"] - _exact_offsets_dB(result, flight))[sent]
    count = deviation.size
    assert count >= 60
    assert abs(float(np.mean(deviation))) <= 4 * noise_dB / math.sqrt(count)
    assert float(np.std(deviation, ddof=1)) == pytest.approx(noise_dB, abs=4 * noise_dB / math.sqrt(2 * count))


def test_the_drawn_noise_has_the_stated_std_and_leaves_the_world_unchanged():
    scenario = ac.load("scenarios/closed_loop_single_node.yaml", ["solver.intervals=400", CHANNEL])
    problem = ac.api.build_problem(scenario)
    noisy = draw(problem, scenario.simulation.truth, 3, 0, measurement_noise_dB=1.5)
    exact = draw(problem, scenario.simulation.truth, 3, 0)
    values = np.concatenate([series for series in noisy.measurement_noise_dB.values()])
    assert values.size == 400
    assert float(np.std(values)) == pytest.approx(1.5, abs=4 * 1.5 / math.sqrt(2 * values.size))
    assert not exact.measurement_noise_dB and exact.measurement_noise(("U1", "AP"), 7) == 0.0
    along = np.linspace(0.0, problem.nodes[0].path_length_m, 11)
    np.testing.assert_array_equal(noisy.true_problem(problem).link_gain("U1", "AP", along),
                                  exact.true_problem(problem).link_gain("U1", "AP", along))


def test_a_link_that_sent_nothing_in_a_step_is_not_measured_in_it():
    _, flight = _closed_loop()
    measured, rate = flight.measured_offset_dB["U1->AP"], flight.rate_bps["U1->AP"]
    silent = rate == 0
    assert silent.sum() >= 5 and (~silent).sum() >= 5, "the node should both send and keep silent"
    assert np.all(np.isnan(measured[silent]))
    assert np.all(np.isfinite(measured[~silent]))


def test_the_estimator_keeps_a_link_s_estimate_while_it_is_not_measured():
    estimator = GainEstimator(margin_std=0.5)
    estimator.measure(("U1", "AP"), -2.0)
    estimator.measure(("U1", "AP"), -4.0)
    before = estimator.correction_dB(("U1", "AP"))
    assert before == pytest.approx(-3.0 - 0.5 * 1.0)
    estimator.measure(("U2", "AP"), 5.0)  # another link's measurement
    assert estimator.correction_dB(("U1", "AP")) == before
    assert estimator.correction_dB(("U3", "AP")) == 0.0  # never measured: the model
    assert corrected_offset_dB(0, 0.0, 0.0, 0.5) == 0.0


def test_the_open_loop_and_the_clairvoyant_measure_nothing():
    result, _ = _closed_loop()
    flights = result.runs[0].flights
    assert flights["open-loop"].measured_offset_dB == {} and flights["clairvoyant"].measured_offset_dB == {}


def test_the_measurement_noise_is_one_decibel_by_default_with_units():
    assert ac.load("scenarios/closed_loop_single_node.yaml").simulation.measurement_noise == 1.0
    scenario = ac.load("scenarios/closed_loop_single_node.yaml", ["simulation.measurement_noise=0.5 dB"])
    assert scenario.simulation.measurement_noise == 0.5


@pytest.mark.parametrize("value, message", [
    ("-1 dB", "expected a non-negative level in decibels"),
    ("inf", "expected a finite level in decibels"),
    ("nan", "expected a finite level in decibels"),
    ("25 dB", "expected a level in decibels of at most 20 dB"),
    ("3 m", "expected a level in decibels"),
    ("loud", "expected a level in decibels"),
])
def test_a_bad_measurement_noise_is_one_line_naming_the_key(value, message):
    with pytest.raises(ScenarioError) as error:
        ac.load("scenarios/closed_loop_single_node.yaml", [f"simulation.measurement_noise={value}"])
    text = str(error.value)
    assert "simulation.measurement_noise: " + message in text and "\n" not in text


def test_the_command_refuses_a_bad_measurement_noise_in_one_line(tmp_path):
    result = CliRunner().invoke(app, ["simulate", "scenarios/closed_loop_single_node.yaml",
                                      "--set", "simulation.measurement_noise=-2 dB", "-o", str(tmp_path / "x")])
    line = one_error_line(result)
    assert "simulation.measurement_noise: expected a non-negative level in decibels" in line
    assert not (tmp_path / "x").exists()
