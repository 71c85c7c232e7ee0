"""Every price is a derivative of the optimum: each node's data price against finite differences of the
optimal energy, on random small scenarios of every method, and the horizon price where a method has one.

A data price is ``dE*/dD_n`` [J/MB]. Where the optimum is smooth it must agree with the central
difference of two solves (same sign, within 1 %); at zero data, where a load cannot go below zero,
with the one-sided difference from above (second order: the energy is most curved there) and be
marked ``right_derivative``; where the two one-sided differences differ by more than a few percent
(a kink) it must be marked ``subgradient`` and lie between them.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import aerocomm_cli as ac
from aerocomm_cli.model import prices
from aerocomm_cli.cli.tables import prices_line
from aerocomm_cli.io.hdf5 import read_solution
from aerocomm_cli.io.schemas import validate_summary
from aerocomm_cli.core.units import BITS_PER_MB

AGREEMENT_REL = 1e-2
"""A price against its finite difference, where the optimum is smooth there."""
STEP_REL = 1e-2
"""The load step of a central difference, relative to the load."""
ZERO_STEP_MB = 0.01
"""The load step of the one-sided difference at zero data [MB]."""
KINK_REL = 0.03
"""One-sided differences further apart than this (relative) mark a kink."""
LENGTH_M = 20_000.0
"""The along-track paths of the scenarios that change their horizon [m]."""

RADIO = {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "antenna_gain": 1, "path_loss_exponent": 1.5}
DEFAULTS = {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB", "drag": {"parasitic": 9.26e-4, "induced": 2250}}
FERRY_SPEED = {"min": "12 m/s", "max": "27.78 m/s"}


def scenario(name: str, nodes: list[dict], intervals: int, **extra) -> dict:
    return {"name": name, "horizon": "20 min", "radio": RADIO, "node_defaults": DEFAULTS, "nodes": nodes,
            "solver": {"intervals": intervals}, **extra}


def flying(node_id: str, lateral_m: float, altitude_m: float, data_MB: float, speed) -> dict:
    return {"id": node_id, "lateral": f"{lateral_m:.1f} m", "altitude": f"{altitude_m:.1f} m", "speed": speed,
            "data": f"{data_MB:.3f} MB"}


def second_ap(rng) -> dict:
    return {"id": "AP2", "position": [f"{rng.uniform(-8, 8):.2f} km", f"{rng.uniform(1, 3):.2f} km", "0 m"]}


# --------------------------------------------------------------------------- random scenarios, by method


def waterfill_scenario(seed: int) -> dict:
    """One node at a fixed speed; no data at seed 0; a second access point at odd seeds."""
    rng = np.random.default_rng(seed)
    node = flying("U1", rng.uniform(0, 1000), rng.uniform(500, 1200), 0.0 if seed == 0 else rng.uniform(5, 35),
                  f"{rng.uniform(55, 75):.1f} km/h")
    aps = [{"id": "AP", "position": ["0 m", "0 m", "0 m"]}] + ([second_ap(rng)] if seed % 2 else [])
    return scenario("waterfill", [node], 60, access_points=aps)


def dual_scenario(seed: int) -> dict:
    """One node free to vary its speed; no data at seed 0."""
    rng = np.random.default_rng(seed)
    node = flying("U1", rng.uniform(0, 1000), rng.uniform(500, 1200), 0.0 if seed == 0 else rng.uniform(5, 50),
                  {"min": "30 km/h", "max": "100 km/h"})
    node["initial_speed"] = f"{rng.uniform(50, 80):.1f} km/h"
    return scenario("dual", [node], 60)


def mac_scenario(seed: int) -> dict:
    """Two or three nodes at fixed speeds on one access point's band, the last without data."""
    rng = np.random.default_rng(seed)
    count = 2 + seed % 2
    nodes = [flying(f"U{i + 1}", 700 * i + rng.uniform(0, 500), rng.uniform(700, 1200),
                    0.0 if i == count - 1 else rng.uniform(3, 15), f"{rng.uniform(55, 75):.1f} km/h")
             for i in range(count)]
    return scenario("mac", nodes, 40)


