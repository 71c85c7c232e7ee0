"""``ferry``: the position-domain model by an interior point built for its structure.

It solves exactly the model of ``position`` (CasADi + Ipopt), so both must find the same
optimal energy: on the shipped ferry, with the relay at a fixed speed, with its final speed
given, and on random ferries (two or three sensors anywhere with any loads, a relay buffer that
binds or not, one or two access points, a sensor that also reaches the AP, a static relay mast).
With the moving node alone it is the single-node problem, which ``dual`` (and at a fixed speed
``waterfill``) solves exactly. Its certificate is a duality gap from its own multipliers, and
its multipliers are the marginal prices of data and time, as ``position``'s are.
"""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest
import yaml

from aerocomm_cli.verification import verify
from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods import _ferry_interior_point, dual, ferry, position, waterfill
from aerocomm_cli.methods._ferry_interior_point import duality_gap, start
from aerocomm_cli.methods._ferry_model import Model
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario, scenario_from_dict
from aerocomm_cli.core.units import BITS_PER_MB
from conftest import PAPER_FIXED, PAPER_SINGLE, SCENARIOS, problem_of

FERRY = SCENARIOS / "ground_sensors_ferry.yaml"
AGREEMENT_REL = 1e-6
"""``ferry`` and ``position`` solve the same discrete model: their energies agree to this."""
GAP_REL = 1e-8
"""The duality gap ``ferry`` certifies, relative to the energy."""
PRICE_REL = 1e-4
"""``ferry``'s prices against ``position``'s (both from multipliers of the same model)."""
DERIVATIVE_REL = 1e-2
"""A price against a finite difference of two solves (as in test_compare)."""
FIXED_16 = ("nodes.R.speed.min=16 m/s", "nodes.R.speed.max=16 m/s")
"""The shipped ferry's relay at a fixed speed: its path in the horizon at 16 m/s."""


def certified_gap_rel(solution) -> float:
    """The relative duality gap that ``ferry`` reports in its return status."""
    found = re.search(r"duality gap (\S+) J \((\S+) of the energy\)", solution.stats.return_status)
    assert found, solution.stats.return_status
    return float(found.group(2))


def assert_agrees_with_position(problem, solution=None, reference=None):
    """``ferry``'s ``solution`` of ``problem`` against ``position``'s ``reference`` (each solved here if
    not given)."""
    solution = ferry.solve(problem) if solution is None else solution
    reference = position.solve(problem) if reference is None else reference
    assert solution.method == "ferry" and solution.certified_global
    assert solution.total_J == pytest.approx(reference.total_J, rel=AGREEMENT_REL)
    assert 0.0 <= certified_gap_rel(solution) <= GAP_REL
    assert verify.verify(problem, solution, tolerance=problem.tolerance).passed
    return solution, reference


@pytest.fixture(scope="module")
def shipped():
    """The shipped ferry, and its relay at a fixed 16 m/s, each solved once in this module:
    overrides -> (problem, ``ferry``'s solution, ``position``'s)."""
    solved = {}
    for overrides in ((), FIXED_16):
        problem = problem_of(FERRY, *overrides)
        solved[overrides] = problem, ferry.solve(problem), position.solve(problem)
    return solved


# --------------------------------------------------------------------------- the shipped ferry


@pytest.mark.parametrize("overrides", [
    (),
    FIXED_16,
    ("nodes.R.final_speed=20 m/s",),
    ("nodes.R.final_speed=initial",),
], ids=["shipped", "fixed-16-mps", "final-20-mps", "final-initial"])
def test_the_shipped_ferry_agrees_with_position(shipped, overrides):
    if overrides in shipped:
        problem, solution, reference = shipped[overrides]
    else:
        problem, solution, reference = problem_of(FERRY, *overrides), None, None
    solution, _ = assert_agrees_with_position(problem, solution, reference)
    relay = solution.node("R")
    if problem.node("R").final_speed_mps is not None:
        assert relay.speed_mps[-1] == pytest.approx(problem.node("R").final_speed_mps, rel=1e-12)
    if problem.node("R").fixed_speed:
        assert np.allclose(relay.speed_mps, 16.0, rtol=1e-12)


