"""Certificates of the Ipopt methods hold for the whole problem the scenario states, within their gaps.

``network`` starts from a subset of the links and prices the rest in; ``transcription`` at fixed
speeds and ``position`` are convex and bound their optima from their multipliers. On explicit link sets in which some
nodes start without a route, with dead ends, ground nodes and two access points, every node's data
must still be delivered, the two methods must agree, and neither may claim more than its gap.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from aerocomm_cli import api
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.methods._ipopt import CERTIFICATE_GAP_REL, lagrangian_lower_bound
from aerocomm_cli.model.problem import build_problem

DRAG = {"parasitic": 9.26e-4, "induced": 2250}
RADIO = {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "antenna_gain": 1, "path_loss_exponent": 1.5}
TWO_ACCESS_POINTS = [{"id": "A", "position": ["0 m", "0 m", "0 m"]}, {"id": "B", "position": ["8 km", "0 m", "0 m"]}]

# The source S has no link to an access point and its one onward link goes to R1, which hears none
# either: a first link set built from links towards nodes that hear an access point leaves S without
# any outgoing link. The optimum, 722.551 J of transmit energy, is the transcription's (all links).
NO_FIRST_ROUTE = {
    "name": "no-first-route", "horizon": "20 min", "radio": RADIO, "access_points": TWO_ACCESS_POINTS,
    "nodes": [
        {"id": "S", "position": ["-3 km", "0 m", "0 m"], "data": "5 MB", "max_power": "100 W", "buffer": "1 GB"},
        {"id": "R1", "path": {"from": ["-6 km", "1 km", "1 km"], "to": ["6 km", "1 km", "1 km"]}, "speed": "10 m/s",
         "data": "0 MB", "max_power": "100 W", "buffer": "1 GB", "mass": "3 kg", "drag": DRAG},
        {"id": "R2", "path": {"from": ["-6 km", "-1 km", "1 km"], "to": ["6 km", "-1 km", "1 km"]}, "speed": "10 m/s",
         "data": "1 MB", "max_power": "100 W", "buffer": "1 GB", "mass": "3 kg", "drag": DRAG},
    ],
    "links": [["S", "R1"], ["R1", "R2"], ["R1", "S"], ["R2", "A"], ["R2", "B"], ["R2", "R1"], ["R2", "S"]],
    "solver": {"intervals": 100},
}


def random_topology(seed: int, intervals: int = 30) -> dict:
    """3 to 5 nodes, ground sensors and relays at a fixed 10 m/s, some without data, two access points,
    and each possible link present with probability 0.35 (so routes, dead ends and cycles vary)."""
    rng = np.random.default_rng(seed)
    nodes = []
    for i in range(int(rng.integers(3, 6))):
        data = f"{rng.uniform(0, 5):.3f} MB" if rng.random() < 0.7 else "0 MB"
        if rng.random() < 0.4:
            nodes.append({"id": f"N{i}", "data": data,
                          "position": [f"{rng.uniform(-6, 6):.2f} km", f"{rng.uniform(-3, 3):.2f} km", "0 m"]})
        else:
            lateral = f"{rng.uniform(-3, 3):.2f} km"
            nodes.append({"id": f"N{i}", "data": data, "speed": "10 m/s", "mass": "3 kg", "drag": DRAG,
                          "path": {"from": ["-6 km", lateral, "1 km"], "to": ["6 km", lateral, "1 km"]}})
    ids = [node["id"] for node in nodes]
    links = [[source, receiver] for source in ids for receiver in ids + ["A", "B"]
             if receiver != source and rng.random() < 0.35]
    return {"name": f"topology-{seed}", "horizon": "20 min", "radio": RADIO, "access_points": TWO_ACCESS_POINTS,
            "node_defaults": {"max_power": "100 W", "buffer": "1 GB"}, "nodes": nodes, "links": links,
            "solver": {"intervals": intervals, "tolerance": 0.05}}


def routable_topologies(count: int) -> list[int]:
    """The first ``count`` seeds whose topology the scenario check accepts (every load has a route)."""
    seeds, seed = [], 0
    while len(seeds) < count:
        try:
            build_problem(api.load(random_topology(seed)))
            seeds.append(seed)
        except ScenarioError:
            pass
        seed += 1
    return seeds


def assert_delivers_every_load(solution) -> None:
    assert solution.status == "optimal", solution.failures
    total_bits = sum(node.data_bits for node in solution.nodes)
    for node in solution.nodes:
        assert node.buffer_bits[-1] <= 1e-6 * total_bits, node.id
    assert sum(node.delivered_bits for node in solution.nodes) == pytest.approx(total_bits, rel=1e-6)


def test_network_delivers_a_source_whose_first_links_give_it_no_route():
    scenario = api.load(NO_FIRST_ROUTE)
    exact = api.solve(scenario, method="network")
    assert_delivers_every_load(exact)
    assert exact.certified_global
    assert exact.transmit_J == pytest.approx(722.551, rel=1e-5)
    general = api.solve(scenario, method="transcription")
    assert general.transmit_J == pytest.approx(exact.transmit_J, rel=1e-5)


@pytest.mark.parametrize("seed", routable_topologies(10))
def test_network_and_transcription_agree_within_their_gaps_on_explicit_topologies(seed):
    scenario = api.load(random_topology(seed))
    exact = api.solve(scenario, method="network")
    general = api.solve(scenario, method="transcription")
    assert_delivers_every_load(exact)
    assert_delivers_every_load(general)
    assert exact.certified_global
    # each energy is at most its gap above the other's (the optimum is at least both bounds); the
    # primal points are feasible to Ipopt's tolerance, 1e-7 of the energy
    slack_J = 1e-7 * exact.total_J
    assert exact.total_J <= general.total_J + exact.stats.duality_gap_J + slack_J
    assert general.total_J <= exact.total_J + general.stats.duality_gap_J + slack_J


def test_a_node_that_receives_but_cannot_send_on_keeps_what_it_receives():
    # N2 receives from the ground sensor N1 and sends nowhere: data sent to it can never be delivered
    scenario = api.load({
        "name": "dead-end", "horizon": "20 min", "radio": RADIO, "access_points": TWO_ACCESS_POINTS,
        "node_defaults": {"max_power": "100 W", "buffer": "1 GB"},
        "nodes": [
            {"id": "N1", "position": ["-3.8 km", "-2.35 km", "0 m"], "data": "4.9 MB"},
            {"id": "N2", "path": {"from": ["-6 km", "-1.53 km", "1 km"], "to": ["6 km", "-1.53 km", "1 km"]},
             "speed": "10 m/s", "data": "0 MB", "mass": "3 kg", "drag": DRAG},
        ],
        "links": [["N1", "N2"], ["N1", "A"]],
        "solver": {"intervals": 30, "tolerance": 0.05},
    })
    for method in ("network", "transcription"):
        solution = api.solve(scenario, method=method)
        assert_delivers_every_load(solution)
        dt_s = solution.time_s[1] - solution.time_s[0]
        assert float(np.sum(solution.link("N1", "N2").rate_bps)) * dt_s <= 1e-6 * 4.9 * 8e6


@pytest.mark.parametrize("seed", routable_topologies(4))
def test_transcription_at_fixed_speeds_states_a_gap_and_certifies_only_within_the_tolerance(seed):
    solution = api.solve(api.load(random_topology(seed)), method="transcription")
    gap_J = solution.stats.duality_gap_J
    assert gap_J is not None and gap_J >= 0
    converged = solution.stats.return_status == "Solve_Succeeded"
    assert solution.certified_global == (converged and gap_J <= CERTIFICATE_GAP_REL * solution.total_J)


def test_free_speed_transcription_proves_no_gap_and_certifies_nothing():
    free = {**NO_FIRST_ROUTE, "nodes": [dict(node) for node in NO_FIRST_ROUTE["nodes"]],
            "solver": {"intervals": 30, "tolerance": 0.05}}
    free["nodes"][1]["speed"] = {"min": "8 m/s", "max": "12 m/s"}
    solution = api.solve(api.load(free), method="transcription")
    assert solution.stats.duality_gap_J is None
    assert not solution.certified_global


def test_the_lagrangian_bound_is_the_optimum_of_a_small_convex_problem():
    # min (x - 2)^2 + y  s.t.  x + y >= 1,  x, y in [0, 3]: x = 2, y = 0 gives 0, and the row is slack;
    # with the row x + y >= 3 instead the optimum is x = 2.5, y = 0.5 (value 0.75) with multiplier -1
    def evaluate(z, lam):
        x, y = z
        return (x - 2) ** 2 + y, np.array([x + y]), np.array([2 * (x - 2) + lam[0], 1.0 + lam[0]])

    box = {"lbx": np.zeros(2), "ubx": np.full(2, 3.0), "ubg": np.array([np.inf])}
    at_optimum = lagrangian_lower_bound(np.array([2.5, 0.5]), np.array([-1.0]), lbg=np.array([3.0]),
                                        evaluate=evaluate, **box)
    assert at_optimum == pytest.approx(0.75, abs=1e-12)
    # any multiplier of the right sign gives a bound below the optimum; one of the wrong sign is dropped
    for multiplier in (-0.5, -2.0, 1.0):
        assert lagrangian_lower_bound(np.array([2.5, 0.5]), np.array([multiplier]), lbg=np.array([3.0]),
                                      evaluate=evaluate, **box) <= 0.75 + 1e-12
    unbounded = {"lbx": np.zeros(2), "ubx": np.array([3.0, np.inf]), "ubg": np.array([np.inf])}
    assert lagrangian_lower_bound(np.array([2.5, 0.5]), np.array([-2.0]), lbg=np.array([3.0]),
                                  evaluate=evaluate, **unbounded) == -np.inf


@pytest.mark.parametrize("name", ["paper_single_node", "ground_sensors_ferry"])
def test_position_states_a_gap_that_the_exact_methods_optimum_respects(name):
    scenario = api.load(Path(__file__).resolve().parents[1] / "scenarios" / f"{name}.yaml")
    convex = api.solve(scenario, method="position")
    exact = api.solve(scenario)  # dual or ferry: exact, on the same grid
    assert exact.method in ("dual", "ferry")
    gap_J = convex.stats.duality_gap_J
    assert convex.certified_global and 0 <= gap_J <= CERTIFICATE_GAP_REL * convex.total_J
    # the optimum is at least the bound: nothing feasible beats position's energy by more than its gap
    assert exact.total_J >= convex.total_J - gap_J - 1e-7 * convex.total_J
