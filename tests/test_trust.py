"""Independent verification, refinement, hostile input, solver failures."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from aerocomm_cli import pipeline
from aerocomm_cli.runs import sweep
from aerocomm_cli.core import physics
from aerocomm_cli.analysis.capacity import network_capacity, single_node_capacity
from aerocomm_cli.cli import app
from aerocomm_cli.errors import InfeasibleError, SolverError
from aerocomm_cli.io.hdf5 import load_result
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import load_scenario, scenario_from_dict
from aerocomm_cli.verification.verify import verify
from conftest import PAPER_SINGLE, SCENARIOS, once_per_run, the_result

SHIPPED = sorted(path for path in SCENARIOS.glob("*.yaml") if not path.stem.startswith(("swarm_", "mac_64")))
"""The shipped scenarios but the swarms (tests/test_network_method.py; make bench-swarms)."""


@pytest.fixture(scope="module")
def results(tmp_path_factory, worker_id):
    """The folder where ``aerocomm solve`` wrote every scenario of :data:`SHIPPED` (once per run)."""
    def written():
        out = tmp_path_factory.mktemp("results")
        runner = CliRunner()
        for path in SHIPPED:
            result = runner.invoke(app, ["solve", str(path), "--output", str(out), "--no-plots"])
            assert result.exit_code == 0, (path, result.output)
        return out

    return once_per_run(tmp_path_factory, worker_id, "test_trust-results", written)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_every_shipped_result_verifies_with_its_discretization_error(results, runner, path):
    name = scenario_from_dict(yaml.safe_load(path.read_text()), default_name=path.stem).name
    folder = results / name
    summary = json.loads((folder / "summary.json").read_text())
    verification = summary["verification"]
    assert verification["passed"] is True and verification["failures"] == []
    assert verification["refinement"] >= 10
    assert 0 <= abs(verification["data_error_rel"]) < 1e-3
    assert 0 <= verification["energy_error_rel"] < 1e-3
    result = runner.invoke(app, ["verify", str(folder / "solution.h5")])
    assert result.exit_code == 0, result.output
    assert "verified" in result.stdout and "energy_error_rel" in result.stdout


def test_a_corrupted_rate_fails_verify_and_names_the_constraint(results, runner, tmp_path):
    source = the_result(results, "paper-two-node-mac") / "solution.h5"
    corrupted = tmp_path / "solution.h5"
    corrupted.write_bytes(source.read_bytes())
    with h5py.File(corrupted, "r+") as file:
        rate = file["link_rate"]  # U1->AP, U2->AP
        values = rate[()]
        k = int(np.argmax(values[1]))
        values[1, k] *= 1.5
        rate[...] = values
    result = runner.invoke(app, ["verify", str(corrupted)])
    assert result.exit_code == 3
    assert "FAILS verification" in result.stdout
    line = result.stderr.strip()
    assert line.startswith(f"error: {corrupted}: the result does not verify: ")
    assert "capacity region violated: rate" in line and "-> AP" in line
    assert "U2" in line


def _corrupt(results, tmp_path, scenario, edit):
    corrupted = tmp_path / "solution.h5"
    corrupted.write_bytes((results / scenario / "solution.h5").read_bytes())
    with h5py.File(corrupted, "r+") as file:
        edit(file)
    return corrupted


def _set(dataset_path, row, change):
    """Change row ``row`` (a node's or a link's, in the order of /node or /link) of a root dataset."""
    def edit(file):
        values = file[dataset_path][()]
        values[row] = change(values[row])
        file[dataset_path][...] = values
    return edit


def _nan_at_5(values):
    values[5] = np.nan
    return values


@pytest.mark.parametrize(
    ("scenario", "edit", "named"),
    [
        ("paper-two-node-mac", _set("link_rate", 1, _nan_at_5), "/link_rate (link U2->AP): expected finite numbers"),
        ("paper-two-node-mac", _set("link_power", 0, _nan_at_5), "/link_power (link U1->AP): expected finite numbers"),
        ("paper-single-node", _set("speed", 0, _nan_at_5), "/speed (node U1): expected finite numbers"),
        ("paper-single-node", _set("thrust", 0, lambda v: v + 1000.0), "stored positions, thrust"),
        ("paper-single-node", _set("position", 0, lambda v: np.full_like(v, v[0])), "stored positions, thrust"),
        ("paper-single-node", _set("delivered", 0, lambda v: 1.0), "/delivered of U1 differs"),
        ("paper-single-node", _set("data", 0, lambda v: 1.0), "/data of U1 differs"),
        ("paper-two-node-mac", _set("sic_priority", 0, lambda v: np.where(np.isnan(v), v, 0.9)), "decoding order"),
        ("paper-two-node-mac", _set("link_power", 0, lambda v: v * 1.5), "transmit power of U1 above max_power"),
        ("relay-far-node", _set("speed", 0, lambda v: v * 0 + 200.0), "speed of U1 above speed.max"),
    ],
    ids=["nan-rate", "nan-power", "nan-speed", "thrust", "position", "delivered", "data", "rho", "power", "speed"],
)
def test_a_tampered_result_fails_verify_and_says_what(results, runner, tmp_path, scenario, edit, named):
    corrupted = _corrupt(results, tmp_path, scenario, edit)
    result = runner.invoke(app, ["verify", str(corrupted)])
    malformed = "expected finite numbers" in named  # refused as it is read: exit 1, not a failed check
    assert result.exit_code == (1 if malformed else 3), result.output
    assert named in result.stderr, result.stderr
    assert "Traceback" not in result.output


@pytest.mark.parametrize("tolerance", ["nan", "inf", "-1", "0"])
def test_verify_refuses_a_tolerance_that_cannot_fail(results, runner, tolerance):
    result = runner.invoke(app, ["verify", str(the_result(results, "paper-single-node") / "solution.h5"),
                                 "--tolerance", tolerance])
    assert result.exit_code == 1, result.output
    assert "--tolerance" in result.stderr


def test_discretization_error_shrinks_with_the_grid():
    errors = []
    for intervals in (100, 200, 400):
        problem = build_problem(load_scenario(PAPER_SINGLE, [f"solver.intervals={intervals}"])[0])
        errors.append(verify(problem, pipeline.solve(problem)).metrics["energy_error_rel"])
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] / errors[2] > 3  # second order


def test_auto_intervals_double_the_grid_until_the_error_is_small_enough():
    """Every error is held to the tolerance, the optimum's grid error too: at a fixed end speed the
    paper's node converges at first order (half-grid differences 1.7e-3, 8.5e-4, 4.2e-4, 2.1e-4).
    The pipeline refines from the problem's grid (``auto`` starts on 400; 200 here)."""
    problem = build_problem(load_scenario(PAPER_SINGLE, ["solver.tolerance=3e-4", "solver.intervals=200",
                                                         "nodes.U1.final_speed=initial"])[0])
    solution = pipeline.solve(replace(problem, refine=True))
    assert solution.stats.grids == (200, 400, 800, 1600)
    assert solution.check["energy_error_rel"] <= 3e-4
    assert solution.check["grid_error_rel"] <= 3e-4 < pipeline.solve(replace(problem, refine=False, intervals=800)
                                                                     ).check["grid_error_rel"]
    assert not solution.failures and solution.status == "optimal"