def test_the_ferry_buffer_binds_and_empties(shipped):
    _, solution, _ = shipped[()]
    held = solution.node("R").buffer_bits
    assert np.max(held) == pytest.approx(15 * BITS_PER_MB, rel=1e-6)  # full for a while: the 15 MB bind
    assert np.min(held) >= -1e-6 * 15 * BITS_PER_MB
    assert held[-1] == pytest.approx(0.0, abs=1e-6 * 15 * BITS_PER_MB)
    assert solution.node("S1").delivered_bits == 0.0  # the sensors reach only R
    assert solution.node("R").delivered_bits == pytest.approx(20 * BITS_PER_MB, rel=1e-8)


@pytest.mark.parametrize("intervals", [800, 1600])
def test_the_ferry_agrees_with_position_on_other_grids(intervals):
    assert_agrees_with_position(problem_of(FERRY, f"solver.intervals={intervals}"))


# --------------------------------------------------------------------------- prices


@pytest.mark.parametrize("overrides", [(), FIXED_16], ids=["free-speed", "fixed-16-mps"])
def test_the_ferry_prices_are_position_s(shipped, overrides):
    """Every node that sends (the sensors' data, the relay's buffer) and the horizon, same keys,
    units and signs. At a fixed speed ``position`` has no horizon price (Ipopt removes the fixed
    cell times, and with them the time row's multiplier): there only the data prices are
    compared, the horizon price is checked against its finite difference below."""
    problem, solution, reference_solution = shipped[overrides]
    prices, reference = solution.prices, reference_solution.prices
    assert prices.keys() == reference.keys() and prices["source"] == "multipliers"
    assert prices["data_J_per_MB"].keys() == reference["data_J_per_MB"].keys() == {"S1", "S2", "R"}
    for node_id, price in reference["data_J_per_MB"].items():
        assert price > 0
        assert prices["data_J_per_MB"][node_id] == pytest.approx(price, rel=PRICE_REL)
    if problem.node("R").fixed_speed:
        assert reference["horizon_J_per_s"] is None
    else:
        assert prices["horizon_J_per_s"] == pytest.approx(reference["horizon_J_per_s"], rel=PRICE_REL)
    assert prices["horizon_J_per_s"] > 0  # at most 27.78 m/s: more time lets the relay collect longer


def _ferry_energy_J(*overrides) -> float:
    return ferry.solve(problem_of(FERRY, *overrides)).total_J


@pytest.mark.parametrize("fixed", [False, True], ids=["free-speed", "fixed-16-mps"])
def test_the_ferry_prices_are_the_derivatives_of_the_energy(shipped, fixed):
    """``(E(D + dD) - E(D - dD)) / 2 dD`` for each sensor's 10 MB; the relay holds none, so its price
    is the one-sided ``(4 E(dD) - E(2 dD) - 3 E(0)) / 2 dD`` (the energy is curved there: a plain forward
    difference is 1% off). The horizon: ``(E(T + dT) - E(T - dT)) / 2 dT`` with the path fixed; at a
    fixed speed the speed (and v(0), which must lie in the speed range) follows ``L / T``."""
    speed = FIXED_16 if fixed else ()
    prices = shipped[speed][1].prices
    step_MB = 0.25
    for sensor in ("S1", "S2"):
        up = _ferry_energy_J(*speed, f"nodes.{sensor}.data={10 + step_MB} MB")
        down = _ferry_energy_J(*speed, f"nodes.{sensor}.data={10 - step_MB} MB")
        assert prices["data_J_per_MB"][sensor] == pytest.approx((up - down) / (2 * step_MB), rel=DERIVATIVE_REL)
    empty, one, two = (_ferry_energy_J(*speed, f"nodes.R.data={n * step_MB} MB") for n in range(3))
    assert prices["data_J_per_MB"]["R"] == pytest.approx((4 * one - two - 3 * empty) / (2 * step_MB),
                                                         rel=DERIVATIVE_REL)
    length_m = problem_of(FERRY).node("R").path_length_m
    step_s = 2.0

    def at(horizon_s: float) -> float:
        cruise = (f"nodes.R.speed.min={length_m / horizon_s!r} m/s", f"nodes.R.speed.max={length_m / horizon_s!r} m/s",
                  f"nodes.R.initial_speed={length_m / horizon_s!r} m/s") if fixed else ()
        return _ferry_energy_J(*cruise, f"horizon={horizon_s!r} s")

    derivative = (at(1200 + step_s) - at(1200 - step_s)) / (2 * step_s)
    assert prices["horizon_J_per_s"] == pytest.approx(derivative, rel=DERIVATIVE_REL)


