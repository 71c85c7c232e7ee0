"""Solutions as self-describing HDF5 files, built in memory and written atomically.

The file is also a netCDF-4 file that follows the CF conventions (``Conventions``: CF-1.10): the
arrays are at the root, their dimensions attached to HDF5 dimension scales, so
``xarray.open_dataset(path, engine="h5netcdf")`` (or ``ncdump``) shows them with named dimensions
and real coordinates: the same variables as :meth:`aerocomm_cli.runs.solution.Solution.to_xarray` (:mod:`aerocomm_cli.model.variables`).
Every number array has ``units`` and ``long_name`` attributes; text coordinates only ``long_name``.
No attribute grows with the grid or the links: what does is a dataset.

Layout (format 4)::

    /                 attrs: Conventions, title, aerocomm_version, format_version, scenario, status, method,
                             certified_global (0/1), total_J, transmit_J, propulsion_J,
                             decoding_receivers, failures, prices (the summary's, as JSON text),
                             and the versions that produced the file:
                             numpy_version, casadi_version, ipopt_version, h5py_version, hdf5_version,
                             digest ("sha256:<hex>" over everything else: :func:`file_digest`)
    /scenario_yaml    the effective scenario (after overrides), as text
    /time, /interval, /node, /link, /xyz
                      dimension scales: the K+1 grid points [s], the K interval mid-times [s], the node
                      ids, the links "S->R", the coordinate labels "x", "y", "z"
    /duration         (interval) each interval's length [s]
    /source, /receiver
                      (link) each link's transmitting node and its receiver
    /distance, /speed, /buffer (node x time), /position (node x time x xyz),
    /power, /rate, /thrust (node x interval)
    /data, /delivered, /relayed, /transmit_energy, /propulsion_energy, /extra_propulsion_energy (node)
    /link_power, /link_rate, /decoding_rank, /sic_priority (link x interval)
    /solver           attrs: solver, return_status, iterations, build_time_s,
                             solve_time_s, intervals, ...
    /check            attrs: what the independent verification measured
                      (root attrs failures: the checks it failed, empty if verified;
                       warnings: what does not fail it; older files may lack it)

Format 4 moved the arrays from a group per node, link and receiver (formats 2 and 3,
:mod:`aerocomm_cli.io.hdf5_group_layout`, still read) to the root, the ids and the interval durations
from attributes to datasets, and added ``Conventions``.
"""

from __future__ import annotations

import ctypes
import functools
import json
from dataclasses import fields, replace
from pathlib import Path

import h5py
import numpy as np

from aerocomm_cli import __version__
from aerocomm_cli.model import variables
from aerocomm_cli.model.variables import DIMENSIONS, LINK_ARRAYS, NODE_AMOUNTS, NODE_ARRAYS
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.io.files import atomic_hdf5
from aerocomm_cli.io.hdf5_checked import (
    BadPart,
    array,
    attribute,
    check_value,
    group,
    kind,
    names,
    number,
    text,
    texts,
)
from aerocomm_cli.io.hdf5_group_layout import read_groups
from aerocomm_cli.model.problem import Problem, build_problem
from aerocomm_cli.scenario import parse_yaml_mapping, scenario_from_dict
from aerocomm_cli.model.solution import DecodingOrder, LinkTrajectory, NodeTrajectory, Solution, SolverStats

FORMAT_VERSION = 4
"""Layout version of result files; bumped when the layout changes."""
READABLE_VERSIONS = (2, 3, 4)
"""Layout versions :func:`read_solution` reads: 4, and 2 and 3 (:mod:`aerocomm_cli.io.hdf5_group_layout`)."""
DIGEST_ATTRIBUTE = "digest"
"""Root attribute holding :func:`file_digest` of the rest of the file (absent in files written before it)."""
_DIMENSION_ATTRIBUTES = frozenset({"CLASS", "NAME", "REFERENCE_LIST", "DIMENSION_LIST"})
"""HDF5 dimension-scale bookkeeping (object references): left out of the digest."""

_STATS = {
    f.name: {"str": str, "int": int, "float": float, "float | None": float,
             "tuple[int, ...]": lambda v: tuple(int(x) for x in v)}[f.type]
    for f in fields(SolverStats)
}
"""SolverStats field -> the type to read its HDF5 attribute back as."""


