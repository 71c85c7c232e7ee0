"""What results print as at a prompt (a few lines, no arrays) and in a notebook (an HTML table), and
what ``dir(aerocomm_cli)`` lists."""

from __future__ import annotations

import subprocess
import sys
from html.parser import HTMLParser

import pytest

import aerocomm_cli as ac
from aerocomm_cli import api
from conftest import ROOT, SCENARIOS

MOST_LINES = 8
"""A repr is a few lines."""


@pytest.fixture
def paper(paper_solution):
    return paper_solution


@pytest.fixture
def mac(mac_solution):
    return mac_solution


def _short(text: str) -> None:
    assert len(text.splitlines()) <= MOST_LINES, text
    assert "array(" not in text and "[" not in text.replace("[MB]", ""), text


def test_a_solution_prints_as_a_few_lines_naming_what_it_is(paper):
    text = repr(paper)
    _short(text)
    for part in ("paper-single-node", "optimal", "method dual", "certified global optimum", "309.57 kJ",
                 "transmit 105.36 kJ", "400 intervals", "verified"):
        assert part in text, (part, text)


def test_a_failed_solution_says_which_checks_it_fails(paper):
    from dataclasses import replace

    failed = replace(paper, status="failed", failures=("discretization error too large",))
    assert "fails 1 check: discretization error too large" in repr(failed)


def test_the_parts_of_a_solution_print_without_arrays(mac):
    for part in (mac.node("U1"), mac.link("U1", "AP"), mac.decoding[0]):
        _short(repr(part))
    assert repr(mac.node("U2")).startswith("<NodeTrajectory U2:")


class _Cells(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.cells: list[str] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)

    def handle_data(self, data):
        if self.tags and self.tags[-1] in ("td", "th", "b"):
            self.cells.append(data)


def _cells(html: str) -> list[str]:
    parser = _Cells()
    parser.feed(html)
    return parser.cells


def test_a_solution_shows_its_summary_table_in_a_notebook(paper, mac):
    cells = _cells(paper._repr_html_())
    assert "paper-single-node: optimal" in cells
    assert {"transmit [kJ]", "total [kJ]"} <= set(cells) and "309.572" in cells
    network = _cells(mac._repr_html_())
    assert {"U1", "U2", "all"} <= set(network)


def test_html_escapes_what_it_shows(paper):
    from dataclasses import replace

    assert "<script>" not in replace(paper, scenario="<script>")._repr_html_()


def test_a_comparison_prints_each_policy_in_a_line(mac):
    comparison = api.compare(mac)
    text = repr(comparison)
    _short(text)
    assert "cruise-full-power" in text and "the optimum saves 12.8%" in text
    assert "orthogonal" in _cells(comparison._repr_html_())


def test_an_infeasible_policy_says_how_much_it_delivers(paper):
    text = repr(api.compare(paper))
    assert "infeasible: delivers 55.97 of 75.00 MB" in text


def test_a_simulation_prints_each_policy_in_a_line():
    result = ac.simulate(ac.load(SCENARIOS / "closed_loop_single_node.yaml", ["solver.intervals=100"]), runs=2)
    text = repr(result)
    _short(text)
    assert text.startswith("<SimulationResult closed-loop-single-node: 2 runs") and "clairvoyant" in text
    _short(repr(result.runs[0]))
    _short(repr(result.runs[0].flights["closed-loop"]))
    assert "closed-loop" in _cells(result._repr_html_())


def test_a_large_scenario_prints_as_a_few_lines():
    scenario = ac.load(SCENARIOS / "mac_64.yaml")
    text = repr(scenario)
    _short(text)
    assert "64 nodes (U1, U2, U3, U4, ..., U64)" in text and "400 intervals" in text


def test_a_verification_prints_its_verdict(paper):
    text = repr(paper.verify())
    _short(text)
    assert text.startswith("<Verification passed")


def test_dir_lists_the_api_without_importing_it():
    code = ("import sys, aerocomm_cli\nnames = dir(aerocomm_cli)\n"
            "print(sorted(set(names) & {'load', 'solve', 'read', 'simulate', 'Solution', 'Scenario', '__version__'}))\n"
            "print(sorted(m for m in ('numpy', 'casadi', 'matplotlib', 'h5py') if m in sys.modules))")
    lines = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           cwd=ROOT).stdout.splitlines()
    assert lines == ["['Scenario', 'Solution', '__version__', 'load', 'read', 'simulate', 'solve']", "[]"]


def test_every_name_dir_lists_is_there():
    for name in dir(ac):
        assert getattr(ac, name) is not None, name
    assert {"Any", "import_module"}.isdisjoint(dir(ac))
