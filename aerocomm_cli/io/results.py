"""Result files of every kind, told apart by what they hold, for ``aerocomm show`` and ``aerocomm plot``.

==================  ===================  =====================================================
kind                written as           holds
==================  ===================  =====================================================
solution            ``solution.h5``      one solve (:mod:`aerocomm_cli.io.hdf5`)
summary             ``summary.json``     its summary (:func:`aerocomm_cli.model.solution.summary`)
comparison          ``comparison.json``  ``aerocomm compare`` (:meth:`aerocomm_cli.analysis.compare.Comparison.summary`)
simulation          ``simulation.h5``    every run of ``aerocomm simulate`` and the aggregates
simulation-summary  ``simulation.json``  the aggregates (:func:`aerocomm_cli.analysis.simulation.aggregate`)
==================  ===================  =====================================================

The kind is read from the file, not its name: an HDF5 file with the root attribute ``format``
``aerocomm-simulation`` is a simulation, any other HDF5 file is read as a solution; a JSON file
is known by its keys.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from aerocomm_cli.errors import ScenarioError

FILE_OF_KIND = {"solution": "solution.h5", "summary": "summary.json", "comparison": "comparison.json",
                "simulation": "simulation.h5", "simulation-summary": "simulation.json"}
"""The kinds of result :func:`kind_of` tells apart, and the file each is written as."""
KINDS = tuple(FILE_OF_KIND)
EXPECTED = "a solution.h5, simulation.h5, summary.json, comparison.json or simulation.json"
"""What a result file may be, for error messages."""
_JSON_KEYS = {
    "summary": {"scenario", "status", "method", "energy_J", "nodes", "solver", "verification"},
    "comparison": {"scenario", "data_bits", "policies", "optimum", "prices"},
    "simulation-summary": {"scenario", "runs", "seed", "policies", "replan_latency_s"},
}
"""The keys a JSON result of each kind has (at least)."""
_LARGEST_JSON_BYTES = 64 * 2**20
"""A JSON result larger than this is not one aerocomm wrote (a summary of 64 nodes is a few hundred kB)."""
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def kind_of(path: str | Path, expected: str = EXPECTED) -> str:
    """The kind of result ``path`` holds: one of :data:`KINDS`.

    Parameters
    ----------
    expected
        What the caller takes, for the message of a file that is no result.

    Raises
    ------
    ScenarioError
        If the file is missing, or neither HDF5 nor a JSON result of a known kind.
    """
    kind, _ = _identified(Path(path), expected)
    return kind


def read_mapping(path: str | Path) -> tuple[str, dict[str, Any]]:
    """The kind of result ``path`` holds and its JSON mapping: the summary of a ``solution.h5``
    (as ``summary.json`` has it), the aggregates of a ``simulation.h5`` (as ``simulation.json``),
    or the contents of a JSON result.

    Raises
    ------
    ScenarioError
        If the file is missing, or not a result of a known kind (:func:`kind_of`).
    """
    path = Path(path)
    kind, mapping = _identified(path)
    if mapping is not None:
        return kind, mapping
    if kind == "simulation":
        from aerocomm_cli.io.simulation_file import read_summary

        return kind, read_summary(path)
    from aerocomm_cli.io.hdf5 import read_solution

    solution, _ = read_solution(path)
    return kind, solution.summary()


def _identified(path: Path, expected: str = EXPECTED) -> tuple[str, dict[str, Any] | None]:
    """The kind of result in ``path``, and the mapping of a JSON result (None for HDF5)."""
    if not path.is_file():
        raise ScenarioError("", "no such result file", str(path))
    try:
        with path.open("rb") as handle:
            head = handle.read(len(_HDF5_SIGNATURE))
            if head == _HDF5_SIGNATURE:
                return _hdf5_kind(path, expected), None
            handle.seek(0)
            text = handle.read(_LARGEST_JSON_BYTES + 1)
    except OSError as error:
        raise ScenarioError("", f"cannot be read ({error.strerror or error})", str(path)) from None
    if len(text) > _LARGEST_JSON_BYTES:
        raise _not_a_result(path, expected, "a file of more than 64 MB")
    try:
        mapping = json.loads(text)
    except (UnicodeDecodeError, ValueError):
        raise _not_a_result(path, expected, "neither HDF5 nor JSON") from None
    if not isinstance(mapping, dict):
        raise _not_a_result(path, expected, "JSON that is not a mapping")
    for kind, keys in _JSON_KEYS.items():
        if keys <= set(mapping):
            return kind, mapping
    raise _not_a_result(path, expected, f"JSON with the keys {sorted(mapping)[:8]}")


def _not_a_result(path: Path, expected: str, got: str) -> ScenarioError:
    """The error of a file that is no result of the kinds ``expected``: what it was instead."""
    return ScenarioError("", f"not an aerocomm result file: expected {expected}, got {got}", str(path))


def _hdf5_kind(path: Path, expected: str) -> str:
    """``simulation`` for a file whose root attribute ``format`` says so; ``solution`` otherwise
    (:func:`aerocomm_cli.io.hdf5.read_solution` then says what is wrong with it, if anything)."""
    import h5py

    from aerocomm_cli.io.simulation_file import FORMAT

    try:
        with h5py.File(path, "r") as file:
            stored = file.attrs.get("format")
    except (OSError, ValueError, TypeError, KeyError, RuntimeError) as error:
        detail = " ".join(f"{type(error).__name__}: {error}".split())[:200]
        raise _not_a_result(path, expected, f"an HDF5 file that cannot be read ({detail})") from None
    if isinstance(stored, bytes):
        stored = stored.decode("utf-8", "replace")
    return "simulation" if stored == FORMAT else "solution"