@pytest.mark.parametrize("path", [PAPER_SINGLE, PAPER_FIXED, SCENARIOS / "two_access_points.yaml"])
def test_the_moving_node_alone_has_the_exact_methods_prices(path):
    """``dual`` (free speed) and ``waterfill`` (fixed speed: the horizon by the envelope theorem)
    price the single-node problem exactly."""
    problem = problem_of(path)
    exact = (waterfill if problem.nodes[0].fixed_speed else dual).solve(problem).prices
    prices = ferry.solve(problem).prices
    assert prices["data_J_per_MB"]["U1"] == pytest.approx(exact["data_J_per_MB"]["U1"], rel=PRICE_REL)
    assert prices["horizon_J_per_s"] == pytest.approx(exact["horizon_J_per_s"], rel=PRICE_REL)


# --------------------------------------------------------------------------- random ferries


def random_ferry(seed: int, intervals: int = 200) -> dict:
    """The shipped ferry's relay among sensors at random places with random loads. By the seed:
    2 or 3 sensors, a relay buffer from 4 MB (binds) to 1 GB, one or two access points, the first
    sensor also linked to the AP, a static relay mast Q between the last sensor and R."""
    rng = np.random.default_rng(seed)
    raw = yaml.safe_load(FERRY.read_text())
    relay = copy.deepcopy(next(node for node in raw["nodes"] if node["id"] == "R"))
    sensors = [{"id": f"S{j + 1}", "position": [f"{-rng.uniform(1, 19):.3f} km", f"{rng.uniform(-3, 3):.3f} km", "0 m"],
                "data": f"{rng.uniform(1, 12):.2f} MB"} for j in range(2 + seed % 2)]
    relay["buffer"] = f"{(4, 8, 15, 1000)[(seed // 2) % 4]} MB"
    aps = [{"id": "AP", "position": ["0 m", "0 m", "0 m"]}]
    if seed % 4 in (1, 2):
        aps.append({"id": "AP2", "position": [f"{-rng.uniform(5, 15):.2f} km", f"{rng.uniform(-3, 3):.2f} km", "0 m"]})
    links = [[sensor["id"], "R"] for sensor in sensors] + [["R", ap["id"]] for ap in aps]
    if seed % 3:
        links.append([sensors[0]["id"], "AP"])
    nodes = [*sensors, relay]
    if seed % 4 == 3:
        nodes.insert(0, {"id": "Q", "position": [f"{-rng.uniform(3, 12):.2f} km", "1 km", "30 m"], "data": "0 MB",
                         "buffer": "4 MB"})
        links += [[sensors[-1]["id"], "Q"], ["Q", "R"]]
    raw.update(access_points=aps, nodes=nodes, links=links, solver={"intervals": intervals})
    return raw


@pytest.fixture(scope="module")
def random_ferries():
    """The random ferries of seeds 0 to 7, each solved once by ``ferry`` in this module: (problem, solution)."""
    problems = [build_problem(scenario_from_dict(random_ferry(seed))) for seed in range(8)]
    return [(problem, ferry.solve(problem)) for problem in problems]


@pytest.mark.parametrize("seed", range(8))
def test_random_ferries_agree_with_position(random_ferries, seed):
    assert_agrees_with_position(*random_ferries[seed])


def test_the_random_ferries_cover_the_cases(random_ferries):
    """Among the seeds above: binding and slack relay buffers, two APs, a sensor with its own AP
    link, three sensors, a static relay."""
    problems = [problem for problem, _ in random_ferries]
    assert any(len(p.access_points) == 2 for p in problems) and any(len(p.access_points) == 1 for p in problems)
    assert any(("S1", "AP") in p.links for p in problems)
    assert any(len([n for n in p.nodes if n.id.startswith("S")]) == 3 for p in problems)
    assert any(any(n.id == "Q" for n in p.nodes) for p in problems)
    full = []
    for p, solution in random_ferries:
        held = solution.node("R").buffer_bits
        full.append(np.max(held) >= (1 - 1e-6) * p.node("R").buffer_bits)
    assert any(full) and not all(full)


