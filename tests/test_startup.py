"""Start-up: what ``import aerocomm_cli.cli`` and its commands load, and the units parsed without pint.

The import graph is asserted, not the time (``tests/bench.py`` times whole processes):
casadi, scipy, matplotlib, h5py and dask are imported by the commands that use them; numpy,
pydantic and yaml by the commands that read a scenario; rich by those that print a table.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from aerocomm_cli.core import units
from conftest import result_folder

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("casadi", "scipy", "matplotlib", "h5py", "dask", "pint")
SCENARIO_READING = ("numpy", "pydantic", "yaml", "importlib.metadata")
"""What reading a scenario needs (``importlib.metadata``: pydantic's plugins, ``__version__``)."""
TABLES = ("rich", "typer.rich_utils")


def _loaded_after(code: str, names: tuple[str, ...] = HEAVY) -> dict[str, bool]:
    """Which of ``names`` a fresh interpreter has in ``sys.modules`` after running ``code``."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps({{name: name in sys.modules for name in {names!r}}}))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(done.stdout.splitlines()[-1])


def _invoking(*arguments: str) -> str:
    """Code that runs ``aerocomm ARGUMENTS`` in-process and fails unless it exits 0."""
    return ("from typer.testing import CliRunner\nfrom aerocomm_cli.cli import app\n"
            f"result = CliRunner().invoke(app, {list(arguments)!r})\n"
            "assert result.exit_code == 0, result.output\n")


def test_importing_the_cli_loads_no_solver_plotting_file_or_cluster_library():
    loaded = _loaded_after("import aerocomm_cli.cli")
    assert not any(loaded.values()), [name for name, present in loaded.items() if present]


def test_importing_the_cli_loads_neither_numpy_pydantic_yaml_nor_rich():
    """``aerocomm --help`` pays for typer (and its rich help) only."""
    loaded = _loaded_after("import aerocomm_cli.cli", SCENARIO_READING + TABLES + ("aerocomm_cli.runs.sweep",))
    assert not any(loaded.values()), [name for name, present in loaded.items() if present]


def test_help_loads_rich_but_nothing_that_reads_a_scenario():
    loaded = _loaded_after(_invoking("--help"), HEAVY + SCENARIO_READING + TABLES)
    assert loaded["typer.rich_utils"], "the help is typer's rich help"
    assert not any(loaded[name] for name in HEAVY + SCENARIO_READING), loaded


def test_a_json_solve_loads_no_rich_casadi_or_matplotlib(tmp_path):
    """``solve --no-plots --json`` prints no table: rich stays unloaded, as do casadi and matplotlib.

    The live status asks rich whether stderr is a terminal once a solve outlasts its delay; the
    delay is made an hour here, so that a slow machine does not decide the import graph.
    """
    patience = ("import aerocomm_cli.cli.console as console\nlive_status = console.live_status\n"
                "console.live_status = lambda what, delay_s=1.0: live_status(what, delay_s=3600.0)\n")
    loaded = _loaded_after(patience + _invoking("solve", "scenarios/paper_single_node.yaml", "--set",
                                                "solver.intervals=200", "--no-plots", "--json", "-o", str(tmp_path)),
                           HEAVY + TABLES + ("rich.console",))
    assert loaded["h5py"], "solve writes solution.h5"
    assert not any(loaded[name] for name in ("casadi", "matplotlib", "dask", "rich", "rich.console")), loaded


@pytest.mark.skipif(sys.platform != "linux", reason="figures are drawn in forked processes on Linux only")
def test_a_solve_with_figures_leaves_matplotlib_to_the_processes_that_draw(tmp_path):
    """With a core to spare, the process that solves never loads matplotlib: the drawing process
    it forked before reading the scenario did (``aerocomm_cli.figures.drawing``)."""
    two_cpus = "import os\nos.cpu_count = lambda: 2\n"
    loaded = _loaded_after(two_cpus + _invoking("solve", "scenarios/paper_single_node.yaml", "--set",
                                                "solver.intervals=200", "-o", str(tmp_path)), ("matplotlib", "h5py"))
    assert loaded == {"matplotlib": False, "h5py": True}
    assert {path.name for path in result_folder(tmp_path, "paper-single-node", "solver.intervals=200").glob("*.png")} == {
        "node_U1.png", "buffers.png", "geometry.png", "energy.png"}


def test_the_deferred_console_is_built_on_first_use_and_keeps_quiet():
    from aerocomm_cli.cli.console import DeferredConsole
    from aerocomm_cli.cli.tables import Table, escape

    console = DeferredConsole(soft_wrap=True)
    console.quiet = True  # held until the console is built
    assert console._console is None and console.quiet
    assert console.console.quiet and console.soft_wrap  # built with both
    console.quiet = False
    assert not console.console.quiet
    with console as held:  # rich's Live holds its console so
        assert held is console.console
    from rich.markup import escape as rich_escape
    from rich.table import Table as RichTable

    assert isinstance(Table(title="t"), RichTable) and escape("[min]") == rich_escape("[min]")


def test_a_numeric_solve_loads_neither_casadi_nor_matplotlib(tmp_path):
    """The paper's single node is solved exactly (``dual``); without figures nothing draws."""
    loaded = _loaded_after(
        "from pathlib import Path\n"
        "from aerocomm_cli import api\n"
        "solution = api.solve(api.load(Path('scenarios/paper_single_node.yaml'), ['solver.intervals=200']))\n"
        f"solution.save(Path({str(tmp_path)!r}), plots=False)\n"
    )
    assert not loaded["casadi"] and not loaded["matplotlib"] and not loaded["dask"]


@pytest.mark.parametrize("asked", [None, "3"])
def test_an_aerocomm_process_runs_numpy_on_one_blas_thread_unless_told_otherwise(asked):
    """``main()`` sets ``OPENBLAS_NUM_THREADS`` before anything loads numpy; a user's own value stays."""
    environment = {key: value for key, value in os.environ.items() if key != "OPENBLAS_NUM_THREADS"}
    if asked is not None:
        environment["OPENBLAS_NUM_THREADS"] = asked
    code = ("import os, sys\nsys.argv = ['aerocomm', '--version']\nfrom aerocomm_cli.cli import main\n"
            "numpy_before = 'numpy' in sys.modules\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "print(numpy_before, os.environ.get('OPENBLAS_NUM_THREADS'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=environment,
                          check=True)
    assert done.stdout.split()[-2:] == ["False", asked or "1"]


def test_the_methods_load_on_demand_and_stay_listed_in_order():
    from aerocomm_cli import methods

    assert list(methods.METHODS) == ["waterfill", "dual", "mac", "ferry", "network", "position", "transcription"]
    assert all(methods.METHODS[name].NAME == name for name in methods.METHODS)
    with pytest.raises(KeyError):
        methods.METHODS["nonesuch"]


def test_the_cli_imports_without_fcntl():
    """Windows has no fcntl: the sweep lock picks msvcrt or fcntl when it locks."""
    code = "import sys\nsys.modules['fcntl'] = None\nimport aerocomm_cli.cli\nimport aerocomm_cli.runs.sweep\nprint('ok')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


# ---- units without pint, against pint ----

NUMBERS = (0.0, 1.0, 2.5, 3.0, 10.83, 30.0, 65.0, 75.0, 100.0, 12345.678, 1e-3, -70.0, -90.0, 0.1, 7e5)


def _scenario_units() -> set[str]:
    """Every unit written in a value of a shipped scenario or sweep file."""
    found: set[str] = set()

    def walk(value: object) -> None:
        if isinstance(value, dict):
            for item in value.values():
                walk(item)
        elif isinstance(value, list):
            for item in value:
                walk(item)
        elif isinstance(value, str):
            split = units.split_number_unit(value)
            if split is not None and split[1]:
                found.add(split[1])

    for path in sorted((ROOT / "scenarios").rglob("*.yaml")):
        walk(yaml.safe_load(path.read_text()))
    return found


def _dimension_of(si_unit: str) -> units.Dimension:
    return next(value for value in vars(units).values()
                if isinstance(value, units.Dimension) and value.si_unit == si_unit)


def test_every_unit_the_shipped_scenarios_use_is_parsed_without_pint():
    used = _scenario_units()
    assert {"km/h", "MB", "min", "kHz", "W", "m", "km"} <= used  # the walk finds them
    assert used <= set(units._COMMON), sorted(used - set(units._COMMON))


@pytest.mark.parametrize("unit", sorted(units._COMMON))
def test_the_unit_parser_agrees_with_pint(unit):
    """To the last bit: a scenario means the same number with pint or without."""
    si_unit, _ = units._COMMON[unit]
    dimension = _dimension_of(si_unit)
    registry = units.registry()
    for number in NUMBERS:
        if (number < 0 and unit != "dBm") or (unit == "dBm" and number > 300):  # 7e5 dBm: beyond any float
            continue
        expected = float(registry.Quantity(number, unit).to(si_unit).magnitude)
        if not math.isfinite(expected) or abs(expected) > dimension.largest:
            continue
        assert dimension.parse(f"{number!r} {unit}") == expected, (number, unit)


def test_a_common_unit_in_the_wrong_dimension_still_gets_pints_message():
    with pytest.raises(ValueError, match="quantity of"):
        units.SPEED.parse("5 km")
    with pytest.raises(ValueError, match="unknown unit"):
        units.SPEED.parse("5 blorps")
    assert units.SPEED.parse("5 mile/hour") == pytest.approx(5 * 1609.344 / 3600, rel=1e-12)  # pint's, beyond _COMMON


def test_the_registry_is_built_once():
    assert units.registry() is units.registry() is units.ureg
