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
                             numpy_version, casadi_version, ipopt_version, h5py_version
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
_NODE_SCALARS = ("data_bits", "delivered_bits", "relayed_bits", "transmit_J", "propulsion_J", "extra_propulsion_J")


_STATS = {
    f.name: {"str": str, "int": int, "float": float, "float | None": float,
             "tuple[int, ...]": lambda v: tuple(int(x) for x in v)}[f.type]
    for f in fields(SolverStats)
}
"""SolverStats field -> the type to read its HDF5 attribute back as."""


def write_solution(target: str | Path, solution: Solution, scenario_yaml: str) -> None:
    """Write ``solution`` and the scenario text that produced it to ``target``, atomically.

    The file is built in memory and then written whole (:func:`aerocomm_cli.files.atomic_hdf5`).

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
            for dataset, values, units in (("power", link.power_W, "W"), ("rate", link.rate_bps, "bit/s")):
                created = group.create_dataset(dataset, data=values)
                created.attrs.update(units=units, grid="intervals", long_name=LONG_NAMES[f"link_{dataset}"])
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

    Raises
    ------
    ScenarioError
        If the file is missing, not HDF5, or not an aerocomm result of this format.
    """
    solution, scenario_yaml = read_solution(source)
    raw = parse_yaml_mapping(scenario_yaml, f"{source} (stored scenario)")
    return solution, build_problem(scenario_from_dict(raw, source=f"{source} (stored scenario)"))


def read_solution(source: str | Path) -> tuple[Solution, str]:
    """Read a file written by :func:`write_solution`: the solution and its scenario text.

    Raises
    ------
    ScenarioError
        If the file is missing, not HDF5, or not an aerocomm result of this format.
    """
    path = Path(source)
    if not path.is_file():
        raise ScenarioError("", "no such result file", str(source))
    try:
        return _read(path)
    except (OSError, KeyError, ValueError, TypeError) as error:
        raise ScenarioError(
            "",
            f"not an aerocomm result file of format {' or '.join(map(str, READABLE_VERSIONS))} "
            f"({type(error).__name__}: {error})",
            str(source),
        ) from None


def _read(source: Path) -> tuple[Solution, str]:
    with h5py.File(source, "r") as file:
        if int(file.attrs["format_version"]) not in READABLE_VERSIONS:
            raise ValueError(f"format {int(file.attrs['format_version'])}")
        nodes = []
        for node_id in file.attrs["node_ids"]:
            node_id = str(node_id)
            group = file["nodes"][node_id]
            arrays = {attribute: np.asarray(group[dataset]) for dataset, attribute in _ARRAYS.items()}
            scalars = {name: float(group.attrs[name]) for name in _NODE_SCALARS}
            nodes.append(NodeTrajectory(id=node_id, **arrays, **scalars))
        links = tuple(
            LinkTrajectory(str(group.attrs["source"]), str(group.attrs["receiver"]),
                           np.asarray(group["power"]), np.asarray(group["rate"]))
            for group in (file["links"][str(name)] for name in file.attrs["link_names"])
        )
        decoding = tuple(
            DecodingOrder(str(name), tuple(str(t) for t in group.attrs["transmitters"]), np.asarray(group["rank"]),
                          np.asarray(group["rho"]) if "rho" in group else None)
            for name, group in ((str(n), file["decoding"][str(n)]) for n in file.attrs["decoding_receivers"])
        )
        solver = file["solver"].attrs
        # A field added after a file was written takes its default.
        stats = SolverStats(**{name: cast(solver[name]) for name, cast in _STATS.items() if name in solver})
        solution = Solution(
            scenario=str(file.attrs["scenario"]),
            status=str(file.attrs["status"]),
            method=str(file.attrs["method"]),
            certified_global=bool(file.attrs["certified_global"]),
            time_s=np.asarray(file["time"]),
            nodes=tuple(nodes),
            links=links,
            stats=stats,
            check={key: float(value) for key, value in file["check"].attrs.items()},
            failures=tuple(str(line) for line in file.attrs["failures"]),
            decoding=decoding,
            prices=json.loads(str(file.attrs["prices"])) if "prices" in file.attrs else {},
        )
        scenario_yaml = file["scenario_yaml"][()].decode("utf-8")
    return solution, scenario_yaml
