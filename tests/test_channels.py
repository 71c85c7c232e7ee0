"""The air-to-ground channels: Al-Hourani's probabilistic line of sight and block Rician fading.

Every expected number here is computed independently of the package: written out by hand from the
formulas of Al-Hourani, Kandeepan and Lardner, "Optimal LAP altitude for maximum coverage", IEEE
Wireless Communications Letters 3(6), 2014 (the environments' a, b, eta_LoS, eta_NLoS of its Table I
at 2 GHz), from a Monte Carlo of the Rician power, or from a water-filling written here.
"""

from __future__ import annotations

import math

import casadi
import numpy as np
import pytest

import aerocomm_cli as ac
from aerocomm_cli.analysis.simulation.truth import draw
from aerocomm_cli.core import channel
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from conftest import PAPER_FIXED, SCENARIOS

URBAN = SCENARIOS / "urban_single_node.yaml"
RICIAN_MAC = SCENARIOS / "rician_mac.yaml"
C_MPS = 299_792_458.0
URBAN_CHANNEL = ("radio.channel={model: probabilistic-los, environment: urban, carrier_frequency: 2 GHz}",
                 "radio.path_loss_exponent=null")


def _problem(path, *overrides):
    return build_problem(load_scenario(path, list(overrides))[0])


# --------------------------------------------------------------------------- the formulas


# (environment, d [m], theta [deg], P_LoS, mean path loss [dB]), by hand: with a, b, eta_LoS, eta_NLoS
# of the paper's Table I and f = 2 GHz,
#   P_LoS = 1 / (1 + a exp(-b (theta - a)))                       (theta in degrees)
#   PL    = 20 log10(4 pi f d / c) + eta_LoS P_LoS + eta_NLoS (1 - P_LoS)
# Urban (a 9.61, b 0.16, 1 dB, 20 dB), d = 500 m, theta = 30 deg:
#   exp(-0.16 (30 - 9.61)) = exp(-3.2624) = 0.0382964;  P_LoS = 1 / (1 + 9.61 * 0.0382964) = 1 / 1.368028
#   = 0.730979;  4 pi 2e9 500 / 299792458 = 41916.90, 20 log10 of it = 92.4478 dB;  excess
#   1 * 0.730979 + 20 * 0.269021 = 6.1114 dB;  PL = 98.5592 dB, a gain of 10^(-9.85592) = 1.39342e-10.
HAND = [
    ("suburban", 500.0, 30.0, 0.999901, 92.5499),
    ("suburban", 1000.0, 10.0, 0.649412, 105.8957),
    ("urban", 500.0, 30.0, 0.730979, 98.5592),
    ("urban", 1000.0, 10.0, 0.099714, 116.5738),
    ("urban", 2000.0, 60.0, 0.996980, 105.5464),
    ("dense-urban", 500.0, 30.0, 0.372770, 107.4705),
    ("dense-urban", 1000.0, 10.0, 0.061783, 120.1462),
    ("highrise-urban", 500.0, 30.0, 0.043826, 125.0585),
    ("highrise-urban", 2000.0, 60.0, 0.335655, 127.8487),
    ("highrise-urban", 300.0, 90.0, 0.847778, 95.1362),
]


@pytest.mark.parametrize(("environment", "distance_m", "elevation_deg", "probability", "loss_dB"), HAND,
                         ids=[f"{e}-{d:g}m-{t:g}deg" for e, d, t, _, _ in HAND])
def test_los_probability_and_mean_path_loss_of_every_environment_are_the_papers(environment, distance_m,
                                                                                 elevation_deg, probability, loss_dB):
    a, b, los_dB, nlos_dB = channel.ENVIRONMENTS[environment]
    assert channel.los_probability(elevation_deg, a, b) == pytest.approx(probability, abs=1e-6)
    gain = channel.probabilistic_los_gain(distance_m**2, elevation_deg, 1.0, 2e9, a, b, los_dB, nlos_dB)
    assert -10 * math.log10(gain) == pytest.approx(loss_dB, abs=1e-4)
    assert gain == pytest.approx(10 ** (-loss_dB / 10), rel=2.5e-5)  # the dB to the 4th decimal


