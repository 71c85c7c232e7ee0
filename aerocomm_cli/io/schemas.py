"""JSON Schemas of what aerocomm reads and writes, and the scenario reference generated from them.

* :func:`scenario_json_schema` (``aerocomm schema``): scenario files, as written
  (:mod:`aerocomm_cli.scenario.schema`, re-exported here);
* :func:`summary_json_schema` (``aerocomm schema --summary``): ``summary.json``, the mapping
  :func:`aerocomm_cli.model.solution.summary` returns, from the pydantic models :class:`Summary` and
  the ones it is made of (descriptions with units);
* :func:`validate_summary`: check a mapping against that schema (needs ``jsonschema``, the
  ``test`` extra), for tests and scripts;
* :func:`scenario_reference_markdown`: ``docs/scenarios.md``, every key of a scenario file, made
  from the JSON Schema so that it cannot drift from it. Regenerate it with::

      python -m aerocomm_cli.io.schemas            # writes docs/scenarios.md
      python -m aerocomm_cli.io.schemas --check    # exit 1 if docs/scenarios.md is out of date
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, create_model
from pydantic.json_schema import SkipJsonSchema

from aerocomm_cli.scenario.fields import ID_JSON_SCHEMA
from aerocomm_cli.scenario.schema import (
    JSON_SCHEMA_DIALECT,
    SCENARIO_SCHEMA_FORM,
    SolverOptions,
    scenario_json_schema,
)
from aerocomm_cli.model.prices import KINDS as PRICE_KINDS
from aerocomm_cli.model.solution import STATUSES, SolverStats

__all__ = [
    "METHOD_NAMES",
    "REFERENCE_PATH",
    "Summary",
    "scenario_json_schema",
    "scenario_reference_markdown",
    "summary_json_schema",
    "validate_summary",
]

METHOD_NAMES: tuple[str, ...] = tuple(name for name in get_args(SolverOptions.model_fields["method"].annotation)
                                      if name != "auto")
"""The methods a result may name (``solver.method`` without ``auto``)."""

REFERENCE_PATH = Path(__file__).resolve().parents[2] / "docs" / "scenarios.md"
"""Where :func:`scenario_reference_markdown` is written in the source tree."""


# --------------------------------------------------------------------------- summary.json


class _Part(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EnergySummary(_Part):
    """The network's energies [J]."""

    total: float = Field(description="transmit + propulsion, summed over the nodes [J]")
    transmit: float = Field(description="transmit energy, summed over every link [J]")
    propulsion: float = Field(description="drag work plus the change of kinetic energy m/2 (v(T)^2 - v(0)^2), "
                              "summed over the flying nodes [J]")


class NodeSummary(_Part):
    """One node's energies and data."""

    transmit_J: float = Field(description="transmit energy over the node's links [J]")
    propulsion_J: float = Field(description="drag work plus the change of kinetic energy [J]; 0 for a static node")
    extra_propulsion_J: float = Field(description="propulsion above flying the same path at the one constant speed "
                                      "that fits the horizon [J]; 0 for a static node")
    data_bits: float = Field(description="data to offload, initially in the buffer [bit]")
    delivered_bits: float = Field(description="data it sent to access points, its own and relayed [bit]")
    relayed_bits: float = Field(description="data it received from other nodes [bit]")


class RhoSummary(_Part):
    """The paper's SIC priority rho(t) over the intervals where both transmitters send [-]."""

    min: float = Field(description="smallest rho [-]")
    max: float = Field(description="largest rho [-]")
    mean: float = Field(description="mean rho over those intervals [-]")


class DecodingSummary(_Part):
    """The successive-interference-cancellation order the optimum implies at one receiver."""

    transmitters: list[str] = Field(description="the nodes that transmit to this receiver, in link order")
    intervals_with_several_senders: int = Field(ge=0, description="intervals in which two or more of them send")
    decoded_last_share: dict[str, float | None] = Field(
        description="per transmitter, the share of those intervals in which it is decoded last (interference-free) "
        "[-]; null when no interval has several senders")
    rho: RhoSummary | None = Field(
        None, description="two transmitters only: rho(t), the operating point rho R(1) + (1 - rho) R(2) (rho = 1: the "
        "first transmitter decoded last); null when both never send at once")