def write_solution(target: str | Path, solution: Solution, scenario_yaml: str) -> None:
    """Write ``solution`` and the scenario text that produced it to ``target``, atomically (format 4).

    The file is built in memory and then written whole (:func:`aerocomm_cli.io.files.atomic_hdf5`),
    sealed by its :func:`file_digest` in the root attribute :data:`DIGEST_ATTRIBUTE`.

    Raises
    ------
    OutputError
        If it cannot be written (no permission, a full disk, a file-size limit); ``target`` is untouched.
    """
    coordinates = variables.coordinates(solution)
    with atomic_hdf5(target) as file:
        file.attrs.update({
            **{key: value for key, value in variables.attributes(solution).items() if key != "failures"},
            "aerocomm_version": __version__,
            "format_version": FORMAT_VERSION,
            **software_versions(),
        })
        scales = {}
        for name in DIMENSIONS:
            scales[name] = _dataset(file, name, coordinates[name])
            scales[name].make_scale(name)
        # The coordinates that are not dimensions (duration, source, receiver): named by the ``coordinates``
        # attribute of every variable on their dimension (CF), so that netCDF readers take them as coordinates
        auxiliaries = [name for name in coordinates if name not in DIMENSIONS]
        for name in auxiliaries:
            _attach(_dataset(file, name, coordinates[name]), coordinates[name].dims, scales)
        for name, variable in variables.data_variables(solution).items():
            created = _dataset(file, name, variable)
            auxiliary = [other for other in auxiliaries if set(coordinates[other].dims) <= set(variable.dims)]
            if auxiliary:
                created.attrs["coordinates"] = " ".join(auxiliary)
            _attach(created, variable.dims, scales)
        file.create_dataset("scenario_yaml", data=scenario_yaml, dtype=h5py.string_dtype()).attrs.update(
            long_name="the effective scenario (after overrides), YAML"
        )
        file.attrs["decoding_receivers"] = [order.receiver for order in solution.decoding]
        file.create_group("solver").attrs.update({f.name: getattr(solution.stats, f.name) for f in fields(SolverStats)
                                                  if getattr(solution.stats, f.name) is not None})
        file.create_group("check").attrs.update(solution.check)
        file.attrs["failures"] = list(solution.failures)
        file.attrs["warnings"] = list(solution.warnings)
        file.attrs["prices"] = json.dumps(solution.prices)  # the summary's prices, as JSON text
        file.attrs[DIGEST_ATTRIBUTE] = file_digest(file)


def _dataset(file: h5py.File, name: str, variable: variables.LabelledArray) -> h5py.Dataset:
    """The dataset ``name`` of ``variable``'s values (text as variable-length UTF-8) and attributes."""
    text_values = variable.values.dtype.kind in "OSU"
    created = file.create_dataset(name, data=variable.values, dtype=h5py.string_dtype() if text_values else None)
    created.attrs.update(variable.attrs)
    return created


def _attach(dataset: h5py.Dataset, dims: tuple[str, ...], scales: dict[str, h5py.Dataset]) -> None:
    """Attach the scales of ``dims`` to the dimensions of ``dataset``, in order."""
    for axis, dim in enumerate(dims):
        dataset.dims[axis].attach_scale(scales[dim])


def file_digest(file: h5py.File) -> str:
    """``sha256:<hex>`` over every dataset (name, dtype, shape, values) and attribute (name, value) of ``file``.

    Objects and attributes are taken in sorted order; left out are :data:`DIGEST_ATTRIBUTE` itself
    and the dimension-scale bookkeeping (:data:`_DIMENSION_ATTRIBUTES`). It detects edits, not
    forgery: anyone can recompute it.
    """
    import hashlib

    digest = hashlib.sha256()
    names = [""]
    file.visit(names.append)
    for name in sorted(names):
        item = file[name] if name else file
        digest.update(b"\0object\0" + name.encode())
        if isinstance(item, h5py.Dataset):
            digest.update(_canonical(item[()]))
        for key in sorted(item.attrs):
            if key not in _DIMENSION_ATTRIBUTES and not (item is file and key == DIGEST_ATTRIBUTE):
                digest.update(b"\0attr\0" + key.encode() + _canonical(item.attrs[key]))
    return f"sha256:{digest.hexdigest()}"