def test_an_unreachable_tolerance_is_a_marked_failure_with_exit_3(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--output", str(tmp_path), "--no-plots",
                                 "--set", "solver.tolerance=1e-12"])
    assert result.exit_code == 3
    assert "discretization error too large: " in result.stderr
    summary = json.loads((the_result(tmp_path, "paper-single-node") / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["verification"]["passed"] is False
    with h5py.File(the_result(tmp_path, "paper-single-node") / "solution.h5") as file:
        assert file.attrs["status"] == "failed"
        assert any("discretization" in str(line) for line in file.attrs["failures"])


def test_the_iteration_limit_is_a_solver_failure(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--output", str(tmp_path),
                                 "--set", "solver.max_iterations=3", "--set", "solver.method=position"])
    assert result.exit_code == 3
    assert "Maximum_Iterations_Exceeded after 3 iterations" in result.stderr
    assert not any(tmp_path.iterdir())


def test_nan_from_a_bad_model_is_a_solver_failure(monkeypatch):
    monkeypatch.setattr(physics, "drag_energy_per_metre_J", lambda u, c1, c2: u * np.nan)
    with pytest.raises(SolverError, match="Ipopt stopped with"):
        pipeline.solve(build_problem(load_scenario(PAPER_SINGLE, ["solver.method=position"])[0]))


def test_a_crashing_sweep_worker_fails_only_its_own_point(tmp_path, monkeypatch):
    original = pipeline.solve

    def crash_on_40_MB(problem, warm_start=None):
        if abs(problem.nodes[0].data_bits - 40 * 8e6) < 1:
            os._exit(13)  # the worker process dies
        return original(problem, warm_start=warm_start)

    monkeypatch.setattr(pipeline, "solve", crash_on_40_MB)  # inherited by forked workers
    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {PAPER_SINGLE}\nset: {{solver.intervals: 100}}\n"
                    "vary: {nodes.U1.data: {from: 20 MB, to: 60 MB, steps: 5}}\n")
    folder = sweep.run_sweep(sweep.load_sweep(path), tmp_path / "out", jobs=2)
    rows = {float(row["nodes.U1.data [MB]"]): row for row in sweep.read_rows(folder / "sweep.csv")}
    assert sorted(rows) == [20.0, 30.0, 40.0, 50.0, 60.0]
    assert rows[40.0]["status"] == "failed" and "worker process died" in rows[40.0]["message"]
    assert all(rows[d]["status"] == "optimal" for d in (20.0, 30.0, 50.0, 60.0))