def test_the_environments_are_the_papers_table():
    assert channel.ENVIRONMENTS == {"suburban": (4.88, 0.43, 0.1, 21.0), "urban": (9.61, 0.16, 1.0, 20.0),
                                    "dense-urban": (12.08, 0.11, 1.6, 23.0), "highrise-urban": (27.23, 0.08, 2.3, 34.0)}


@pytest.mark.parametrize("environment", list(channel.ENVIRONMENTS))
def test_the_s_curve_is_in_degrees_a_line_of_sight_even_odds_at_a_plus_ln_a_over_b(environment):
    """P_LoS = 1/2 where a exp(-b (theta - a)) = 1: theta = a + ln(a) / b degrees (23.75 deg in a city);
    in radians the same numbers would put it beyond 90 degrees."""
    a, b, _, _ = channel.ENVIRONMENTS[environment]
    assert channel.los_probability(a + math.log(a) / b, a, b) == pytest.approx(0.5, abs=1e-12)


def test_a_line_of_sight_costs_its_excess_loss_in_decibels_over_ten():
    """With P_LoS = 1 (straight up, suburban) the gain is Friis' times 10^(-0.1 / 10), not / 20."""
    a, b, los_dB, nlos_dB = channel.ENVIRONMENTS["suburban"]
    friis = (C_MPS / (4 * math.pi * 2e9 * 1000.0)) ** 2
    gain = channel.probabilistic_los_gain(1000.0**2, 90.0, 1.0, 2e9, a, b, los_dB, nlos_dB)
    assert gain == pytest.approx(friis * 10 ** (-0.1 / 10), rel=1e-9)
    assert channel.probabilistic_los_gain(1000.0**2, 90.0, 4.0, 2e9, a, b, los_dB, nlos_dB) == pytest.approx(4 * gain)


@pytest.mark.parametrize(("source", "receiver", "expected_deg"), [
    ((0.0, 0.0, 1000.0), (0.0, 0.0, 0.0), 90.0),
    ((1000.0, 0.0, 1000.0), (0.0, 0.0, 0.0), 45.0),
    ((0.0, 0.0, 0.0), (600.0, 800.0, 1000.0), 45.0),   # horizontal 1000 m, either end up
    ((5000.0, 0.0, 100.0), (0.0, 0.0, 100.0), 0.0),
    ((math.sqrt(3) * 100, 0.0, 110.0), (0.0, 0.0, 10.0), 30.0),
])
def test_the_elevation_angle_is_that_of_the_line_between_the_ends_in_degrees(source, receiver, expected_deg):
    assert channel.elevation_angle_deg(source, receiver) == pytest.approx(expected_deg, abs=1e-9)
    assert channel.elevation_angle_deg(receiver, source) == pytest.approx(expected_deg, abs=1e-9)


def test_numpy_and_casadi_give_the_same_gains_and_finite_derivatives_overhead():
    problem = _problem(URBAN)
    length_m = problem.nodes[0].path_length_m
    along_m = np.array([0.0, 1234.5, length_m / 2, 0.7 * length_m, length_m])  # length / 2: over the AP
    numeric = problem.link_gain("U1", "AP", along_m)
    distance = casadi.MX.sym("s")
    gain = problem.link_gain("U1", "AP", distance)
    evaluate = casadi.Function("gain", [distance], [gain, casadi.jacobian(gain, distance)])
    for at_m, expected in zip(along_m, numeric, strict=True):
        value, slope = (float(part) for part in evaluate(at_m))
        assert value == pytest.approx(expected, rel=1e-12)
        assert math.isfinite(slope)
    assert float(evaluate(length_m / 2)[1]) == pytest.approx(0.0, abs=1e-20)  # symmetric about the AP


# --------------------------------------------------------------------------- Rician outage


