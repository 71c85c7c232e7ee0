"""The public API: load, solve, read and the Solution's methods, on which the CLI is built."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

import aerocomm_cli as ac
from aerocomm_cli.cli import app
from aerocomm_cli.errors import InfeasibleError, ScenarioError
from conftest import MAC, PAPER_FIXED, PAPER_SINGLE


@pytest.fixture
def mac(mac_solution):
    return mac_solution


def test_load_takes_a_path_a_string_path_yaml_text_and_a_mapping():
    from_path = ac.load(PAPER_FIXED)
    text = PAPER_FIXED.read_text()
    for other in (ac.load(str(PAPER_FIXED)), ac.load(text), ac.load(yaml.safe_load(text))):
        assert other.model_dump() == from_path.model_dump()


def test_overrides_apply_as_on_the_command_line():
    scenario = ac.load(PAPER_FIXED, ["nodes.U1.data=40 MB", "solver.intervals=200"])
    assert scenario.nodes[0].data == 40 * 8e6 and scenario.solver.intervals == 200
    assert "40 MB" in ac.solve(scenario).scenario_yaml


def test_bad_input_is_a_scenario_error_naming_the_key_path():
    with pytest.raises(ScenarioError, match="nodes.U1.data") as raised:
        ac.load(PAPER_FIXED, ["nodes.U1.data=lots"])
    assert raised.value.key_path == "nodes.U1.data"
    with pytest.raises(ScenarioError, match="solver.method"):
        ac.solve(ac.load(PAPER_FIXED), method="simplex")


def test_infeasible_is_an_error_with_demand_and_limit():
    with pytest.raises(InfeasibleError) as raised:
        ac.solve(ac.load(PAPER_SINGLE, ["nodes.U1.speed=65 km/h"]))
    assert raised.value.demand_bits == 75 * 8e6
    assert raised.value.limit_bits == pytest.approx(55.97 * 8e6, rel=1e-3)


def test_solve_overrides_method_and_intervals_and_remembers_them_for_verify(tmp_path):
    exact = ac.solve(ac.load(PAPER_SINGLE))
    general = ac.solve(ac.load(PAPER_SINGLE), method="position", intervals=500)
    assert (general.method, general.stats.intervals) == ("position", 500)
    assert general.total_J == pytest.approx(309.511e3, rel=1e-5)
    assert exact.method == "dual" and exact.stats.intervals == 400
    again = ac.read(general.save(tmp_path / "general", plots=False) / "solution.h5")
    assert again.problem.intervals == 500 and again.problem.method == "position"
    assert again.verify().passed


def test_the_api_gives_what_the_command_line_gives(tmp_path, runner):
    result = runner.invoke(app, ["solve", str(MAC), "--json", "--no-plots", "--output", str(tmp_path)])
    assert result.exit_code == 0, result.output
    printed = json.loads(result.stdout)
    ours = ac.solve(ac.load(MAC)).summary()
    assert ours["energy_J"] == printed["energy_J"]
    assert ours["nodes"] == printed["nodes"]


def test_save_writes_a_result_folder_and_read_gives_it_back(mac, tmp_path):
    folder = mac.save(tmp_path / "mac")
    names = {path.name for path in folder.iterdir()}
    assert {"solution.h5", "summary.json", "geometry.png", "mac_AP.png", "node_U1.png"} <= names
    assert json.loads((folder / "summary.json").read_text()) == json.loads(json.dumps(mac.summary()))
    again = ac.read(folder / "solution.h5")
    assert again.total_J == mac.total_J and again.certified_global and again.method == "mac"
    np.testing.assert_array_equal(again.node("U2").power_W, mac.node("U2").power_W)
    assert again.scenario_yaml == mac.scenario_yaml


def test_saving_without_figures_removes_the_old_ones(mac, tmp_path):
    folder = mac.save(tmp_path / "mac")
    assert (folder / "energy.png").exists()
    mac.save(folder, plots=False)
    assert not (folder / "energy.png").exists() and (folder / "solution.h5").exists()


def test_verify_and_plot_work_on_a_solution(mac):
    verification = mac.verify(refinement=20)
    assert verification.passed and verification.metrics["refinement"] == 20
    assert not mac.verify(tolerance=1e-9).passed  # the discretization error is about 1e-5
    figures = mac.plot()
    assert {"geometry", "buffers", "energy", "node_U1", "node_U2", "mac_AP", "capacity_region_AP"} == set(figures)
    assert mac.plot("mac_AP").axes
    with pytest.raises(KeyError, match="no figure 'nope'"):
        mac.plot("nope")


def test_a_solution_without_its_problem_says_where_to_get_one(mac):
    from dataclasses import replace

    with pytest.raises(ValueError, match="aerocomm_cli.solve or read"):
        replace(mac, problem=None).verify()


def test_importing_the_package_is_cheap():
    import subprocess
    import sys

    code = "import sys, aerocomm_cli; print(sorted(m for m in ('casadi', 'matplotlib', 'h5py') if m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "[]"
