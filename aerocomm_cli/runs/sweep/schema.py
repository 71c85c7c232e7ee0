"""The schema of sweep files: the pydantic models :func:`aerocomm_cli.runs.sweep.load_sweep` validates a file
with, and the JSON Schema made from them (``aerocomm schema --sweep``).

A sweep file::

    name: sweep-data                       # default: the file's stem
    base: ../paper_single_node.yaml        # relative to the sweep file
    set: {solver.intervals: 400}           # optional: overrides for every point
    vary:                                  # key path -> a range or a list of values
      nodes.U1.data: {from: 10 MB, to: 78 MB, steps: 18}               # evenly spaced
      radio.bandwidth: {from: 10 kHz, to: 1 MHz, steps: 5, scale: log}  # geometric
      nodes.U1.speed: [{min: 30 km/h, max: 100 km/h}, 65 km/h]
    mode: grid                             # grid (every combination) or zip
    outputs: {solutions: false, compare: false}

The schema is the structure; :func:`~aerocomm_cli.runs.sweep.load_sweep` checks more: the key paths and
values against the base scenario, the units of a range's ends, every point.
"""

from __future__ import annotations

import copy
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from aerocomm_cli.scenario.schema import JSON_SCHEMA_DIALECT
from aerocomm_cli.core.units import _NUMBER_THEN_UNIT

MAX_POINTS = 100_000
"""The most points a sweep may expand to (and so the most steps of a range)."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


_END = ("a number (SI) or a string with units, like '10 MB'; both ends in units of one dimension (to is "
        "converted to the unit of from)")


class Range(_Model):
    """``steps`` values from ``from`` to ``to``, both included, in the unit of ``from``: evenly spaced
    (``scale: linear``) or in a geometric progression (``scale: log``: each value the same factor times the
    one before; both ends above 0)."""

    start: float | str = Field(alias="from", description=f"the first value: {_END}")
    stop: float | str = Field(alias="to", description=f"the last value: {_END}")
    steps: int = Field(ge=1, le=MAX_POINTS, strict=True,
                       description="how many values, both ends included: an integer, at least 2 unless from "
                       "equals to")
    scale: Literal["linear", "log"] = Field(
        "linear", description="linear: evenly spaced values; log: each value the same factor times the one "
        "before (geometric spacing), for from and to above 0")


class Outputs(_Model):
    solutions: bool = Field(False, description="also keep every point's solution.h5")
    compare: bool = Field(False, description="also compare each point with today's policies (aerocomm compare): "
                                             "the optimum's savings per policy as columns, and sweep_savings.png")


class SweepFile(_Model):
    name: str | None = Field(None, description="default: the file's stem")
    description: str = ""
    base: str = Field(min_length=1, description="base scenario, relative to the sweep file")
    set: dict[str, Any] = Field(default_factory=dict, description="key path -> value: overrides applied to every "
                                "point, as --set does")
    vary: dict[str, Any] = Field(min_length=1, description="key path -> a range {from, to, steps, scale} or a list "
                                 "of values; the points are every combination (mode grid) or the i-th values "
                                 "together (mode zip)")
    mode: Literal["grid", "zip"] = Field("grid", description="grid: every combination of the values; zip: the "
                                         "first values together, then the second, ... (as many of each)")
    outputs: Outputs = Field(Outputs(), description="what a sweep writes besides sweep.csv and sweep.png")


SWEEP_SCHEMA_FORM = ("A sweep file: a base scenario and the key paths to vary, each over a range {from, to, steps, "
                     "scale} or a list of values (aerocomm sweep). The key paths and values are checked against the "
                     "base scenario when the sweep is loaded (aerocomm validate SWEEP.yaml), beyond this schema.")
"""What :func:`sweep_json_schema` describes, for its ``description``."""


def sweep_json_schema() -> dict[str, Any]:
    """The JSON Schema (Draft 2020-12) of sweep files (``aerocomm schema --sweep``).

    Every shipped sweep validates against it; a file it rejects is refused by
    :func:`~aerocomm_cli.runs.sweep.load_sweep` too.
    """
    schema = SweepFile.model_json_schema(ref_template="#/$defs/{model}")
    defs = schema.setdefault("$defs", {})
    defs["Range"] = Range.model_json_schema(ref_template="#/$defs/{model}")
    end = {"anyOf": [{"type": "number"}, {"type": "string", "pattern": _NUMBER_THEN_UNIT.pattern}]}
    for key in ("from", "to"):
        defs["Range"]["properties"][key] = {**end, "description": defs["Range"]["properties"][key]["description"]}
    properties = schema["properties"]
    properties["name"] = {"type": ["string", "number"], "description": "default: the file's stem"}
    properties["vary"]["additionalProperties"] = {"anyOf": [
        {"$ref": "#/$defs/Range"},
        {"type": "array", "minItems": 1, "description": "the values, as the scenario key takes them"},
    ]}
    properties["vary"]["minProperties"] = properties["vary"].pop("minItems", 1)
    properties["vary"].pop("minLength", None)
    defs["Range"]["description"] = ("steps values from `from` to `to`, both included, in the unit of from: evenly "
                                    "spaced (scale linear, the default) or in a geometric progression (scale log: "
                                    "each value the same factor times the one before; from and to above 0)")
    return {"$schema": JSON_SCHEMA_DIALECT, "title": "aerocomm sweep file", "description": SWEEP_SCHEMA_FORM,
            **{key: copy.deepcopy(value) for key, value in schema.items() if key not in ("title", "description")}}
