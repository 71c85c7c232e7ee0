"""``aerocomm compare``: the optimum against today's policies, and the marginal prices of every solve."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import aerocomm_cli as ac
from aerocomm_cli.analysis import compare
from aerocomm_cli import pipeline
from aerocomm_cli.cli import app
from aerocomm_cli.io.hdf5 import read_solution
from conftest import MAC, PAPER_FIXED, PAPER_SINGLE, SCENARIOS, result_folder, the_result

PATH = "{start: -10833.333333333334, end: 10833.333333333334}"
"""The paper's default path written out, so that a change of horizon does not move it."""
LENGTH_M = 21666.666666666668


def solved(path, *overrides):
    return ac.solve(ac.load(path, list(overrides)))


def compared(path, *overrides) -> compare.Comparison:
    optimum = solved(path, *overrides)
    return compare.compare(optimum.problem, optimum)


@pytest.fixture(scope="module")
def mac(mac_solution):
    return compare.compare(mac_solution.problem, mac_solution)


# --------------------------------------------------------------------------- the policies


def test_cruise_waterfill_is_waterfill_at_the_fixed_speed():
    free = compared(PAPER_SINGLE, "nodes.U1.data=50 MB")
    fixed = solved(PAPER_FIXED)  # the same node at a fixed 65 km/h with 50 MB
    assert fixed.method == "waterfill"
    policy = free.policy("cruise-waterfill")
    assert policy.feasible
    assert policy.transmit_total_J == pytest.approx(fixed.transmit_J, rel=1e-12)
    assert policy.propulsion_total_J == pytest.approx(fixed.propulsion_J, rel=1e-12)


SCENARIOS_COMPARED = [
    (PAPER_SINGLE, ("nodes.U1.data=30 MB",)),
    (PAPER_SINGLE, ("nodes.U1.data=50 MB",)),
    (PAPER_SINGLE, ()),
    (MAC, ()),
    (MAC, ("nodes.U2.data=40 MB", "nodes.U1.data=10 MB")),
    (SCENARIOS / "two_access_points.yaml", ()),
    (SCENARIOS / "relay_far_node.yaml", ()),
    (SCENARIOS / "relay_chain.yaml", ()),
    (SCENARIOS / "ground_sensors_ferry.yaml", ("solver.intervals=200",)),
    (SCENARIOS / "split_over_two_relays.yaml", ()),
    (SCENARIOS / "loiter_circle.yaml", ()),
]


@pytest.mark.parametrize(("path", "overrides"), SCENARIOS_COMPARED,
                         ids=[f"{p.stem}{'-' + '-'.join(o) if o else ''}" for p, o in SCENARIOS_COMPARED])
def test_the_optimum_is_never_above_a_feasible_baseline(path, overrides):
    result = compared(path, *overrides)
    best = result.policy("optimal")
    assert best.feasible and result.optimum.certified_global
    for policy in result.policies:
        assert policy.feasible is not None, policy.note  # every policy could be evaluated
        if policy.feasible:
            assert best.total_J <= policy.total_J, policy.name  # exact: no slack for rounding
            slack = 1e-9 if policy.name.startswith("cruise-") and "waterfill" not in policy.name else 1e-8
            # (the solved policies deliver to their solvers' tolerance, the closed forms exactly)
            assert policy.delivered_bits >= policy.data_bits * (1 - slack)
        else:
            assert policy.delivered_bits is None or policy.delivered_bits < policy.data_bits
    assert result.optimum_above == ()
    summary = result.summary()
    assert set(summary["policies"]) == set(result.names)
    json.dumps(summary)  # plain JSON


@pytest.mark.parametrize(("path", "overrides"), [(PAPER_SINGLE, ("nodes.U1.data=50 MB",)), (MAC, ())])
@pytest.mark.parametrize("name", ["cruise-full-power", "cruise-constant-power"])
def test_the_closed_form_policies_agree_on_a_ten_times_finer_grid(path, overrides, name):
    coarse = compared(path, *overrides, "solver.intervals=400").policy(name)
    fine = compared(path, *overrides, "solver.intervals=4000").policy(name)
    assert coarse.feasible and fine.feasible
    assert fine.transmit_total_J == pytest.approx(coarse.transmit_total_J, rel=2e-3)
    for node_id, transmit_J in coarse.transmit_J.items():
        assert fine.transmit_J[node_id] == pytest.approx(transmit_J, rel=2e-3)