def _canonical(value) -> bytes:
    """Bytes that identify ``value`` (an HDF5 dataset's or attribute's value) with its type and shape."""
    if isinstance(value, bytes):
        value = value.decode("utf-8", "surrogateescape")
    if isinstance(value, str):
        return b"s" + value.encode("utf-8", "surrogateescape") + b"\0"
    array = np.asarray(value)
    head = f"{array.dtype.kind}{array.shape}".encode()
    if array.dtype.kind in "OSU":
        return head + b"".join(_canonical(item) for item in array.ravel().tolist())
    return head + array.dtype.str.encode() + np.ascontiguousarray(array).tobytes()



@functools.cache
def software_versions() -> dict[str, str]:
    """The versions of the software a result depends on, as root attributes of its file.

    ``ipopt_version`` is read from the Ipopt library that casadi ships (its C function
    ``GetIpoptVersion``); ``"unknown"`` where that library cannot be found or loaded.
    casadi is found, not imported: a result of an exact method is written without loading it.
    """
    import importlib.metadata
    import importlib.util

    casadi = importlib.util.find_spec("casadi")
    return {
        "numpy_version": np.__version__,
        "casadi_version": importlib.metadata.version("casadi"),
        "ipopt_version": _ipopt_version(Path(casadi.origin).parent) if casadi and casadi.origin else "unknown",
        "h5py_version": h5py.__version__,
        "hdf5_version": h5py.version.hdf5_version,
    }


def _ipopt_version(casadi_folder: Path) -> str:
    """``major.minor.release`` of the Ipopt library in ``casadi_folder``, or ``"unknown"``."""
    libraries = sorted(
        path for path in casadi_folder.glob("*ipopt*")
        if path.name.startswith(("libipopt.", "ipopt", "libipopt-")) and path.suffix != ".la"
    )
    for library in libraries:
        try:
            get_version = ctypes.CDLL(str(library)).GetIpoptVersion  # Ipopt >= 3.14
        except (OSError, AttributeError):
            continue
        major, minor, release = ctypes.c_int(), ctypes.c_int(), ctypes.c_int()
        get_version(ctypes.byref(major), ctypes.byref(minor), ctypes.byref(release))
        return f"{major.value}.{minor.value}.{release.value}"
    return "unknown"


def load_result(source: str | Path) -> tuple[Solution, Problem]:
    """Read a result file and rebuild the problem it solved from the scenario stored in it: the one
    way a ``solution.h5`` is read back whole (:func:`aerocomm_cli.read`, :func:`aerocomm_cli.verify`,
    ``aerocomm plot``).

    Parameters
    ----------
    source
        The ``solution.h5`` file.

    Returns
    -------
    solution, problem
        What the file holds (with ``problem`` and ``scenario_yaml`` set), and the problem rebuilt
        from its stored scenario.

    Raises
    ------
    ScenarioError
        If the file is missing, not HDF5, not an aerocomm result of this format, holds an array of
        the wrong shape or type, or its nodes and links are not those of its stored scenario.
    """
    solution, scenario_yaml = read_solution(source)
    where = f"{source} (stored scenario)"
    raw = parse_yaml_mapping(scenario_yaml, where)
    problem = build_problem(scenario_from_dict(raw, source=where))
    _check_against(solution, problem, str(source))
    return replace(solution, problem=problem, scenario_yaml=scenario_yaml), problem


def _check_against(solution: Solution, problem: Problem, source: str) -> None:
    """Refuse a solution whose nodes, links or decoding orders are not those of ``problem``."""
    expected = [node.id for node in problem.nodes]
    stored = [node.id for node in solution.nodes]
    if stored != expected:
        raise ScenarioError("/node", f"expected the stored scenario's nodes {expected}, got {stored}", source)
    links = sorted((link.source, link.receiver) for link in solution.links)
    if links != sorted(problem.links):
        names = [f"{s}->{r}" for s, r in problem.links]
        raise ScenarioError("/link", f"expected the stored scenario's links {names}, got "
                            f"{[f'{s}->{r}' for s, r in links]}", source)
    known = set(expected) | set(problem.access_point_ids)
    for order in solution.decoding:
        unknown = [name for name in (order.receiver, *order.transmitters) if name not in known]
        if unknown:
            raise ScenarioError("/@decoding_receivers", f"expected receivers and transmitters of the stored "
                                f"scenario, got {unknown[0]!r}", source)
        senders = {link.source for link in solution.links if link.receiver == order.receiver}
        if not set(order.transmitters) <= senders:
            raise ScenarioError("/@decoding_receivers", f"expected transmitters with a link to {order.receiver}, got "
                                f"{sorted(set(order.transmitters) - senders)}", source)


