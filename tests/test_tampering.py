"""``verify`` checks everything a result stores; a tampered copy fails and names what changed."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from aerocomm_cli.cli import app
from conftest import PAPER_SINGLE, the_result

NAME = "paper-single-node"


def _solve(out, *overrides):
    arguments = ["solve", str(PAPER_SINGLE), "--set", "solver.intervals=60", "--no-plots", "-o", str(out)]
    for override in overrides:
        arguments += ["--set", override]
    return CliRunner().invoke(app, arguments)


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("solved")
    result = _solve(out)
    assert result.exit_code == 0, result.output
    return the_result(out, NAME)


@pytest.fixture(scope="module")
def failed(tmp_path_factory):
    out = tmp_path_factory.mktemp("failed")
    result = _solve(out, "solver.tolerance=1e-7")
    assert result.exit_code == 3, result.output  # written, but it does not verify
    return the_result(out, NAME)


def _scale(name, factor):
    def tamper(file, folder):
        file[name][...] = file[name][()] * factor
    return tamper


def _zero(name):
    def tamper(file, folder):
        file[name][...] = np.zeros(file[name].shape)
    return tamper


def _attr(name, value, where="/"):
    def tamper(file, folder):
        file[where].attrs[name] = value
    return tamper


def _summary(key, factor):
    def tamper(file, folder):
        path = folder / "summary.json"
        summary = json.loads(path.read_text())
        summary["energy_J"][key] *= factor
        path.write_text(json.dumps(summary))
    return tamper


def _shorten(name):
    def tamper(file, folder):
        values = file[name][:-1]
        del file[name]
        file[name] = values
    return tamper


CASES = {
    "doubled node power": (_scale("power", 2.0), 3, "/power of U1"),
    "doubled node rate": (_scale("rate", 2.0), 3, "/rate of U1"),
    "changed units": (_attr("units", "km/h", "speed"), 3, "/speed units"),
    "units on a text coordinate": (_attr("units", "1", "node"), 3, "/node units '1', the layout says it has none"),
    "doubled total_J": (lambda file, folder: _attr("total_J", 2 * file.attrs["total_J"])(file, folder), 3, "total_J"),
    "zeroed extra propulsion": (_zero("extra_propulsion_energy"), 3, "extra_propulsion_energy of U1"),
    "edited duration": (_scale("duration", 1.001), 1, "/duration: expected the lengths of the intervals of /time"),
    "edited Conventions": (_attr("Conventions", "CF-1.6"), 3, "digest"),
    "edited status": (_attr("status", "failed"), 3, "status"),
    "edited method": (_attr("method", "waterfill"), 3, "method 'waterfill'"),
    "edited certified_global": (_attr("certified_global", np.int8(0)), 3, "certified_global"),
    "edited summary.json": (_summary("total", 2.0), 3, "summary.json: energy_J.total"),
    "shortened array": (_shorten("thrust"), 1, "/thrust"),
}


def _copy(folder, tmp_path):
    copy = tmp_path / NAME
    shutil.copytree(folder, copy)
    return copy


def _verify(folder):
    return CliRunner().invoke(app, ["verify", str(folder / "solution.h5")])


def test_the_untampered_copy_verifies_sealed(solved, tmp_path):
    result = _verify(_copy(solved, tmp_path))
    assert result.exit_code == 0, result.output
    assert "digest_mismatch" in result.output and "not sealed" not in result.output


@pytest.mark.parametrize("case", CASES, ids=lambda case: case.replace(" ", "-"))
def test_a_tampered_copy_fails_verify_naming_what_changed(solved, tmp_path, case):
    tamper, exit_code, named = CASES[case]
    copy = _copy(solved, tmp_path)
    with h5py.File(copy / "solution.h5", "r+") as file:
        tamper(file, copy)
    result = _verify(copy)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception  # no traceback
    assert result.exit_code == exit_code, result.output
    assert named in " ".join(result.output.split()), result.output


def test_a_failed_result_with_a_loosened_tolerance_and_cleared_failures_fails_its_digest(failed, tmp_path):
    copy = _copy(failed, tmp_path)
    (copy / "summary.json").unlink()  # the summary would tell too
    with h5py.File(copy / "solution.h5", "r+") as file:
        assert file.attrs["status"] == "failed" and len(file.attrs["failures"])
        text = file["scenario_yaml"][()].decode()
        assert "tolerance: 1e-7" in text, text
        del file["scenario_yaml"]
        file.create_dataset("scenario_yaml", data=text.replace("tolerance: 1e-7", "tolerance: 0.5"),
                            dtype=h5py.string_dtype())
        file.attrs["failures"] = []
        file.attrs["status"] = "optimal"
    result = _verify(copy)
    assert result.exit_code == 3, result.output
    assert "digest: the file was changed after it was written" in " ".join(result.output.split()), result.output


def test_a_file_without_a_digest_is_reported_not_sealed_and_checked_on_the_rest(solved, tmp_path):
    copy = _copy(solved, tmp_path)
    with h5py.File(copy / "solution.h5", "r+") as file:
        del file.attrs["digest"]
    result = _verify(copy)
    assert result.exit_code == 0, result.output
    assert "not sealed" in result.output
