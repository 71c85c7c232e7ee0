"""``network``: fixed trajectories of any network, exact, against the general transcription
and ``mac``; relaying never costs energy; the shipped swarm files are what their generator writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from aerocomm_cli import api
from aerocomm_cli.scenario import swarms
from aerocomm_cli.methods import network, transcription
from aerocomm_cli.methods._network_nlp import Nlp
from aerocomm_cli.core.polymatroid import membership
from aerocomm_cli.model.problem import build_problem

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def random_network(seed: int, *, relaying: bool = True, intervals: int = 40) -> dict:
    """3 to 6 nodes at a fixed 65 km/h on random parallel tracks with random loads; with odd seeds a
    ground sensor far out, explicit links (each node to the AP and to two others), and a second AP."""
    rng = np.random.default_rng(seed)
    count = int(rng.integers(3, 7))
    nodes = []
    for i in range(count):
        lateral = float(rng.uniform(500, 6000)) * (1 if i % 2 else -1)
        nodes.append({"id": f"U{i + 1}", "lateral": f"{lateral:.1f} m", "data": f"{rng.uniform(0.5, 6):.3f} MB"})
    scenario = {
        "name": f"random-{seed}", "horizon": "20 min",
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "path_loss_exponent": 1.5},
        "node_defaults": {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB", "altitude": "1000 m",
                          "drag": {"parasitic": 9.26e-4, "induced": 2250}, "speed": "65 km/h"},
        "nodes": nodes,
        "solver": {"intervals": intervals, "tolerance": 0.05},  # the methods are compared on one grid
    }
    if seed % 2:
        nodes.append({"id": "S1", "position": ["-4 km", f"{rng.uniform(7, 9):.2f} km", "0 m"], "data": "2 MB"})
        scenario["access_points"] = [{"id": "AP", "position": ["0 m", "0 m", "0 m"]},
                                     {"id": "B", "position": ["6 km", "-3 km", "0 m"]}]
        ids = [node["id"] for node in nodes]
        links = [[i, "AP"] for i in ids if i != "S1"] + [[ids[0], "B"]]
        if relaying:
            for number, source in enumerate(ids):
                links += [[source, ids[(number + step) % count]] for step in (1, 2)
                          if ids[(number + step) % count] != source]
        scenario["links"] = links
    else:
        scenario["relaying"] = relaying
    return scenario


@pytest.mark.parametrize("seed", range(6))
def test_network_equals_the_transcription_on_random_relaying_networks(seed):
    scenario = api.load(random_network(seed))
    exact = api.solve(scenario, method="network")
    general = api.solve(scenario, method="transcription")
    assert exact.status == "optimal" and general.status == "optimal"
    assert exact.certified_global
    assert exact.transmit_J == pytest.approx(general.transmit_J, rel=1e-5)
    gap = exact.stats.duality_gap_J
    assert 0 <= gap <= 1e-5 * exact.transmit_J
    problem = build_problem(scenario)
    dt_s = problem.horizon_s / problem.intervals
    at_access_points = sum(float(np.sum(link.rate_bps)) * dt_s for link in exact.links
                           if problem.is_access_point(link.receiver))
    assert at_access_points == pytest.approx(sum(node.data_bits for node in exact.nodes), rel=1e-7)
    assert all(node.buffer_bits[-1] <= 1e-6 * node.data_bits + 1.0 for node in exact.nodes)


@pytest.mark.parametrize("seed", range(4))
def test_network_equals_mac_without_relaying(seed):
    scenario = api.load(random_network(2 * seed, relaying=False))
    exact = api.solve(scenario, method="network")
    assert api.solve(scenario).method == "mac"
    assert exact.transmit_J == pytest.approx(api.solve(scenario, method="mac").transmit_J, rel=1e-5)


def coarse_swarm(count: int, *, relaying: bool) -> dict:
    """The MAC swarm's loads (each node can deliver its own) on 30 intervals, with or without relaying."""
    scenario = swarms.swarm(count, relaying=False, intervals=30)
    scenario["relaying"] = relaying
    scenario["solver"]["tolerance"] = 0.05  # the methods are compared on one coarse grid
    return scenario


def test_auto_takes_network_for_fixed_relaying_and_every_rate_lies_in_its_region():
    scenario = api.load(coarse_swarm(8, relaying=True))
    solution = api.solve(scenario)
    assert solution.method == "network" and solution.certified_global and solution.status == "optimal"
    problem = build_problem(scenario)
    for receiver in problem.receivers:
        links = [solution.link(*link) for link in problem.incoming(receiver)]
        gains = []
        for link in links:
            source = solution.node(link.source)
            where = source.distance_m[:-1] + np.diff(source.distance_m) / 2
            receiving = solution.node(receiver).distance_m if receiver in [n.id for n in problem.nodes] else None
            other = 0.0 if receiving is None else receiving[:-1] + np.diff(receiving) / 2
            gains.append(problem.link_gain(link.source, receiver, where, other) + np.zeros(problem.intervals))
        snr = np.array([link.power_W for link in links]) * np.array(gains) / problem.noise_power_W
        found = membership(np.array([link.rate_bps for link in links]), snr, problem.bandwidth_Hz)
        assert found.excess_bps.max() <= 1e-6 * problem.bandwidth_Hz


