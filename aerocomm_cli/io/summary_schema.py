"""The JSON Schema of ``summary.json`` (``aerocomm schema --summary``): the mapping
:func:`aerocomm_cli.model.solution.summary` returns, from the pydantic model :class:`Summary` and
the ones it is made of (descriptions with units), and :func:`validate_summary`, which checks a
mapping against it (needs ``jsonschema``, the ``test`` extra), for tests and scripts.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import fields
from typing import Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, create_model
from pydantic.json_schema import SkipJsonSchema

from aerocomm_cli.scenario.schema import JSON_SCHEMA_DIALECT, SolverOptions
from aerocomm_cli.model.prices import KINDS as PRICE_KINDS
from aerocomm_cli.model.solution import STATUSES, SolverStats
from aerocomm_cli.model.variables import SUMMARY_NODE_AMOUNTS

METHOD_NAMES: tuple[str, ...] = tuple(name for name in get_args(SolverOptions.model_fields["method"].annotation)
                                      if name != "auto")
"""The methods a result may name (``solver.method`` without ``auto``)."""


class _Part(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EnergySummary(_Part):
    """The network's energies [J]."""

    total: float = Field(description="transmit + propulsion, summed over the nodes [J]")
    transmit: float = Field(description="transmit energy, summed over every link [J]")
    propulsion: float = Field(description="drag work plus the change of kinetic energy m/2 (v(T)^2 - v(0)^2), "
                              "summed over the flying nodes [J]")


NodeSummary = create_model(
    "NodeSummary",
    __base__=_Part,
    __doc__="One node's energies and data.",
    **{amount.field: (float, Field(description=amount.description)) for amount in SUMMARY_NODE_AMOUNTS},
)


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
    nodes: dict[str, NodeSummary] = Field(  # type: ignore[valid-type]
        description="per node id: its energies [J] and data [bit]")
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