def test_full_power_on_one_node_is_the_time_until_the_data_is_sent():
    result = compared(PAPER_SINGLE, "nodes.U1.data=30 MB")
    problem = result.optimum.problem
    node = problem.nodes[0]
    K = problem.intervals
    dt = problem.horizon_s / K
    rate = problem.bandwidth_Hz * np.log2(1 + problem.access_gains(node, node.cell_midpoints_m(K))[0]
                                          * node.max_power_W / problem.noise_power_W)
    sent = np.cumsum(rate * dt)
    k = int(np.searchsorted(sent, node.data_bits))  # the interval in which the data is done
    seconds = k * dt + (node.data_bits - (sent[k - 1] if k else 0.0)) / rate[k]
    policy = result.policy("cruise-full-power")
    assert policy.transmit_J["U1"] == pytest.approx(node.max_power_W * seconds, rel=1e-12)
    cruise = node.cruise_speed_mps(problem.horizon_s)
    assert policy.propulsion_J["U1"] == pytest.approx(problem.horizon_s * cruise * (
        node.parasitic_drag * cruise**2 + node.induced_drag / cruise**2), rel=1e-12)  # v(0) is cruise here


def test_constant_power_on_one_node_delivers_exactly_the_data():
    result = compared(PAPER_SINGLE, "nodes.U1.data=30 MB")
    problem = result.optimum.problem
    node = problem.nodes[0]
    power = result.policy("cruise-constant-power").transmit_J["U1"] / problem.horizon_s
    gain = problem.access_gains(node, node.cell_midpoints_m(problem.intervals))[0]
    bits = np.sum(problem.bandwidth_Hz * np.log2(1 + gain * power / problem.noise_power_W)) * (
        problem.horizon_s / problem.intervals)
    assert bits == pytest.approx(node.data_bits, rel=1e-10)


def test_full_power_on_the_mac_decodes_in_the_optimum_s_order_and_frees_the_band():
    """Brute force: small time steps, U2 decoded last (the optimum's order), each node off once done."""
    K = 40  # coarse, so that the brute force is quick
    small = compared(MAC, f"solver.intervals={K}")
    problem = small.optimum.problem
    (order,) = small.optimum.decoding
    assert np.all(order.rank[np.isfinite(order.rho), 1] == 1)  # U2 decoded last where both send
    dt = problem.horizon_s / K
    snr = [list(problem.link_gain(n.id, "AP", n.cell_midpoints_m(K)) * n.max_power_W / problem.noise_power_W)
           for n in problem.nodes]
    B = problem.bandwidth_Hz
    left = [n.data_bits for n in problem.nodes]
    seconds = [0.0, 0.0]
    steps = 4000
    h = dt / steps
    for k in range(K):
        for _ in range(steps):
            on = [left[0] > 0, left[1] > 0]
            if not (on[0] or on[1]):
                break
            interference = snr[1][k] if on[1] else 0.0
            rates = [B * np.log2(1 + snr[0][k] / (1 + interference)) if on[0] else 0.0,
                     B * np.log2(1 + interference)]
            for i in (0, 1):
                if on[i]:
                    sent = min(rates[i] * h, left[i])
                    seconds[i] += sent / rates[i]
                    left[i] -= sent
    policy = small.policy("cruise-full-power")
    assert policy.feasible
    for i, node in enumerate(problem.nodes):
        assert policy.transmit_J[node.id] == pytest.approx(node.max_power_W * seconds[i], rel=1e-4)


def test_constant_power_on_the_mac_is_each_node_s_least(mac):
    problem = mac.optimum.problem
    K = problem.intervals
    power = np.array([mac.policy("cruise-constant-power").transmit_J[n.id] / problem.horizon_s for n in problem.nodes])
    c = np.array([problem.link_gain(n.id, "AP", n.cell_midpoints_m(K)) / problem.noise_power_W for n in problem.nodes])

    def bits(p):  # U2 decoded last throughout (the optimum's order)
        last = np.log2(1 + c[1] * p[1])
        first = np.log2(1 + c[0] * p[0] / (1 + c[1] * p[1]))
        return problem.bandwidth_Hz * problem.horizon_s / K * np.array([first.sum(), last.sum()])

    assert bits(power) == pytest.approx([n.data_bits for n in problem.nodes], rel=1e-10)
    assert np.all(bits(power * (1 - 1e-6)) < [n.data_bits for n in problem.nodes])  # the least


def test_orthogonal_is_each_node_alone_on_half_the_band(mac):
    problem = mac.optimum.problem
    policy = mac.policy("orthogonal")
    for node in problem.nodes:
        alone = solved(MAC, f"nodes={json.dumps([{'id': node.id, 'lateral': '0 m' if node.id == 'U1' else '1000 m'}])}",
                       "radio.bandwidth=50 kHz", "radio.noise_power=5e-11 W")
        assert policy.transmit_J[node.id] == pytest.approx(alone.transmit_J, rel=1e-9)


