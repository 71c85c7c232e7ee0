"""File-level checks of a result: what :func:`aerocomm_cli.verification.verify.verify` cannot see in a :class:`Solution`.

:func:`check_file` re-reads ``solution.h5`` and checks

* nothing of its shapes and types: :func:`aerocomm_cli.io.hdf5.load_result`, which read the solution it is
  given, refuses a malformed file (exit 1);
* its digest (:func:`aerocomm_cli.io.hdf5.file_digest`): the file is what :func:`~aerocomm_cli.io.hdf5.write_solution`
  wrote, down to the stored scenario text; a file without one (written before the digest) is
  reported as *not sealed* and checked on the rest;
* the ``units`` attribute of every array against the layout (:data:`aerocomm_cli.model.variables.UNITS`;
  for files of formats 2 and 3 :func:`aerocomm_cli.io.hdf5_group_layout.expected_units`);
* the root ``total_J``, ``transmit_J`` and ``propulsion_J`` against the nodes' energies;
* a ``summary.json`` beside it against the summary of the file (:func:`aerocomm_cli.model.solution.summary`),
  every key they share.

The digest detects edits, not forgery: whoever can edit the file can recompute it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import h5py

from aerocomm_cli.model import variables
from aerocomm_cli.io import hdf5, hdf5_group_layout
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.model.solution import Solution, summary
from aerocomm_cli.verification.verify import EXACT_TOLERANCE, Verification

THRESHOLDS = {"digest_mismatch": 0.0, "units_mismatch": 0.0, "totals_mismatch_rel": EXACT_TOLERANCE,
              "summary_mismatch": 0.0}
"""The limit of each metric of :func:`check_file` (NaN: not checked, e.g. no digest or no summary.json)."""

@dataclass(frozen=True)
class FileCheck:
    """What :func:`check_file` found.

    Attributes
    ----------
    metrics : dict
        ``digest_mismatch`` (1 if the digest differs, NaN if there is none), ``units_mismatch``
        (arrays whose units differ from the layout), ``totals_mismatch_rel`` (largest relative
        difference of a root total to the nodes' sum), ``summary_mismatch`` (keys of summary.json
        that differ, NaN if there is none).
    failures : tuple[str, ...]
        One line per mismatch, naming the dataset, attribute or key.
    notes : tuple[str, ...]
        What was not checked, and why (``not sealed``, no summary.json).
    """

    metrics: dict[str, float]
    failures: tuple[str, ...]
    notes: tuple[str, ...] = ()


def check_file(path: str | Path, solution: Solution) -> FileCheck:
    """Check the result file ``path`` (and a ``summary.json`` beside it) as a file.

    Parameters
    ----------
    path
        The ``solution.h5`` file.
    solution
        What :func:`aerocomm_cli.io.hdf5.load_result` read from it.

    Raises
    ------
    ScenarioError
        If it is not a readable result file.
    """
    path = Path(path)
    failures: list[str] = []
    notes: list[str] = []
    try:
        with h5py.File(path, "r") as file:
            stored = file.attrs.get(hdf5.DIGEST_ATTRIBUTE)
            if stored is None:
                digest = float("nan")
                notes.append(f"not sealed: {path} has no {hdf5.DIGEST_ATTRIBUTE} (written before aerocomm sealed "
                             "its files); edits to it cannot be detected, the checks below still ran")
            else:
                digest = float(str(stored) != hdf5.file_digest(file))
                if digest:
                    failures.append(f"/ {hdf5.DIGEST_ATTRIBUTE}: the file was changed after it was written (its "
                                    "arrays, attributes or scenario_yaml differ from what was sealed)")
            units = _units(file)
            totals, totals_failures = _totals(file)
            version = str(file.attrs["aerocomm_version"])
            has_warnings = "warnings" in file.attrs
    except (OSError, KeyError, ValueError, TypeError) as error:
        raise ScenarioError("", f"not an aerocomm result file ({type(error).__name__}: {error})", str(path)) from None
    failures += units + totals_failures
    beside = path.parent / "summary.json"
    mismatched = float("nan")
    if beside.is_file():
        expected = {**summary(solution), "aerocomm_version": version}
        if not has_warnings:  # written before results had warnings: neither file has them
            expected["verification"] = {key: value for key, value in expected["verification"].items()
                                        if key != "warnings"}
        differences = _summary_differences(beside, expected)
        mismatched = float(len(differences))
        failures += differences
    else:
        notes.append(f"no summary.json beside {path.name}: not compared")
    metrics = {"digest_mismatch": digest, "units_mismatch": float(len(units)), "totals_mismatch_rel": totals,
               "summary_mismatch": mismatched}
    return FileCheck(metrics, tuple(failures), tuple(notes))


def merged(verification: Verification, check: FileCheck) -> Verification:
    """``verification`` with the metrics, thresholds (of the metrics measured), failures and notes of ``check``
    (its failures first)."""
    return replace(verification, metrics={**verification.metrics, **check.metrics},
                   thresholds={**verification.thresholds, **{key: limit for key, limit in THRESHOLDS.items()
                                                             if _checked(check.metrics.get(key))}},
                   failures=check.failures + verification.failures, notes=verification.notes + check.notes)


def _checked(value: float | None) -> bool:
    """Whether a file metric was measured: a skipped one (NaN: no digest, no summary.json) has no
    threshold to fail, as ``grid_error_rel`` where it is skipped."""
    return value is not None and value == value


def _units(file: h5py.File) -> list[str]:
    """One line per array whose ``units`` attribute is not the layout's (text coordinates have none)."""
    if int(file.attrs["format_version"]) >= 4:
        expected: dict[str, str | None] = dict(variables.UNITS)
    else:
        expected = dict(hdf5_group_layout.expected_units(file))
    return [f"/{name} units {_text(file[name].attrs.get('units'))!r}, the layout says "
            + (repr(units) if units is not None else "it has none")
            for name, units in expected.items() if _text(file[name].attrs.get("units")) != units]


