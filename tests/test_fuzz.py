"""A structure-aware fuzz of the command line; no input ends in a traceback.

Each case goes through the CLI (validate, solve --no-plots on 20 intervals, show, verify) and must
exit 0, 1, 2 or 3 with no traceback in its output. CI runs a small budget per test
(``AEROCOMM_FUZZ_EXAMPLES`` unset: 30 examples, which reach every command, key and place the
strategies draw from); ``AEROCOMM_FUZZ_EXAMPLES=10000`` runs a large one.
A failing case is printed by hypothesis as the smallest input that fails.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from aerocomm_cli.cli import app
from conftest import PAPER_FIXED, PAPER_SINGLE, SCENARIOS

EXAMPLES = int(os.environ.get("AEROCOMM_FUZZ_EXAMPLES", "30"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 60, database=None,
                suppress_health_check=list(HealthCheck))
BASES = [PAPER_FIXED, PAPER_SINGLE, SCENARIOS / "paper_two_node_mac.yaml", SCENARIOS / "relay_chain.yaml"]
RAW = {path: yaml.safe_load(path.read_text(encoding="utf-8")) for path in BASES}
FAST = ["--set", "solver.intervals=20"]

COUNT = {"cases": 0}
"""Cases run in this session (printed at the end of the module: the large budget's count)."""


def run(*args: object) -> None:
    """Run the CLI and assert it ended as designed: exit 0..3, no exception, no traceback."""
    COUNT["cases"] += 1
    result = CliRunner().invoke(app, [str(arg) for arg in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        args, f"{type(result.exception).__name__}: {result.exception}")
    assert "Traceback" not in result.output, (args, result.output[-2000:])
    assert result.exit_code in (0, 1, 2, 3), (args, result.exit_code, result.output[-2000:])
    if result.exit_code:
        assert result.stderr.strip().startswith("error: ") or result.exit_code == 3, (args, result.output[-2000:])


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    print(f"\nfuzz: {COUNT['cases']} CLI cases")


# ---- strategies ---------------------------------------------------------------------------------------------

MARKUP = st.sampled_from(["[/]", "[bold red]", "[link=x]", "[", "]", "[/bold]", "\\[", ":smile:", "[[/]]", "%s", "{}"])
NAMES = st.one_of(
    st.text(min_size=0, max_size=20),
    st.builds(lambda a, b, c: a + b + c, st.text(max_size=5), MARKUP, st.text(max_size=5)),
)
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 5e-324, 1e300, 1e308, -1e308, 2**63, -(2**63), 10**30]),
    st.integers(),
)
UNITS = st.sampled_from(["", " m", " km/h", " MB", " W", " kHz", " min", " s", " kg", " GB", " bogus", " mph", "%"])
QUANTITIES = st.builds(lambda n, u: f"{n}{u}", NUMBERS, UNITS)
SCALARS = st.one_of(st.none(), st.booleans(), NUMBERS, QUANTITIES, NAMES)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(NAMES, inner, max_size=4)), max_leaves=12)


def paths_of(raw: object, prefix: tuple = ()) -> list[tuple]:
    """Every key path of ``raw`` (a nested mapping and list)."""
    found = [prefix] if prefix else []
    if isinstance(raw, dict):
        for key, value in raw.items():
            found += paths_of(value, (*prefix, key))
    elif isinstance(raw, list):
        for index, value in enumerate(raw):
            found += paths_of(value, (*prefix, index))
    return found


def set_at(raw: dict, path: tuple, value: object) -> dict:
    import copy

    result = copy.deepcopy(raw)
    cursor = result
    for part in path[:-1]:
        cursor = cursor[part]
    cursor[path[-1]] = value
    return result


@st.composite
def mutated_scenarios(draw) -> tuple[Path, dict]:
    """A shipped scenario with a few of its values replaced by wrong types, extreme numbers or markup."""
    base = draw(st.sampled_from(BASES))
    raw = RAW[base]
    for _ in range(draw(st.integers(1, 3))):
        paths = paths_of(raw)
        path = draw(st.sampled_from(paths))
        raw = set_at(raw, path, draw(VALUES))
    return base, raw


def nested(depth: int, flow: bool) -> str:
    if flow:
        return "[" * depth + "]" * depth
    return "".join(f"{'  ' * level}k:\n" for level in range(depth)) + "  " * depth + "v\n"


def alias_bomb(levels: int, width: int) -> str:
    items = ["&a0 [" + ", ".join(["x"] * width) + "]"]
    items += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


HOSTILE_YAML = st.one_of(
    st.builds(nested, st.integers(1, 3000), st.booleans()),
    st.builds(alias_bomb, st.integers(1, 12), st.integers(1, 12)),
    st.sampled_from(["? [a, b]\n: 1", "{? {a: 1} : 2}", "&n [x, *n]", "*undefined", "<<: 5", "<<: [1, 2]",
                     "!!python/object:os.system ls", "!!binary AAAA", "2001-13-45", "9" * 5000, "0x" + "f" * 3000,
                     "'unclosed", "[1, 2", "{a: 1, a: 2}", "- a\nb: c", "\t", "---\n---", "%YAML 9.9\n---\nx",
                     "!custom x", "!!set {a, b}", "!!omap [a: 1]", ".nan", "-.inf", "~", "\x00", "\ufeffname: x"]),
)