def test_an_infeasible_baseline_is_reported_with_what_it_delivers():
    result = compared(PAPER_SINGLE)  # 75 MB: only a variable speed delivers it
    limit_bits = 447_761_992.5  # 55.97 MB at a fixed 65 km/h (the paper: about 56 MB)
    for name in ("cruise-waterfill", "cruise-constant-power", "cruise-full-power"):
        policy = result.policy(name)
        assert policy.feasible is False
        assert policy.delivered_bits == pytest.approx(limit_bits, rel=1e-6)
        assert policy.transmit_total_J == pytest.approx(100 * 1200)  # full power all the way
        assert result.savings(policy) == {"transmit": None, "total": None}


def test_no_relaying_is_compared_where_the_scenario_relays():
    result = compared(SCENARIOS / "relay_far_node.yaml")
    assert "no-relaying" in result.names and "orthogonal" not in result.names
    direct = solved(SCENARIOS / "relay_far_node.yaml", "relaying=false")
    assert result.policy("no-relaying").total_J == pytest.approx(direct.total_J, rel=1e-6)
    assert result.savings(result.policy("no-relaying"))["transmit"] == pytest.approx(1 - 4.745 / 8.046, abs=1e-3)


def test_compare_costs_at_most_three_solves():
    problem = solved(PAPER_SINGLE).problem

    def fastest(run) -> float:
        times = []
        for _ in range(7):
            started = time.perf_counter()
            run()
            times.append(time.perf_counter() - started)
        return min(times)

    one_solve = fastest(lambda: pipeline.solve(problem))
    assert fastest(lambda: compare.compare(problem)) <= 3 * one_solve


# --------------------------------------------------------------------------- prices


def _energy(path, *overrides) -> float:
    return solved(path, *overrides).total_J


@pytest.mark.parametrize(("path", "node_data", "extra"), [
    (PAPER_SINGLE, {"U1": 75}, ()),
    (PAPER_SINGLE, {"U1": 30}, ()),
    (PAPER_FIXED, {"U1": 50}, ()),
    (MAC, {"U1": 25, "U2": 25}, ()),
    (MAC, {"U1": 25, "U2": 25}, ("solver.method=transcription",)),
    (SCENARIOS / "relay_far_node.yaml", {"U1": 5, "U2": 10}, ()),
    (SCENARIOS / "ground_sensors_ferry.yaml", {"S1": 10, "S2": 10}, ("solver.intervals=200",)),
])
def test_the_data_price_is_the_derivative_of_the_energy(path, node_data, extra):
    loads = [f"nodes.{node_id}.data={mb} MB" for node_id, mb in node_data.items()]
    prices = solved(path, *loads, *extra).prices
    assert prices["source"] == "multipliers"
    step_MB = 0.25
    for node_id, mb in node_data.items():
        others = [load for load in loads if not load.startswith(f"nodes.{node_id}.")]
        up = _energy(path, *others, f"nodes.{node_id}.data={mb + step_MB} MB", *extra)
        down = _energy(path, *others, f"nodes.{node_id}.data={mb - step_MB} MB", *extra)
        assert prices["data_J_per_MB"][node_id] == pytest.approx((up - down) / (2 * step_MB), rel=1e-2)


@pytest.mark.parametrize(("path", "fixed_speed"), [(PAPER_SINGLE, False), (PAPER_FIXED, True), (MAC, True)])
def test_the_horizon_price_is_the_derivative_of_the_energy(path, fixed_speed):
    paths = [f"nodes.{node_id}.path={PATH}" for node_id in (("U1", "U2") if path == MAC else ("U1",))]
    prices = solved(path, *paths).prices
    step_s = 2.0

    def at(horizon_s: float) -> float:
        speed = [f"nodes.{p.split('.')[1]}.speed={LENGTH_M / horizon_s}" for p in paths] if fixed_speed else []
        return _energy(path, *paths, *speed, f"horizon={horizon_s} s")

    derivative = (at(1200 + step_s) - at(1200 - step_s)) / (2 * step_s)
    assert prices["horizon_J_per_s"] == pytest.approx(derivative, rel=1e-2)


def test_a_method_without_a_time_multiplier_says_so():
    prices = solved(MAC, "solver.method=transcription").summary()["prices"]
    assert prices["horizon_J_per_s"] is None and prices["data_J_per_MB"]["U1"] > 0


