"""Solutions as self-describing HDF5 files, built in memory and written atomically.

The file is also a netCDF-4 file: every array has its dimensions attached to
HDF5 dimension scales, so ``xarray.open_datatree(path, engine="h5netcdf")`` (or
``ncdump``) sees named dimensions with real coordinates rather than
``phony_dim_*``; every array has ``units`` and ``long_name`` attributes.

Layout::

    /                 attrs: aerocomm_version, format_version, scenario, status, method, certified_global (0/1),
                             total_J, transmit_J, propulsion_J, node_ids (in order), link_names,
                             decoding_receivers, failures, prices (the summary's, as JSON text),
                             and the versions that produced the file:
                             numpy_version, casadi_version, ipopt_version, h5py_version,
                             digest ("sha256:<hex>" over everything else: :func:`file_digest`)
    /scenario_yaml    the effective scenario (after overrides), as text
    /time             dimension scale: the K+1 grid points [s]
    /interval         dimension scale: the K interval mid-times [s]
    /xyz              dimension scale: the 3 coordinate labels "x", "y", "z"
    /nodes/<id>/      distance (flown along the path), speed, buffer (time: K+1), position (time x xyz:
                      K+1 x 3), power, rate, thrust (interval: K);
                      each with attrs units, long_name and grid ("nodes" or "intervals");
                      group attrs: data_bits, delivered_bits, relayed_bits, transmit_J,
                      propulsion_J, extra_propulsion_J
    /links/<S->R>/    power, rate (interval: K); group attrs source, receiver
    /decoding/<rx>/   transmitter (dimension scale: the transmitter ids), rank (interval x
                      transmitter), rho (interval; two transmitters only)
    /solver           attrs: solver, return_status, iterations, build_time_s,
                             solve_time_s, intervals, ...
    /check            attrs: what the independent verification measured
                      (root attr failures: the checks it failed, empty if verified)

Format 3 added the dimension scales, ``long_name``, the version attributes and
stores ``certified_global`` as 0/1 (int8) rather than an HDF5 enum; files of
format 2 are still read.
"""

from __future__ import annotations

import ctypes
import functools
import json
from dataclasses import fields
from pathlib import Path

import h5py
import numpy as np

from aerocomm_cli import __version__
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.files import atomic_hdf5
from aerocomm_cli.problem import Problem, build_problem
from aerocomm_cli.scenario import parse_yaml_mapping, scenario_from_dict
from aerocomm_cli.solution import DecodingOrder, LinkTrajectory, NodeTrajectory, Solution, SolverStats

FORMAT_VERSION = 3
"""Layout version of result files; bumped when the layout changes."""
READABLE_VERSIONS = (2, 3)
"""Layout versions :func:`read_solution` reads: 3 only adds to 2 (and stores certified_global as 0/1)."""

NODE_ARRAYS = {
    "distance": "distance_m",
    "position": "position_m",
    "speed": "speed_mps",
    "buffer": "buffer_bits",
    "power": "power_W",
    "rate": "rate_bps",
    "thrust": "thrust_N",
}
"""Dataset name in a node's group -> :class:`NodeTrajectory` attribute."""
_ARRAYS = NODE_ARRAYS
LONG_NAMES = {
    "distance": "distance flown along the path",
    "position": "position (x, y, z)",
    "speed": "speed (speed[0] = initial speed; speed[k+1] is flown on interval k)",
    "buffer": "data in the buffer",
    "power": "transmit power, summed over outgoing links",
    "rate": "transmission rate, summed over outgoing links",
    "thrust": "thrust (force whose work over the interval is its propulsion energy)",
    "link_power": "transmit power on the link",
    "link_rate": "transmission rate on the link",
}
"""Dataset (or, for links, ``link_<dataset>``) -> its ``long_name`` attribute (also used by
:mod:`aerocomm_cli.frames`)."""
LINK_UNITS = {"power": "W", "rate": "bit/s"}
"""Dataset name in a link's group -> its ``units`` attribute."""
DIGEST_ATTRIBUTE = "digest"
"""Root attribute holding :func:`file_digest` of the rest of the file (absent in files written before it)."""
_DIMENSION_ATTRIBUTES = frozenset({"CLASS", "NAME", "REFERENCE_LIST", "DIMENSION_LIST"})
"""HDF5 dimension-scale bookkeeping (object references): left out of the digest."""
_NODE_SCALARS = ("data_bits", "delivered_bits", "relayed_bits", "transmit_J", "propulsion_J", "extra_propulsion_J")