def _rician_power(rician_k: float, count: int, seed: int = 7) -> np.ndarray:
    """Unit-mean Rician power |h|^2, h = sqrt(K / (K + 1)) + sqrt(1 / (K + 1)) w, w circular normal."""
    rng = np.random.default_rng(seed)
    scattered = rng.normal(0.0, math.sqrt(0.5 / (rician_k + 1)), (2, count))
    return (math.sqrt(rician_k / (rician_k + 1)) + scattered[0]) ** 2 + scattered[1] ** 2


def _rician_pdf(x: np.ndarray, rician_k: float) -> np.ndarray:
    """The density of the unit-mean Rician power: (K + 1) e^(-K - (K + 1) x) I0(2 sqrt(K (K + 1) x))."""
    return (rician_k + 1) * np.exp(-rician_k - (rician_k + 1) * x) * np.i0(2 * np.sqrt(rician_k * (rician_k + 1) * x))


@pytest.mark.parametrize("rician_k_dB", [None, 0.0, 3.0, 10.0, 20.0])
@pytest.mark.parametrize("outage", [0.01, 0.1])
def test_the_outage_factor_is_the_quantile_of_a_million_rician_draws(rician_k_dB, outage):
    rician_k = 0.0 if rician_k_dB is None else 10 ** (rician_k_dB / 10)
    factor = channel.rician_outage_factor(rician_k, outage)
    draws = _rician_power(rician_k, 10**6)
    assert np.mean(draws) == pytest.approx(1.0, abs=5e-3)
    standard_error = math.sqrt(outage * (1 - outage) / draws.size)
    assert np.mean(draws < factor) == pytest.approx(outage, abs=5 * standard_error)
    quantile_error = standard_error / float(_rician_pdf(np.array([factor]), rician_k)[0])
    assert np.quantile(draws, outage) == pytest.approx(factor, abs=5 * quantile_error)


@pytest.mark.parametrize("outage", [1e-4, 0.01, 0.1, 0.5, 0.9])
def test_without_a_line_of_sight_the_outage_factor_is_rayleighs_closed_form(outage):
    assert channel.rician_outage_factor(0.0, outage) == pytest.approx(-math.log(1 - outage), rel=1e-14)
    assert channel.rician_outage_factor(1e-9, outage) == pytest.approx(-math.log(1 - outage), rel=1e-6)


def test_the_outage_factor_of_the_rician_mac_is_minus_6_18_db():
    problem = _problem(RICIAN_MAC)
    assert problem.channel.outage_factor == pytest.approx(0.2408, abs=1e-4)
    assert 10 * math.log10(problem.channel.outage_factor) == pytest.approx(-6.18, abs=0.005)


def test_a_bare_rician_k_is_decibels_as_every_level_in_a_scenario():
    from aerocomm_cli.scenario.bare_numbers import bare_number_notes

    bare = _problem(PAPER_FIXED, "radio.fading={rician_k: 10, outage: 0.01}").channel
    assert bare == _problem(PAPER_FIXED, "radio.fading={rician_k: 10 dB, outage: 0.01}").channel
    assert bare.rician_k == pytest.approx(10.0, rel=1e-15)
    assert bare_number_notes(["radio.fading.rician_k=10"]) == ["note: radio.fading.rician_k=10 read as 10 dB"]


@pytest.mark.parametrize("outage", [0.0, 1.0, -0.1])
def test_the_outage_factor_refuses_a_probability_outside_zero_one(outage):
    with pytest.raises(ValueError, match="outage probability in"):
        channel.rician_outage_factor(10.0, outage)


# --------------------------------------------------------------------------- solves against water-filling


def _waterfill_J(gains: np.ndarray, duration_s: float, data_bits: float, noise_W: float, band_Hz: float,
                 max_power_W: float) -> float:
    """The least transmit energy that sends ``data_bits`` over intervals of these gains: powers
    clip(level - noise / gain, 0, max), the level found by bisection (written here, not the package's)."""
    def bits(level):
        power = np.clip(level - noise_W / gains, 0.0, max_power_W)
        return duration_s * band_Hz * np.sum(np.log2(1 + gains * power / noise_W)), power

    low, high = 0.0, 1.0
    while bits(high)[0] < data_bits:
        high *= 2
    for _ in range(200):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if bits(middle)[0] < data_bits else (low, middle)
    return float(np.sum(bits(high)[1]) * duration_s)


