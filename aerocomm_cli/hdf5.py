"""Solutions as self-describing HDF5 files, written atomically.

Layout::

    /                 attrs: aerocomm_version, format_version, scenario, status, method, certified_global,
                             total_J, transmit_J, propulsion_J, node_ids (in order)
    /scenario_yaml    the effective scenario (after overrides), as text
    /time             K+1 grid points, attrs units="s"
    /nodes/<id>/      distance (flown along the path), speed, buffer (K+1), position (K+1 x 3: x, y, z),
                      power, rate, thrust (K);
                      each with attrs units and grid ("nodes" or "intervals");
                      group attrs: data_bits, delivered_bits, transmit_J,
                      propulsion_J, extra_propulsion_J
    /solver           attrs: solver, return_status, iterations, build_time_s,
                             solve_time_s, intervals
    /check            attrs: what the independent verification measured
                      (root attr failures: the checks it failed, empty if verified)
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import h5py
import numpy as np

from aerocomm_cli import __version__
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.files import atomic_path
from aerocomm_cli.problem import Problem, build_problem
from aerocomm_cli.scenario import parse_yaml_mapping, scenario_from_dict
from aerocomm_cli.solution import DecodingOrder, LinkTrajectory, NodeTrajectory, Solution, SolverStats

FORMAT_VERSION = 2
"""Layout version of result files; bumped when the layout changes."""

_ARRAYS = {
    "distance": "distance_m",
    "position": "position_m",
    "speed": "speed_mps",
    "buffer": "buffer_bits",
    "power": "power_W",
    "rate": "rate_bps",
    "thrust": "thrust_N",
}
"""Dataset name in a node's group -> :class:`NodeTrajectory` attribute."""
_NODE_SCALARS = ("data_bits", "delivered_bits", "relayed_bits", "transmit_J", "propulsion_J", "extra_propulsion_J")


_STATS = {
    f.name: {"str": str, "int": int, "float": float, "tuple[int, ...]": lambda v: tuple(int(x) for x in v)}[f.type]
    for f in fields(SolverStats)
}
"""SolverStats field -> the type to read its HDF5 attribute back as."""


def write_solution(target: str | Path, solution: Solution, scenario_yaml: str) -> None:
    """Write ``solution`` and the scenario text that produced it to ``target``, atomically."""
    with atomic_path(target) as temporary, h5py.File(temporary, "w") as file:
        file.attrs.update(
            aerocomm_version=__version__,
            format_version=FORMAT_VERSION,
            scenario=solution.scenario,
            status=solution.status,
            method=solution.method,
            certified_global=solution.certified_global,
            total_J=solution.total_J,
            transmit_J=solution.transmit_J,
            propulsion_J=solution.propulsion_J,
            node_ids=[node.id for node in solution.nodes],
        )
        file.create_dataset("scenario_yaml", data=scenario_yaml, dtype=h5py.string_dtype())
        file.create_dataset("time", data=solution.time_s).attrs["units"] = "s"
        for node in solution.nodes:
            group = file.create_group(f"nodes/{node.id}")
            group.attrs.update({name: getattr(node, name) for name in _NODE_SCALARS})
            for dataset, attribute in _ARRAYS.items():
                units, grid = NodeTrajectory.ARRAY_UNITS[attribute]
                created = group.create_dataset(dataset, data=getattr(node, attribute))
                created.attrs.update(units=units, grid=grid)
        for link in solution.links:
            group = file.create_group(f"links/{link.name}")
            group.attrs.update(source=link.source, receiver=link.receiver)
            group.create_dataset("power", data=link.power_W).attrs.update(units="W", grid="intervals")
            group.create_dataset("rate", data=link.rate_bps).attrs.update(units="bit/s", grid="intervals")
        file.attrs["link_names"] = [link.name for link in solution.links]
        for order in solution.decoding:
            group = file.create_group(f"decoding/{order.receiver}")
            group.attrs["transmitters"] = list(order.transmitters)
            group.create_dataset("rank", data=order.rank).attrs["meaning"] = (
                "per interval and transmitter: 0 = decoded first (most interference); NaN = not sending"
            )
            if order.rho is not None:
                group.create_dataset("rho", data=order.rho).attrs["meaning"] = (
                    "SIC priority: operating point = rho R(1) + (1 - rho) R(2); 1 = first transmitter decoded last"
                )
        file.attrs["decoding_receivers"] = [order.receiver for order in solution.decoding]
        file.create_group("solver").attrs.update({f.name: getattr(solution.stats, f.name) for f in fields(SolverStats)})
        file.create_group("check").attrs.update(solution.check)
        file.attrs["failures"] = list(solution.failures)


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
            "", f"not an aerocomm result file of format {FORMAT_VERSION} ({type(error).__name__}: {error})", str(source)
        ) from None


def _read(source: Path) -> tuple[Solution, str]:
    with h5py.File(source, "r") as file:
        if int(file.attrs["format_version"]) != FORMAT_VERSION:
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
        )
        scenario_yaml = file["scenario_yaml"][()].decode("utf-8")
    return solution, scenario_yaml