_STATS = {
    f.name: {"str": str, "int": int, "float": float, "float | None": float,
             "tuple[int, ...]": lambda v: tuple(int(x) for x in v)}[f.type]
    for f in fields(SolverStats)
}
"""SolverStats field -> the type to read its HDF5 attribute back as."""


def write_solution(target: str | Path, solution: Solution, scenario_yaml: str) -> None:
    """Write ``solution`` and the scenario text that produced it to ``target``, atomically.

    The file is built in memory and then written whole (:func:`aerocomm_cli.files.atomic_hdf5`),
    sealed by its :func:`file_digest` in the root attribute :data:`DIGEST_ATTRIBUTE`.

    Raises
    ------
    OutputError
        If it cannot be written (no permission, a full disk, a file-size limit); ``target`` is untouched.
    """
    time_s = np.asarray(solution.time_s, dtype=float)
    with atomic_hdf5(target) as file:
        file.attrs.update(
            aerocomm_version=__version__,
            format_version=FORMAT_VERSION,
            scenario=solution.scenario,
            status=solution.status,
            method=solution.method,
            # 0/1, not an HDF5 enum (h5py's bool), which netCDF tools skip silently
            certified_global=np.int8(solution.certified_global),
            total_J=solution.total_J,
            transmit_J=solution.transmit_J,
            propulsion_J=solution.propulsion_J,
            node_ids=[node.id for node in solution.nodes],
            **software_versions(),
        )
        file.create_dataset("scenario_yaml", data=scenario_yaml, dtype=h5py.string_dtype()).attrs.update(
            long_name="the effective scenario (after overrides), YAML"
        )
        time = _scale(file, "time", time_s, units="s", long_name="time at the grid points", axis="T")
        interval = _scale(file, "interval", 0.5 * (time_s[1:] + time_s[:-1]), units="s",
                          long_name="time at the middle of the interval")
        interval.attrs["duration_s"] = np.diff(time_s)
        xyz = _scale(file, "xyz", np.array(["x", "y", "z"], dtype=object), dtype=h5py.string_dtype(),
                     units="1", long_name="Cartesian coordinate")
        for node in solution.nodes:
            group = file.create_group(f"nodes/{node.id}")
            group.attrs.update({name: getattr(node, name) for name in _NODE_SCALARS})
            for dataset, attribute in _ARRAYS.items():
                units, grid = NodeTrajectory.ARRAY_UNITS[attribute]
                created = group.create_dataset(dataset, data=getattr(node, attribute))
                created.attrs.update(units=units, grid=grid, long_name=LONG_NAMES[dataset])
                _attach(created, time if grid == "nodes" else interval, xyz)
        for link in solution.links:
            group = file.create_group(f"links/{link.name}")
            group.attrs.update(source=link.source, receiver=link.receiver)
            for dataset, values in (("power", link.power_W), ("rate", link.rate_bps)):
                created = group.create_dataset(dataset, data=values)
                created.attrs.update(units=LINK_UNITS[dataset], grid="intervals", long_name=LONG_NAMES[f"link_{dataset}"])
                _attach(created, interval)
        file.attrs["link_names"] = [link.name for link in solution.links]
        for order in solution.decoding:
            group = file.create_group(f"decoding/{order.receiver}")
            group.attrs["transmitters"] = list(order.transmitters)
            transmitter = _scale(group, "transmitter", np.array(order.transmitters, dtype=object),
                                 dtype=h5py.string_dtype(), units="1",
                                 long_name=f"node transmitting to {order.receiver}")
            rank = group.create_dataset("rank", data=order.rank)
            rank.attrs.update(
                meaning="per interval and transmitter: 0 = decoded first (most interference); NaN = not sending",
                units="1", grid="intervals", long_name=f"SIC decoding rank at {order.receiver}",
            )
            _attach(rank, interval, transmitter)
            if order.rho is not None:
                rho = group.create_dataset("rho", data=order.rho)
                rho.attrs.update(
                    meaning="SIC priority: operating point = rho R(1) + (1 - rho) R(2); 1 = first transmitter "
                    "decoded last",
                    units="1", grid="intervals", long_name=f"SIC priority rho at {order.receiver}",
                )
                _attach(rho, interval)
        file.attrs["decoding_receivers"] = [order.receiver for order in solution.decoding]
        file.create_group("solver").attrs.update({f.name: getattr(solution.stats, f.name) for f in fields(SolverStats)
                                                  if getattr(solution.stats, f.name) is not None})
        file.create_group("check").attrs.update(solution.check)
        file.attrs["failures"] = list(solution.failures)
        file.attrs["prices"] = json.dumps(solution.prices)  # the summary's prices, as JSON text
        file.attrs[DIGEST_ATTRIBUTE] = file_digest(file)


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


