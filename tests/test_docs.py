"""docs/: the worked API example runs and agrees with the command line, the scenario reference is
what its generator writes, and the files, keys and columns the pages name exist.

After changing the scenario models or the generator, regenerate the reference with
``python -m aerocomm_cli.io.schemas`` (``--check`` tells whether it is up to date).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import re
from pathlib import Path

import h5py
import jsonschema
import pytest
from typer.testing import CliRunner

import aerocomm_cli as ac
from aerocomm_cli.io import schemas
from aerocomm_cli.cli import app
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.scenario import parse_yaml_mapping, scenario_json_schema
from aerocomm_cli.runs.sweep import RESULT_COLUMNS
from conftest import ROOT, SCENARIOS

DOCS = ROOT / "docs"
PAGES = ("README.md", "model.md", "methods.md", "scenarios.md", "outputs.md", "sweeps.md", "api.md", "architecture.md")


def python_blocks(markdown: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", markdown, re.S | re.M)


def yaml_blocks(markdown: str) -> list[str]:
    return re.findall(r"^```yaml\n(.*?)^```", markdown, re.S | re.M)


def test_every_page_is_there_and_the_readme_links_them() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "## Documentation" in readme
    for page in PAGES:
        assert (DOCS / page).is_file(), page
        assert f"docs/{page}" in readme, f"README.md does not link docs/{page}"
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    for page in PAGES[1:]:
        assert f"]({page})" in index, f"docs/README.md does not link {page}"


@pytest.mark.parametrize("page", PAGES)
def test_pages_name_only_what_is_in_the_repository(page: str) -> None:
    text = (DOCS / page).read_text(encoding="utf-8")
    assert not re.search(r"https?://", text), f"docs/{page} sends readers to the web"
    for climb in re.findall(r"(?:\.\./)+[\w.-]+", text):  # a relative path must stay in the project
        assert ROOT in (DOCS / climb).resolve().parents, f"docs/{page} names {climb}, outside the project"
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):  # relative links
        assert (DOCS / target).resolve().exists(), f"docs/{page} links {target}, which does not exist"
    for named in re.findall(r"`((?:aerocomm_cli|docs|tests|scenarios)/[\w./-]*\.(?:py|md|yaml))`", text):
        assert (ROOT / named).exists(), f"docs/{page} names {named}, which does not exist"


# --------------------------------------------------------------------------- scenarios.md


def test_scenarios_md_is_what_the_generator_writes() -> None:
    written = (DOCS / "scenarios.md").read_text(encoding="utf-8")
    assert written == schemas.scenario_reference_markdown(), (
        "docs/scenarios.md is out of date: regenerate it with `python -m aerocomm_cli.io.schemas`")
    assert schemas.main(["--check"]) == 0


def test_the_reference_lists_every_key_of_the_schema() -> None:
    text = (DOCS / "scenarios.md").read_text(encoding="utf-8")
    schema = scenario_json_schema()
    for name, definition in [("scenario", schema), *schema["$defs"].items()]:
        if name == "NodeDefaults":
            continue
        for key in definition.get("properties", {}):
            assert f"| `{key}` |" in text, f"{name}.{key} is missing from docs/scenarios.md"
    assert schemas.SCENARIO_SCHEMA_FORM in text


def test_the_main_entry_point_writes_the_reference(tmp_path: Path) -> None:
    target = tmp_path / "scenarios.md"
    assert schemas.main([str(target)]) == 0
    assert target.read_text(encoding="utf-8") == schemas.scenario_reference_markdown()
    target.write_text("stale\n", encoding="utf-8")
    assert schemas.main(["--check", str(target)]) == 1


@pytest.mark.parametrize("page", ["scenarios.md", "../README.md"])
def test_the_scenario_examples_in_the_docs_load(page: str) -> None:
    validator = jsonschema.Draft202012Validator(scenario_json_schema())
    blocks = [block for block in yaml_blocks((DOCS / page).read_text(encoding="utf-8"))
              if "nodes:" in block and "horizon:" in block]
    assert blocks
    for block in blocks:
        raw = parse_yaml_mapping(block, page)
        assert list(validator.iter_errors(raw)) == []
        build_problem(ac.load(raw))  # paths that can be flown, known links, ...


# --------------------------------------------------------------------------- api.md


def test_api_md_runs_and_prints_what_aerocomm_solve_reports(tmp_path: Path, monkeypatch) -> None:
    blocks = python_blocks((DOCS / "api.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 8
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__api_md__"}
    output = io.StringIO()
    has_xarray = importlib.util.find_spec("xarray") is not None
    for index, block in enumerate(blocks):
        if not has_xarray and ("to_xarray" in block or "to_dataframe" in block):
            continue  # the `xarray` extra is not installed
        with contextlib.redirect_stdout(output):
            exec(compile(block, f"docs/api.md, python block {index + 1}", "exec"), namespace)  # noqa: S102
    printed = output.getvalue()
    scenario_file = namespace["scenario_file"]
    assert Path(scenario_file).resolve() == (SCENARIOS / "paper_single_node.yaml").resolve()

    result = CliRunner().invoke(app, ["solve", str(scenario_file), "--json", "--no-plots",
                                      "--output", str(tmp_path / "cli")])
    assert result.exit_code == 0, result.output
    energy = json.loads(result.stdout)["energy_J"]
    for name, key in (("total_J", "total"), ("transmit_J", "transmit"), ("propulsion_J", "propulsion")):
        match = re.search(rf"^{name} (\S+)$", printed, re.M)
        assert match, f"api.md does not print {name}"
        assert float(match.group(1)) == pytest.approx(energy[key], rel=1e-9), name
    assert namespace["solution"].total_J == pytest.approx(energy["total"], rel=1e-9)
    assert (tmp_path / "results" / "paper-single-node" / "solution.h5").is_file()
    assert (tmp_path / "node_U1.png").is_file()


# --------------------------------------------------------------------------- outputs.md


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    """A saved result with a receiver of two transmitters (decoding, rho)."""
    folder = tmp_path_factory.mktemp("result")
    solution = ac.solve(ac.load(SCENARIOS / "paper_two_node_mac.yaml"), intervals=120)
    return solution.save(folder / "paper-two-node-mac", plots=True)


def test_outputs_md_names_every_dataset_and_attribute_of_solution_h5(saved: Path) -> None:
    text = (DOCS / "outputs.md").read_text(encoding="utf-8")
    names: set[str] = set(h5py.File(saved / "solution.h5").attrs)

    def collect(name: str, item) -> None:
        names.update(name.split("/")[-1:] if isinstance(item, h5py.Dataset) else [])
        internal = {"DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME"}
        names.update(key for key in item.attrs if key not in internal)

    with h5py.File(saved / "solution.h5") as file:
        file.visititems(collect)
        check, solver = set(file["check"].attrs), set(file["solver"].attrs)
    names -= check | solver  # listed with summary.json's verification and solver
    ids = {"U1", "U2", "AP", "U1->AP", "U2->AP"}
    missing = sorted(name for name in names - ids if f"`{name}`" not in text and f"/{name}`" not in text)
    assert missing == [], f"docs/outputs.md does not describe {missing}"


def test_outputs_md_names_every_summary_key_and_sweep_column(saved: Path) -> None:
    text = (DOCS / "outputs.md").read_text(encoding="utf-8")
    summary = json.loads((saved / "summary.json").read_text(encoding="utf-8"))
    keys = set(summary) | set(summary["energy_J"]) | set(summary["solver"]) | set(summary["verification"])
    keys |= set(next(iter(summary["nodes"].values()))) | set(summary["decoding"]["AP"])
    missing = sorted(key for key in keys if f"`{key}" not in text and f"{key}`" not in text
                     and f", {key}," not in text and f"{{{key}," not in text and f", {key}}}" not in text)
    assert missing == [], f"docs/outputs.md does not describe the summary keys {missing}"
    for column in RESULT_COLUMNS:
        assert f"`{column}`" in text, f"docs/outputs.md does not describe the sweep column {column}"
    for figure in saved.glob("*.png"):
        stem = re.sub(r"_(U\d|AP)$", "", figure.stem)
        assert f"`{stem}" in text, f"docs/outputs.md does not describe {figure.name}"


def test_the_docs_index_names_every_method_and_counts_them():
    import re

    from aerocomm_cli.methods import METHODS

    index = (DOCS / "README.md").read_text(encoding="utf-8")
    match = re.search(r"the (\w+) methods \(([^)]*)\)", index)
    assert match, "docs/README.md lists the methods"
    named = re.findall(r"`(\w+)`", match[2])
    assert named == list(METHODS)
    words = {5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine"}
    assert match[1] == words[len(METHODS)]
