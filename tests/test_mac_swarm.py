"""``mac`` on swarms: equal loads whose optimum time-shares decoding orders, a random MAC of
16 nodes through the pipeline, 64 nodes, and the warm start.

Equal loads on parallel tracks near the MAC's capacity put the optimum inside a face of the
capacity region (prices tie, the decoding order of the tied nodes is time-shared), where the
dual is not differentiable; ``mac`` solves each case here itself (``auto`` does not fall back to
the transcription).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from aerocomm_cli import api
from aerocomm_cli.methods import mac
from aerocomm_cli.model.problem import build_problem


def parallel_tracks(count: int, data: str, intervals: int, **solver) -> dict:
    """``count`` UAVs at a fixed 65 km/h on tracks 600 m, 1200 m, ... to the side of the AP, equal loads."""
    return {
        "name": f"mac-{count}", "horizon": "20 min",
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "path_loss_exponent": 1.5},
        "node_defaults": {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB", "altitude": "1000 m",
                          "drag": {"parasitic": 9.26e-4, "induced": 2250}, "speed": "65 km/h", "data": data},
        "nodes": [{"id": f"U{i + 1}", "lateral": f"{600 * (i + 1)} m"} for i in range(count)],
        "relaying": False,
        "solver": {"intervals": intervals, **solver},
    }


def arrays_of(problem):
    """:func:`aerocomm_cli.methods.mac.offload`'s arguments for a problem with one access point."""
    K = problem.intervals
    gain = np.stack([np.broadcast_to(problem.link_gain(n.id, "AP", n.cell_midpoints_m(K)), (K,))
                     for n in problem.nodes], axis=1)[:, :, None]
    return (gain, True, np.array([n.max_power_W for n in problem.nodes]),
            np.array([n.data_bits for n in problem.nodes]), problem.horizon_s / K, problem.bandwidth_Hz,
            problem.noise_power_W)


# (nodes, load each, intervals, the transcription's faces): 80-95 % of the MAC's capacity
TIED = [(6, "12 MB", 30, "all"), (8, "10 MB", 40, "lazy"), (12, "7 MB", 30, "lazy")]


@pytest.mark.parametrize(("count", "data", "intervals", "faces"), TIED)
def test_equal_loads_tie_prices_and_agree_with_the_transcription(count, data, intervals, faces):
    scenario = api.load(parallel_tracks(count, data, intervals))
    exact = api.solve(scenario)  # auto: mac, no fallback
    general = api.solve(api.load(parallel_tracks(count, data, intervals, subset_constraints=faces)),
                        method="transcription")
    assert exact.method == "mac" and exact.certified_global
    assert general.method == "transcription" and general.certified_global
    assert exact.transmit_J == pytest.approx(general.transmit_J, rel=1e-5)
    for node in exact.nodes:
        assert node.delivered_bits == pytest.approx(node.data_bits, rel=1e-8)
    prices = list(exact.prices["data_J_per_MB"].values())
    assert len(set(prices)) < count  # the optimum is inside a face: some prices tie exactly


def random_mac(count: int, intervals: int, seed: int) -> dict:
    """UAVs at random fixed speeds on random parallel tracks and every fifth node a ground sensor, random
    loads and power limits, one AP."""
    rng = np.random.default_rng(seed)
    nodes = []
    for i in range(count):
        node = {"id": f"N{i + 1}", "data": f"{rng.uniform(0.3, 2.5):.3f} MB",
                "max_power": f"{rng.uniform(20, 100):.1f} W"}
        if i % 5 == 4:
            node["position"] = [f"{rng.uniform(-3000, 3000):.0f} m", f"{rng.uniform(-3000, 3000):.0f} m", "0 m"]
        else:
            speed_mps = round(float(rng.uniform(8, 22)), 2)
            node |= {"altitude": f"{rng.uniform(500, 1500):.0f} m", "lateral": f"{rng.uniform(-3000, 3000):.0f} m",
                     "speed": f"{speed_mps} m/s",
                     "path": {"start": f"{-600 * speed_mps} m", "end": f"{600 * speed_mps} m"}}
        nodes.append(node)
    return {"name": f"random-mac-{count}", "horizon": "20 min",
            "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "path_loss_exponent": 1.5},
            "node_defaults": {"mass": "3 kg", "buffer": "1 GB", "drag": {"parasitic": 9.26e-4, "induced": 2250}},
            "nodes": nodes, "relaying": False, "solver": {"intervals": intervals}}