@pytest.mark.parametrize("count", [2, 3, 5, 8, 12])
def test_relaying_never_costs_more_energy_than_not_relaying(count):
    relaying = api.solve(api.load(coarse_swarm(count, relaying=True)))
    direct = api.solve(api.load(coarse_swarm(count, relaying=False)))
    assert relaying.method == "network" and direct.method == "mac"
    assert relaying.certified_global and direct.certified_global
    assert relaying.transmit_J <= direct.transmit_J * (1 + 1e-5)  # the certificate: within 1e-5 of the optimum


def test_network_refuses_free_speeds():
    scenario = random_network(2)
    scenario["node_defaults"]["speed"] = {"min": "30 km/h", "max": "100 km/h"}
    with pytest.raises(Exception, match="network.*speed range"):
        api.solve(api.load(scenario), method="network")
    assert "speed range" in network.unsuitable(build_problem(api.load(scenario)))


@pytest.mark.parametrize("name", sorted(swarms.SHIPPED))
def test_shipped_swarms_are_what_the_generator_writes_and_validate(name):
    text = (SCENARIOS / name).read_text(encoding="utf-8")
    assert text == swarms.render(name), "run `make swarms` after changing aerocomm_cli/scenario/swarms.py"
    scenario = api.load(SCENARIOS / name)
    problem = build_problem(scenario)
    expected = swarms.SHIPPED[name]
    assert len(problem.nodes) == expected["nodes"] and problem.intervals == expected["intervals"]
    assert problem.relaying == expected["relaying"]
    assert yaml.safe_load(text)["nodes"][0]["id"] == "U1"


def test_free_speeds_start_from_the_exact_fixed_trajectory_optimum_and_each_nodes_own():
    free = api.load(swarms.swarm(4, relaying=True, intervals=40, free_speeds=True, tolerance=0.05))
    fixed = api.solve(api.load(swarms.swarm(4, relaying=True, intervals=40, tolerance=0.05)))
    problem = build_problem(free)
    dt_s = problem.horizon_s / problem.intervals
    decisions, _ = transcription.fixed_trajectory_start(problem)
    assert dt_s * sum(float(np.sum(power)) for power in decisions.power_W.values()) == pytest.approx(
        fixed.transmit_J, rel=1e-9)  # the exact optimum of network, not a guess
    alone = transcription.single_node_start(problem, decisions)
    for node in problem.nodes:
        speeds = alone.speeds_mps[node.id]
        assert np.all((speeds >= node.speed_min_mps - 1e-9) & (speeds <= node.speed_max_mps + 1e-9))
        assert dt_s * speeds.sum() == pytest.approx(node.path_length_m, rel=1e-6)
    assert any(not np.allclose(alone.speeds_mps[n.id], decisions.speeds_mps[n.id]) for n in problem.nodes)
    solution = api.solve(free)
    assert solution.method == "transcription" and solution.stats.starts == 3  # fixed, alone, no relaying
    assert solution.total_J <= fixed.total_J * (1 + 1e-9)


def test_the_shipped_16_node_swarm_solves_certified_and_verifies_at_its_tolerance(swarm_16_solved):
    solution, _ = swarm_16_solved
    assert solution.method == "network" and solution.certified_global
    assert solution.status == "optimal" and not solution.failures
    assert 0 <= solution.stats.duality_gap_J <= 1e-5 * solution.transmit_J
    assert sum(node.relayed_bits for node in solution.nodes) > 0.1 * sum(node.data_bits for node in solution.nodes)


@pytest.mark.parametrize("seed", [2, 3])
def test_binding_power_limits_take_the_powers_and_the_oracles_faces_and_still_equal_the_transcription(
        seed, monkeypatch):
    raw = random_network(seed)
    raw["node_defaults"]["max_power"] = "3 W"  # 80-95 % of what the network can carry
    scenario = api.load(raw)
    modes = []
    build = Nlp.__init__

    def spy(self, net, faces, power, rate, with_powers=True):
        modes.append(with_powers)
        build(self, net, faces, power, rate, with_powers)

    monkeypatch.setattr(Nlp, "__init__", spy)
    exact = api.solve(scenario, method="network")
    assert modes[0] is False and modes[-1] is True  # the rates alone would take some node over P_max
    assert exact.certified_global and 0 <= exact.stats.duality_gap_J <= 1e-5 * exact.transmit_J
    assert exact.transmit_J == pytest.approx(api.solve(scenario, method="transcription").transmit_J, rel=1e-5)
    for node in exact.nodes:
        outgoing = [link.power_W for link in exact.links if link.source == node.id]
        assert np.max(np.sum(outgoing, axis=0)) <= 3.0 * (1 + 1e-6)
