"""The example scenarios ship with the package: `aerocomm examples`, `examples copy`, and a wheel
installed into a fresh venv that reproduces the paper from an empty folder."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import time
import tomllib
import zipfile
from pathlib import Path

import pytest
from rich.console import Console

from aerocomm_cli.cli import console
from aerocomm_cli.io import examples
from aerocomm_cli.cli import app
from aerocomm_cli.scenario import read_yaml_mapping
from aerocomm_cli.runs.sweep import load_sweep
from conftest import ROOT, SCENARIOS, one_error_line

SHIPPED = {path.stem: path for path in sorted(SCENARIOS.glob("*.yaml"))} | {
    f"sweeps/{path.stem}": path for path in sorted((SCENARIOS / "sweeps").glob("*.yaml"))}
"""Every example, by name, and its file in the repository."""

WHEEL_TEST_BUDGET_S = 60.0


@pytest.fixture
def wide(monkeypatch):
    """A console wide enough that no table cell wraps."""
    monkeypatch.setattr(console, "stdout", Console(width=250, soft_wrap=True))


def _description(path: Path) -> str:
    return " ".join(str(read_yaml_mapping(path)["description"]).split())


# --------------------------------------------------------------------------- the package configuration

def test_pyproject_lists_every_subpackage_and_maps_the_examples_to_scenarios():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    on_disk = {".".join(init.parent.relative_to(ROOT).parts) for init in (ROOT / "aerocomm_cli").rglob("__init__.py")}
    listed = set(config["packages"])
    assert on_disk <= listed, f"add {sorted(on_disk - listed)} to [tool.setuptools] packages"
    assert config["package-dir"] == {examples.PACKAGE: "scenarios"}
    assert {examples.PACKAGE, f"{examples.PACKAGE}.sweeps"} <= listed


def test_the_examples_are_the_repository_scenarios():
    """In this (editable) install the package is the scenarios/ folder itself: one copy of each file."""
    import aerocomm_cli.examples_data as data

    assert Path(data.__file__).resolve().parent == SCENARIOS.resolve()
    found = {example.name: example for example in examples.examples()}
    assert list(found) == list(SHIPPED)
    for name, path in SHIPPED.items():
        assert found[name].description == _description(path)
        assert examples.text(name) == path.read_text()
    assert found["sweeps/data_load"].base == "paper_single_node.yaml"
    assert found["paper_single_node"].base is None


# --------------------------------------------------------------------------- aerocomm examples

def test_examples_lists_every_shipped_scenario_with_its_description(runner, wide):
    result = runner.invoke(app, ["examples"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    for name, path in SHIPPED.items():
        assert any(f" {name} " in line and _description(path) in line for line in lines), (name, result.stdout)


def test_examples_help_names_the_copy_command(runner):
    result = runner.invoke(app, ["examples", "--help"])
    assert result.exit_code == 0, result.output
    assert "copy" in result.stdout


@pytest.mark.parametrize("name", list(SHIPPED))
def test_copy_writes_a_file_identical_to_the_shipped_one(runner, tmp_path, name):
    result = runner.invoke(app, ["examples", "copy", name, str(tmp_path / "mine")])
    assert result.exit_code == 0, result.output
    copy = tmp_path / "mine" / SHIPPED[name].relative_to(SCENARIOS)
    assert copy.read_bytes() == SHIPPED[name].read_bytes()
    assert str(copy) in result.stdout
    command = "sweep" if name.startswith("sweeps/") else "simulate" if "\nsimulation:" in copy.read_text() else "solve"
    assert f"run it: aerocomm {command} {copy}" in result.stdout
    written = {path.relative_to(tmp_path / "mine") for path in (tmp_path / "mine").rglob("*") if path.is_file()}
    if name.startswith("sweeps/"):  # with the base scenario, where its `base: ../...` points
        assert written == {copy.relative_to(tmp_path / "mine"), Path("paper_single_node.yaml")}
        assert (tmp_path / "mine" / "paper_single_node.yaml").read_bytes() == (
            SCENARIOS / "paper_single_node.yaml").read_bytes()
    else:
        assert written == {Path(SHIPPED[name].name)}


def test_copy_goes_to_the_current_folder_by_default_and_accepts_a_file_name(runner, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["examples", "copy", "relay_chain.yaml"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "relay_chain.yaml").read_bytes() == SHIPPED["relay_chain"].read_bytes()
    assert examples.copy("data_load", tmp_path) == tmp_path / "sweeps" / "data_load.yaml"  # a sweep's bare stem


def test_a_copied_sweep_runs_on_its_copied_base(runner, tmp_path):
    copy = examples.copy("sweeps/data_load", tmp_path / "mine")
    assert Path(load_sweep(copy).base_source) == (tmp_path / "mine" / "paper_single_node.yaml").resolve()
    result = runner.invoke(app, ["sweep", str(copy), "--output", str(tmp_path / "out"), "--jobs", "2"])
    assert result.exit_code == 0, result.output
    assert "36 points: 30 solved, 6 infeasible, 0 failed" in result.stdout
    assert (tmp_path / "out" / "sweep-data" / "sweep.csv").is_file()


def test_a_second_sweep_reuses_an_identical_base(tmp_path):
    examples.copy("sweeps/data_load", tmp_path)
    examples.copy("sweeps/max_speed", tmp_path)
    assert (tmp_path / "sweeps" / "max_speed.yaml").read_bytes() == SHIPPED["sweeps/max_speed"].read_bytes()


def _one_line_error(result) -> str:
    """The one ``error:`` line of a command that failed with exit 1 and printed nothing on stdout."""
    assert result.stdout == "", result.stdout
    return one_error_line(result)


def test_copy_refuses_to_overwrite_an_existing_file(runner, tmp_path):
    mine = tmp_path / "paper_single_node.yaml"
    mine.write_text("mine\n")
    message = _one_line_error(runner.invoke(app, ["examples", "copy", "paper_single_node", str(tmp_path)]))
    assert str(mine) in message and "already exists" in message
    assert mine.read_text() == "mine\n"


def test_copy_refuses_a_sweep_whose_base_there_differs_and_writes_nothing(runner, tmp_path):
    base = tmp_path / "paper_single_node.yaml"
    base.write_text("an edited scenario\n")
    message = _one_line_error(runner.invoke(app, ["examples", "copy", "sweeps/max_speed", str(tmp_path)]))
    assert str(base) in message and "differs" in message
    assert base.read_text() == "an edited scenario\n"
    assert not (tmp_path / "sweeps").exists()


def test_copy_of_an_unknown_name_lists_the_examples(runner, tmp_path):
    message = _one_line_error(runner.invoke(app, ["examples", "copy", "paper_three_nodes", str(tmp_path)]))
    assert "'paper_three_nodes'" in message
    for name in SHIPPED:
        assert name in message
    assert list(tmp_path.iterdir()) == []


def test_copy_into_a_file_is_an_output_error(runner, tmp_path):
    (tmp_path / "file").write_text("")
    message = _one_line_error(runner.invoke(app, ["examples", "copy", "relay_chain", str(tmp_path / "file")]))
    assert "cannot create the output folder" in message


# --------------------------------------------------------------------------- a wheel in a fresh venv

def _source_copy(destination: Path) -> Path:
    """The project's source, without build/, .venv/, results/ ...: a stale build/lib in the
    working tree would otherwise end up in the wheel, and the working tree stays untouched."""
    ignore = shutil.ignore_patterns(".git", ".venv", "build", "dist", "results", "tests", "__pycache__",
                                    "*.egg-info", ".pytest_cache", "*.tmp")
    return Path(shutil.copytree(ROOT, destination, ignore=ignore))


def test_a_wheel_installed_in_a_fresh_venv_reproduces_the_paper_from_an_empty_folder(tmp_path):
    """pip install (not -e) of a wheel: the scenarios come from the package, not the source tree."""
    started = time.monotonic()
    timings: dict[str, float] = {}
    environment = {key: value for key, value in os.environ.items()
                   if key not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "PYTHONSAFEPATH")}
    environment |= {"MPLBACKEND": "Agg", "COLUMNS": "250", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}

    def run(step: str, command: list[str | Path], cwd: Path) -> subprocess.CompletedProcess:
        left = WHEEL_TEST_BUDGET_S - (time.monotonic() - started)
        if left <= 0:
            pytest.fail(f"the wheel test is over its {WHEEL_TEST_BUDGET_S:.0f} s budget before {step}: {timings}")
        begun = time.monotonic()
        try:
            done = subprocess.run([str(part) for part in command], cwd=cwd, env=environment, capture_output=True,
                                  text=True, timeout=left)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{step} did not finish within the wheel test's {WHEEL_TEST_BUDGET_S:.0f} s budget: {timings}")
        timings[step] = round(time.monotonic() - begun, 2)
        assert done.returncode == 0, f"{step} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
        return done

    source = _source_copy(tmp_path / "source")
    wheels = tmp_path / "wheels"
    run("build the wheel", [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", wheels, source],
        tmp_path)
    (wheel,) = wheels.glob("aerocomm_cli-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        for name, path in SHIPPED.items():
            inside = f"aerocomm_cli/examples_data/{path.relative_to(SCENARIOS).as_posix()}"
            assert archive.read(inside) == path.read_bytes(), name

    venv = tmp_path / "venv"
    run("create the venv", [sys.executable, "-m", "venv", "--without-pip", venv], tmp_path)
    python = venv / "bin" / "python"
    site = Path(run("find its site-packages", [python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                    tmp_path).stdout.strip())
    # The dependencies already installed here, after the venv's own site-packages: a plain path
    # line does not run the .pth files there (this install's editable finder among them).
    ours = dict.fromkeys(sysconfig.get_path(kind) for kind in ("purelib", "platlib"))
    (site / "_aerocomm_test_dependencies.pth").write_text("".join(f"{path}\n" for path in ours))
    run("install the wheel", [sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index",
                              "--quiet", wheel], tmp_path)

    empty = tmp_path / "empty"
    empty.mkdir()
    where = run("import it", [python, "-c", "import aerocomm_cli, aerocomm_cli.examples_data as data; "
                                            "print(aerocomm_cli.__file__); print(data.__file__)"], empty)
    for file in where.stdout.split():
        assert Path(file).resolve().is_relative_to(venv.resolve()), where.stdout
    aerocomm = venv / "bin" / "aerocomm"

    listed = run("aerocomm examples", [aerocomm, "examples"], empty).stdout
    for name in SHIPPED:
        assert f" {name} " in listed, listed
    run("aerocomm examples copy", [aerocomm, "examples", "copy", "sweeps/data_load", "mine"], empty)
    assert (empty / "mine" / "sweeps" / "data_load.yaml").read_bytes() == SHIPPED["sweeps/data_load"].read_bytes()

    run("aerocomm reproduce", [aerocomm, "reproduce", "--output", "out"], empty)
    assert (empty / "out" / "reproduction.md").is_file()
    assert len(list((empty / "out" / "figures").glob("*.png"))) == 7  # 4 of the paper, 3 comparisons
    timings["total"] = round(time.monotonic() - started, 2)
    print("wheel test timings [s]:", timings)


# --------------------------------------------------------------------------- make run, make test

def _make_dry_run(folder: Path, target: str) -> list[str]:
    """The pip installs ``make -n TARGET`` would run in ``folder`` (a copy of the Makefile and pyproject.toml)."""
    done = subprocess.run(["make", "-n", "-s", target], cwd=folder, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    return [line.split("pip install", 1)[1].split()[-1] for line in done.stdout.splitlines()
            if "pip install" in line and "--upgrade pip" not in line]


def _stamp(path: Path, seconds_from_now: float) -> None:
    """Create ``path`` with a modification time ``seconds_from_now`` (later than the copied files), as a touch would."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.touch()
    when = time.time() + seconds_from_now
    os.utime(path, (when, when))


