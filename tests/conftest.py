"""Shared fixtures: the shipped scenarios and a CLI runner."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PAPER_SINGLE = SCENARIOS / "paper_single_node.yaml"
PAPER_FIXED = SCENARIOS / "paper_single_node_fixed_speed.yaml"


def result_folder(output: Path, name: str, *overrides: str) -> Path:
    """Where a command writes the results of scenario ``name`` run with ``--set`` ``overrides``."""
    from aerocomm_cli.io.result_folders import result_folder as folder_of

    return folder_of(output, name, overrides)


def written_with(folder: Path, scenario: Path, *overrides: str) -> Path:
    """A copy of ``scenario`` in ``folder`` with ``overrides`` written into it (so that its results go to
    the folder of its name, not to a variant's)."""
    from aerocomm_cli.scenario import dump_yaml, read_yaml_mapping, resolve_overrides

    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / scenario.name
    copy.write_text(dump_yaml(resolve_overrides(read_yaml_mapping(scenario), overrides, str(scenario))),
                    encoding="utf-8")
    return copy


def the_result(output: Path, name: str) -> Path:
    """The one folder a command wrote in ``output`` for scenario ``name``, with or without ``--set``
    (``output / name`` where there is none)."""
    written = [folder for folder in (output / name, *sorted(output.glob(f"{name}-set-*"))) if folder.exists()]
    assert len(written) <= 1, f"several results of {name}: {written}"
    return written[0] if written else output / name


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


def one_error_line(result, exit_code: int = 1) -> str:
    """Check the failure contract shared by every failing run (a clean exit with ``exit_code``, no
    traceback, one ``error:`` line on stderr); return that line."""
    assert isinstance(result.exception, SystemExit), (
        f"expected a clean exit, got {result.exception!r}\n{result.output}"
    )
    assert result.exit_code == exit_code, result.output
    assert "Traceback" not in result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, f"expected exactly one line on stderr, got {result.stderr!r}"
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]