def test_thousands_of_nodes_are_refused_at_once(runner, tmp_path):
    raw = yaml.safe_load((SCENARIOS / "paper_two_node_mac.yaml").read_text())
    raw["nodes"] = [{"id": f"U{i}", "lateral": f"{i + 1} m"} for i in range(5000)]
    path = tmp_path / "many.yaml"
    path.write_text(yaml.safe_dump(raw))
    result = runner.invoke(app, ["solve", str(path), "--output", str(tmp_path / "out")])
    assert result.exit_code == 1
    assert result.stderr.strip() == f"error: {path}: nodes: at most 64 nodes are supported (the size the methods " \
        "and the verification are built and tested for), got 5000"


# --------------------------------------------------------------------------- property-based

BASE = yaml.safe_load(PAPER_SINGLE.read_text())
PROPERTY_SETTINGS = settings(max_examples=25, deadline=None, derandomize=True,
                             suppress_health_check=[HealthCheck.too_slow])


@PROPERTY_SETTINGS
@given(
    altitude=st.floats(200, 3000), lateral=st.floats(0, 2000), v_min=st.floats(20, 60),
    v_span=st.floats(0, 80), data=st.floats(0.5, 120), power=st.floats(5, 200), intervals=st.integers(50, 200),
)
def test_random_single_nodes_solve_and_verify_or_are_infeasible(altitude, lateral, v_min, v_span, data, power,
                                                                intervals):
    raw = yaml.safe_load(yaml.safe_dump(BASE))
    node = raw["nodes"][0]
    node.update(altitude=f"{altitude} m", lateral=f"{lateral} m", data=f"{data} MB", max_power=f"{power} W",
                speed={"min": f"{v_min} km/h", "max": f"{v_min + v_span} km/h"})
    node.pop("initial_speed", None)  # the default: the midpoint of the random range
    raw["solver"].update(intervals=intervals)
    problem = replace(build_problem(scenario_from_dict(raw)), refine=True)  # auto, from a coarse grid
    limit = single_node_capacity(problem).variable_speed_bits
    try:
        solution = pipeline.solve(problem)
    except InfeasibleError as error:
        assert problem.nodes[0].data_bits > limit
        assert "at most" in str(error)
        return
    assert problem.nodes[0].data_bits <= limit * (1 + 1e-12)
    assert solution.failures == (), solution.failures
    assert solution.certified_global


def _small_network_solves_and_verifies_or_is_infeasible(count: int, relaying: bool, free: bool, data: float,
                                                        spread: float) -> bool:
    """The paper's MAC with ``count`` nodes ``spread`` [m] apart, U1 with ``data`` [MB] and node i with
    1/i of it, at 65 km/h or (``free``) 40..90 km/h, solved on a grid refined from 60 intervals: it
    verifies (certified at fixed speeds), or it is infeasible and its capacity says so; returns
    whether it was infeasible."""
    raw = yaml.safe_load((SCENARIOS / "paper_two_node_mac.yaml").read_text())
    raw["nodes"] = [{"id": f"U{i + 1}", "lateral": f"{spread * i} m", "data": f"{data / (i + 1)} MB"}
                    for i in range(count)]
    raw["relaying"] = relaying
    raw["solver"].update(intervals=60)
    if free:
        raw["node_defaults"]["speed"] = {"min": "40 km/h", "max": "90 km/h"}
    problem = replace(build_problem(scenario_from_dict(raw)), refine=True)  # auto, from a coarse grid
    try:
        solution = pipeline.solve(problem)
    except InfeasibleError as error:
        assert "at most" in str(error)
        assert network_capacity(problem).variable_speed_scale < 1 + 1e-3
        return True
    assert solution.failures == (), solution.failures
    assert solution.certified_global == (not free)
    return False


