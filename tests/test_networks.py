"""Networks: the paper's two-node MAC, relaying, buffers, thrust bounds, lazy faces."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import yaml

import reference as ref
from aerocomm_cli import pipeline
from aerocomm_cli.analysis.capacity import network_capacity, single_node_capacity
from aerocomm_cli.cli import app
from aerocomm_cli.errors import InfeasibleError
from aerocomm_cli.io.hdf5 import read_solution
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario, scenario_from_dict
from conftest import MAC, PAPER_FIXED, PAPER_SINGLE, SCENARIOS, problem_of, solve, the_result

RELAY = SCENARIOS / "relay_far_node.yaml"


@pytest.fixture
def mac(mac_solution):
    return mac_solution


@pytest.fixture(scope="module")
def relay():
    return solve(RELAY)


def network(count: int, *, speed="65 km/h", relaying=True, intervals=60, data="4 MB", **solver):
    """A line of ``count`` nodes ever further to the side of the AP."""
    raw = {
        "name": f"line-of-{count}",
        "horizon": "20 min",
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "path_loss_exponent": 1.5},
        "node_defaults": {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB",
                          "drag": {"parasitic": 9.26e-4, "induced": 2250}, "altitude": "1000 m", "speed": speed},
        "nodes": [{"id": f"U{i + 1}", "lateral": f"{600 * (i + 1)} m", "data": data} for i in range(count)],
        "relaying": relaying,
        "solver": {"intervals": intervals, **solver},
    }
    return build_problem(scenario_from_dict(raw))


# --------------------------------------------------------------------------- the paper's MAC


def test_paper_two_node_mac_energies(mac):
    assert mac.method == "mac"  # exact: its optimum is a corner of the capacity region
    assert mac.certified_global  # fixed speeds: convex in powers and rates
    assert mac.node("U1").transmit_J == pytest.approx(ref.PAPER_MAC_U1_TRANSMIT_J, rel=ref.MAC_RTOL)
    assert mac.node("U2").transmit_J == pytest.approx(ref.PAPER_MAC_U2_TRANSMIT_J, rel=ref.MAC_RTOL)


def test_paper_two_node_mac_decodes_the_disadvantaged_node_last(mac):
    (order,) = mac.decoding
    assert order.receiver == "AP" and order.transmitters == ("U1", "U2")
    both = np.isfinite(order.rho)
    assert both.sum() > 100  # they share the band for most of the flight
    assert np.max(np.abs(order.rho[both])) <= 0.01
    assert np.all(order.rank[both, 1] == 1)  # U2 decoded last, interference-free


@pytest.mark.parametrize("intervals", [400, 2400])
def test_the_mac_method_agrees_with_the_transcription(intervals):
    exact = solve(MAC, f"solver.intervals={intervals}")
    general = solve(MAC, f"solver.intervals={intervals}", "solver.method=transcription")
    assert exact.method == "mac" and general.method == "transcription"
    assert exact.certified_global and general.certified_global
    assert exact.transmit_J == pytest.approx(general.transmit_J, rel=1e-6)
    for node in ("U1", "U2"):
        assert exact.node(node).transmit_J == pytest.approx(general.node(node).transmit_J, rel=1e-4)
        assert exact.node(node).delivered_bits == pytest.approx(25 * 8e6, rel=1e-6)


def test_nearly_equal_channels_are_solved_by_mac_itself():
    """Nearly equal channels, a near tie of the prices: ``mac`` solves the problem itself, certified,
    without handing it to the transcription, and agrees with it."""
    overrides = ("nodes.U1.lateral=500 m", "nodes.U2.lateral=520 m", "nodes.U2.data=24 MB")
    chosen = solve(MAC, *overrides)
    assert chosen.method == "mac"
    general = solve(MAC, *overrides, "solver.method=transcription")
    assert chosen.transmit_J == pytest.approx(general.transmit_J, rel=1e-6)
    assert chosen.status == "optimal" and chosen.certified_global


def test_rho_is_recomputed_from_the_corner_points(mac):
    """Independent: rho from R(1), R(2) of the paper's Fig. 2 with positions integrated here."""
    v = 65 / 3.6
    t = mac.time_s
    midpoint = -600 * v + v * 0.5 * (t[1:] + t[:-1])
    snr = {n: 1 / (1e-10 * (1000.0**2 + lateral**2 + midpoint**2) ** 1.5) * mac.link(n, "AP").power_W
           for n, lateral in (("U1", 0.0), ("U2", 1000.0))}
    r1 = mac.link("U1", "AP").rate_bps
    r1_decoded_last = 1e5 * np.log2(1 + snr["U1"])
    r1_decoded_first = 1e5 * np.log2(1 + snr["U1"] / (1 + snr["U2"]))
    both = (r1 > 10) & (mac.link("U2", "AP").rate_bps > 10)
    rho = (r1[both] - r1_decoded_first[both]) / (r1_decoded_last[both] - r1_decoded_first[both])
    assert np.max(np.abs(rho)) < 0.01