def _fixed_speed_expectation(gain_of_x, data_MB: float, noise_W: float, intervals: int = 4000) -> tuple[float, float]:
    """Transmit and total energy [J] of the paper's node at a fixed 65 km/h on its 21.67 km path at 1000 m over
    the AP, with the gains ``gain_of_x(x)`` at the middles of ``intervals`` equal intervals."""
    speed = 65 / 3.6
    half = 0.5 * 1200 * speed
    x = -half + 2 * half * (np.arange(intervals) + 0.5) / intervals
    transmit = _waterfill_J(gain_of_x(x), 1200 / intervals, data_MB * 8e6, noise_W, 1e5, 100.0)
    drag_W = speed * (9.26e-4 * speed**2 + 2250 / speed**2)
    return transmit, transmit + 1200 * drag_W


def test_the_urban_node_at_a_fixed_speed_spends_what_water_filling_on_the_papers_formula_spends():
    def urban(x):  # Al-Hourani's mean loss, urban, 2 GHz, 1000 m above the AP, written out again
        d = np.sqrt(x**2 + 1000.0**2)
        theta = np.degrees(np.arctan2(1000.0, np.abs(x)))
        p = 1 / (1 + 9.61 * np.exp(-0.16 * (theta - 9.61)))
        loss_dB = 20 * np.log10(4 * np.pi * 2e9 * d / C_MPS) + 1.0 * p + 20.0 * (1 - p)
        return 10 ** (-loss_dB / 10)

    transmit, total = _fixed_speed_expectation(urban, 50.0, 1e-12)
    solution = ac.solve(ac.load(URBAN, ["nodes.U1.speed=65 km/h", "nodes.U1.data=50 MB"]))
    assert solution.status == "optimal"
    assert solution.transmit_J == pytest.approx(transmit, rel=5e-3)
    assert solution.total_J == pytest.approx(total, rel=5e-3)


def test_fading_plans_the_free_space_node_on_the_outage_quantile_of_its_gain():
    # the 1 % quantile of the unit-mean Rician power at K = 10, by integrating its density (not scipy)
    grid = np.linspace(0.0, 1.0, 200_001)
    density = _rician_pdf(grid, 10.0)
    cdf = np.concatenate(([0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(grid))))
    factor = float(np.interp(0.01, cdf, grid))
    assert factor == pytest.approx(0.2408, abs=1e-4)
    transmit, total = _fixed_speed_expectation(lambda x: factor * (x**2 + 1000.0**2) ** -1.5, 30.0, 1e-10)
    solution = ac.solve(ac.load(PAPER_FIXED, ["radio.fading={rician_k: 10 dB, outage: 0.01}", "nodes.U1.data=30 MB"]))
    assert solution.status == "optimal"
    assert solution.transmit_J == pytest.approx(transmit, rel=5e-3)
    assert solution.total_J == pytest.approx(total, rel=5e-3)


@pytest.mark.parametrize("path", [PAPER_FIXED, SCENARIOS / "relay_chain.yaml"], ids=lambda p: p.stem)
def test_free_space_given_explicitly_is_the_default_to_the_last_bit(path):
    plain, explicit = _problem(path, "solver.intervals=50"), _problem(path, "solver.intervals=50",
                                                                     "radio.channel={model: free-space}")
    assert plain.channel == explicit.channel
    assert np.array_equal(midpoint_gains(plain, plain.links), midpoint_gains(explicit, explicit.links))


def test_free_space_given_explicitly_solves_to_the_same_numbers():
    plain = ac.solve(ac.load(PAPER_FIXED, ["solver.intervals=200"]))
    explicit = ac.solve(ac.load(PAPER_FIXED, ["solver.intervals=200", "radio.channel={model: free-space}"]))
    assert explicit.total_J == plain.total_J
    assert np.array_equal(explicit.links[0].power_W, plain.links[0].power_W)