class PricesSummary(_Part):
    """The optimum's marginal prices, from the method's multipliers; null where the method has none."""

    data_J_per_MB: dict[str, float | None] = Field(
        description="per node id: the derivative of the optimal energy in its data load, the energy one more "
        "megabyte of its data would cost [J/MB] (data_kind says which derivative); null where the method gives "
        "no price or the node's data cannot reach an access point")
    data_kind: dict[str, Literal[PRICE_KINDS] | None] = Field(  # type: ignore[valid-type]
        default_factory=dict,
        description="per node id: derivative, right_derivative (no data: the derivative from above, the price of "
        "the first bit), subgradient (a kink: between the one-sided derivatives of data_subgradient_J_per_MB) or "
        "multiplier (not checked for a kink); null without a price; absent in older results")
    data_subgradient_J_per_MB: dict[str, list[float | None]] = Field(
        default_factory=dict,
        description="per node id whose price is a subgradient: [left, right], the derivatives from below and "
        "from above [J/MB] (right null: no more data fits)")
    horizon_J_per_s: float | None = Field(
        description="the energy one more second of horizon would save or cost, with the paths fixed [J/s]; null "
        "where the method gives none")
    source: str | None = Field(description="where the prices come from (multipliers); null when there are none")


SOLVER_FIELDS = {
    "solver": "the numerical engine (ipopt, bisection, newton-multipliers, ...)",
    "return_status": "the engine's own return code, verbatim (of the best start)",
    "iterations": "iterations of the engine, summed over rounds and starts",
    "build_time_s": "wall time to build the problem [s]",
    "solve_time_s": "wall time to solve it [s]",
    "intervals": "number of discretization intervals K",
    "starts": "initial guesses tried (solver.multistart, and the optimum without relaying)",
    "starts_converged": "of those, how many converged",
    "objective_spread_J": "largest minus smallest objective over the starts that converged [J]",
    "rounds": "solves of a growing set of capacity-region faces (1 unless lazy)",
    "face_constraints": "capacity-region face constraints in the final NLP, over all intervals (0 for the exact "
                        "methods)",
    "inner_iterations": "iterations of an inner solver, summed (mac: projected Newton steps); 0 where there is none",
    "grids": "interval counts solved, coarsest first (more than one with solver.intervals: auto)",
    "duality_gap_J": "objective minus a lower bound proven from the multipliers [J], where the method proves "
                     "one (ferry, network, position, transcription at fixed speeds); null otherwise",
}
"""Description of every :class:`~aerocomm_cli.model.solution.SolverStats` field (tests check that none is missing)."""

_JSON_TYPES = {"str": str, "int": int, "float": float, "float | None": float | None, "tuple[int, ...]": list[int]}

SolverSummary = create_model(
    "SolverSummary",
    __base__=_Part,
    __doc__="How the solution was computed (the solver statistics).",
    **{f.name: (_JSON_TYPES[f.type], Field(description=SOLVER_FIELDS.get(f.name, ""))) for f in fields(SolverStats)},
)