def ferry_scenario(seed: int, intervals: int = 60) -> dict:
    """A moving relay F without data of its own among two ground sensors, one access point. By the seed:
    F flies towards the AP or out from above it, low or high, its buffer binds or not, the first sensor
    also reaches the AP, and a third sensor without data."""
    rng = np.random.default_rng(seed)
    sensors = [{"id": f"S{j + 1}", "position": [f"{-rng.uniform(3, 19):.3f} km", f"{rng.uniform(-2, 2):.3f} km", "0 m"],
                "data": f"{rng.uniform(1, 4):.3f} MB"} for j in range(2)]
    altitude = f"{rng.uniform(100, 1000):.0f} m"
    start, end = -rng.uniform(18, 24), rng.uniform(-2, 3)
    if seed % 2:  # from above the access point, out
        start, end = rng.uniform(-1, 1), -rng.uniform(16, 22)
    relay = {"id": "F", "path": {"from": [f"{start:.3f} km", "0 m", altitude], "to": [f"{end:.3f} km", "0 m", altitude]},
             "speed": FERRY_SPEED, "initial_speed": "16 m/s", "data": "0 MB",
             "buffer": f"{(4, 1000)[(seed // 2) % 2]} MB"}
    links = [["S1", "F"], ["S2", "F"], ["F", "AP"]] + ([["S1", "AP"]] if seed % 3 == 1 else [])
    nodes = [*sensors, relay]
    if seed % 3 == 2:
        nodes.append({"id": "S3", "position": ["-10 km", "1 km", "0 m"], "data": "0 MB"})
        links.append(["S3", "F"])
    return scenario("ferry", nodes, intervals, access_points=[{"id": "AP", "position": ["0 m", "0 m", "0 m"]}],
                    links=links)


def network_scenario(seed: int, intervals: int = 40, count: int = 3) -> dict:
    """Nodes at fixed speeds on parallel tracks, the nearest without data (a relay). By the seed: every
    node may relay for every other, or a chain of links with the far node's direct link too."""
    rng = np.random.default_rng(seed)
    nodes = [flying(f"U{i + 1}", 1500 * (i + 1) + rng.uniform(-300, 300), rng.uniform(800, 1200),
                    0.0 if i == 0 else rng.uniform(2, 8), f"{rng.uniform(55, 75):.1f} km/h") for i in range(count)]
    if seed % 2:
        links = [[f"U{i + 1}", f"U{i}"] for i in range(count - 1, 0, -1)] + [["U1", "AP"], [f"U{count}", "AP"]]
        return scenario("network", nodes, intervals, links=links)
    return scenario("network", nodes, intervals, relaying=True)


CASES = [
    *((f"waterfill-{seed}", "waterfill", waterfill_scenario(seed)) for seed in range(3)),
    *((f"dual-{seed}", "dual", dual_scenario(seed)) for seed in range(2)),
    *((f"mac-{seed}", "mac", mac_scenario(seed)) for seed in range(2)),
    *((f"ferry-{seed}", "ferry", ferry_scenario(seed)) for seed in range(3)),
    *((f"network-{seed}", "network", network_scenario(seed)) for seed in range(2)),
    ("position-1", "position", ferry_scenario(1, intervals=40)),
    ("transcription-0", "transcription", network_scenario(0, count=2)),
]


# --------------------------------------------------------------------------- finite differences


def energy_J(raw: dict, method: str, node_id: str, data_MB: float) -> float:
    """The optimal total energy with ``node_id``'s load set to ``data_MB`` [J]."""
    with prices.multipliers_only():  # only the energy is used
        return ac.solve(ac.load(raw, [f"nodes.{node_id}.data={data_MB!r} MB"]), method=method).total_J