def _scale(group: h5py.Group, name: str, data: np.ndarray, dtype=None, **attrs: str) -> h5py.Dataset:
    """A 1-D dataset ``name`` in ``group`` made a dimension scale of the same name (a netCDF dimension)."""
    scale = group.create_dataset(name, data=data, dtype=dtype)
    scale.make_scale(name)
    scale.attrs.update(attrs)
    return scale


def _attach(dataset: h5py.Dataset, *scales: h5py.Dataset) -> None:
    """Attach ``scales`` to the dimensions of ``dataset``, in order (extra scales are ignored)."""
    for axis in range(dataset.ndim):
        dataset.dims[axis].attach_scale(scales[axis])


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
    """Read a result file and rebuild the problem it solved from the scenario stored in it.

    Parameters
    ----------
    source
        The ``solution.h5`` file.

    Returns
    -------
    solution, problem
        What the file holds, and the problem rebuilt from its stored scenario.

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
    return solution, problem


def _check_against(solution: Solution, problem: Problem, source: str) -> None:
    """Refuse a solution whose nodes, links or decoding orders are not those of ``problem``."""
    expected = [node.id for node in problem.nodes]
    stored = [node.id for node in solution.nodes]
    if stored != expected:
        raise ScenarioError("node_ids", f"expected the stored scenario's nodes {expected}, got {stored}", source)
    links = sorted((link.source, link.receiver) for link in solution.links)
    if links != sorted(problem.links):
        names = [f"{s}->{r}" for s, r in problem.links]
        raise ScenarioError("link_names", f"expected the stored scenario's links {names}, got "
                            f"{[f'{s}->{r}' for s, r in links]}", source)
    known = set(expected) | set(problem.access_point_ids)
    for order in solution.decoding:
        unknown = [name for name in (order.receiver, *order.transmitters) if name not in known]
        if unknown:
            raise ScenarioError(f"/decoding/{order.receiver}", f"expected receivers and transmitters of the stored "
                                f"scenario, got {unknown[0]!r}", source)
        senders = {link.source for link in solution.links if link.receiver == order.receiver}
        if not set(order.transmitters) <= senders:
            raise ScenarioError(f"/decoding/{order.receiver}", "expected transmitters with a link to the receiver, got "
                                f"{sorted(set(order.transmitters) - senders)}", source)


def read_solution(source: str | Path) -> tuple[Solution, str]:
    """Read a file written by :func:`write_solution`: the solution and its scenario text.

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
    except _BadPart as error:
        raise ScenarioError(error.where, error.expected, str(source)) from None
    except (OSError, KeyError, ValueError, TypeError, AttributeError, IndexError, RuntimeError) as error:
        detail = " ".join(f"{type(error).__name__}: {error}".split())
        raise ScenarioError(
            "",
            f"not an aerocomm result file of format {' or '.join(map(str, READABLE_VERSIONS))} "
            f"({detail[:200]})",
            str(source),
        ) from None


class _BadPart(Exception):
    """A dataset or attribute of a result file that is missing or of the wrong shape or type.

    Parameters
    ----------
    where
        The HDF5 path of the dataset (``/nodes/U1/speed``) or attribute (``/nodes/U1@data_bits``).
    expected
        What was expected, and what was found, in one line.
    """

    def __init__(self, where: str, expected: str) -> None:
        super().__init__(f"{where}: {expected}")
        self.where, self.expected = where, expected


def _attribute(item: h5py.Group | h5py.Dataset, name: str) -> object:
    """The attribute ``name`` of ``item``; :class:`_BadPart` if it is missing or unreadable."""
    where = f"{item.name.rstrip('/')}@{name}" if item.name != "/" else f"/@{name}"
    if name not in item.attrs:
        raise _BadPart(where, "missing attribute")
    try:
        return item.attrs[name]
    except (OSError, TypeError, ValueError) as error:
        raise _BadPart(where, f"unreadable attribute ({type(error).__name__})") from None


def _text(value: object, where: str) -> str:
    """``value`` (an HDF5 attribute) as text; :class:`_BadPart` unless it is one string."""
    if isinstance(value, bytes):
        try:
            return value.decode("utf-8")
        except UnicodeDecodeError:
            raise _BadPart(where, "expected UTF-8 text") from None
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "OSU":
        return _text(value[()], where)
    raise _BadPart(where, f"expected text, got {_kind(value)}")