def test_every_face_of_the_capacity_region_holds(mac, relay):
    """Re-check with itertools, gains from positions in the solution, independent of the solver."""
    for solution, problem in ((mac, problem_of(MAC)), (relay, problem_of(RELAY))):
        # Positions (x, y, z) at the interval midpoints: the paths are straight lines along x.
        mid = {n.id: 0.5 * (n.position_m[1:] + n.position_m[:-1]) for n in solution.nodes}
        for receiver in problem.receivers:
            incoming = [link for link in solution.links if link.receiver == receiver]
            for size in range(1, len(incoming) + 1):
                for subset in itertools.combinations(incoming, size):
                    received = 0.0
                    for link in subset:
                        end = np.zeros(3) if receiver == "AP" else mid[receiver]
                        d2 = np.sum((mid[link.source] - end) ** 2, axis=-1)
                        received = received + d2**-1.5 * link.power_W
                    bound = 1e5 * np.log2(1 + received / 1e-10)
                    total = sum(link.rate_bps for link in subset)
                    assert np.max(total - bound) < 1e-5 * 1e5, (receiver, [link.name for link in subset])


def test_one_silent_node_leaves_the_other_its_single_link_optimum():
    alone = solve(PAPER_FIXED, "nodes.U1.data=25 MB")
    pair = solve(MAC, "nodes.U2.data=0")
    assert pair.node("U1").transmit_J == pytest.approx(alone.transmit_J, rel=2e-3)
    assert pair.node("U2").transmit_J == pytest.approx(0.0, abs=1.0)


# --------------------------------------------------------------------------- relaying


def test_relaying_saves_energy_and_relays_data(relay):
    direct = solve(RELAY, "relaying=false")
    assert relay.certified_global and direct.certified_global
    assert relay.transmit_J < 0.8 * direct.transmit_J
    assert relay.node("U1").relayed_bits > 0.5 * relay.node("U2").data_bits
    assert relay.node("U1").delivered_bits == pytest.approx(
        relay.node("U1").data_bits + relay.node("U1").relayed_bits, rel=1e-6)
    assert direct.node("U1").relayed_bits == 0.0


def test_relaying_never_costs_more_than_direct_links():
    for path in (MAC, RELAY):
        with_relays = solve(path, "relaying=true")
        without = solve(path, "relaying=false")
        assert with_relays.total_J <= without.total_J * (1 + 1e-6)


def test_buffers_start_full_stay_in_bounds_and_end_empty(relay):
    for node in relay.nodes:
        assert node.buffer_bits[0] == node.data_bits
        assert node.buffer_bits.min() >= -1e-6 * node.data_bits
        assert node.buffer_bits.max() <= 8e9
        assert abs(node.buffer_bits[-1]) <= 1e-6 * node.data_bits
    # Decode-and-forward: the relay never sends more than it has received plus its own data.
    u1 = relay.node("U1")
    dt = np.diff(relay.time_s)
    received = np.cumsum(relay.link("U2", "U1").rate_bps * dt)
    sent = np.cumsum(relay.link("U1", "AP").rate_bps * dt)
    assert np.all(sent <= u1.data_bits + received + 1e-6 * u1.data_bits)