def assert_prices_are_derivatives(raw: dict, method: str) -> ac.Solution:
    """Each node's price against the finite differences of the optimum in its load (module docstring)."""
    solution = ac.solve(ac.load(raw), method=method)
    assert solution.method == method
    found = solution.prices
    for node in solution.nodes:
        price, kind = found["data_J_per_MB"][node.id], found["data_kind"][node.id]
        load_MB = node.data_bits / BITS_PER_MB
        assert price is not None, f"{node.id}: no price"
        if load_MB == 0:
            h = ZERO_STEP_MB
            one, two = (energy_J(raw, method, node.id, n * h) for n in (1, 2))
            slope = (4 * one - two - 3 * solution.total_J) / (2 * h)
            assert kind == prices.RIGHT_DERIVATIVE, (node.id, kind)
            assert np.sign(price) == np.sign(slope) and price == pytest.approx(slope, rel=AGREEMENT_REL), (node.id, price, slope)
            continue
        h = STEP_REL * load_MB
        below, above = (energy_J(raw, method, node.id, load_MB + d) for d in (-h, h))
        left, right = (solution.total_J - below) / h, (above - solution.total_J) / h
        if abs(right - left) > KINK_REL * max(abs(left), abs(right)):
            assert kind == prices.SUBGRADIENT, (node.id, kind, left, right)
            assert left * (1 - AGREEMENT_REL) <= price <= right * (1 + AGREEMENT_REL), (node.id, left, price, right)
            continue
        assert kind in (prices.DERIVATIVE, prices.MULTIPLIER), (node.id, kind)
        central = (above - below) / (2 * h)
        assert np.sign(price) == np.sign(central) and price == pytest.approx(central, rel=AGREEMENT_REL), (node.id, price, central)
    return solution


# --------------------------------------------------------------------------- the relay without data


def test_a_relay_without_data_of_its_own_is_priced_by_its_first_bit():
    """A moving relay F with no data, two ground sensors, one access point: F flies low over the AP and
    holds nothing until it reaches the sensors. Its buffer's multiplier was any point of a range reaching
    down to the price of a negative load (it printed -137 J/MB); one more bit of F's own costs +421 J/MB."""
    raw = scenario("relay-ferry", [
        {"id": "S1", "position": ["-19.2 km", "0 m", "0 m"], "data": "10 MB"},
        {"id": "S2", "position": ["-18.2 km", "0 m", "0 m"], "data": "10 MB"},
        {"id": "F", "path": {"from": ["-25 km", "0 m", "100 m"], "to": ["2 km", "0 m", "100 m"]}, "speed": FERRY_SPEED,
         "initial_speed": "16 m/s", "data": "0 MB"},
    ], 200, access_points=[{"id": "AP", "position": ["0 m", "0 m", "0 m"]}],
        links=[["S1", "F"], ["S2", "F"], ["F", "AP"]])
    solution = assert_prices_are_derivatives(raw, "ferry")
    assert solution.prices["data_J_per_MB"]["F"] == pytest.approx(420.7, rel=AGREEMENT_REL)
    assert solution.prices["data_kind"]["F"] == prices.RIGHT_DERIVATIVE


@pytest.mark.parametrize(("method", "raw"), [case[1:] for case in CASES], ids=[case[0] for case in CASES])
def test_data_prices_are_derivatives_of_the_optimum(method, raw):
    assert_prices_are_derivatives(raw, method)


def test_the_random_scenarios_cover_the_cases():
    """Nodes without data in every method; relays without data in ferry, network, position and
    transcription, one of them never used; a binding relay buffer and a relay flying out from the AP."""
    for method in ("waterfill", "dual", "mac", "ferry", "network", "position", "transcription"):
        assert any(case[1] == method and any(node["data"] == "0 MB" or node["data"].startswith("0.000")
                                              for node in case[2]["nodes"]) for case in CASES), method
    ferries = [case[2] for case in CASES if case[1] == "ferry"]
    assert {node["buffer"] for raw in ferries for node in raw["nodes"] if node["id"] == "F"} == {"4 MB", "1000 MB"}
    assert any(any(node["id"] == "S3" for node in raw["nodes"]) for raw in ferries)


# --------------------------------------------------------------------------- kinks


def kink_scenario(with_second_node: bool) -> tuple[dict, float]:
    """A node at 5 W on four intervals whose water levels do not overlap (each next interval's floor
    ``sigma^2/eta`` lies above the full-power level of the one before), loaded with exactly what the first
    interval carries at full power; with a second node flying the other way. Returns the scenario and the
    load [MB]."""
    intervals, altitude_m, power_W = 4, 500.0, 5.0
    first_m = -1000 + LENGTH_M / intervals / 2
    floor_W = 1e-10 * (first_m**2 + altitude_m**2) ** 1.5
    load_MB = 1200 / intervals * 1e5 * math.log2(1 + power_W / floor_W) / BITS_PER_MB
    speed = f"{LENGTH_M / 1200!r} m/s"
    nodes = [{"id": "U1", "altitude": "500 m", "lateral": "0 m", "speed": speed, "max_power": "5 W",
              "data": f"{load_MB!r} MB", "path": {"start": "-1 km", "end": "19 km"}}]
    if with_second_node:
        nodes.append({"id": "U2", "altitude": "500 m", "lateral": "0 m", "speed": speed, "data": "2 MB",
                      "path": {"start": "19 km", "end": "-1 km"}})
    return scenario("kink", nodes, intervals), load_MB