def test_the_four_numbers_in_place_of_an_environment_are_the_same_channel():
    named = _problem(URBAN)
    numbers = _problem(URBAN, "radio.channel={model: probabilistic-los, a: 9.61, b: 0.16, los_loss: 1 dB, "
                              "nlos_loss: 20 dB, carrier_frequency: 2000 MHz}")
    assert numbers.channel.environment is None
    along_m = np.linspace(0.0, named.nodes[0].path_length_m, 7)
    assert np.array_equal(named.link_gain("U1", "AP", along_m), numbers.link_gain("U1", "AP", along_m))


def test_a_result_read_back_keeps_its_channel(tmp_path):
    solution = ac.solve(ac.load(RICIAN_MAC, ["solver.intervals=400"]))
    folder = solution.save(tmp_path / "out", plots=False)
    again = ac.read(folder / "solution.h5")
    assert again._problem().channel == solution._problem().channel
    assert again.verify().passed


def test_the_normalized_scenario_keeps_the_channel():
    from aerocomm_cli.scenario import scenario_from_dict

    scenario = ac.load(URBAN)
    from aerocomm_cli.api import normalized as normalized_of

    normalized = normalized_of(scenario)
    assert normalized["radio"]["channel"] == {"model": "probabilistic-los", "environment": "urban",
                                              "carrier_frequency": 2e9}
    assert "path_loss_exponent" not in normalized["radio"]
    assert build_problem(scenario_from_dict(normalized)).channel == build_problem(scenario).channel


# --------------------------------------------------------------------------- figures


def test_the_channel_figure_is_drawn_for_the_new_channels_only_and_names_the_model():
    from aerocomm_cli.figures.plots import figure_makers

    urban = ac.solve(ac.load(URBAN, ["solver.intervals=100"]))
    assert urban._problem().channel.label() == "probabilistic LoS, urban, 2 GHz"
    assert _problem(RICIAN_MAC).channel.label() == "free space, alpha 1.5; Rician K 10 dB, 1% outage"
    assert "channel" in figure_makers(urban, urban._problem())
    figure = urban.plot("channel")
    assert figure._suptitle.get_text() == "urban-single-node: channel (probabilistic LoS, urban, 2 GHz)"
    plain = ac.solve(ac.load(PAPER_FIXED, ["solver.intervals=100"]))
    assert "channel" not in figure_makers(plain, plain._problem())
    assert "channel" in figure_makers(plain, plain._problem(), families=("channel",))


# --------------------------------------------------------------------------- simulate's truth


def _simulated(path, *overrides):
    scenario = ac.load(path, ["simulation={replan_every: 60 s}", *overrides])
    return build_problem(scenario), scenario.simulation


def test_the_drawn_line_of_sight_is_there_with_the_probability_p_los():
    """Over 1000 runs, the fraction of worlds with a line of sight at a point is P_LoS there (4 sigma); the
    state is a step of the excess loss from its mean: up (eta_LoS) or down (eta_NLoS)."""
    problem, simulation = _simulated(URBAN)
    node = problem.nodes[0]
    half_m = node.path_length_m / 2
    # points at 35, 23.75 (P = 1/2) and 15 degrees of elevation, before and after the AP: P 0.9, 0.5, 0.2
    angles = np.array([35.0, 23.75, 15.0])
    offsets_m = 1000.0 / np.tan(np.radians(angles))
    along_m = np.concatenate((half_m - offsets_m, half_m + offsets_m))
    probability = np.tile(1 / (1 + 9.61 * np.exp(-0.16 * (angles - 9.61))), 2)
    runs = 1000
    seen = np.zeros(along_m.size)
    model = problem.link_gain("U1", "AP", along_m)
    for run in range(runs):
        truth = draw(problem, simulation.truth, 11, run).true_problem(problem)
        ratio_dB = 10 * np.log10(truth.link_gain("U1", "AP", along_m) / model)
        assert np.all(np.abs(ratio_dB) > 0.5)  # a state, not the mean
        seen += ratio_dB > 0
    sigma = np.sqrt(probability * (1 - probability) / runs)
    assert np.all(np.abs(seen / runs - probability) < 4 * sigma), (seen / runs, probability)