VERIFICATION_METRICS = {
    "refinement": "sub-intervals per solver interval of the fine grid the checks ran on [-]",
    "bound_violation_rel": "largest violation of a bound (power, speed, final speed, buffer, thrust), relative [-]",
    "path_end_error_rel": "distance integrated from the speeds minus the path's length, relative [-]",
    "energy_mismatch_rel": "stored energies against what the arrays imply, relative [-]",
    "buffer_mismatch_rel": "stored buffers against what the rates imply, relative to the data [-]",
    "derived_mismatch_rel": "stored positions, thrust, data amounts and decoding order against what the speeds "
                            "and rates imply, relative [-]",
    "horizon_error_rel": "last grid point minus the horizon, relative [-]",
    "data_shortfall_rel": "demand minus what reached the access points, over all demand [-]",
    "face_violation_bps": "largest excess of a sum rate over its capacity-region face at the solver's midpoints "
                          "[bit/s]",
    "face_violation_rel": "the same, relative to the band B [-]",
    "fine_face_violation_bps": "largest excess of a sum rate over its face at every instant of the fine grid "
                               "[bit/s] (the piecewise-constant rates against the exact channel)",
    "fine_face_violation_rel": "the same, relative to the band B [-]",
    "data_error_rel": "discretization error: data the rates claim but the exact channel does not carry, over all "
                      "data [-]",
    "energy_error_rel": "discretization error: the transmit energy that data is worth, relative to the energy "
                        "spent [-]",
    "grid_error_rel": "a bound on how far the optimal energy is from its grid limit, relative: from the same "
                      "method with the end speeds of the limit on half, this and twice this grid; null where "
                      "skipped (the Ipopt methods) [-]",
    "grid_change_rel": "where grid_error_rel is skipped and intervals: auto solved a coarser grid: the optimal "
                       "energy's change from it, relative (an indication, not a bound); null otherwise [-]",
}
"""What the independent verification measures (:func:`aerocomm_cli.verification.verify.verify`)."""

_metric = float | SkipJsonSchema[None]
NULLABLE_METRICS = ("grid_error_rel", "grid_change_rel")
"""Metrics that are null where they were not estimated."""

VerificationSummary = create_model(
    "VerificationSummary",
    __config__=ConfigDict(extra="allow", json_schema_extra={"additionalProperties": {"type": "number"}}),
    __doc__="The independent re-check of the solution on a grid `refinement` times finer (aerocomm_cli/verification/verify.py); "
            "every measured figure is a number. A solution with non-finite values has only refinement.",
    passed=(bool, Field(description="true when every check passed (status is then not failed)")),
    failures=(list[str], Field(description="one line per failed check, naming the constraint and the value")),
    warnings=(list[str], Field([], description="what does not fail the result but a user should know: the "
                               "optimum still moving with the grid (grid_error_rel above solver.tolerance)")),
    refinement=(float, Field(description=VERIFICATION_METRICS["refinement"])),
    **{name: (float | None if name in NULLABLE_METRICS else _metric, Field(None, description=text))
       for name, text in VERIFICATION_METRICS.items() if name != "refinement"},
)


class Summary(_Part):
    """summary.json: what a solve found, as aerocomm_cli.model.solution.summary(solution) returns it."""

    scenario: str = Field(description="the scenario's name")
    status: Literal[STATUSES] = Field(  # type: ignore[valid-type]
        description="optimal, or failed when the independent verification failed")
    method: Literal[METHOD_NAMES] = Field(  # type: ignore[valid-type]
        description="the method that solved it (docs/methods.md)")
    certified_global: bool = Field(description="true when the method solved a convex (or exact) formulation: the "
                                   "optimum is global; false for a local optimum")
    energy_J: EnergySummary = Field(description="the network's energies [J]")
    nodes: dict[str, NodeSummary] = Field(description="per node id: its energies [J] and data [bit]")
    decoding: dict[str, DecodingSummary] = Field(
        description="per receiver that hears two or more transmitters: the SIC decoding order")
    prices: PricesSummary | SkipJsonSchema[None] = Field(
        None, description="marginal prices of data and of the horizon, where the method has multipliers")
    solver: SolverSummary = Field(description="solver statistics")  # type: ignore[valid-type]
    verification: VerificationSummary = Field(  # type: ignore[valid-type]
        description="the independent verification: passed, failures and every metric it measured")
    aerocomm_version: str = Field(description="the aerocomm version that wrote it")


def summary_json_schema() -> dict[str, Any]:
    """The JSON Schema (Draft 2020-12) of ``summary.json`` (``aerocomm schema --summary``)."""
    schema = _without_null_defaults(Summary.model_json_schema())
    return {"$schema": JSON_SCHEMA_DIALECT, "title": "aerocomm summary.json",
            **{key: value for key, value in schema.items() if key != "title"}}