def _texts(value: object, where: str) -> tuple[str, ...]:
    """``value`` (an HDF5 attribute) as a tuple of strings; :class:`_BadPart` unless it is a 1-D list of strings
    (an empty list may be stored as an empty float array)."""
    array = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if array is None or array.ndim != 1 or (array.dtype.kind not in "OSU" and array.size):
        raise _BadPart(where, f"expected a list of names, got {_kind(value)}")
    return tuple(_text(item, where) for item in array.tolist())


def _number(value: object, where: str, integer: bool = False) -> float:
    """``value`` (an HDF5 attribute) as one finite number; :class:`_BadPart` otherwise."""
    array = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if array is None or array.size != 1 or array.dtype.kind not in "biuf":
        raise _BadPart(where, f"expected a number, got {_kind(value)}")
    number = float(array.reshape(()))
    if not np.isfinite(number) or (integer and number != int(number)):
        raise _BadPart(where, f"expected a finite {'integer' if integer else 'number'}, got {number!r}")
    return number


def _kind(value: object) -> str:
    """What ``value`` is, for a message: "text", "a 2-D array of float64 (3, 4)"."""
    if isinstance(value, (str, bytes)):
        return "text"
    array = np.asarray(value)
    return f"a {array.ndim}-D array of {array.dtype} {array.shape}" if array.ndim else f"a {array.dtype} scalar"


def _array(group: h5py.Group, name: str, shape: tuple[int, ...], meaning: str, finite: bool = True) -> np.ndarray:
    """The dataset ``name`` of ``group`` as float64 of ``shape``; :class:`_BadPart` if it is missing, not
    numeric, of another shape or (``finite``) holds NaN or infinity."""
    where = f"{group.name.rstrip('/')}/{name}"
    item = group.get(name)
    if not isinstance(item, h5py.Dataset):
        raise _BadPart(where, f"missing dataset, expected {meaning}")
    if item.dtype.kind not in "biuf":
        raise _BadPart(where, f"expected numbers ({meaning}), got {item.dtype} values")
    if item.shape != shape:
        raise _BadPart(where, f"expected shape {shape} ({meaning}), got {item.shape}")
    values = np.asarray(item[()], dtype=float)
    if finite and not np.all(np.isfinite(values)):
        raise _BadPart(where, f"expected finite numbers ({meaning}), got NaN or infinity")
    return values


def _group(parent: h5py.Group, name: str) -> h5py.Group:
    """The group ``name`` of ``parent``; :class:`_BadPart` if it is missing or not a group."""
    item = parent.get(name)
    if not isinstance(item, h5py.Group):
        raise _BadPart(f"{parent.name.rstrip('/')}/{name}", "missing group")
    return item


