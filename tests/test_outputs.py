"""`aerocomm solve` end to end through the CLI: table, summary.json, HDF5, --json."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

import reference as ref
from aerocomm_cli import __version__
from aerocomm_cli.cli import app
from aerocomm_cli.io.files import atomic_path
from aerocomm_cli.io.hdf5 import read_solution
from conftest import PAPER_SINGLE, ROOT, the_result


@pytest.fixture
def solved(paper_solved_with_figures):
    return paper_solved_with_figures


def test_solve_prints_a_summary_table(solved):
    result, _ = solved
    assert result.exit_code == 0, result.output
    assert "paper-single-node: optimal" in result.output
    assert "certified global optimum" in result.output
    assert "method dual" in result.output
    total_kJ = float(next(line for line in result.output.splitlines() if line.startswith("│ U1")).split("│")[-2])
    assert total_kJ * ref.KJ == pytest.approx(ref.PAPER_TOTAL_J, rel=ref.TOTAL_RTOL)


def test_summary_json_has_the_documented_shape(solved):
    _, folder = solved
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["scenario"] == "paper-single-node"
    assert summary["status"] == "optimal"
    assert summary["method"] == "dual"
    assert summary["certified_global"] is True
    energy = summary["energy_J"]
    assert energy["total"] == pytest.approx(energy["transmit"] + energy["propulsion"], rel=1e-12)
    assert energy["total"] == pytest.approx(ref.PAPER_TOTAL_J, rel=ref.TOTAL_RTOL)
    node = summary["nodes"]["U1"]
    assert set(node) >= {"transmit_J", "propulsion_J", "data_bits", "delivered_bits"}
    assert node["data_bits"] == 75 * ref.MB
    assert summary["solver"]["intervals"] == 400
    assert summary["solver"]["iterations"] > 0
    assert summary["solver"]["solve_time_s"] > 0
    assert summary["verification"]["passed"] is True


def test_hdf5_is_self_describing(solved):
    _, folder = solved
    with h5py.File(folder / "solution.h5") as file:
        assert file.attrs["aerocomm_version"] == __version__
        assert file.attrs["status"] == "optimal"
        assert bool(file.attrs["certified_global"]) is True
        assert file["time"].attrs["units"] == "s"
        assert file["time"].shape == (401,)
        assert [name.decode() for name in file["node"][()]] == ["U1"]
        expected = {"distance": ("m", (1, 401)), "position": ("m", (1, 401, 3)), "speed": ("m/s", (1, 401)),
                    "buffer": ("bit", (1, 401)), "power": ("W", (1, 400)), "rate": ("bit/s", (1, 400)),
                    "thrust": ("N", (1, 400)), "duration": ("s", (400,)), "transmit_energy": ("J", (1,))}
        for name, (units, shape) in expected.items():
            assert file[name].attrs["units"] == units
            assert file[name].shape == shape
        assert file["solver"].attrs["solver"] == "newton-multipliers"
        scenario = yaml.safe_load(file["scenario_yaml"][()].decode())
    assert scenario["nodes"][0]["data"] == "75 MB"


def test_hdf5_round_trip_is_exact(solved, paper_solution):
    _, folder = solved
    read, _ = read_solution(folder / "solution.h5")
    fresh = paper_solution
    assert read.method == fresh.method and read.status == fresh.status
    np.testing.assert_allclose(read.time_s, fresh.time_s, rtol=1e-9)
    for name in ("distance_m", "position_m", "speed_mps", "buffer_bits", "power_W", "rate_bps", "thrust_N"):
        np.testing.assert_allclose(getattr(read.node("U1"), name), getattr(fresh.node("U1"), name), rtol=1e-6, atol=1e-6)
    assert read.total_J == pytest.approx(fresh.total_J, rel=1e-9)


def test_json_flag_prints_only_the_summary(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--json", "--output", str(tmp_path),
                                 "--set", "nodes.U1.data=60 MB"])
    assert result.exit_code == 0
    printed = json.loads(result.stdout)
    assert printed == json.loads((the_result(tmp_path, "paper-single-node") / "summary.json").read_text())
    assert printed["nodes"]["U1"]["data_bits"] == 60 * ref.MB
    with h5py.File(the_result(tmp_path, "paper-single-node") / "solution.h5") as file:
        assert "60 MB" in file["scenario_yaml"][()].decode()


def test_overrides_reach_the_solver(runner, tmp_path):
    result = runner.invoke(app, ["solve", str(PAPER_SINGLE), "--json", "--output", str(tmp_path), "--no-plots",
                                 "--set", "solver.method=transcription", "--set", "solver.intervals=200"])
    assert result.exit_code == 0
    summary = json.loads(result.stdout)
    assert summary["method"] == "transcription"
    assert summary["certified_global"] is False
    assert summary["solver"]["intervals"] == 200


def test_validate_prints_the_normalized_scenario_in_si(runner):
    result = runner.invoke(app, ["validate", str(PAPER_SINGLE)])
    assert result.exit_code == 0
    normalized = yaml.safe_load(result.stdout.split("\n", 1)[1])
    node = normalized["nodes"][0]
    assert normalized["horizon"] == 1200.0
    assert node["data"] == 6e8
    assert node["speed"] == {"min": pytest.approx(30 / 3.6), "max": pytest.approx(100 / 3.6)}
    assert node["initial_speed"] == pytest.approx(65 / 3.6)
    assert node["path"]["to"] == pytest.approx([600 * 65 / 3.6, 0.0, 1000.0])
    assert node["mass"] == 3.0  # merged from node_defaults
    assert normalized["links"] == [["U1", "AP"]]
    assert normalized["access_points"] == [{"id": "AP", "position": [0.0, 0.0, 0.0]}]


def test_the_normalized_scenario_is_itself_a_valid_scenario_with_the_same_optimum(runner, tmp_path):
    from aerocomm_cli import pipeline
    from aerocomm_cli.model.problem import build_problem
    from aerocomm_cli.scenario import load_scenario

    result = runner.invoke(app, ["validate", str(PAPER_SINGLE)])
    normalized = tmp_path / "normalized.yaml"
    normalized.write_text(result.stdout.split("\n", 1)[1])
    again = pipeline.solve(build_problem(load_scenario(normalized)[0]))
    first = pipeline.solve(build_problem(load_scenario(PAPER_SINGLE)[0]))
    assert again.total_J == pytest.approx(first.total_J, rel=1e-12)


def test_schema_describes_scenario_files(runner):
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert {"horizon", "radio", "nodes", "node_defaults", "solver"} <= set(schema["properties"])
    assert "name" not in schema["required"]
    assert schema["additionalProperties"] is False


def test_python_dash_m_runs_the_cli():
    result = subprocess.run([sys.executable, "-m", "aerocomm_cli", "--version"], capture_output=True, text=True,
                            cwd=ROOT, check=False)
    assert result.returncode == 0
    assert result.stdout.strip() == f"aerocomm {__version__}"


def test_atomic_write_leaves_the_old_file_when_writing_fails(tmp_path):
    target = tmp_path / "result.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as temporary:
        temporary.write_text("half a new fi")
        raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


def test_a_new_result_removes_the_figures_of_the_old_one(runner, tmp_path, paper_solved_with_figures):
    _, written = paper_solved_with_figures  # the old result, figures included
    folder = Path(shutil.copytree(written, tmp_path / written.name))
    (folder / "notes.txt").write_text("mine\n")
    assert (folder / "node_U1.png").exists()
    edited = tmp_path / "edited" / PAPER_SINGLE.name  # the same scenario, its data changed in the file
    edited.parent.mkdir()
    edited.write_text(PAPER_SINGLE.read_text().replace("data: 75 MB", "data: 5 MB"))
    again = runner.invoke(app, ["solve", str(edited), "--output", str(tmp_path), "--no-plots"])
    assert again.exit_code == 0, again.output
    assert sorted(path.name for path in folder.iterdir()) == ["notes.txt", "scenario.yaml", "solution.h5",
                                                              "summary.json"]
    assert "data: 5 MB" in (folder / "scenario.yaml").read_text()