def _without_null_defaults(schema: Any) -> Any:
    """``schema`` without ``"default": null`` of keys that may be absent but are never null."""
    if isinstance(schema, dict):
        return {key: _without_null_defaults(value) for key, value in schema.items()
                if not (key == "default" and value is None)}
    if isinstance(schema, list):
        return [_without_null_defaults(value) for value in schema]
    return schema


def validate_summary(summary: Mapping[str, Any]) -> None:
    """Check ``summary`` (a ``summary.json`` mapping) against :func:`summary_json_schema`.

    Raises
    ------
    jsonschema.ValidationError
        At the first key that does not fit.
    ImportError
        If ``jsonschema`` is not installed (``pip install 'aerocomm_cli[test]'``).
    """
    import jsonschema

    jsonschema.Draft202012Validator(summary_json_schema()).validate(json.loads(json.dumps(summary)))


# --------------------------------------------------------------------------- docs/scenarios.md

_GENERATED = ("<!-- Generated by `python -m aerocomm_cli.io.schemas` from the scenario JSON Schema (`aerocomm schema`): "
              "do not edit by hand; tests/test_docs.py checks that this file is what the generator writes. -->")

_INTRO = f"""\
# Scenario files

A scenario is a YAML file: the horizon, the radio, the access points, the nodes (UAVs flying a path,
or static nodes such as ground sensors), the links that may carry data, and how to solve. Every key
is listed below, object by object, with its type, units, default and meaning.

`aerocomm validate FILE` checks a file and prints it normalized (every default resolved, in SI);
`aerocomm schema` prints the JSON Schema these tables are generated from; `aerocomm examples` lists
the scenarios shipped in `scenarios/`, each of which validates against it.

## Which form the schema describes

{SCENARIO_SCHEMA_FORM}

## Quantities and units

A quantity is a number in SI base units (m, s, m/s, bit, kg, W, Hz, N, rad) or a string that starts
with a number and names a unit: `"30 km/h"`, `"75 MB"`, `"20 min"`, `"100 kHz"`, `"-70 dBm"`,
`"90 deg"`. MB and GB are decimal bytes (1 MB = 8e6 bit), as in the paper. A unit of the wrong
dimension (`speed: 3 kg`) is an error naming the key. Unknown keys are errors everywhere. YAML reads
`1e-3` (without a dot) as text: quantities and the two solver tolerances accept it as the number.

An id (of a node or an access point) is at most 64 letters, digits, `_` or `-`: it names files, HDF5
groups and `--set` paths. A number is read as its text (`id: 1` is the id `1`).

A node's own key replaces the same key of `node_defaults` whole (a node's `drag: {{parasitic: ...}}`
replaces the default `drag`, it is not merged key by key). `--set` overrides address nodes by id:
`--set nodes.U1.data="60 MB" --set solver.intervals=800`.

## Example

```yaml
name: paper-single-node            # default: the file's stem
description: One UAV offloads 75 MB while free to vary its speed
horizon: 20 min
radio: {{noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}}
access_point: {{position: [0 m, 0 m, 0 m]}}        # x, y, z: along-track, lateral, altitude
node_defaults:                                     # merged under every node
  mass: 3 kg
  max_power: 100 W
  buffer: 1 GB
  drag: {{parasitic: 9.26e-4, induced: 2250}}
nodes:
  - id: U1
    altitude: 1000 m
    speed: {{min: 30 km/h, max: 100 km/h}}           # or one value: a fixed speed
    initial_speed: 65 km/h
    path: {{start: -10.83 km, end: 10.83 km}}
    data: 75 MB
    final_speed: free
solver: {{method: auto, intervals: 400}}
```

A network with a static node and explicit links (a data ferry):

```yaml
name: ferry
horizon: 20 min
radio: {{noise_power: 1e-10 W, bandwidth: 100 kHz, antenna_gain: 1, path_loss_exponent: 1.5}}
access_points:
  - {{id: AP, position: [0 m, 0 m, 0 m]}}
node_defaults: {{mass: 3 kg, max_power: 100 W, buffer: 1 GB, drag: {{parasitic: 9.26e-4, induced: 2250}}}}
nodes:
  - {{id: S1, position: [-19.2 km, 0 m, 0 m], data: 10 MB}}     # static: takes only max_power, buffer, data
  - id: R
    path: {{from: [-19.2 km, 0 m, 1 km], to: [0 m, 0 m, 1 km]}}
    speed: {{min: 12 m/s, max: 27.78 m/s}}
    initial_speed: 16 m/s
    data: 0 MB
    buffer: 15 MB
links: [[S1, R], [R, AP]]
```
"""

