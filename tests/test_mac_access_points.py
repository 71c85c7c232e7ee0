"""``mac`` with several access points: the exact core against an independent NLP, and the pipeline.

The reference is the convex problem written out directly in CasADi + Ipopt from raw
arrays: powers and rates per node, AP and interval, every subset face of every AP's
capacity region, each node's powers summed over its APs within P_max, and every
node's data delivered. Nothing of it comes from :mod:`aerocomm_cli.methods.mac`.
"""

from __future__ import annotations

import itertools
import math

import casadi
import numpy as np
import pytest

from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods import mac

NOISE_W = 1e-10
BANDWIDTH_HZ = 1e5
HORIZON_S = 600.0
INTERVALS = 24


def reference_energy_J(gain, linked, max_power_W, demand_bits, duration_s, bandwidth_Hz, noise_W):
    """Least total transmit energy [J] by Ipopt on the NLP in powers and rates (every face imposed)."""
    K, N, A = gain.shape
    snr_per_W = gain / noise_W
    power_scale = float(np.max(max_power_W))
    links = [(n, a) for n in range(N) for a in range(A) if linked[n, a]]
    p = {(k, n, a): casadi.SX.sym(f"p_{k}_{n}_{a}") for k in range(K) for n, a in links}  # power / power_scale
    r = {(k, n, a): casadi.SX.sym(f"r_{k}_{n}_{a}") for k in range(K) for n, a in links}  # rate / B
    x = list(p.values()) + list(r.values())
    constraints, lower, upper = [], [], []
    for k in range(K):
        for a in range(A):
            members = [n for n in range(N) if linked[n, a]]
            for size in range(1, len(members) + 1):
                for subset in itertools.combinations(members, size):
                    received = sum(snr_per_W[k, n, a] * power_scale * p[k, n, a] for n in subset)
                    constraints.append(sum(r[k, n, a] for n in subset) - casadi.log(1 + received) / math.log(2))
                    lower.append(-casadi.inf)
                    upper.append(0.0)
        for n in range(N):
            constraints.append(sum(p[k, n, a] for a in range(A) if linked[n, a]))
            lower.append(0.0)
            upper.append(max_power_W[n] / power_scale)
    for n in range(N):
        bits = sum(r[k, n, a] for k in range(K) for a in range(A) if linked[n, a]) * bandwidth_Hz * duration_s
        constraints.append(bits / demand_bits[n])
        lower.append(1.0)
        upper.append(1.0)
    energy_scale = power_scale * duration_s * K
    objective = sum(p.values()) * power_scale * duration_s / energy_scale
    options = {"print_level": 0, "sb": "yes", "tol": 1e-12, "max_iter": 3000,
               "bound_relax_factor": 0.0}  # Ipopt's default relaxes the faces by 1e-8: 1e-7 too little energy
    solver = casadi.nlpsol("reference", "ipopt", {"x": casadi.vertcat(*x), "f": objective,
                                                  "g": casadi.vertcat(*constraints)},
                           {"print_time": False, "ipopt": options})
    start = np.concatenate((np.full(len(p), 0.3), np.full(len(r), 0.1)))
    found = solver(x0=start, lbx=0.0, ubx=casadi.inf, lbg=lower, ubg=upper)
    assert solver.stats()["success"], solver.stats()["return_status"]
    return float(found["f"]) * energy_scale