def test_a_node_flying_the_other_way_gives_the_mirrored_answer(mac):
    mirrored = solve(MAC, "nodes.U2.path={start: 10833.333333333334, end: -10833.333333333334}")
    np.testing.assert_allclose(mirrored.node("U2").position_m[:, 0], mac.node("U2").position_m[::-1, 0], rtol=0,
                               atol=1e-6)
    assert mirrored.total_J == pytest.approx(mac.total_J, rel=1e-6)


def test_opposite_directions_change_relaying_geometry():
    same = solve(RELAY)
    opposite = solve(RELAY, "nodes.U2.path={start: 10833.333333333334, end: -10833.333333333334}")
    assert opposite.check["face_violation_rel"] < 1e-6
    # Meeting only once mid-flight, U2 relays less and spends more than flying alongside U1.
    assert opposite.node("U1").relayed_bits < same.node("U1").relayed_bits
    assert opposite.transmit_J > same.transmit_J


# --------------------------------------------------------------------------- variable speed, thrust


def test_a_one_node_network_equals_the_single_node_methods():
    position = solve(PAPER_SINGLE)
    transcription = solve(PAPER_SINGLE, "solver.method=transcription", "relaying=true")
    assert transcription.total_J == pytest.approx(position.total_J, rel=0.005)


def test_variable_speed_network_is_local_and_no_worse_than_fixed_speeds(mac):
    free = solve(MAC, "node_defaults.speed={min: 30 km/h, max: 100 km/h}", "solver.multistart=2")
    assert not free.certified_global
    assert free.stats.starts == 3 and 1 <= free.stats.starts_converged <= 3  # fixed, one perturbed, each node alone
    assert free.stats.objective_spread_J >= 0.0
    fixed_start = solve(MAC, "node_defaults.speed={min: 30 km/h, max: 100 km/h}")
    assert free.total_J <= fixed_start.total_J * (1 + 1e-9)
    assert free.transmit_J < mac.transmit_J  # slowing near the AP helps both


def test_inactive_thrust_bounds_change_nothing():
    free = solve(PAPER_SINGLE, "solver.method=transcription")
    bounded = solve(PAPER_SINGLE, "nodes.U1.thrust={min: -100 N, max: 100 N}")
    assert bounded.method == "transcription"
    assert bounded.total_J == pytest.approx(free.total_J, rel=1e-6)


def test_active_thrust_bounds_are_respected_and_cost_propulsion():
    free = solve(PAPER_SINGLE, "solver.method=transcription")
    no_reverse = solve(PAPER_SINGLE, "nodes.U1.thrust={min: 0 N, max: 100 N}")
    thrust = no_reverse.node("U1").thrust_N
    assert free.node("U1").thrust_N.min() < -1.0  # unbounded, it brakes hard before the AP
    assert thrust.min() >= -1e-6
    assert np.sum(np.abs(thrust) < 1e-3) >= 1  # the bound is active
    assert no_reverse.propulsion_J > free.propulsion_J
    assert no_reverse.total_J > free.total_J


def test_thrust_limits_that_forbid_slow_flight_shrink_the_capacity():
    with pytest.raises(InfeasibleError, match=r"U1 must offload 75\.00 MB but .* thrust bounds at most 6\d\.\d\d MB"):
        solve(PAPER_SINGLE, "nodes.U1.thrust={min: -100 N, max: 10 N}")


# --------------------------------------------------------------------------- capacity region faces


