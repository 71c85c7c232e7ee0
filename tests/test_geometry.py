"""Networks as they are flown: 3-D paths, circles, static nodes, several access points,
explicit links and the final-speed convention, with the same guarantees as the paper's geometry."""

from __future__ import annotations

import copy
import math

import h5py
import numpy as np
import pytest
import yaml

from aerocomm_cli import api, pipeline
from aerocomm_cli.core import geometry
from aerocomm_cli.cli import app
from aerocomm_cli.io.hdf5 import load_result
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario, scenario_from_dict
from aerocomm_cli.verification.verify import verify
from conftest import PAPER_SINGLE, SCENARIOS, problem_of, solve, the_result

FERRY = SCENARIOS / "ground_sensors_ferry.yaml"
SPLIT = SCENARIOS / "split_over_two_relays.yaml"
CHAIN = SCENARIOS / "relay_chain.yaml"
TWO_APS = SCENARIOS / "two_access_points.yaml"
CIRCLE = SCENARIOS / "loiter_circle.yaml"
RELAY = SCENARIOS / "relay_far_node.yaml"
NEW_SCENARIOS = (FERRY, SPLIT, CHAIN, TWO_APS, CIRCLE)

RADIO = {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "antenna_gain": 1, "path_loss_exponent": 1.5}
AIRFRAME = {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB", "drag": {"parasitic": 9.26e-4, "induced": 2250}}
HALF_PATH_M = 600 * 65 / 3.6  # the paper's path: 20 min at 65 km/h, symmetric about the AP


def raw_of(path, *overrides):
    from aerocomm_cli.scenario import read_yaml_mapping, resolve_overrides

    return resolve_overrides(read_yaml_mapping(path), list(overrides), str(path))


def solve_raw(raw):
    return pipeline.solve(build_problem(scenario_from_dict(copy.deepcopy(raw))))


def paper_node(**changes):
    node = {"id": "U1", "speed": {"min": "30 km/h", "max": "100 km/h"}, "initial_speed": "65 km/h", "data": "75 MB",
            **AIRFRAME, **changes}
    if "path" not in node:  # the default path, along x at the node's altitude
        node["altitude"] = "1000 m"
    return node


def scenario(nodes, **top):
    return {"name": "t", "horizon": "20 min", "radio": dict(RADIO), "nodes": nodes,
            "solver": {"intervals": 400}, **top}


# --------------------------------------------------------------------------- the shipped scenarios


@pytest.fixture(scope="module")
def shipped():
    return {path.stem: solve(path) for path in NEW_SCENARIOS}


@pytest.mark.parametrize("path", NEW_SCENARIOS, ids=lambda path: path.stem)
def test_every_shipped_network_solves_verified_and_delivers_everything(shipped, path):
    solution = shipped[path.stem]
    assert solution.status == "optimal" and not solution.failures, solution.failures
    assert solution.certified_global, solution.method
    demand = sum(node.data_bits for node in solution.nodes)
    assert sum(node.delivered_bits for node in solution.nodes) == pytest.approx(demand, rel=1e-6)
    for node in solution.nodes:
        assert node.buffer_bits[-1] == pytest.approx(0.0, abs=1e-6 * demand)


def test_the_methods_auto_chooses_on_the_new_geometry(shipped):
    assert shipped["ground_sensors_ferry"].method == "ferry"
    assert shipped["two_access_points"].method == "dual"
    assert shipped["loiter_circle"].method == "dual"


def test_the_ferry_collects_within_its_buffer_and_static_nodes_stay_put(shipped):
    ferry = shipped["ground_sensors_ferry"]
    relay = ferry.node("R")
    assert relay.relayed_bits == pytest.approx(20 * 8e6, rel=1e-6)
    assert relay.buffer_bits.max() <= 15 * 8e6 * (1 + 1e-6)
    assert relay.buffer_bits.max() >= 14.9 * 8e6  # the 15 MB buffer binds: R forwards while it collects
    for sensor_id, x_m in (("S1", -19_200.0), ("S2", -18_200.0)):
        sensor = ferry.node(sensor_id)
        assert sensor.propulsion_J == 0.0 and np.all(sensor.speed_mps == 0.0)
        np.testing.assert_array_equal(sensor.position_m, np.tile([x_m, 0.0, 0.0], (len(ferry.time_s), 1)))
        assert sensor.delivered_bits == 0.0  # no link of theirs reaches the AP
    np.testing.assert_allclose(relay.position_m[0], [-19_200.0, 0.0, 1000.0])
    np.testing.assert_allclose(relay.position_m[-1], [0.0, 0.0, 1000.0], atol=1e-6)


def test_the_ferry_method_agrees_with_the_general_methods_and_is_never_worse(shipped):
    exact = shipped["ground_sensors_ferry"]
    ipopt = solve(FERRY, "solver.method=position")
    assert exact.total_J == pytest.approx(ipopt.total_J, rel=1e-6)
    assert exact.stats.duality_gap_J <= 1e-8 * exact.total_J
    local = solve(FERRY, "solver.method=transcription")
    assert not local.certified_global
    assert exact.total_J == pytest.approx(local.total_J, rel=1e-3)
    # The two discretize differently (cells of the path against intervals of time): the exact
    # method may be above the transcription by no more than that difference.
    assert exact.total_J <= local.total_J * (1 + 1e-4)


def test_the_ferry_at_fixed_speed_is_the_same_convex_problem_for_both_methods():
    fixed = ("nodes.R.speed=16 m/s",)
    exact, transcribed = solve(FERRY, *fixed), solve(FERRY, *fixed, "solver.method=transcription")
    assert exact.method == "ferry" and transcribed.certified_global
    assert exact.total_J == pytest.approx(transcribed.total_J, rel=1e-6)


def test_the_two_access_point_node_splits_its_power_where_both_are_in_reach(shipped):
    solution = shipped["two_access_points"]
    to_a, to_b = solution.link("U1", "A"), solution.link("U1", "B")
    both = (to_a.power_W > 1e-3) & (to_b.power_W > 1e-3)
    assert both.any() and (to_a.power_W > 1e-3).sum() > both.sum()
    # Water-filling over the two bands: where both carry power their water levels are equal.
    midpoint = 0.5 * (solution.node("U1").position_m[1:] + solution.node("U1").position_m[:-1])
    level = {}
    for ap, link in (("A", to_a), ("B", to_b)):
        d2 = np.sum((midpoint - dict(A=[-4e3, -2e3, 0], B=[4e3, 2e3, 0])[ap]) ** 2, axis=1)
        level[ap] = link.power_W + 1e-10 * d2**1.5
    below_cap = both & (to_a.power_W + to_b.power_W < 100 - 1e-6)
    np.testing.assert_allclose(level["A"][below_cap], level["B"][below_cap], rtol=1e-9)


@pytest.mark.parametrize("method", ["position", "transcription"])
def test_the_two_access_point_node_agrees_with_the_general_methods(shipped, method):
    other = solve(TWO_APS, f"solver.method={method}")
    tolerance = 1e-6 if method == "position" else 1e-3  # the same cells, or a time grid
    assert other.total_J == pytest.approx(shipped["two_access_points"].total_J, rel=tolerance)


# --------------------------------------------------------------------------- equivalences


def test_todays_form_and_the_new_coordinates_give_identical_results():
    old = solve(PAPER_SINGLE)
    new = solve_raw(scenario(
        [paper_node(path={"from": [-HALF_PATH_M, 0, 1000], "to": [HALF_PATH_M, 0, 1000]})],
        access_points=[{"id": "AP", "position": [0, 0, 0]}]))
    assert new.total_J == old.total_J
    np.testing.assert_array_equal(new.node("U1").power_W, old.node("U1").power_W)


def test_an_along_track_path_is_a_segment_parallel_to_x():
    problem = build_problem(load_scenario(PAPER_SINGLE, ["nodes.U1.lateral=300 m"])[0])
    assert problem.nodes[0].path == geometry.Polyline(((-HALF_PATH_M, 300.0, 1000.0), (HALF_PATH_M, 300.0, 1000.0)))


def test_explicit_links_equal_to_relayings_full_set_give_the_same_optimum():
    relaying = solve(RELAY)
    explicit = solve(RELAY, "relaying=false", "links=[[U1, AP], [U1, U2], [U2, AP], [U2, U1]]")
    assert explicit.total_J == pytest.approx(relaying.total_J, rel=1e-9)


def test_removing_a_link_never_lowers_the_energy():
    full = solve(RELAY).transmit_J
    for links in ("[[U1, AP], [U2, AP], [U2, U1]]", "[[U1, AP], [U2, AP]]", "[[U1, AP], [U2, U1]]"):
        assert solve(RELAY, "relaying=false", f"links={links}").transmit_J >= full * (1 - 1e-7), links


@pytest.mark.parametrize("speed", [{"min": "30 km/h", "max": "100 km/h"}, "65 km/h"], ids=["dual", "waterfill"])
def test_two_access_points_at_one_place_equal_one_with_twice_the_band_and_the_noise(speed):
    node = paper_node(speed=speed)
    two = solve_raw(scenario([node], access_points=[{"id": "A", "position": [0, 0, 0]},
                                                   {"id": "B", "position": [0, 0, 0]}]))
    wide_radio = {**RADIO, "noise_power": "2e-10 W", "bandwidth": "200 kHz"}
    one = solve_raw({**scenario([node]), "radio": wide_radio})
    assert two.total_J == pytest.approx(one.total_J, rel=1e-9)
    np.testing.assert_allclose(two.link("U1", "A").power_W, two.link("U1", "B").power_W, rtol=1e-9, atol=1e-12)


def test_a_circle_agrees_with_a_fine_polygon_of_itself():
    circle = solve(CIRCLE)
    angle = np.linspace(0.0, 3 * math.pi, 1081)  # 1.5 turns, 720 chords a turn
    waypoints = [[3000 + 2000 * math.cos(a), 2000 * math.sin(a), 1000.0] for a in angle]
    polygon = solve(CIRCLE, f"nodes.U1.path={{waypoints: {waypoints}}}",
                    f"nodes.U1.initial_speed={circle.node('U1').speed_mps[0]}")
    assert polygon.total_J == pytest.approx(circle.total_J, rel=1e-3)


def test_a_polyline_agrees_with_a_fine_subdivision_of_itself():
    corners = np.array([[-8000.0, -2000.0, 1000.0], [0.0, 1500.0, 1200.0], [9000.0, 0.0, 900.0]])
    fine = np.concatenate([np.linspace(corners[i], corners[i + 1], 60, endpoint=False) for i in range(2)]
                          + [corners[-1:]])
    results = [solve_raw(scenario([paper_node(data="40 MB", path={"waypoints": points.tolist()},
                                              initial_speed="55 km/h")]))
               for points in (corners, fine)]
    assert results[0].total_J == pytest.approx(results[1].total_J, rel=1e-3)
    assert results[0].status == "optimal" and not results[0].failures


def test_geometry_is_exact_where_it_can_be():
    circle = geometry.Circle((1.0, 2.0), 3.0, 4.0, math.pi / 2, 0.5, -1)
    assert circle.length_m == pytest.approx(3 * math.pi)
    np.testing.assert_allclose(geometry.points(circle, [0.0, 3 * math.pi]), [[1, 5, 4], [1, -1, 4]], atol=1e-12)
    line = geometry.Polyline(((0, 0, 0), (3, 4, 0), (3, 4, 10)))
    np.testing.assert_allclose(geometry.points(line, [2.5, 10.0]), [[1.5, 2, 0], [3, 4, 5]])
    assert geometry.closest_approach_m(np.array([[0.0, 0.0, 7.0]]), line.polyline()) == pytest.approx(5.0)


def test_segment_distances_match_brute_force():
    rng = np.random.default_rng(7)
    for trial in range(40):
        a, b = rng.normal(size=(2, 3)), rng.normal(size=(2, 3))
        if trial % 4 == 0:
            b[1] = b[0]  # a point
        s = np.linspace(0, 1, 601)[:, None]
        brute = np.min(np.linalg.norm((a[0] + s * (a[1] - a[0]))[:, None] - (b[0] + s * (b[1] - b[0]))[None], axis=-1))
        exact = geometry.closest_approach_m(a, b)
        assert exact <= brute + 1e-12 and brute - exact < 5e-3


# --------------------------------------------------------------------------- final speed


def test_final_speed_initial_returns_to_the_initial_speed_and_costs_no_less():
    free = solve(PAPER_SINGLE)
    held = solve(PAPER_SINGLE, "nodes.U1.final_speed=initial")
    assert held.node("U1").speed_mps[-1] == pytest.approx(65 / 3.6, rel=1e-12)
    assert held.total_J > free.total_J
    assert held.status == "optimal" and not held.failures


@pytest.mark.parametrize("method", ["position", "transcription"])
def test_a_given_final_speed_agrees_across_methods(method):
    exact = solve(PAPER_SINGLE, "nodes.U1.final_speed=80 km/h")
    other = solve(PAPER_SINGLE, "nodes.U1.final_speed=80 km/h", f"solver.method={method}")
    assert exact.node("U1").speed_mps[-1] == pytest.approx(80 / 3.6)
    assert other.node("U1").speed_mps[-1] == pytest.approx(80 / 3.6)
    assert other.total_J == pytest.approx(exact.total_J, rel=1e-5 if method == "position" else 2e-3)


# --------------------------------------------------------------------------- capacity and verify


def test_capacity_of_one_node_on_a_circle_and_of_the_ferry_network(runner):
    import json

    result = runner.invoke(app, ["capacity", str(CIRCLE), "--json"])
    assert result.exit_code == 0, result.output
    limits = json.loads(result.stdout)["nodes"]["U1"]
    assert limits["variable_speed_bits"] > limits["fixed_speed_bits"] > 50 * 8e6
    result = runner.invoke(app, ["capacity", str(FERRY), "--json", "--set", "solver.intervals=100"])
    assert result.exit_code == 0, result.output
    network = json.loads(result.stdout)["network"]
    assert network["variable_speed_scale"] >= network["fixed_speed_scale"] > 1.0


def test_verify_recomputes_positions_from_the_path_geometry(tmp_path, runner):
    result = runner.invoke(app, ["solve", str(CIRCLE), "--output", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    file = the_result(tmp_path, "loiter-circle") / "solution.h5"
    with h5py.File(file, "r+") as h5:
        position = h5["position"]  # node x time x xyz; U1 is the only node
        moved = position[()]
        moved[0, :, 1] *= -1  # the circle mirrored: the same distances, the wrong places
        position[...] = moved
    solution, problem = load_result(file)
    assert not verify(problem, solution).passed
    assert runner.invoke(app, ["verify", str(file)]).exit_code == 3


# --------------------------------------------------------------------------- bad input


def _ferry_text(**replace) -> str:
    text = FERRY.read_text()
    for old, new in replace.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


BAD_NETWORKS = [
    pytest.param("links: [[S1, R], [S2, R], [R, AP]]", "links: [[S1, R], [S2, X], [R, AP]]", "links[1][1]",
                 "unknown id 'X'", id="link-to-unknown-id"),
    pytest.param("links: [[S1, R], [S2, R], [R, AP]]", "links: [[S1, R], [Q, R], [R, AP]]", "links[1][0]",
                 "unknown id 'Q'", id="link-from-unknown-id"),
    pytest.param("links: [[S1, R], [S2, R], [R, AP]]", "links: [[S1, R], [S2, R], [R, R], [R, AP]]", "links[2]",
                 "to itself", id="self-link"),
    pytest.param("links: [[S1, R], [S2, R], [R, AP]]", "links: [[S1, R], [S2, R], [R, AP], [AP, R]]", "links[3][0]",
                 "is an access point", id="link-out-of-an-ap"),
    pytest.param("links: [[S1, R], [S2, R], [R, AP]]", "links: [[S1, R], [R, AP]]", "links",
                 "'S2' has 10.00 MB of data but no route to an access point", id="data-without-route"),
    pytest.param("{id: S1, position: [-19.2 km, 0 m, 0 m], data: 10 MB}",
                 "{id: S1, position: [-19.2 km, 0 m, 0 m], data: 10 MB, speed: 1 m/s}", "nodes.S1.speed",
                 "a static node (it has a position) has no speed", id="static-node-with-speed"),
    pytest.param("{id: S1, position: [-19.2 km, 0 m, 0 m], data: 10 MB}",
                 "{id: S1, position: [-19.2 km, 0 m, 0 m], data: 10 MB, path: {start: 0 m, end: 1 km}}",
                 "nodes.S1.position", "a node with 'path' flies: it has no position", id="static-node-with-path"),
    pytest.param("    initial_speed: 16 m/s", "    initial_speed: 16 m/s\n    position: [0 m, 0 m, 1 km]",
                 "nodes.R.position", "it has no position", id="flying-node-with-position"),
    pytest.param("    path: {from: [-19.2 km, 0 m, 1 km], to: [0 m, 0 m, 1 km]}",
                 "    path: {circle: {center: [0 m, 0 m], radius: 0 m, altitude: 1 km}}",
                 "nodes.R.path.circle.radius", "positive length", id="circle-of-zero-radius"),
    pytest.param("    path: {from: [-19.2 km, 0 m, 1 km], to: [0 m, 0 m, 1 km]}",
                 "    path: {waypoints: [[-19.2 km, 0 m, 1 km], [-9 km, 0 m, 1 km], [-9 km, 0 m, 1 km], "
                 "[0 m, 0 m, 1 km]]}",
                 "nodes.R.path.waypoints", "waypoint 2 repeats waypoint 1", id="waypoints-repeat-a-point"),
    pytest.param("{id: S2, position: [-18.2 km, 0 m, 0 m], data: 10 MB}",
                 "{id: S2, position: [-18.2 km, 0 m, 1 km], data: 10 MB}", "nodes.S2.position",
                 "comes to zero distance of 'R'", id="zero-distance-to-a-link-partner"),
    pytest.param("{id: S2, position: [-18.2 km, 0 m, 0 m], data: 10 MB}",
                 "{id: AP, position: [-18.2 km, 0 m, 0 m], data: 10 MB}", "nodes[1].id",
                 "duplicate id 'AP'", id="duplicate-id-across-nodes-and-aps"),
    pytest.param("links: [[S1, R], [S2, R], [R, AP]]", "links: [[S1, R], [S2, R], [R, AP]]\nrelaying: true",
                 "relaying", "not both", id="links-and-relaying"),
]


@pytest.mark.parametrize(("old", "new", "key_path", "message"), BAD_NETWORKS)
def test_a_bad_network_is_refused_naming_the_key_path(tmp_path, old, new, key_path, message):
    from test_bad_input import bad_file, names_key

    line, _ = bad_file(tmp_path, _ferry_text(**{old: new}))
    assert names_key(line, key_path), line
    assert message in line, line


def test_a_fixed_speed_that_does_not_fly_a_3d_path_in_the_horizon_names_the_speed_that_would(tmp_path):
    from test_bad_input import bad_file, names_key

    line, _ = bad_file(tmp_path, _ferry_text(**{"    speed: {min: 12 m/s, max: 27.78 m/s}\n    initial_speed: 16 m/s":
                                                "    speed: 15 m/s"}))
    assert names_key(line, "nodes.R.speed"), line
    assert "the speed that flies it in the horizon is 57.6 km/h (16 m/s; speed: cruise names it)" in line


def test_a_sensor_under_a_fixed_speed_track_at_its_altitude_is_zero_distance_at_an_instant(tmp_path):
    from test_bad_input import bad_file, names_key

    text = _ferry_text(**{"    speed: {min: 12 m/s, max: 27.78 m/s}\n    initial_speed: 16 m/s": "    speed: 16 m/s",
                          "{id: S2, position: [-18.2 km, 0 m, 0 m], data: 10 MB}":
                          "{id: S2, position: [-10 km, 0 m, 1 km], data: 10 MB}"})
    line, _ = bad_file(tmp_path, text)
    assert names_key(line, "nodes.S2.position") and "at some instant" in line, line


def test_node_defaults_give_a_static_node_only_what_it_has():
    problem = build_problem(load_scenario(FERRY)[0])
    sensor = problem.node("S1")
    assert sensor.static and sensor.mass_kg == 0.0 and sensor.max_power_W == 100.0
    assert problem.links == (("S1", "R"), ("S2", "R"), ("R", "AP"))


def test_validate_prints_a_network_that_is_itself_valid(runner, tmp_path):
    result = runner.invoke(app, ["validate", str(FERRY)])
    assert result.exit_code == 0, result.output
    normalized = yaml.safe_load(result.stdout.split("\n", 1)[1])
    assert normalized["links"] == [["S1", "R"], ["S2", "R"], ["R", "AP"]]
    assert "speed" not in normalized["nodes"][0] and normalized["nodes"][0]["position"] == [-19200.0, 0.0, 0.0]
    copy_path = tmp_path / "again.yaml"
    copy_path.write_text(yaml.safe_dump(normalized))
    assert build_problem(load_scenario(copy_path)[0]).links == build_problem(load_scenario(FERRY)[0]).links


def _diagonal_node(speed) -> dict:
    """A node on a 1.41421 km diagonal in 400 s (cruise 3.5355339059 m/s) at the paper's airframe."""
    return {"name": "diagonal", "horizon": "400 s",
            "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "antenna_gain": 1, "path_loss_exponent": 2},
            "access_point": {"position": ["0 m", "0 m", "0 m"]},
            "nodes": [{"id": "U1", "path": {"from": ["-500 m", "-500 m", "100 m"], "to": ["500 m", "500 m", "100 m"]},
                       "speed": speed, "data": "1 MB", "mass": "3 kg", "max_power": "100 W", "buffer": "1 GB",
                       "drag": {"parasitic": 9.26e-4, "induced": 2250}}]}


def test_a_fixed_speed_typed_to_seven_digits_flies_the_exact_cruise_speed():
    typed = api.solve(api.load(_diagonal_node("3.5355339 m/s")))
    cruise = api.solve(api.load(_diagonal_node("cruise")))
    exact_mps = np.hypot(1000.0, 1000.0) / 400.0
    assert typed.node("U1").speed_mps[1:] == pytest.approx(exact_mps, rel=1e-12)
    assert typed.node("U1").distance_m[-1] == pytest.approx(np.hypot(1000.0, 1000.0), rel=1e-12)
    assert typed.total_J == pytest.approx(cruise.total_J, rel=1e-12)


def test_the_default_path_is_symmetric_about_the_access_point():
    node = problem_of(PAPER_SINGLE, "access_point.position=[5 km, 0 m, 0 m]").nodes[0]
    (start, end) = node.path.waypoints
    assert (start[0] + end[0]) / 2 == pytest.approx(5000.0)
    assert node.path_length_m == pytest.approx(1200 * 65 / 3.6)


def test_sweeping_the_top_speed_of_the_paper_case_keeps_its_path():
    slow, fast = (problem_of(PAPER_SINGLE, f"nodes.U1.speed.max={v} km/h").nodes[0] for v in (80, 120))
    assert slow.path == fast.path