def read_solution(source: str | Path) -> tuple[Solution, str]:
    """Read a file written by :func:`write_solution`: the solution and its scenario text, the problem
    not rebuilt (:func:`load_result` rebuilds it and checks the solution against it).

    Every array is checked for its type (numbers) and shape (K+1 grid points or K intervals, as
    ``/time`` has them), every required attribute for its presence and type.

    Parameters
    ----------
    source
        The ``solution.h5`` file.

    Returns
    -------
    solution, scenario_yaml
        What the file holds, and its stored scenario text.

    Raises
    ------
    ScenarioError
        If the file is missing, not HDF5, or not an aerocomm result of this format; one naming the
        dataset or attribute for a part of the wrong shape or type, or missing.
    """
    path = Path(source)
    if not path.is_file():
        raise ScenarioError("", "no such result file", str(source))
    try:
        return _read(path)
    except ScenarioError:
        raise
    except BadPart as error:
        raise ScenarioError(error.where, error.expected, str(source)) from None
    except (OSError, KeyError, ValueError, TypeError, AttributeError, IndexError, RuntimeError) as error:
        detail = " ".join(f"{type(error).__name__}: {error}".split())
        raise ScenarioError(
            "",
            f"not an aerocomm result file of format {', '.join(map(str, READABLE_VERSIONS[:-1]))} or "
            f"{READABLE_VERSIONS[-1]} "
            f"({detail[:200]})",
            str(source),
        ) from None


def _read(source: Path) -> tuple[Solution, str]:
    with h5py.File(source, "r") as file:
        if file.attrs.get("format") in ("aerocomm-simulation", b"aerocomm-simulation"):
            raise BadPart("/@format", "expected a solution.h5, got a simulation.h5 (aerocomm show and plot read it; "
                           "aerocomm_cli.io.simulation_file.read_result in Python)")
        version = int(number(attribute(file, "format_version"), "/@format_version", integer=True))
        if version not in READABLE_VERSIONS:
            raise ValueError(f"format {version}")
        time = file.get("time")
        if not isinstance(time, h5py.Dataset) or time.ndim != 1 or time.shape[0] < 2:
            raise BadPart("/time", "expected a 1-D dataset of at least 2 grid points"
                          + (f", got shape {time.shape}" if isinstance(time, h5py.Dataset) else ", missing"))
        time_s = array(file, "time", time.shape, "the grid times [s]")
        if not np.all(np.diff(time_s) > 0):
            raise BadPart("/time", "expected increasing grid times")
        nodes, links, decoding = (_read_root(file, time_s.shape[0]) if version >= 4
                                  else read_groups(file, time_s.shape[0]))
        solver = group(file, "solver").attrs
        # A field added after a file was written takes its default.
        stats = SolverStats(**{name: _stat(solver[name], name, cast) for name, cast in _STATS.items() if name in solver})
        check = {str(key): number(value, f"/check@{key}") if np.asarray(value).dtype.kind in "biu"
                 else check_value(value, f"/check@{key}") for key, value in group(file, "check").attrs.items()}
        prices: dict = {}
        if "prices" in file.attrs:
            try:
                prices = json.loads(text(file.attrs["prices"], "/@prices"))
            except ValueError:
                raise BadPart("/@prices", "expected JSON text") from None
            if not isinstance(prices, dict):
                raise BadPart("/@prices", "expected a JSON object")
        solution = Solution(
            scenario=text(attribute(file, "scenario"), "/@scenario"),
            status=text(attribute(file, "status"), "/@status"),
            method=text(attribute(file, "method"), "/@method"),
            certified_global=bool(number(attribute(file, "certified_global"), "/@certified_global", integer=True)),
            time_s=time_s,
            nodes=nodes,
            links=links,
            stats=stats,
            check=check,
            failures=texts(attribute(file, "failures"), "/@failures"),
            warnings=texts(file.attrs["warnings"], "/@warnings") if "warnings" in file.attrs else (),
            decoding=decoding,
            prices=prices,
        )
        stored = file.get("scenario_yaml")
        if not isinstance(stored, h5py.Dataset) or stored.shape != () or stored.dtype.kind not in "OSU":
            raise BadPart("/scenario_yaml", "expected one text (the stored scenario)")
        scenario_yaml = text(stored[()], "/scenario_yaml")
    return solution, scenario_yaml