def test_prices_are_in_the_summary_and_the_result_file(tmp_path):
    solution = solved(PAPER_SINGLE)
    solution.save(tmp_path, plots=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["prices"] == solution.prices
    assert summary["prices"]["data_J_per_MB"]["U1"] == pytest.approx(6876.6, rel=1e-4)
    again, _ = read_solution(tmp_path / "solution.h5")
    assert again.prices == solution.prices


# --------------------------------------------------------------------------- the command


def test_compare_command_writes_the_table_json_and_figure(runner, tmp_path):
    result = runner.invoke(app, ["compare", str(MAC), "--output", str(tmp_path)])
    assert result.exit_code == 0, result.output
    for name in ("optimal", "cruise-waterfill", "cruise-constant-power", "cruise-full-power", "orthogonal"):
        assert name in result.output
    assert "J/MB" in result.output and "J/s" in result.output
    folder = the_result(tmp_path, "paper-two-node-mac")
    data = json.loads((folder / "comparison.json").read_text())
    assert (folder / "comparison.png").stat().st_size > 10_000
    assert data["scenario"] == "paper-two-node-mac"
    for policy in data["policies"].values():
        assert set(policy) == {"feasible", "delivered_bits", "energy_J", "nodes", "savings"}
        assert set(policy["energy_J"]) == {"total", "transmit", "propulsion"}
        assert set(policy["nodes"]) == {"U1", "U2"}
        assert set(policy["savings"]) == {"transmit", "total"}
    full = data["policies"]["cruise-full-power"]
    assert full["savings"]["total"] == pytest.approx(
        1 - data["policies"]["optimal"]["energy_J"]["total"] / full["energy_J"]["total"])


def test_compare_json_prints_the_file(runner, tmp_path):
    result = runner.invoke(app, ["compare", str(PAPER_SINGLE), "--json", "--output", str(tmp_path),
                                 "--set", "nodes.U1.data=50 MB"])
    assert result.exit_code == 0, result.output
    printed = json.loads(result.output)
    assert printed == json.loads((result_folder(tmp_path, "paper-single-node", "nodes.U1.data=50 MB") / "comparison.json").read_text())
    assert list(printed["policies"]) == ["optimal", "cruise-waterfill", "cruise-constant-power", "cruise-full-power"]


def test_compare_exits_0_when_only_baselines_are_infeasible(runner, tmp_path):
    result = runner.invoke(app, ["compare", str(PAPER_SINGLE), "--json", "--output", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["policies"]["cruise-full-power"]["feasible"] is False


def test_compare_exit_codes_follow_solve(runner, tmp_path):
    infeasible = runner.invoke(app, ["compare", str(PAPER_SINGLE), "--json", "--output", str(tmp_path),
                                     "--set", "nodes.U1.data=80 MB"])
    assert infeasible.exit_code == 2
    assert json.loads(infeasible.stdout)["status"] == "infeasible"
    bad = runner.invoke(app, ["compare", str(PAPER_SINGLE), "--set", "nodes.U1.data=lots"])
    assert bad.exit_code == 1 and "nodes.U1.data" in bad.output
    assert not (the_result(tmp_path, "paper-single-node")).exists()


# --------------------------------------------------------------------------- sweeps


def test_a_sweep_row_carries_the_comparison(tmp_path):
    from aerocomm_cli.runs import sweep as sweeps
    from aerocomm_cli.runs.sweep.points import COMPARE_COLUMNS

    definition = tmp_path / "savings.yaml"
    definition.write_text(f"name: savings\nbase: {PAPER_SINGLE}\nvary:\n  nodes.U1.data: [30 MB, 50 MB, 70 MB]\n"
                          "outputs: {compare: true}\n")
    loaded = sweeps.load_sweep(definition)
    assert loaded.compare and loaded.columns[-len(COMPARE_COLUMNS):] == COMPARE_COLUMNS
    folder = sweeps.run_sweep(loaded, tmp_path / "out", jobs=1)
    rows = {float(row["nodes.U1.data [MB]"]): row for row in sweeps.read_rows(folder / "sweep.csv")}
    assert (folder / "sweep_savings.png").stat().st_size > 10_000
    direct = compared(PAPER_SINGLE, "nodes.U1.data=50 MB")
    for name in ("cruise-waterfill", "cruise-constant-power", "cruise-full-power"):
        saving = direct.savings(direct.policy(name))
        assert float(rows[50.0][f"{name}_saves_total"]) == pytest.approx(saving["total"], rel=1e-8)
        assert float(rows[50.0][f"{name}_saves_transmit"]) == pytest.approx(saving["transmit"], rel=1e-8)
        assert rows[50.0][f"{name}_feasible"] == "True"
        assert rows[70.0][f"{name}_feasible"] == "False" and rows[70.0][f"{name}_saves_total"] == ""
    assert rows[30.0]["orthogonal_feasible"] == "" and rows[30.0]["no-relaying_saves_total"] == ""  # one node
    assert rows[30.0]["fly-hover-communicate_feasible"] == ""  # fixed-wing: it does not apply


def test_the_shipped_savings_sweep_loads():
    from aerocomm_cli.runs import sweep as sweeps

    loaded = sweeps.load_sweep(SCENARIOS / "sweeps" / "savings.yaml")
    assert loaded.compare and len(loaded.points) == 15