def instance(seed: int, nodes: int, access_points: int, *, load: tuple[float, float], every_link: bool = False,
             heavy: int = 0):
    """Gains of nodes flying straight lines (every third instance: the last node static) past APs
    on the ground; a random non-empty set of APs per node (or every AP); each node's load a random
    fraction in ``load`` (in ``HEAVY`` for the first ``heavy`` nodes) of what it delivers at full
    power, split at random over its links, at random corners of the APs' regions (so the loads
    are feasible)."""
    rng = np.random.default_rng(seed)
    K = INTERVALS
    dt = HORIZON_S / K
    t = (np.arange(K) + 0.5) * dt
    aps = rng.uniform(-4e3, 4e3, size=(access_points, 2))
    gain = np.empty((K, nodes, access_points))
    for n in range(nodes):
        start = rng.uniform(-4e3, 4e3, size=2)
        heading = rng.uniform(0, 2 * np.pi)
        speed = 0.0 if n == nodes - 1 and seed % 3 == 0 else 18.0
        xy = start + speed * t[:, None] * np.array([math.cos(heading), math.sin(heading)])
        altitude = rng.uniform(500, 1500)
        gain[:, n, :] = (np.sum((xy[:, None, :] - aps[None]) ** 2, axis=2) + altitude**2) ** -1.5
    linked = rng.random((nodes, access_points)) < 0.6
    for n in range(nodes):
        if not linked[n].any():
            linked[n, rng.integers(access_points)] = True
    if every_link:
        linked[:] = True
    max_power = rng.uniform(20, 100, size=nodes)
    share = np.where(linked, rng.random((K, nodes, access_points)), 0.0)
    snr = share / share.sum(axis=2, keepdims=True) * max_power[None, :, None] * gain / NOISE_W
    bits = np.zeros(nodes)
    for k in range(K):
        for a in range(access_points):
            undecoded = snr[k, :, a].sum()
            for n in rng.permutation(nodes):  # decoded first to last
                if linked[n, a]:
                    undecoded -= snr[k, n, a]
                    bits[n] += BANDWIDTH_HZ * math.log2(1 + snr[k, n, a] / (1 + undecoded)) * dt
    fraction = np.where(np.arange(nodes) < heavy, rng.uniform(*HEAVY, size=nodes), rng.uniform(*load, size=nodes))
    return gain, linked, max_power, fraction * bits, dt


LIGHT, MODERATE, HIGH, HEAVY = (0.05, 0.3), (0.2, 0.5), (0.6, 0.9), (0.85, 0.97)
CASES = [  # seed, nodes, access points, load, every link, heavy nodes
    (1, 2, 1, MODERATE, False, 0), (2, 3, 1, HIGH, False, 0), (118, 3, 1, LIGHT, True, 2),
    (4, 3, 2, HIGH, False, 0), (5, 4, 2, HIGH, True, 0), (111, 2, 2, LIGHT, False, 1),
    (139, 3, 2, LIGHT, False, 2), (158, 4, 2, LIGHT, True, 2), (7, 3, 3, MODERATE, False, 0),
    (9, 3, 3, HIGH, True, 0), (302, 3, 3, LIGHT, False, 2), (124, 3, 3, LIGHT, True, 2),
    (125, 4, 3, LIGHT, False, 2), (151, 3, 3, LIGHT, False, 1), (344, 3, 2, LIGHT, True, 2),
    (359, 4, 3, LIGHT, False, 1),
]


@pytest.mark.parametrize(("seed", "nodes", "access_points", "load", "every_link", "heavy"), CASES)
def test_the_core_meets_an_independent_nlp(seed, nodes, access_points, load, every_link, heavy):
    gain, linked, max_power, demand, dt = instance(seed, nodes, access_points, load=load, every_link=every_link,
                                                   heavy=heavy)
    found = mac.offload(gain, linked, max_power, demand, dt, BANDWIDTH_HZ, NOISE_W)
    expected = reference_energy_J(gain, linked, max_power, demand, dt, BANDWIDTH_HZ, NOISE_W)
    assert found.energy_J == pytest.approx(expected, rel=1e-5)
    # Feasible on its own terms: links, caps, data, and every face of every region.
    assert np.all(found.power_W[:, ~linked] == 0) and np.all(found.rate_bps[:, ~linked] == 0)
    assert np.all(found.power_W >= 0)
    assert np.all(found.power_W.sum(axis=2) <= max_power * (1 + 1e-12))
    np.testing.assert_allclose(found.rate_bps.sum(axis=(0, 2)) * dt, demand, rtol=1e-7)
    snr = found.power_W * gain / NOISE_W
    for a in range(access_points):
        for size in range(1, nodes + 1):
            for subset in map(list, itertools.combinations(range(nodes), size)):
                bound = BANDWIDTH_HZ * np.log2(1 + snr[:, subset, a].sum(axis=1))
                assert np.all(found.rate_bps[:, subset, a].sum(axis=1) <= bound * (1 + 1e-9) + 1e-9)