def _read(source: Path) -> tuple[Solution, str]:
    with h5py.File(source, "r") as file:
        if file.attrs.get("format") in ("aerocomm-simulation", b"aerocomm-simulation"):
            raise _BadPart("/@format", "expected a solution.h5, got a simulation.h5 (aerocomm show and plot read it; "
                           "aerocomm_cli.simulation.outputs.read_result in Python)")
        version = _number(_attribute(file, "format_version"), "/@format_version", integer=True)
        if int(version) not in READABLE_VERSIONS:
            raise ValueError(f"format {int(version)}")
        time = file.get("time")
        if not isinstance(time, h5py.Dataset) or time.ndim != 1 or time.shape[0] < 2:
            raise _BadPart("/time", "expected a 1-D dataset of at least 2 grid points"
                           + (f", got shape {time.shape}" if isinstance(time, h5py.Dataset) else ", missing"))
        time_s = _array(file, "time", time.shape, "the grid times [s]")
        if not np.all(np.diff(time_s) > 0):
            raise _BadPart("/time", "expected increasing grid times")
        points, intervals = time_s.shape[0], time_s.shape[0] - 1
        grid = {"nodes": ((points,), f"one value per point of /time: {points}"),
                "intervals": ((intervals,), f"one value per interval of /time: {intervals}")}
        nodes_group = _group(file, "nodes")
        nodes = []
        node_ids = _texts(_attribute(file, "node_ids"), "/@node_ids")
        if len(set(node_ids)) != len(node_ids):
            raise _BadPart("/@node_ids", "expected distinct node ids")
        for node_id in node_ids:
            group = _group(nodes_group, node_id)
            arrays = {}
            for dataset, attribute in _ARRAYS.items():
                shape, meaning = grid[NodeTrajectory.ARRAY_UNITS[attribute][1]]
                if dataset == "position":
                    shape, meaning = (points, 3), f"x, y, z at each point of /time: {points} x 3"
                arrays[attribute] = _array(group, dataset, shape, meaning)
            scalars = {name: _number(_attribute(group, name), f"{group.name}@{name}") for name in _NODE_SCALARS}
            nodes.append(NodeTrajectory(id=node_id, **arrays, **scalars))
        links = []
        links_group = file.get("links")
        link_names = _texts(_attribute(file, "link_names"), "/@link_names")
        for name in link_names:
            if not isinstance(links_group, h5py.Group):
                raise _BadPart("/links", "missing group")
            group = _group(links_group, name)
            shape, meaning = grid["intervals"]
            links.append(LinkTrajectory(_text(_attribute(group, "source"), f"{group.name}@source"),
                                        _text(_attribute(group, "receiver"), f"{group.name}@receiver"),
                                        _array(group, "power", shape, meaning), _array(group, "rate", shape, meaning)))
        decoding = []
        receivers = _texts(_attribute(file, "decoding_receivers"), "/@decoding_receivers")
        for receiver in receivers:
            decoding_group = _group(file, "decoding")
            group = _group(decoding_group, receiver)
            transmitters = _texts(_attribute(group, "transmitters"), f"{group.name}@transmitters")
            rank = _array(group, "rank", (intervals, len(transmitters)),
                          f"one row per interval of /time and a column per transmitter: {intervals} x "
                          f"{len(transmitters)}", finite=False)
            rho = _array(group, "rho", (intervals,), grid["intervals"][1], finite=False) if "rho" in group else None
            decoding.append(DecodingOrder(receiver, transmitters, rank, rho))
        solver = _group(file, "solver").attrs
        # A field added after a file was written takes its default.
        stats = SolverStats(**{name: _stat(solver[name], name, cast) for name, cast in _STATS.items() if name in solver})
        check = {str(key): _number(value, f"/check@{key}") if np.asarray(value).dtype.kind in "biu"
                 else _check_value(value, f"/check@{key}") for key, value in _group(file, "check").attrs.items()}
        prices: dict = {}
        if "prices" in file.attrs:
            try:
                prices = json.loads(_text(file.attrs["prices"], "/@prices"))
            except ValueError:
                raise _BadPart("/@prices", "expected JSON text") from None
            if not isinstance(prices, dict):
                raise _BadPart("/@prices", "expected a JSON object")
        solution = Solution(
            scenario=_text(_attribute(file, "scenario"), "/@scenario"),
            status=_text(_attribute(file, "status"), "/@status"),
            method=_text(_attribute(file, "method"), "/@method"),
            certified_global=bool(_number(_attribute(file, "certified_global"), "/@certified_global", integer=True)),
            time_s=time_s,
            nodes=tuple(nodes),
            links=tuple(links),
            stats=stats,
            check=check,
            failures=_texts(_attribute(file, "failures"), "/@failures"),
            decoding=tuple(decoding),
            prices=prices,
        )
        stored = file.get("scenario_yaml")
        if not isinstance(stored, h5py.Dataset) or stored.shape != () or stored.dtype.kind not in "OSU":
            raise _BadPart("/scenario_yaml", "expected one text (the stored scenario)")
        scenario_yaml = _text(stored[()], "/scenario_yaml")
    return solution, scenario_yaml


def _check_value(value: object, where: str) -> float:
    """A ``/check`` attribute: a number, NaN where a check was skipped."""
    array = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if array is None or array.size != 1 or array.dtype.kind not in "biuf":
        raise _BadPart(where, f"expected a number, got {_kind(value)}")
    return float(array.reshape(()))


def _stat(value: object, name: str, cast: object) -> object:
    """A ``/solver`` attribute read back as its :class:`SolverStats` field's type."""
    where = f"/solver@{name}"
    if cast is str:
        return _text(value, where)
    if cast is int:
        return int(_number(value, where, integer=True))
    if cast is float:
        return _check_value(value, where)
    array = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if array is None or array.ndim > 1 or array.dtype.kind not in "biuf" or not np.all(np.isfinite(array)):
        raise _BadPart(where, f"expected a list of integers, got {_kind(value)}")
    return tuple(int(x) for x in array.reshape(-1))