_CHECKS = """\
## Checked beyond the schema

`aerocomm validate` (and every command that reads a scenario) checks the merged scenario further;
each of these is bad input (exit 1, one line naming the key path):

- every node has `data`, `max_power` and `buffer`; a flying node `speed`, `mass` and `drag`, and
  `altitude` on an along-track path (`{start, end}` or the default path); a node with a path in
  coordinates has no `altitude` or `lateral`;
- every quantity has the right dimension and range (positive speeds, masses, powers ...;
  `speed.min <= speed.max`, `initial_speed` within the speed range, `data <= buffer`,
  `thrust.min < thrust.max`, `path_loss_exponent >= 1`);
- ids are unique across nodes and access points (the one-AP form's id is `AP`); links join known ids,
  start at a node, and are not given twice or from a node to itself; every node with data has a route
  to an access point;
- a path can be flown in the horizon within the speed limits, and a fixed speed flies it in the
  horizon (to 1e-6, and the node then flies the exact cruise speed; the message gives the speed that
  would, and `speed: cruise` names it); `final_speed` lies within the
  speed range (and equals a fixed speed); no path has a zero-length leg or circle;
- no node comes to zero distance of one of its link partners (the gain would be infinite): at some
  instant for given trajectories, anywhere on the paths where a node is free to vary its speed.

Feasibility (is there enough capacity for the data?) is decided before any solver runs; see
`docs/methods.md`.
"""


def scenario_reference_markdown(schema: Mapping[str, Any] | None = None) -> str:
    """``docs/scenarios.md``: an introduction, examples, and a table of keys per object of the
    scenario JSON Schema (key, type and units, default, description), generated from it."""
    schema = scenario_json_schema() if schema is None else schema
    defs = schema.get("$defs", {})
    order, places = _objects_in_order(schema, defs)
    lines = [_GENERATED, "", _INTRO, "## Keys", "",
             "Each table is one mapping of the file; **required** marks the keys a file must give there.", ""]
    lines += _object_section("The top level", "scenario", schema, ["(the file)"], defs)
    for name in order:
        lines += _object_section(defs[name].get("title", name), name, defs[name], places[name], defs)
    lines += [_CHECKS]
    return "\n".join(lines).rstrip("\n") + "\n"


_SAME_KEYS = {"NodeDefaults": "Node"}
"""Objects whose keys are another's (listed once)."""


def _objects_in_order(schema: Mapping[str, Any], defs: Mapping[str, Any]) -> tuple[list[str], dict[str, list[str]]]:
    """The referenced objects, breadth first from the top level in key order, and every key path
    where each appears (an object with another's keys, :data:`_SAME_KEYS`, is not walked into)."""
    order: list[str] = []
    places: dict[str, list[str]] = {}
    queue: list[tuple[Mapping[str, Any], str]] = [(schema, "")]
    while queue:  # the schema is a tree of references (no cycles): every path is walked
        current, prefix = queue.pop(0)
        for key, sub in current.get("properties", {}).items():
            where = f"{prefix}{key}"
            for name, suffix in _refs(sub):
                places.setdefault(name, []).append(where + suffix)
                if name not in order:
                    order.append(name)
                if name not in _SAME_KEYS:
                    queue.append((defs[name], f"{where}{suffix}."))
    return order, places