def _totals(file: h5py.File) -> tuple[float, list[str]]:
    """The largest relative difference of the root energies to the nodes' sums, and one line per total off."""
    if int(file.attrs["format_version"]) >= 4:
        nodes = list(zip(file["transmit_energy"][()].tolist(), file["propulsion_energy"][()].tolist()))
    else:
        nodes = hdf5_group_layout.node_energies(file)
    sums = {"transmit_J": sum(float(transmit) for transmit, _ in nodes),
            "propulsion_J": sum(float(propulsion) for _, propulsion in nodes)}
    sums["total_J"] = sums["transmit_J"] + sums["propulsion_J"]
    scale = max(abs(sums["transmit_J"]) + abs(sums["propulsion_J"]), 1.0)
    worst, failures = 0.0, []
    for name, implied in sums.items():
        stored = float(file.attrs[name])
        difference = abs(stored - implied) / scale
        worst = max(worst, difference) if difference == difference else float("nan")
        if not difference <= EXACT_TOLERANCE:
            failures.append(f"/ {name} = {stored:.10g} J, the nodes' energies sum to {implied:.10g} J")
    return worst, failures


def _summary_differences(path: Path, expected: dict[str, Any]) -> list[str]:
    """One line per key of the summary.json at ``path`` that differs from ``expected`` (or is missing)."""
    try:
        found = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        return [f"summary.json: not readable JSON ({type(error).__name__})"]
    return [f"summary.json: {key} {problem}" for key, problem in _differences(found, expected, "")]


def _differences(found: Any, expected: Any, key: str):
    """``(dotted key, what differs)`` for every leaf of ``found`` and ``expected`` that differs."""
    if isinstance(expected, dict) and isinstance(found, dict):
        for name in sorted(set(found) | set(expected), key=str):
            where = f"{key}.{name}" if key else str(name)
            if name not in found:
                yield where, "is missing (solution.h5 has it)"
            elif name not in expected:
                yield where, "is not in solution.h5"
            else:
                yield from _differences(found[name], expected[name], where)
    elif isinstance(expected, list) and isinstance(found, list) and len(found) == len(expected):
        for index, (one, other) in enumerate(zip(found, expected)):
            yield from _differences(one, other, f"{key}[{index}]")
    elif not _same(found, expected):
        yield key or "(the whole file)", f"is {_short(found)}, solution.h5 says {_short(expected)}"


def _same(found: Any, expected: Any) -> bool:
    if isinstance(expected, bool) or isinstance(found, bool):
        return type(found) is type(expected) and found == expected
    if isinstance(expected, (int, float)) and isinstance(found, (int, float)):
        return math.isclose(found, expected, rel_tol=1e-12, abs_tol=0.0) or (found != found and expected != expected)
    return found == expected


def _short(value: Any) -> str:
    text = json.dumps(value, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def _text(value: Any) -> str | None:
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return None if value is None else str(value)