def test_some_cases_bind_the_power_limit_over_several_links():
    """The cases above reach the coupling: nodes at P_max in total, split over two or more APs."""
    coupled = 0
    for seed, nodes, access_points, load, every_link, heavy in CASES:
        gain, linked, max_power, demand, dt = instance(seed, nodes, access_points, load=load,
                                                       every_link=every_link, heavy=heavy)
        found = mac.offload(gain, linked, max_power, demand, dt, BANDWIDTH_HZ, NOISE_W)
        at_limit = found.power_W.sum(axis=2) >= max_power * (1 - 1e-9)
        split = np.sum(found.power_W > 1e-6 * max_power[None, :, None], axis=2) >= 2
        coupled += int(np.any(at_limit & split))
    assert coupled >= 6


def test_nodes_on_separate_access_points_are_independent_macs():
    """Each node linked to one of two APs: two independent MACs, the energy of solving each alone."""
    gain, linked, max_power, demand, dt = instance(13, 4, 2, load=MODERATE)
    linked = np.array([[True, False], [True, False], [False, True], [False, True]])
    together = mac.offload(gain, linked, max_power, demand, dt, BANDWIDTH_HZ, NOISE_W)
    apart = sum(mac.offload(gain[:, rows][:, :, [a]], True, max_power[rows], demand[rows], dt, BANDWIDTH_HZ,
                            NOISE_W).energy_J for a, rows in ((0, [0, 1]), (1, [2, 3])))
    assert together.energy_J == pytest.approx(apart, rel=1e-9)


def test_a_node_with_data_and_no_link_is_refused():
    gain, linked, max_power, demand, dt = instance(14, 2, 2, load=MODERATE)
    with pytest.raises(SolverError, match="no link"):
        mac.offload(gain, np.array([[True, True], [False, False]]), max_power, demand, dt, BANDWIDTH_HZ, NOISE_W)


# --------------------------------------------------------------------------- through the pipeline


def two_ap_raw(count: int, *, intervals: int = 60, links=None, method: str = "auto") -> dict:
    """tests/test_networks.py's line of nodes, with two access points 5 km apart."""
    raw = {
        "name": f"line-of-{count}-two-aps",
        "horizon": "20 min",
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "path_loss_exponent": 1.5},
        "node_defaults": {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB",
                          "drag": {"parasitic": 9.26e-4, "induced": 2250}, "altitude": "1000 m",
                          "speed": "65 km/h"},
        "nodes": [{"id": f"U{i + 1}", "lateral": f"{600 * (i + 1)} m", "data": "4 MB"} for i in range(count)],
        "access_points": [{"id": "A", "position": ["0 m", "0 m", "0 m"]},
                          {"id": "B", "position": ["5 km", "0 m", "0 m"]}],
        "solver": {"intervals": intervals, "method": method},
    }
    if links is not None:
        raw["links"] = links
    else:
        raw["relaying"] = False
    return raw


def build(raw: dict):
    from aerocomm_cli.model.problem import build_problem
    from aerocomm_cli.scenario import scenario_from_dict

    return build_problem(scenario_from_dict(raw))


def two_ap_network(count: int, **options):
    return build(two_ap_raw(count, **options))


def arrays_of(problem):
    K = problem.intervals
    aps = problem.access_point_ids
    linked = np.array([[(n.id, ap) in problem.links for ap in aps] for n in problem.nodes])
    gain = np.ones((K, len(problem.nodes), len(aps)))
    for i, node in enumerate(problem.nodes):
        for a, ap in enumerate(aps):
            if linked[i, a]:
                gain[:, i, a] = np.broadcast_to(problem.link_gain(node.id, ap, node.cell_midpoints_m(K)), (K,))
    return (gain, linked, np.array([n.max_power_W for n in problem.nodes]),
            np.array([n.data_bits for n in problem.nodes]), problem.horizon_s / K, problem.bandwidth_Hz,
            problem.noise_power_W)


