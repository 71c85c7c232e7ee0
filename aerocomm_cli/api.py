"""The public API: load a scenario, solve it, read a result back.

Every command (``solve``, ``sweep``, ``reproduce``, ...) is built on these three
functions and on the methods of :class:`~aerocomm_cli.solution.Solution`
(``save``, ``summary``, ``verify``, ``plot``, ``to_xarray``, ``to_dataframes``, ``to_dataframe``)::

    import aerocomm_cli as ac

    scenario = ac.load("scenarios/paper_single_node.yaml", ["nodes.U1.data=60 MB"])
    solution = ac.solve(scenario, intervals=800)
    print(solution.total_J, solution.certified_global)
    solution.save("results/paper")
    again = ac.read("results/paper/solution.h5")
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from aerocomm_cli import methods
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.problem import build_problem
from aerocomm_cli.scenario import (
    Scenario,
    SolverOptions,
    dump_yaml,
    load_scenario,
    parse_yaml_mapping,
    resolve_overrides,
    scenario_from_dict,
)
from aerocomm_cli.solution import Solution


def load(source: str | os.PathLike[str] | Mapping[str, Any], overrides: Sequence[str] = ()) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    source
        A path to a YAML file (a :class:`~pathlib.Path`, or a one-line string naming an
        existing file or ending in ``.yaml``/``.yml``), YAML text, or a mapping as YAML
        would give it.
    overrides
        ``"dotted.path=value"`` strings, as on the command line (``--set``).

    Returns
    -------
    Scenario
        Validated, every quantity in SI; it remembers its effective YAML (after the
        overrides) for the provenance of the results solved from it.

    Raises
    ------
    ScenarioError
        With the key path of the first problem found.
    """
    if isinstance(source, Mapping):
        return _from_mapping(dict(source), overrides, "<dict>")
    if isinstance(source, os.PathLike) or _names_a_file(source):
        scenario, yaml_text = load_scenario(Path(source), tuple(overrides))
        return _remembering(scenario, yaml_text)
    return _from_mapping(parse_yaml_mapping(source, "<yaml>"), overrides, "<yaml>")


def solve(scenario: Scenario, *, method: str | None = None, intervals: int | None = None,
          warm_start: Solution | None = None) -> Solution:
    """Solve a scenario, and verify the result independently of the solver.

    Parameters
    ----------
    scenario
        From :func:`load`.
    method, intervals
        Override ``solver.method`` and ``solver.intervals``.
    warm_start
        A solution of a scenario of the same shape (nodes, links, intervals) to start from.

    Returns
    -------
    Solution
        With its status (``optimal``, or ``failed`` when it does not verify), method,
        ``certified_global``, solver statistics and the verification; ``save``,
        ``summary``, ``plot`` and ``to_xarray`` work on it.

    Raises
    ------
    ScenarioError
        If the scenario cannot be flown or the method cannot solve it.
    InfeasibleError
        If the data exceeds what the mission can offload (demand and limit in the message).
    SolverError
        If the method fails.
    """
    changes = {key: value for key, value in (("method", method), ("intervals", intervals)) if value is not None}
    if changes:
        scenario = _with_solver_options(scenario, changes)
    problem = build_problem(scenario)
    solution = methods.solve(problem, warm_start=warm_start)
    return replace(solution, problem=problem, scenario_yaml=scenario_yaml(scenario))


def read(path: str | os.PathLike[str]) -> Solution:
    """Read a ``solution.h5`` written by :meth:`Solution.save` (or ``aerocomm solve``).

    Raises
    ------
    ScenarioError
        If the file is missing or not an aerocomm result.
    """
    from aerocomm_cli.hdf5 import read_solution

    solution, yaml_text = read_solution(path)
    source = f"{path} (stored scenario)"
    problem = build_problem(scenario_from_dict(parse_yaml_mapping(yaml_text, source), source=source))
    return replace(solution, problem=problem, scenario_yaml=yaml_text)


def scenario_yaml(scenario: Scenario) -> str:
    """The YAML a scenario was loaded from (after overrides), or its normalized dump."""
    return scenario._source_yaml or dump_yaml(scenario.model_dump(mode="json", by_alias=True, exclude_none=True))


def _names_a_file(text: str) -> bool:
    return "\n" not in text and (text.endswith((".yaml", ".yml")) or Path(text).is_file())


def _from_mapping(raw: dict[str, Any], overrides: Sequence[str], source: str) -> Scenario:
    effective = resolve_overrides(raw, tuple(overrides), source)
    return _remembering(scenario_from_dict(effective, source=source), dump_yaml(effective))


def _remembering(scenario: Scenario, yaml_text: str) -> Scenario:
    scenario._source_yaml = yaml_text
    return scenario


def _with_solver_options(scenario: Scenario, changes: dict[str, Any]) -> Scenario:
    """``scenario`` with some ``solver`` options replaced, in its remembered YAML too (results
    store it, and ``verify`` rebuilds the problem from it)."""
    try:
        solver = SolverOptions.model_validate({**scenario.solver.model_dump(), **changes})
    except ValidationError as error:
        first = error.errors()[0]
        raise ScenarioError("solver." + ".".join(str(part) for part in first["loc"]), first["msg"], "solve()") from None
    raw = parse_yaml_mapping(scenario_yaml(scenario), "<scenario>")
    raw["solver"] = {**(raw.get("solver") or {}), **changes}
    return _remembering(scenario.model_copy(update={"solver": solver}), dump_yaml(raw))