SMALL_NETWORKS = [
    # count, relaying, free speeds, data of U1 [MB], spread [m], infeasible: every kind of small network with
    # loads it can offload, and loads beyond capacity, proven before solving at fixed and at free speeds and
    # found by the solve (relaying)
    (2, False, False, 20.0, 800.0, False), (3, False, False, 25.0, 500.0, False), (2, True, False, 20.0, 800.0, False),
    (3, True, False, 25.0, 500.0, False), (2, False, True, 20.0, 800.0, False), (3, False, True, 25.0, 500.0, False),
    (2, True, True, 20.0, 800.0, False), (3, True, True, 10.0, 800.0, False),
    (2, False, False, 110.0, 500.0, True), (2, False, True, 90.0, 1200.0, True), (3, True, False, 130.0, 300.0, True),
]


@pytest.mark.parametrize(("count", "relaying", "free", "data", "spread", "infeasible"), SMALL_NETWORKS,
                         ids=[f"{count}-nodes-{'relaying' if relaying else 'direct'}-{'free' if free else 'fixed'}-"
                              f"{data:g}MB{'-beyond' if infeasible else ''}"
                              for count, relaying, free, data, _, infeasible in SMALL_NETWORKS])
def test_small_networks_of_every_kind_solve_and_verify_or_are_infeasible(count, relaying, free, data, spread,
                                                                         infeasible):
    assert _small_network_solves_and_verifies_or_is_infeasible(count, relaying, free, data, spread) == infeasible


@settings(PROPERTY_SETTINGS, max_examples=4)
@given(
    count=st.integers(2, 3), relaying=st.booleans(), free=st.booleans(), data=st.floats(1, 30),
    spread=st.floats(300, 1500),
)
def test_random_small_networks_solve_and_verify_or_are_infeasible(count, relaying, free, data, spread):
    """Around the kinds of :data:`SMALL_NETWORKS`, hypothesis varies the kind, the loads and the spacing."""
    _small_network_solves_and_verifies_or_is_infeasible(count, relaying, free, data, spread)


GOOD_TEXT = PAPER_SINGLE.read_text()


@settings(max_examples=60, deadline=None, derandomize=True)
@given(data=st.data())
def test_random_corruptions_of_a_valid_file_are_rejected_cleanly(tmp_path_factory, data):
    text = GOOD_TEXT
    kind = data.draw(st.sampled_from(["delete", "insert", "replace", "truncate", "bytes"]))
    position = data.draw(st.integers(0, len(text) - 1))
    if kind == "delete":
        text = text[:position] + text[position + data.draw(st.integers(1, 20)):]
    elif kind == "insert":
        text = text[:position] + data.draw(st.text(max_size=12)) + text[position:]
    elif kind == "replace":
        text = text[:position] + data.draw(st.sampled_from(["-", ":", "[", "{", "nan", "1e400", "kg", "\t", "'"])) \
            + text[position + 1:]
    elif kind == "truncate":
        text = text[:position]
    folder = tmp_path_factory.mktemp("corrupt")
    path = Path(folder) / "scenario.yaml"
    if kind == "bytes":
        raw = bytearray(text.encode())
        raw[position] = data.draw(st.integers(0x80, 0xFF))
        path.write_bytes(bytes(raw))
    else:
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code in (0, 1, 2), result.output
    assert not isinstance(result.exception, Exception) or isinstance(result.exception, SystemExit), result.exception
    if result.exit_code:
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in result.output


def test_load_result_rebuilds_the_problem(results):
    solution, problem = load_result(the_result(results, "paper-single-node") / "solution.h5")
    assert problem.nodes[0].data_bits == 75 * 8e6
    assert solution.node("U1").data_bits == problem.nodes[0].data_bits