@pytest.mark.parametrize(("method", "with_second_node"), [("waterfill", False), ("mac", True)])
def test_at_a_kink_the_price_is_a_subgradient_between_the_one_sided_derivatives(method, with_second_node):
    raw, load_MB = kink_scenario(with_second_node)
    solution = assert_prices_are_derivatives(raw, method)
    found = solution.prices
    assert found["data_kind"]["U1"] == prices.SUBGRADIENT
    left, right = found["data_subgradient_J_per_MB"]["U1"]
    h = 1e-3 * load_MB
    below, above = (energy_J(raw, method, "U1", load_MB + d) for d in (-h, h))
    assert left == pytest.approx((solution.total_J - below) / h, rel=AGREEMENT_REL)
    assert right == pytest.approx((above - solution.total_J) / h, rel=AGREEMENT_REL)
    assert right > 4 * left  # the next interval's channel is far worse
    line = prices_line(solution.summary()["prices"])
    assert f"U1 {left:.1f} to {right:.1f} J/MB (kink)" in line, line


# --------------------------------------------------------------------------- the horizon


def horizon_scenario(method: str, horizon_s: float) -> dict:
    """A scenario of ``method`` with horizon ``horizon_s`` [s], its paths fixed (a fixed speed follows
    them: ``v = L/T``)."""
    fixed = f"{LENGTH_M / horizon_s!r} m/s"
    path = {"start": "-10 km", "end": "10 km"}
    if method in ("ferry", "position"):
        raw = ferry_scenario(4, intervals=60 if method == "ferry" else 40)
        relay = next(node for node in raw["nodes"] if node["id"] == "F")
        relay["path"] = {"from": ["-19 km", "0 m", "800 m"], "to": ["1 km", "0 m", "800 m"]}
    elif method == "dual":
        raw = dual_scenario(1)
        raw["nodes"][0].update(path=path, initial_speed="60 km/h")
    else:
        raw = waterfill_scenario(1) if method == "waterfill" else mac_scenario(1)
        for node in raw["nodes"]:
            node.update(path=path, speed=fixed)
    raw["horizon"] = f"{horizon_s!r} s"
    return raw


@pytest.mark.parametrize("method", ["waterfill", "dual", "mac", "ferry", "position"])
def test_horizon_prices_are_derivatives_of_the_optimum(method):
    solution = ac.solve(ac.load(horizon_scenario(method, 1200.0)), method=method)
    step_s = 2.0
    with prices.multipliers_only():
        later, earlier = (ac.solve(ac.load(horizon_scenario(method, 1200.0 + d)), method=method).total_J
                          for d in (step_s, -step_s))
    derivative = (later - earlier) / (2 * step_s)
    price = solution.prices["horizon_J_per_s"]
    assert np.sign(price) == np.sign(derivative) and price == pytest.approx(derivative, rel=AGREEMENT_REL)


# --------------------------------------------------------------------------- where the kinds are written


def test_the_kinds_are_in_the_summary_and_the_result_file(tmp_path):
    raw, _ = kink_scenario(False)
    solution = ac.solve(ac.load(raw))
    solution.save(tmp_path, plots=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    validate_summary(summary)
    assert summary["prices"]["data_kind"] == {"U1": "subgradient"}
    assert summary["prices"]["data_subgradient_J_per_MB"]["U1"] == solution.prices["data_subgradient_J_per_MB"]["U1"]
    again, _ = read_solution(tmp_path / "solution.h5")
    assert again.prices == solution.prices
    relay = ac.solve(ac.load(ferry_scenario(2)))
    validate_summary(relay.summary())
    assert relay.prices["data_kind"] == {"S1": "derivative", "S2": "derivative", "F": "right_derivative",
                                         "S3": "right_derivative"}