def test_lazy_faces_give_the_same_optimum_as_all_faces():
    everything = pipeline.solve(network(5, subset_constraints="all", method="transcription"))
    lazy = pipeline.solve(network(5, subset_constraints="lazy", method="transcription"))
    assert lazy.total_J == pytest.approx(everything.total_J, rel=1e-6)
    assert lazy.stats.face_constraints < everything.stats.face_constraints
    assert lazy.check["face_violation_rel"] < 1e-6


def test_six_relaying_nodes_at_200_intervals():
    problem = network(6, intervals=200)
    solution = pipeline.solve(problem)
    assert solution.certified_global
    assert solution.stats.face_constraints < 200 * (63 + 6 * 31)  # auto chose lazy faces
    assert solution.check["face_violation_rel"] < 1e-6
    assert not solution.failures
    assert sum(node.relayed_bits for node in solution.nodes) > 4 * 8e6  # the outer nodes relay inwards
    direct = pipeline.solve(network(6, intervals=200, relaying=False))
    assert solution.total_J < direct.total_J


# --------------------------------------------------------------------------- network capacity


def test_network_capacity_of_one_node_is_its_single_node_limit():
    problem = problem_of(PAPER_SINGLE)
    limits = network_capacity(problem)
    single = single_node_capacity(problem)
    assert limits.fixed_speed_scale * 75 * ref.MB == pytest.approx(single.fixed_speed_bits, rel=2e-3)
    assert limits.variable_speed_scale * 75 * ref.MB == pytest.approx(single.variable_speed_bits, rel=5e-3)


def test_network_capacity_separates_feasible_from_infeasible_loads():
    scale = network_capacity(problem_of(MAC)).fixed_speed_scale
    assert scale > 1
    solve(MAC, f"node_defaults.data={0.99 * scale * 25e6 * 8}")
    for method in ("auto", "mac", "transcription"):  # decided before any method runs, exactly
        with pytest.raises(InfeasibleError) as raised:
            solve(MAC, f"node_defaults.data={1.01 * scale * 25e6 * 8}", f"solver.method={method}")
        assert (f"U1 and U2 must offload {2 * 1.01 * scale * 25:.2f} MB together but at their fixed speeds on "
                f"the access point's band at most {2 * scale * 25:.2f} MB") in str(raised.value)


def test_fixed_speed_network_capacity_in_closed_form_equals_the_transcription_maximum():
    from aerocomm_cli.limits import fixed_speed_load_scale
    from aerocomm_cli.methods import transcription

    for overrides in ((), ("nodes.U2.data=5 MB",), ("nodes.U1.data=0",), ("node_defaults.buffer=30 MB",)):
        problem = problem_of(MAC, "solver.intervals=200", *overrides)
        exact = fixed_speed_load_scale(problem, mission=False)  # on the transcription's grid
        by_nlp, _ = transcription.fixed_speed_load_scale(problem)
        assert exact == pytest.approx(by_nlp, rel=1e-6), overrides
    # The paper's MAC: U2's own limit alone would allow 1.34 x 25 MB; together 67.08 MB for both.
    assert fixed_speed_load_scale(problem_of(MAC)) * 50 == pytest.approx(67.08, abs=0.01)


def test_capacity_cli_for_networks(runner):
    result = runner.invoke(app, ["capacity", str(MAC), "--json"])
    assert result.exit_code == 0, result.output
    limits = json.loads(result.stdout)["network"]
    assert limits["fixed_speed_scale"] == pytest.approx(limits["variable_speed_scale"])
    assert limits["fixed_speed_certified_global"] is True


# --------------------------------------------------------------------------- files