def _refs(schema: Any, suffix: str = "") -> list[tuple[str, str]]:
    """``(def name, path suffix)`` of every ``$ref`` in a property's schema (``[]`` for list items)."""
    if not isinstance(schema, Mapping):
        return []
    found: list[tuple[str, str]] = []
    if "$ref" in schema:
        found.append((schema["$ref"].rsplit("/", 1)[-1], suffix))
    for key in ("anyOf", "oneOf", "allOf"):
        for option in schema.get(key, []):
            found += _refs(option, suffix)
    if isinstance(schema.get("items"), Mapping):
        found += _refs(schema["items"], suffix + "[]")
    return found


def _object_section(title: str, name: str, schema: Mapping[str, Any], places: Sequence[str],
                    defs: Mapping[str, Any]) -> list[str]:
    lines = [f"### {title}", ""]
    if name != "scenario":
        lines += ["At " + ", ".join(f"`{place}`" for place in places) + ".", ""]
    description = schema.get("description", "") if name != "scenario" else ""
    if description:
        lines += [_sentence(description), ""]
    if name in _SAME_KEYS:
        other = defs[_SAME_KEYS[name]].get("title", _SAME_KEYS[name])
        lines += [f"Its keys are those of [{other}](#{_anchor(other)}), every one optional, but `id`: the objects "
                  f"below that appear at `nodes[]...` appear under `{places[0]}` too.", ""]
        return lines
    required = set(schema.get("required", []))
    lines += ["| key | type / units | default | description |", "|---|---|---|---|"]
    for key, sub in schema.get("properties", {}).items():
        default = "**required**" if key in required else _default(sub) or "—"
        if "$ref" in sub and isinstance(sub.get("default"), Mapping):
            default = "each key's default"
        cells = (f"`{key}`", _cell(_type(sub, defs)), _cell(default), _cell(sub.get("description", "")))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    rules = [rule["description"] for rule in schema.get("allOf", []) if "description" in rule]
    if rules:
        lines += ["Also: " + "; ".join(rules) + ".", ""]
    return lines


def _sentence(text: str) -> str:
    text = text.strip().replace("``", "`")
    return text[0].upper() + text[1:] + ("" if text.endswith(".") else ".")


def _anchor(title: str) -> str:
    return "".join(char for char in title.lower().replace(" ", "-") if char.isalnum() or char in "-_")


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _default(schema: Mapping[str, Any]) -> str:
    if "default" not in schema:
        return ""
    value = schema["default"]
    if value is None:
        return "none"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, (dict, list)):
        return f"`{json.dumps(value)}`"
    if isinstance(value, str):
        return f"`{value}`" if value else '`""`'
    return f"`{value:g}`" if isinstance(value, float) else f"`{value}`"


def _type(schema: Any, defs: Mapping[str, Any]) -> str:
    """A short human reading of a property's schema."""
    if schema is False:
        return "not allowed"
    if not isinstance(schema, Mapping):
        return "any"
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        title = defs.get(name, {}).get("title", name)
        return f"[{title}](#{_anchor(title)})"
    if schema.get("anyOf") == ID_JSON_SCHEMA["anyOf"]:
        return "id"
    quantity = _quantity_text(schema)
    if quantity:
        return quantity
    for key in ("anyOf", "oneOf"):
        if key in schema:
            options = [option for option in schema[key] if option != {"type": "null"}]
            return _join_options(options, defs)
    if "enum" in schema:
        return " | ".join(f"`{value}`" for value in schema["enum"])
    if "const" in schema:
        return f"`{json.dumps(schema['const'])}`"
    kind = schema.get("type")
    if isinstance(kind, list):
        return " or ".join(_PLAIN.get(k, k) for k in kind if k != "null")
    if kind == "array":
        return _array_text(schema, defs)
    if kind in ("integer", "number"):
        return _PLAIN[kind] + _bounds(schema)
    if kind == "string" and "pattern" in schema:
        return f"text ({schema['description']})" if "description" in schema else f"text matching `{schema['pattern']}`"
    if kind == "object" and isinstance(schema.get("additionalProperties"), Mapping):
        return f"mapping of {_type(schema['additionalProperties'], defs)}"
    return _PLAIN.get(kind, str(kind))


_PLAIN = {"string": "text", "number": "number", "integer": "integer", "boolean": "`true` | `false`",
          "object": "mapping", "array": "list", "null": "null"}


