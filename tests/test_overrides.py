"""``--set`` overrides and ``node_defaults``: what an override changes, and what it leaves as it was."""

from __future__ import annotations

import warnings

import pytest

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario import load_scenario
from conftest import MAC, PAPER_SINGLE, problem_of


def test_an_override_of_a_key_from_node_defaults_changes_that_node_only():
    problem = problem_of(MAC, "nodes.U1.drag.parasitic=0.5", "nodes.U2.speed=70 km/h")
    u1, u2 = problem.nodes
    assert (u1.parasitic_drag, u2.parasitic_drag) == (0.5, pytest.approx(9.26e-4))
    assert u1.speed_min_mps == pytest.approx(65 / 3.6, rel=1e-3) and u2.speed_min_mps == pytest.approx(70 / 3.6)


def test_a_new_node_list_gets_the_node_defaults():
    problem = problem_of(MAC, "nodes=[{id: A, lateral: 0 m}, {id: B, lateral: 500 m}]")
    assert [node.id for node in problem.nodes] == ["A", "B"]
    assert all(node.path.waypoints[0][2] == 1000 and node.max_power_W == 100 for node in problem.nodes)


def test_overrides_of_list_elements_texts_and_numbers_as_names():
    problem = problem_of(PAPER_SINGLE, "access_point.position.0=1 km")
    assert problem.access_points == (("AP", (1000.0, 0.0, 0.0)),)
    scenario, _ = load_scenario(PAPER_SINGLE, ["description=# a note", "name=2024"])
    assert (scenario.description, scenario.name) == ("# a note", "2024")
    with pytest.raises(ScenarioError, match=r"access_point.position.5: expected an index 0..2 into the list"):
        problem_of(PAPER_SINGLE, "access_point.position.5=1 km")


def test_physical_drag_serializes_without_pydantic_warnings():
    scenario, _ = load_scenario(PAPER_SINGLE, ["node_defaults.drag={air_density: 1.225 kg/m^3, zero_lift_drag: "
                                               "0.02, wing_area: 0.5 m^2, oswald_efficiency: 0.8, aspect_ratio: 8}"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dumped = scenario.model_dump(mode="json")
    assert dumped["nodes"][0]["drag"]["wing_area"] == 0.5
