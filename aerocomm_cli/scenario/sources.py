"""Scenarios from where users keep them: a file, YAML text or a mapping, and the YAML each remembers.

Every result stores the effective scenario it was solved from (after ``--set`` overrides and
solver options changed in code): :func:`load` remembers it on the scenario, :func:`with_solver_options`
changes it with the options, and :func:`scenario_yaml` gives it back for the result files.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.scenario import (
    Scenario,
    SolverOptions,
    dump_yaml,
    load_scenario,
    parse_yaml_mapping,
    resolve_overrides,
    scenario_from_dict,
)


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


def scenario_yaml(scenario: Scenario) -> str:
    """The YAML a scenario was loaded from (after overrides), or its normalized dump."""
    return scenario._source_yaml or dump_yaml(scenario.model_dump(mode="json", by_alias=True, exclude_none=True))


def with_solver_options(scenario: Scenario, changes: dict[str, Any]) -> Scenario:
    """``scenario`` with some ``solver`` options replaced, in its remembered YAML too (results
    store it, and ``verify`` rebuilds the problem from it).

    Raises
    ------
    ScenarioError
        Naming the ``solver`` key of the first option that does not validate.
    """
    try:
        solver = SolverOptions.model_validate({**scenario.solver.model_dump(), **changes})
    except ValidationError as error:
        first = error.errors()[0]
        raise ScenarioError("solver." + ".".join(str(part) for part in first["loc"]), first["msg"], "solve()") from None
    raw = parse_yaml_mapping(scenario_yaml(scenario), "<scenario>")
    raw["solver"] = {**(raw.get("solver") or {}), **changes}
    return _remembering(scenario.model_copy(update={"solver": solver}), dump_yaml(raw))


def _names_a_file(text: str) -> bool:
    return "\n" not in text and (text.endswith((".yaml", ".yml")) or Path(text).is_file())


def _from_mapping(raw: dict[str, Any], overrides: Sequence[str], source: str) -> Scenario:
    effective = resolve_overrides(raw, tuple(overrides), source)
    return _remembering(scenario_from_dict(effective, source=source), dump_yaml(effective))


def _remembering(scenario: Scenario, yaml_text: str) -> Scenario:
    scenario._source_yaml = yaml_text
    return scenario