@pytest.mark.parametrize("speed", [None, "16 m/s"], ids=["free-speed", "fixed-speed"])
def test_a_network_without_data_only_flies(speed):
    raw = random_ferry(0)
    for node in raw["nodes"]:
        node["data"] = "0 MB"
        if node["id"] == "R" and speed:
            node["speed"] = {"min": speed, "max": speed}
    problem = build_problem(scenario_from_dict(raw))
    solution, reference = assert_agrees_with_position(problem)
    assert all(np.all(link.power_W == 0.0) for link in solution.links)
    # no link carries data: each node's price is that of its first bit, from above; the horizon prices the flight alone
    assert all(price > 0 for price in solution.prices["data_J_per_MB"].values())
    assert set(solution.prices["data_kind"].values()) == {"right_derivative"}
    if speed:  # d(T Omega(L/T))/dT = -2 C1 v^3 + 2 C2 / v (position reports 0 at a fixed speed)
        relay = problem.node("R")
        v = relay.speed_min_mps
        flight_J_per_s = -2 * relay.parasitic_drag * v**3 + 2 * relay.induced_drag / v
    else:
        flight_J_per_s = reference.prices["horizon_J_per_s"]
    assert solution.prices["horizon_J_per_s"] == pytest.approx(flight_J_per_s, rel=PRICE_REL)


# --------------------------------------------------------------------------- the node alone


@pytest.mark.parametrize("path", [PAPER_SINGLE, SCENARIOS / "two_access_points.yaml"])
def test_the_moving_node_alone_equals_dual(path):
    problem = problem_of(path)
    solution = ferry.solve(problem)
    assert solution.total_J == pytest.approx(dual.solve(problem).total_J, rel=1e-8)
    assert certified_gap_rel(solution) <= GAP_REL


def test_the_moving_node_alone_at_a_fixed_speed_equals_waterfill():
    problem = problem_of(PAPER_FIXED)
    assert ferry.solve(problem).total_J == pytest.approx(waterfill.solve(problem).total_J, rel=1e-8)


# --------------------------------------------------------------------------- the certificate


def test_the_certificate_bounds_the_optimum(shipped):
    """energy - gap is a lower bound: it is below what Ipopt finds (to Ipopt's own tolerance),
    and the gap is a small positive number."""
    _, solution, reference = shipped[()]
    gap_rel = certified_gap_rel(solution)
    assert 0.0 < gap_rel <= GAP_REL
    lower_J = solution.total_J * (1 - gap_rel)
    assert lower_J <= reference.total_J * (1 + 1e-7)


def test_the_gap_of_a_suboptimal_point_is_large():
    """The certificate is not a formality: at the starting point (multipliers of the start) it
    is far from zero."""
    model = Model(problem_of(FERRY, "solver.intervals=100"))
    x, s = start(model)
    g, faces = model.constraints(x)
    assert duality_gap(model, x, s, np.concatenate((np.maximum(-g, 1.0).ravel(), np.ones(model.pairs - g.size))),
                       np.full(model.pairs, 1.0), np.zeros((model.R, model.K)), np.zeros(model.G),
                       model.objective(x), g, *model.equality_residual(x, s),
                       np.ones((model.nc, model.K)), np.ones((model.R, model.K))) > 1.0


def test_it_never_returns_an_unconverged_result(monkeypatch):
    monkeypatch.setattr(_ferry_interior_point, "_MAX_ITERATIONS", 3)
    with pytest.raises(SolverError, match="no convergence"):
        ferry.solve(problem_of(FERRY))


# --------------------------------------------------------------------------- suitability


def test_it_says_why_it_cannot_solve_a_problem():
    assert ferry.unsuitable(problem_of(FERRY)) is None
    assert ferry.unsuitable(problem_of(PAPER_SINGLE)) is None
    assert "2" in ferry.unsuitable(problem_of(SCENARIOS / "paper_two_node_mac.yaml"))
    thrust = ferry.unsuitable(problem_of(FERRY, "nodes.R.thrust.min=0 N", "nodes.R.thrust.max=20 N"))
    assert "thrust" in thrust