def test_a_random_mac_of_16_nodes_meets_every_demand_and_passes_the_verification():
    solved = api.solve(api.load(random_mac(16, 200, seed=16)))
    assert solved.method == "mac" and solved.certified_global
    assert solved.status == "optimal", solved.failures
    for node in solved.nodes:
        assert node.delivered_bits == pytest.approx(node.data_bits, rel=1e-8)


def test_64_nodes_in_ties_of_two_meet_every_demand_in_any_order():
    """Tracks symmetric about the AP: the two nodes of a pair see the same channel in every interval, so
    their prices tie and their data time-shares. Numbering the nodes otherwise changes nothing."""
    base = build_problem(api.load(parallel_tracks(1, "0.1 MB", 40)))
    node = base.nodes[0]
    (start, end) = node.path.waypoints
    lateral_m = 150.0 * np.arange(-32, 32) + 75.0
    nodes = tuple(replace(node, id=f"U{i + 1}", path=replace(node.path, waypoints=(
        (start[0], y, start[2]), (end[0], y, end[2])))) for i, y in enumerate(lateral_m))
    problem = replace(base, nodes=nodes, links=tuple((n.id, "AP") for n in nodes))
    gain, linked, max_power, demand, dt, bandwidth, noise = arrays_of(problem)
    found = mac.offload(gain, linked, max_power, demand, dt, bandwidth, noise)
    assert found.certified
    np.testing.assert_allclose(found.rate_bps.sum(axis=(0, 2)) * dt, demand, rtol=1e-8)
    assert np.all(found.power_W.sum(axis=2) <= max_power * (1 + 1e-12))
    assert len(np.unique(found.price_J_per_bit)) == 32  # in pairs
    shuffled = np.random.default_rng(64).permutation(64)
    again = mac.offload(gain[:, shuffled], linked, max_power[shuffled], demand[shuffled], dt, bandwidth, noise)
    assert again.energy_J == pytest.approx(found.energy_J, rel=1e-8)


def test_the_warm_start_starts_from_the_prices_and_their_ties():
    problem = build_problem(api.load(parallel_tracks(8, "10 MB", 40)))
    cold = mac.solve(problem)
    assert len(set(cold.prices["data_J_per_MB"].values())) < 8
    again = mac.solve(problem, warm_start=cold)
    assert again.stats.iterations == 0
    assert again.transmit_J == pytest.approx(cold.transmit_J, rel=1e-9)
    heavier = replace(problem, nodes=(replace(problem.nodes[0], data_bits=problem.nodes[0].data_bits * 1.02),
                                      *problem.nodes[1:]))
    warm, fresh = mac.solve(heavier, warm_start=cold), mac.solve(heavier)
    assert warm.stats.iterations < fresh.stats.iterations
    assert warm.transmit_J == pytest.approx(fresh.transmit_J, rel=1e-8)


@pytest.mark.parametrize("scale", [1e-6, 1e-3])
def test_a_warm_start_whose_prices_buy_no_data_still_reaches_the_optimum(scale):
    """A replan in a better world than planned starts from prices at which no node sends at all:
    the prices rise to where each starts to send (this raised IndexError in ``aerocomm simulate``
    of scenarios/closed_loop_two_node_mac.yaml)."""
    problem = build_problem(api.load(parallel_tracks(3, "10 MB", 40)))
    cold = mac.solve(problem)
    cheap = {node_id: price * scale for node_id, price in cold.prices["data_J_per_MB"].items()}
    warm = mac.solve(problem, warm_start=replace(cold, prices={**cold.prices, "data_J_per_MB": cheap}))
    assert warm.certified_global
    assert warm.transmit_J == pytest.approx(cold.transmit_J, rel=1e-8)