# ---- the fuzz tests -----------------------------------------------------------------------------------------

@FUZZ
@given(case=mutated_scenarios(), command=st.sampled_from(["validate", "solve"]))
def test_mutated_scenarios_end_as_designed(case, command):
    base, raw = case
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scenario.yaml"
        path.write_text(yaml.safe_dump(raw, allow_unicode=True), encoding="utf-8")
        if command == "validate":
            run("validate", path)
        else:
            run("solve", path, *FAST, "--no-plots", "-o", Path(folder) / "out")


@FUZZ
@given(key=st.sampled_from(["description", "name", "nodes.U1.data", "nodes.U1.speed", "radio", "solver",
                            "node_defaults.drag", "nodes.0.altitude", "horizon"]),
       value=st.one_of(HOSTILE_YAML, NAMES, QUANTITIES, st.builds(lambda v: yaml.safe_dump(v, default_flow_style=True)
                                                                  .strip(), VALUES)))
def test_hostile_set_values_end_as_designed(key, value):
    run("validate", PAPER_SINGLE, "--set", f"{key}={value}")


@FUZZ
@given(where=st.sampled_from(["description", "name", "notes", "nodes", "radio", "solver"]), text=HOSTILE_YAML)
def test_hostile_yaml_files_end_as_designed(where, text):
    body = PAPER_SINGLE.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scenario.yaml"
        indented = text.replace("\n", "\n  ")
        path.write_text(f"{body}\n{where}:\n  {indented}\n" if where != "description" else
                        body.replace("description: One", f"description: {indented}\nx_description: One"),
                        encoding="utf-8", errors="surrogatepass")
        run("validate", path)


@FUZZ
@given(name=NAMES, command=st.sampled_from(["solve", "capacity"]))
def test_markup_in_names_ends_as_designed(name, command, tmp_path_factory):
    quoted = yaml.safe_dump(name, default_style='"').strip()  # a YAML double-quoted scalar
    if command == "solve":
        run("solve", PAPER_FIXED, *FAST, "--set", f"name={quoted}", "--no-plots", "-o",
            tmp_path_factory.mktemp("out"))
    else:
        run("capacity", PAPER_SINGLE, "--set", f"name={quoted}")


def datasets_of(path: Path) -> list[str]:
    names: list[str] = []
    with h5py.File(path, "r") as file:
        file.visititems(lambda name, item: names.append(name) if isinstance(item, h5py.Dataset) else None)
    return sorted(names)


def attributes_of(path: Path) -> list[tuple[str, str]]:
    found: list[tuple[str, str]] = []
    with h5py.File(path, "r") as file:
        groups = [""]
        file.visititems(lambda name, item: groups.append(name) if isinstance(item, h5py.Group) else None)
        for group in groups:
            found += [(group, key) for key in (file[group] if group else file).attrs]
    return sorted(found)


ARRAYS = st.one_of(
    st.integers(0, 45).map(lambda n: np.linspace(0, 1200, n)),
    st.tuples(st.integers(0, 25), st.integers(0, 4)).map(lambda shape: np.ones(shape)),
    st.integers(0, 25).map(lambda n: np.array(["x"] * n, dtype="S1")),
    st.sampled_from([np.float64(3.0), np.full(21, np.nan), np.full(20, np.inf), np.full(21, -1e308),
                     np.zeros((21, 3, 2)), np.array([], dtype=float), np.arange(21)[::-1].astype(float),
                     np.full(20, 1e-320), np.ones(20, dtype=bool), np.ones(20, dtype=np.complex128)]),
)
ATTRIBUTES = st.one_of(st.sampled_from(["text", b"\xff\xfe", "", "[/]", "{not json", "null", "[]", "7"]),
                       NUMBERS, st.lists(st.sampled_from(["U1", "U2", "AP", "", "nope"]), max_size=4),
                       st.just(np.ones((2, 2))), st.just(np.array([], dtype=float)))


@FUZZ
@given(data=st.data(), command=st.sampled_from(["show", "verify", "plot"]))
def test_malformed_result_files_end_as_designed(mac_coarse_h5, data, command):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "solution.h5"
        shutil.copy(mac_coarse_h5, path)
        for _ in range(data.draw(st.integers(1, 3))):
            if data.draw(st.booleans()):
                name = data.draw(st.sampled_from(datasets_of(path)))
                value = data.draw(ARRAYS)
                with h5py.File(path, "r+") as file:
                    del file[name]
                    if data.draw(st.integers(0, 4)):
                        file.create_dataset(name, data=value)
            else:
                group, key = data.draw(st.sampled_from(attributes_of(path)))
                value = data.draw(ATTRIBUTES)
                with h5py.File(path, "r+") as file:
                    item = file[group] if group else file
                    if data.draw(st.integers(0, 4)):
                        try:
                            item.attrs[key] = value
                        except (TypeError, ValueError):  # h5py cannot store it: delete the attribute instead
                            del item.attrs[key]
                    else:
                        del item.attrs[key]
        run(command, path, *(("-o", Path(folder) / "figures") if command == "plot" else ()))
