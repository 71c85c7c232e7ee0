"""Shared fixtures: the shipped scenarios and a CLI runner."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PAPER_SINGLE = SCENARIOS / "paper_single_node.yaml"
PAPER_FIXED = SCENARIOS / "paper_single_node_fixed_speed.yaml"


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()