def test_the_line_of_sight_is_correlated_over_its_distance():
    problem, simulation = _simulated(URBAN, "simulation.truth.los_correlation_distance=200 m")
    middle_m = problem.nodes[0].path_length_m / 2 - 1000.0 / math.tan(math.radians(23.75))
    near, far = np.array([middle_m, middle_m + 10.0]), np.array([middle_m, middle_m + 2000.0])
    same_near = same_far = 0
    runs = 300
    for run in range(runs):
        truth = draw(problem, simulation.truth, 3, run).true_problem(problem)
        states = [truth.link_gain("U1", "AP", at) > problem.link_gain("U1", "AP", at) for at in (near, far)]
        same_near += states[0][0] == states[0][1]
        same_far += states[1][0] == states[1][1]
    assert same_near / runs > 0.9
    assert same_far / runs < 0.8


def test_the_drawn_fading_has_unit_mean_and_falls_below_the_plan_one_interval_in_a_hundred():
    problem, simulation = _simulated(RICIAN_MAC)
    factor = problem.channel.outage_factor
    along_m = problem.nodes[0].cell_midpoints_m(problem.intervals)
    draws = []
    for run in range(25):
        truth = draw(problem, simulation.truth, 5, run).true_problem(problem)
        for source, receiver in problem.links:
            draws.append(truth.link_gain(source, receiver, along_m) / problem.link_gain(source, receiver, along_m)
                         * factor)
    draws = np.concatenate(draws)  # 25 runs x 2 links x 400 intervals of unit-mean Rician power
    assert draws.size == 20_000 and len(np.unique(draws)) == draws.size
    assert np.mean(draws) == pytest.approx(1.0, abs=4 * math.sqrt((2 * 10 + 1) / 11**2 / draws.size))
    assert np.mean(draws < factor) == pytest.approx(0.01, abs=4 * math.sqrt(0.01 * 0.99 / draws.size))


def test_without_the_new_models_a_seed_draws_the_worlds_it_drew_before_them():
    """Numbers of the worlds as drawn before the channels existed (commit 0433b9e, run 3 of each file)."""
    for name, links in (("closed_loop_single_node", 1), ("closed_loop_two_node_mac", 2)):
        scenario = ac.load(SCENARIOS / f"{name}.yaml")
        problem = build_problem(scenario)
        realization = draw(problem, scenario.simulation.truth, scenario.simulation.seed, 3,
                           scenario.simulation.measurement_noise)
        assert len(realization.true_maps) == links
        (_, first), *_ = realization.true_maps
        assert first.under is None
        assert first.offset_dB == -0.22031604369484736
        assert first.exponent_offset == 0.004865827853401624
        assert first.table_dB[:3].tolist() == [-4.802908869185743, -5.144570509174982, -3.8619096536734707]
        assert realization.measurement_noise_dB[("U1", "AP")][:2].tolist() == [-1.6126834371237448,
                                                                              2.126237022817483]
    assert realization.true_maps[1][1].offset_dB == 1.0449526006935723


def test_the_new_channels_leave_the_other_draws_of_a_world_as_they_were():
    with_errors = ("simulation.truth={gain_error: {std: 2 dB}, shadowing: {std: 4 dB}, "
                   "speed_error: {std: 0.5 m/s}}")
    plain, simulation = _simulated(SCENARIOS / "paper_single_node.yaml", with_errors)
    urban, _ = _simulated(SCENARIOS / "paper_single_node.yaml", with_errors, *URBAN_CHANNEL,
                          "radio.fading={rician_k: 10 dB, outage: 0.01}")
    before, after = draw(plain, simulation.truth, 2, 0), draw(urban, simulation.truth, 2, 0)
    (_, old), (_, new) = before.true_maps[0], after.true_maps[0]
    assert new.offset_dB == old.offset_dB and np.array_equal(new.table_dB, old.table_dB)
    assert np.array_equal(before.speed_error_mps["U1"], after.speed_error_mps["U1"])
    assert old.under is None and new.under is not None and new.under.under is not None  # fading over the LoS
