"""Result files of every kind, told apart by what they hold, for ``aerocomm show`` and ``aerocomm plot``.

==================  ===================  =====================================================
kind                written as           holds
==================  ===================  =====================================================
solution            ``solution.h5``      one solve (:mod:`aerocomm_cli.hdf5`)
summary             ``summary.json``     its summary (:func:`aerocomm_cli.solution.summary`)
comparison          ``comparison.json``  ``aerocomm compare`` (:meth:`aerocomm_cli.compare.Comparison.summary`)
simulation          ``simulation.h5``    every run of ``aerocomm simulate`` and the aggregates
simulation-summary  ``simulation.json``  the aggregates (:func:`aerocomm_cli.simulation.aggregate`)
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

KINDS = ("solution", "summary", "comparison", "simulation", "simulation-summary")
"""The kinds of result :func:`kind_of` tells apart."""
EXPECTED = "a solution.h5, simulation.h5, summary.json, comparison.json or simulation.json written by aerocomm"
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


def kind_of(path: str | Path) -> str:
    """The kind of result ``path`` holds: one of :data:`KINDS`.

    Raises
    ------
    ScenarioError
        If the file is missing, or neither HDF5 nor a JSON result of a known kind.
    """
    kind, _ = _identified(Path(path))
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
        from aerocomm_cli.simulation.outputs import read_summary

        return kind, read_summary(path)
    from aerocomm_cli.hdf5 import read_solution

    solution, _ = read_solution(path)
    return kind, solution.summary()


def _identified(path: Path) -> tuple[str, dict[str, Any] | None]:
    """The kind of result in ``path``, and the mapping of a JSON result (None for HDF5)."""
    if not path.is_file():
        raise ScenarioError("", "no such result file", str(path))
    try:
        with path.open("rb") as handle:
            head = handle.read(len(_HDF5_SIGNATURE))
            if head == _HDF5_SIGNATURE:
                return _hdf5_kind(path), None
            handle.seek(0)
            text = handle.read(_LARGEST_JSON_BYTES + 1)
    except OSError as error:
        raise ScenarioError("", f"cannot be read ({error.strerror or error})", str(path)) from None
    if len(text) > _LARGEST_JSON_BYTES:
        raise ScenarioError("", f"expected {EXPECTED}, got a file of more than 64 MB", str(path))
    try:
        mapping = json.loads(text)
    except (UnicodeDecodeError, ValueError):
        raise ScenarioError("", f"expected {EXPECTED}, got neither HDF5 nor JSON", str(path)) from None
    if not isinstance(mapping, dict):
        raise ScenarioError("", f"expected {EXPECTED}, got JSON that is not a mapping", str(path))
    for kind, keys in _JSON_KEYS.items():
        if keys <= set(mapping):
            return kind, mapping
    raise ScenarioError("", f"expected {EXPECTED}, got JSON with the keys {sorted(mapping)[:8]}", str(path))


def _hdf5_kind(path: Path) -> str:
    """``simulation`` for a file whose root attribute ``format`` says so; ``solution`` otherwise
    (:func:`aerocomm_cli.hdf5.read_solution` then says what is wrong with it, if anything)."""
    import h5py

    from aerocomm_cli.simulation.outputs import FORMAT

    try:
        with h5py.File(path, "r") as file:
            stored = file.attrs.get("format")
    except (OSError, ValueError, TypeError, KeyError, RuntimeError) as error:
        detail = " ".join(f"{type(error).__name__}: {error}".split())[:200]
        raise ScenarioError("", f"expected {EXPECTED}, got an HDF5 file that cannot be read ({detail})",
                            str(path)) from None
    if isinstance(stored, bytes):
        stored = stored.decode("utf-8", "replace")
    return "simulation" if stored == FORMAT else "solution"