def _join_options(options: list[Any], defs: Mapping[str, Any]) -> str:
    parts: list[str] = []
    numbers = [option for option in options if isinstance(option, Mapping) and option.get("type") == "number"]
    texts = [option for option in options if isinstance(option, Mapping) and option.get("type") == "string"]
    if len(numbers) == 1 and len(texts) == 1 and _quantity_text({"anyOf": [numbers[0], texts[0]]}):
        options = [option for option in options if option is not numbers[0] and option is not texts[0]]
        quantity = _quantity_text({"anyOf": [numbers[0], texts[0]]})
    else:
        quantity = ""
    parts = [_type(option, defs) for option in options]
    if quantity:
        parts.append(quantity)
    return " or ".join(dict.fromkeys(parts))


def _quantity_text(schema: Mapping[str, Any]) -> str:
    """``speed [m/s] > 0, or text with units ('65 km/h')`` for a quantity's ``anyOf``; "" for anything else."""
    options = schema.get("anyOf", [])
    if len(options) == 1 and isinstance(options[0], Mapping):  # Optional[quantity] nests the quantity
        return _quantity_text(options[0])
    inner = [option for option in options if option != {"type": "null"}]
    if len(inner) == 1 and isinstance(inner[0], Mapping) and "anyOf" in inner[0]:
        return _quantity_text(inner[0])
    if len(inner) != 2 or not all(isinstance(option, Mapping) for option in inner):
        return ""
    number, text = inner
    if number.get("type") != "number" or text.get("type") != "string" or " in " not in number.get("description", ""):
        return ""
    what, unit = number["description"].rsplit(" in ", 1)
    example = text.get("description", "").rsplit("e.g. ", 1)[-1]
    if unit == "dimensionless":
        return f"number{_bounds(number)} [-], or text ({example})"
    return f"{what} [{unit}]{_bounds(number)}, or text with units ({example})"


def _bounds(schema: Mapping[str, Any]) -> str:
    parts = []
    for key, sign in (("exclusiveMinimum", ">"), ("minimum", ">="), ("exclusiveMaximum", "<"), ("maximum", "<=")):
        if key in schema:
            parts.append(f"{sign} {schema[key]:g}")
    return (" " + ", ".join(parts)) if parts else ""


def _array_text(schema: Mapping[str, Any], defs: Mapping[str, Any]) -> str:
    prefix = schema.get("prefixItems")
    if prefix:
        kinds = list(dict.fromkeys(_type(item, defs) for item in prefix))
        of = kinds[0] if len(kinds) == 1 else ", ".join(kinds)
        return f"list of {len(prefix)}: {of}" if not of.startswith("list") else f"list of {len(prefix)}: ({of})"
    count = ""
    low, high = schema.get("minItems"), schema.get("maxItems")
    if low is not None and high is not None:
        count = f" ({low} to {high})"
    elif low:
        count = f" (at least {low})"
    items = schema.get("items")
    if items is None:
        return f"list{count}"
    of = _type(items, defs)
    return f"list{count} of ({of})" if of.startswith("list") else f"list{count} of {of}"


def write_reference(path: str | Path = REFERENCE_PATH) -> Path:
    """Write :func:`scenario_reference_markdown` to ``path`` (docs/scenarios.md); return it."""
    path = Path(path)
    path.write_text(scenario_reference_markdown(), encoding="utf-8")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m aerocomm_cli.io.schemas [--check] [PATH]``: write docs/scenarios.md, or with
    ``--check`` exit 1 if it differs from what would be written."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    check = "--check" in arguments
    paths = [argument for argument in arguments if argument != "--check"]
    path = Path(paths[0]) if paths else REFERENCE_PATH
    if check:
        current = path.read_text(encoding="utf-8") if path.is_file() else ""
        if current != scenario_reference_markdown():
            print(f"{path} is out of date: run python -m aerocomm_cli.io.schemas", file=sys.stderr)
            return 1
        print(f"{path} is up to date")
        return 0
    print(f"wrote {write_reference(path)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
