"""JSON Schemas of what aerocomm reads and writes, and the scenario reference generated from them.

* :func:`scenario_json_schema` (``aerocomm schema``): scenario files, as written
  (:mod:`aerocomm_cli.scenario.schema`);
* :func:`summary_json_schema` (``aerocomm schema --summary``): ``summary.json``, and
  :func:`validate_summary`, which checks a mapping against it (:mod:`.summary_schema`);
* :func:`scenario_reference_markdown`: ``docs/scenarios.md``, every key of a scenario file, made
  from the JSON Schema so that it cannot drift from it (:mod:`.scenario_reference`). Regenerate
  it with::

      python -m aerocomm_cli.io.schemas            # writes docs/scenarios.md
      python -m aerocomm_cli.io.schemas --check    # exit 1 if docs/scenarios.md is out of date
"""

from __future__ import annotations

from aerocomm_cli.io.scenario_reference import REFERENCE_PATH, main, scenario_reference_markdown, write_reference
from aerocomm_cli.io.summary_schema import (
    METHOD_NAMES,
    NULLABLE_METRICS,
    SOLVER_FIELDS,
    VERIFICATION_METRICS,
    Summary,
    summary_json_schema,
    validate_summary,
)
from aerocomm_cli.scenario.schema import SCENARIO_SCHEMA_FORM, scenario_json_schema

__all__ = [
    "METHOD_NAMES",
    "NULLABLE_METRICS",
    "REFERENCE_PATH",
    "SCENARIO_SCHEMA_FORM",
    "SOLVER_FIELDS",
    "Summary",
    "VERIFICATION_METRICS",
    "main",
    "scenario_json_schema",
    "scenario_reference_markdown",
    "summary_json_schema",
    "validate_summary",
    "write_reference",
]

if __name__ == "__main__":
    raise SystemExit(main())
