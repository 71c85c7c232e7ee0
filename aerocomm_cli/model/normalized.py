"""A scenario with every default resolved, as plain SI numbers: what ``aerocomm validate`` prints."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from aerocomm_cli.core import geometry
from aerocomm_cli.scenario.schema import STATIC_NODE_KEYS

if TYPE_CHECKING:
    from aerocomm_cli.model.problem import Problem
    from aerocomm_cli.scenario import Scenario


def normalized_scenario(scenario: Scenario, problem: Problem) -> dict[str, Any]:
    """The scenario with every default resolved, as plain SI numbers (m, s, m/s, bit, kg, W, Hz, N),
    itself a valid scenario.

    Parameters
    ----------
    scenario
        The validated scenario.
    problem
        The problem built from it: the access points, links, paths, initial speeds [m/s] and drag
        coefficients it resolved.

    Returns
    -------
    dict
        The scenario's mapping with ``access_points`` and ``links`` spelled out, static nodes reduced
        to their keys, and each flying node's path given by its waypoints [m].
    """
    data = scenario.model_dump(mode="json", by_alias=True, exclude_none=True)
    data.pop("access_point", None)
    data["access_points"] = [{"id": ap_id, "position": list(point)} for ap_id, point in problem.access_points]
    data["links"] = [list(link) for link in problem.links]
    data.pop("relaying", None)
    for index, spec in enumerate(problem.nodes):
        node_data = data["nodes"][index]
        if spec.static:
            data["nodes"][index] = {key: value for key, value in node_data.items() if key in STATIC_NODE_KEYS}
            continue
        node_data["initial_speed"] = spec.initial_speed_mps
        if isinstance(spec.path, geometry.Polyline):
            for key in ("altitude", "lateral"):
                node_data.pop(key, None)
            points = [list(point) for point in spec.path.waypoints]
            node_data["path"] = {"from": points[0], "to": points[1]} if len(points) == 2 else {"waypoints": points}
        if spec.rotor is None:  # a rotary node's rotor is in the dump already, every default resolved
            node_data["drag"] = {"parasitic": spec.parasitic_drag, "induced": spec.induced_drag}
    return data