def _read_root(file: h5py.File, points: int
               ) -> tuple[tuple[NodeTrajectory, ...], tuple[LinkTrajectory, ...], tuple[DecodingOrder, ...]]:
    """The nodes, links and decoding orders of a format 4 ``file``, from its root arrays."""
    intervals = points - 1
    time_s = file["time"][()]
    for name, implied, meaning in (("interval", 0.5 * (time_s[1:] + time_s[:-1]), "the mid-times"),
                                   ("duration", np.diff(time_s), "the lengths")):
        stored = array(file, name, (intervals,), f"{meaning} of the intervals of /time: {intervals}")
        if not np.allclose(stored, implied, rtol=1e-12, atol=0.0):
            raise BadPart(f"/{name}", f"expected {meaning} of the intervals of /time")
    node_ids = names(file, "node", None, "node ids")
    if len(set(node_ids)) != len(node_ids):
        raise BadPart("/node", "expected distinct node ids")
    link_names = names(file, "link", None, "link names source->receiver")
    sources = names(file, "source", len(link_names), "link sources, one per /link")
    receivers = names(file, "receiver", len(link_names), "link receivers, one per /link")
    for name, source, receiver in zip(link_names, sources, receivers, strict=True):
        if name != f"{source}->{receiver}":
            raise BadPart("/link", f"expected {source}->{receiver} (its /source and /receiver), got {name!r}")
    count = len(node_ids)
    per_node = {("node", "time"): ((count, points), f"a row per node of /node and a value per point of /time: "
                                                    f"{count} x {points}"),
                ("node", "interval"): ((count, intervals), f"a row per node of /node and a value per interval of "
                                                           f"/time: {count} x {intervals}"),
                ("node", "time", "xyz"): ((count, points, 3), f"x, y, z per node and point of /time: {count} x "
                                                              f"{points} x 3")}
    arrays = {variable.field: array(file, variable.name, *per_node[variable.dims], rows=("node", node_ids))
              for variable in NODE_ARRAYS}
    amounts = {variable.field: array(file, variable.name, (count,), f"one value per node of /node: {count}",
                                     rows=("node", node_ids))
               for variable in NODE_AMOUNTS}
    nodes = tuple(NodeTrajectory(id=node_id, **{field: values[index] for field, values in arrays.items()},
                                 **{field: float(values[index]) for field, values in amounts.items()})
                  for index, node_id in enumerate(node_ids))
    per_link = ((len(link_names), intervals),
                f"a row per link of /link and a value per interval of /time: {len(link_names)} x {intervals}")
    link_arrays = {variable.field: array(file, variable.name, *per_link, rows=("link", link_names))
                   for variable in LINK_ARRAYS}
    links = tuple(LinkTrajectory(source, receiver, **{field: values[index] for field, values in link_arrays.items()})
                  for index, (source, receiver) in enumerate(zip(sources, receivers, strict=True)))
    rank = array(file, "decoding_rank", *per_link, finite=False)
    priority = array(file, "sic_priority", *per_link, finite=False)
    decoding = []
    for receiver in texts(attribute(file, "decoding_receivers"), "/@decoding_receivers"):
        rows = [index for index, link in enumerate(links) if link.receiver == receiver]
        if len(rows) < 2:
            raise BadPart("/@decoding_receivers", f"expected receivers of two or more links, got {receiver!r}")
        decoding.append(DecodingOrder(receiver, tuple(links[row].source for row in rows),
                                      np.ascontiguousarray(rank[rows].T),
                                      priority[rows[0]].copy() if len(rows) == 2 else None))
    return nodes, links, tuple(decoding)


def _stat(value: object, name: str, cast: object) -> object:
    """A ``/solver`` attribute read back as its :class:`SolverStats` field's type."""
    where = f"/solver@{name}"
    if cast is str:
        return text(value, where)
    if cast is int:
        return int(number(value, where, integer=True))
    if cast is float:
        return check_value(value, where)
    array = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if array is None or array.ndim > 1 or array.dtype.kind not in "biuf" or not np.all(np.isfinite(array)):
        raise BadPart(where, f"expected a list of integers, got {kind(value)}")
    return tuple(int(x) for x in array.reshape(-1))