@pytest.fixture
def make_folder(tmp_path):
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy(ROOT / name, tmp_path / name)
    return tmp_path


def test_make_run_installs_only_what_running_needs_and_make_test_adds_the_test_extra(make_folder):
    assert _make_dry_run(make_folder, "run") == ["."]
    assert _make_dry_run(make_folder, "test") == [".", "'.[test]'"]


def test_make_test_after_make_run_installs_the_test_extra(make_folder):
    _stamp(make_folder / ".venv" / ".installed", 5)  # make run installed the runtime dependencies
    assert _make_dry_run(make_folder, "run") == []
    assert _make_dry_run(make_folder, "test") == ["'.[test]'"]


def test_make_run_after_make_test_installs_nothing_again(make_folder):
    _stamp(make_folder / ".venv" / ".installed", 5)
    _stamp(make_folder / ".venv" / ".installed-test", 10)  # make test touches it after the runtime stamp
    assert _make_dry_run(make_folder, "test") == []
    assert _make_dry_run(make_folder, "run") == []


def test_a_changed_pyproject_installs_again(make_folder):
    _stamp(make_folder / ".venv" / ".installed", 5)
    _stamp(make_folder / ".venv" / ".installed-test", 10)
    _stamp(make_folder / "pyproject.toml", 20)
    assert _make_dry_run(make_folder, "run") == ["."]
    assert _make_dry_run(make_folder, "test") == [".", "'.[test]'"]


def test_the_readme_gives_the_two_commands_and_what_each_installs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("```sh\n", 1)[1].split("```", 1)[0]
    assert [line.split()[:2] for line in block.splitlines()] == [["make", "run"], ["make", "test"]]
    assert "pip install -e ." in readme and "pip install -e '.[test]'" in readme