@pytest.mark.parametrize("links", [None, [["U1", "A"], ["U1", "B"], ["U2", "B"], ["U3", "A"], ["U3", "B"]]])
def test_two_access_points_through_the_pipeline(links):
    from aerocomm_cli import pipeline

    problem = two_ap_network(3, intervals=240, links=links)
    assert mac.unsuitable(problem) is None
    solved = pipeline.solve(problem)
    assert solved.method == "mac" and solved.certified_global
    assert not solved.failures
    assert {(link.source, link.receiver) for link in solved.links} == set(problem.links)
    expected = reference_energy_J(*arrays_of(problem))
    assert solved.transmit_J == pytest.approx(expected, rel=1e-5)
    for node in problem.nodes:
        assert solved.node(node.id).delivered_bits == pytest.approx(node.data_bits, rel=1e-6)


def test_a_static_sensor_among_uavs_through_the_pipeline():
    """A ground sensor between the two APs among two UAVs: zero speed, power on both of its links,
    and the optimum is the NLP's."""
    from aerocomm_cli import pipeline

    raw = two_ap_raw(2, intervals=240)
    raw["nodes"].append({"id": "S", "position": ["2.5 km", "800 m", "0 m"], "data": "10 MB", "max_power": "2 W"})
    problem = build(raw)
    assert problem.node("S").static and mac.unsuitable(problem) is None
    solved = pipeline.solve(problem)
    assert solved.method == "mac" and not solved.failures
    assert np.all(solved.node("S").speed_mps == 0)
    assert all(np.any(solved.link("S", ap).power_W > 0.1) for ap in ("A", "B"))
    assert solved.transmit_J == pytest.approx(reference_energy_J(*arrays_of(problem)), rel=1e-5)


def test_two_access_points_agree_with_the_transcription():
    from aerocomm_cli import pipeline

    exact = pipeline.solve(two_ap_network(3, intervals=60))
    general = pipeline.solve(two_ap_network(3, intervals=60, method="transcription"))
    assert exact.method == "mac" and general.method == "transcription"
    assert exact.transmit_J == pytest.approx(general.transmit_J, rel=1e-6)


def test_what_mac_does_not_solve():
    assert "two or more nodes" in mac.unsuitable(two_ap_network(1))
    assert "relaying" in mac.unsuitable(two_ap_network(2, links=[["U1", "A"], ["U2", "U1"]]))
    raw = two_ap_raw(2)
    raw["nodes"][0] |= {"speed": {"min": "30 km/h", "max": "100 km/h"}, "initial_speed": "65 km/h"}
    assert "fixed speeds, U1" in mac.unsuitable(build(raw))


def test_where_the_optimum_needs_equal_prices_the_decoding_orders_are_time_shared():
    """The optimum of this instance time-shares a face of an AP's region: at Ipopt's optimum two
    data prices agree to 1e-11, where the dual is not differentiable. ``mac`` gives them one price
    and shares the two decoding orders in time, and meets the NLP."""
    gain, linked, max_power, demand, dt = instance(203, 4, 2, load=HIGH, heavy=1)
    found = mac.offload(gain, linked, max_power, demand, dt, BANDWIDTH_HZ, NOISE_W)
    assert found.certified
    assert len(np.unique(found.price_J_per_bit)) == 3
    np.testing.assert_allclose(found.rate_bps.sum(axis=(0, 2)) * dt, demand, rtol=1e-8)
    expected = reference_energy_J(gain, linked, max_power, demand, dt, BANDWIDTH_HZ, NOISE_W)
    assert found.energy_J == pytest.approx(expected, rel=1e-6)