def test_hdf5_holds_links_and_the_decoding_order(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(RELAY), "--output", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    assert "relayed" in result.stdout
    solution, text = read_solution(the_result(tmp_path, "relay-far-node") / "solution.h5")
    assert yaml.safe_load(text)["relaying"] is True
    assert {link.name for link in solution.links} == {"U1->AP", "U1->U2", "U2->AP", "U2->U1"}
    assert solution.link("U2", "U1").rate_bps.shape == (200,)
    assert {order.receiver for order in solution.decoding} == {"AP"}
    summary = json.loads((the_result(tmp_path, "relay-far-node") / "summary.json").read_text())
    assert summary["nodes"]["U1"]["relayed_bits"] == pytest.approx(solution.node("U1").relayed_bits)


def test_problems_that_differ_only_in_their_loads_share_the_built_solver(monkeypatch):
    import casadi

    from aerocomm_cli.methods import _ipopt

    _ipopt._SOLVERS.clear()
    built = []
    original = casadi.nlpsol
    monkeypatch.setattr(casadi, "nlpsol", lambda *args, **kwargs: built.append(1) or original(*args, **kwargs))
    first = solve(MAC, "solver.method=transcription", "nodes.U1.data=20 MB", "solver.intervals=200")
    second = solve(MAC, "solver.method=transcription", "nodes.U1.data=22 MB", "solver.intervals=200")
    assert len(built) == 1  # the second load reused the first solver
    _ipopt._SOLVERS.clear()
    fresh = solve(MAC, "solver.method=transcription", "nodes.U1.data=22 MB", "solver.intervals=200")
    assert len(built) == 2
    assert second.total_J == pytest.approx(fresh.total_J, rel=1e-9)
    assert second.node("U1").delivered_bits == pytest.approx(22 * 8e6, rel=1e-9)
    assert first.node("U1").delivered_bits == pytest.approx(20 * 8e6, rel=1e-9)


def test_relaying_with_free_speeds_never_costs_more_than_without():
    """Ipopt alone finds a local optimum with relaying (363.09 kJ) worse than without (353.03 kJ); the
    optimum without relaying is feasible with it, so it competes as a start and relaying costs nothing."""
    free = ("node_defaults.speed={min: 30 km/h, max: 100 km/h}", "node_defaults.initial_speed=65 km/h",
            "solver.intervals=200")
    relayed = solve(MAC, *free, "relaying=true")
    direct = solve(MAC, *free, "relaying=false")
    assert relayed.total_J <= direct.total_J * (1 + 1e-9)
    assert relayed.total_J / 1e3 == pytest.approx(353.03, rel=1e-3)
    assert relayed.stats.starts == 3 and not relayed.failures  # fixed, each alone, no relaying


def test_capacity_table_for_networks(runner):
    result = runner.invoke(app, ["capacity", str(MAC)])
    assert result.exit_code == 0, result.output
    assert "largest feasible scale of all data loads in 20 min" in result.stdout
    assert "fixed cruise speeds" in result.stdout and "1.3416" in result.stdout
    assert "U1: 25.00 MB" in result.stdout and "33.54 MB" in result.stdout


def test_lazy_faces_seeded_weakest_first_need_one_round_on_a_many_node_mac():
    """Without relaying the faces that bind are the chains of the weakest transmitters (the
    least-energy point decodes the weakest last): seeded with them, the lazy NLP needs no
    second round, and it equals the NLP with every one of the 63 faces."""
    lazy = pipeline.solve(network(6, relaying=False, intervals=150, subset_constraints="lazy", method="transcription"))
    everything = pipeline.solve(network(6, relaying=False, intervals=150, subset_constraints="all",
                                       method="transcription"))
    exact = pipeline.solve(network(6, relaying=False, intervals=150))
    assert exact.method == "mac"  # the price search converges on six equal nodes
    assert exact.total_J == pytest.approx(everything.total_J, rel=1e-7)
    assert lazy.stats.rounds == 1
    assert lazy.stats.face_constraints < everything.stats.face_constraints / 3
    assert lazy.total_J == pytest.approx(everything.total_J, rel=1e-7)
    assert lazy.check["face_violation_rel"] < 1e-6 and not lazy.failures


def test_a_network_without_data_verifies():
    solution = solve(MAC, "nodes.U1.data=0", "nodes.U2.data=0", "solver.intervals=50")
    assert solution.status == "optimal", solution.failures
