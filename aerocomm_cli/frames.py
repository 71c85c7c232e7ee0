"""Solutions as labelled arrays (xarray) and tidy tables (pandas), for notebooks.

The tables are tidy: one per grid, so that no column mixes grid points with intervals
(:func:`to_dataframes`: ``samples``, ``intervals``, ``links``, ``nodes``).

xarray and pandas are optional (``pip install 'aerocomm_cli[xarray]'``); they are
imported only when these functions are called.

Grids (see :mod:`aerocomm_cli.solution`): ``time`` holds the K+1 grid points,
``interval`` the K intervals, labelled by their mid-times; quantities constant on an
interval (powers, rates, thrust) live on ``interval``, the others on ``time``.

Example::

    import aerocomm_cli as ac

    solution = ac.read("out/paper-two-node-mac/solution.h5")
    ds = solution.to_xarray()
    ds.power.sel(node="U1").plot()
    (ds.link_power * ds.duration).sum("interval")  # transmit energy per link [J]
    tables = solution.to_dataframes()             # samples, intervals, links, nodes
    intervals = tables["intervals"]
    (intervals.power_W * intervals.duration_s).groupby(intervals.node).sum()  # transmit energy per node [J]
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from aerocomm_cli.hdf5 import LONG_NAMES, NODE_ARRAYS
from aerocomm_cli.solution import NodeTrajectory, Solution

if TYPE_CHECKING:
    import pandas
    import xarray

_INSTALL = "pip install 'aerocomm_cli[xarray]'"

_NODE_ARRAYS = NODE_ARRAYS
"""Dataset variable -> :class:`NodeTrajectory` array attribute (units and grid from ``ARRAY_UNITS``):
the names of ``solution.h5``."""

_NODE_SCALARS = {
    "data": ("data_bits", "bit", "data to offload, initially in the buffer"),
    "delivered": ("delivered_bits", "bit", "data delivered to access points (own and relayed)"),
    "relayed": ("relayed_bits", "bit", "data received from other nodes"),
    "transmit_energy": ("transmit_J", "J", "transmit energy"),
    "propulsion_energy": ("propulsion_J", "J", "propulsion energy"),
    "extra_propulsion_energy": (
        "extra_propulsion_J", "J", "propulsion energy above flying the path at the one constant speed that fits",
    ),
}
"""Dataset variable -> (:class:`NodeTrajectory` attribute, units, long_name)."""

def interval_midtimes_s(time_s: np.ndarray) -> np.ndarray:
    """The middle of each interval of the grid ``time_s`` (K values) [s]."""
    time_s = np.asarray(time_s, dtype=float)
    return 0.5 * (time_s[1:] + time_s[:-1])


def to_xarray(solution: Solution) -> xarray.Dataset:
    """``solution`` as an :class:`xarray.Dataset`.

    Coordinates: ``time`` (K+1 grid points [s]), ``interval`` (K mid-times [s], with
    ``duration(interval)`` [s]), ``node`` (ids), ``link`` (``"S->R"``, with
    ``source(link)`` and ``receiver(link)``), ``xyz`` (``"x"``, ``"y"``, ``"z"``).

    Variables: ``distance``, ``speed``, ``buffer`` (node, time); ``position`` (node,
    time, xyz); ``power``, ``rate``, ``thrust`` (node, interval); ``link_power``,
    ``link_rate`` (link, interval); ``decoding_rank`` (link, interval: the SIC rank of
    the link's source at its receiver, 0 = decoded first; NaN where it sends nothing
    or the receiver has a single transmitter); per node ``data``, ``delivered``,
    ``relayed``, ``transmit_energy``, ``propulsion_energy``, ``extra_propulsion_energy``.
    Every variable and coordinate has ``units`` and ``long_name`` attributes.

    Attributes: scenario, status, method, certified_global (0/1), total_J,
    transmit_J, propulsion_J, failures (one per line, empty if verified).

    Raises
    ------
    ImportError
        If xarray is not installed.
    """
    try:
        import xarray as xr
    except ImportError as error:
        raise ImportError(f"to_xarray needs xarray: {_INSTALL}") from error

    time_s = np.asarray(solution.time_s, dtype=float)
    intervals = len(time_s) - 1
    node_ids = [node.id for node in solution.nodes]
    links = solution.links
    coords = {
        "time": ("time", time_s, {"units": "s", "long_name": "time at the grid points"}),
        "interval": ("interval", interval_midtimes_s(time_s),
                     {"units": "s", "long_name": "time at the middle of the interval"}),
        "duration": ("interval", np.diff(time_s), {"units": "s", "long_name": "duration of the interval"}),
        "node": ("node", np.array(node_ids, dtype=object), {"units": "1", "long_name": "node id"}),
        "link": ("link", np.array([link.name for link in links], dtype=object),
                 {"units": "1", "long_name": "link source->receiver"}),
        "source": ("link", np.array([link.source for link in links], dtype=object),
                   {"units": "1", "long_name": "transmitting node of the link"}),
        "receiver": ("link", np.array([link.receiver for link in links], dtype=object),
                     {"units": "1", "long_name": "receiving node or access point of the link"}),
        "xyz": ("xyz", np.array(["x", "y", "z"], dtype=object), {"units": "1", "long_name": "Cartesian coordinate"}),
    }
    variables = {}
    for name, attribute in _NODE_ARRAYS.items():
        units, grid = NodeTrajectory.ARRAY_UNITS[attribute]
        dims = ("node", "time" if grid == "nodes" else "interval") + (("xyz",) if name == "position" else ())
        shape = (len(node_ids), len(time_s) if grid == "nodes" else intervals) + ((3,) if name == "position" else ())
        values = np.array([getattr(node, attribute) for node in solution.nodes], dtype=float).reshape(shape)
        variables[name] = (dims, values, {"units": units, "long_name": LONG_NAMES[name]})
    for name, (attribute, units, long_name) in _NODE_SCALARS.items():
        values = np.array([getattr(node, attribute) for node in solution.nodes], dtype=float)
        variables[name] = ("node", values, {"units": units, "long_name": long_name})
    for name, attribute, units in (("link_power", "power_W", "W"), ("link_rate", "rate_bps", "bit/s")):
        values = np.array([getattr(link, attribute) for link in links], dtype=float).reshape(len(links), intervals)
        variables[name] = (("link", "interval"), values, {"units": units, "long_name": LONG_NAMES[name]})
    variables["decoding_rank"] = (
        ("link", "interval"), decoding_rank(solution),
        {"units": "1", "long_name": "SIC decoding rank of the source at the receiver (0 = decoded first)"},
    )
    attrs = {
        "scenario": solution.scenario,
        "status": solution.status,
        "method": solution.method,
        "certified_global": np.int8(solution.certified_global),
        "total_J": float(solution.total_J),
        "transmit_J": float(solution.transmit_J),
        "propulsion_J": float(solution.propulsion_J),
        "failures": "\n".join(solution.failures),
    }
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def decoding_rank(solution: Solution) -> np.ndarray:
    """Per link and interval (L x K), its source's SIC rank at its receiver: 0 = decoded first; NaN where it
    sends nothing or the receiver hears a single transmitter."""
    rank = np.full((len(solution.links), len(solution.time_s) - 1), np.nan)
    row = {(link.source, link.receiver): index for index, link in enumerate(solution.links)}
    for order in solution.decoding:
        for column, transmitter in enumerate(order.transmitters):
            index = row.get((transmitter, order.receiver))
            if index is not None:
                rank[index] = order.rank[:, column]
    return rank


SAMPLE_COLUMNS = ("node", "sample", "time_s", "distance_m", "x_m", "y_m", "z_m", "speed_mps", "buffer_bits")
"""The columns of the ``samples`` table: one row per node and grid point (K+1 per node)."""
INTERVAL_COLUMNS = ("node", "interval", "start_s", "end_s", "duration_s", "speed_mps", "power_W", "rate_bps",
                    "thrust_N")
"""The columns of the ``intervals`` table: one row per node and interval (K per node)."""
LINK_COLUMNS = ("source", "receiver", "interval", "start_s", "end_s", "duration_s", "power_W", "rate_bps",
                "decoding_rank")
"""The columns of the ``links`` table: one row per link and interval (K per link)."""
NODE_COLUMNS = ("node", "data_bits", "delivered_bits", "relayed_bits", "transmit_J", "propulsion_J",
                "extra_propulsion_J")
"""The columns of the ``nodes`` table: one row per node."""
TABLES = {"samples": SAMPLE_COLUMNS, "intervals": INTERVAL_COLUMNS, "links": LINK_COLUMNS, "nodes": NODE_COLUMNS}
"""The tables of :func:`to_dataframes`, by name, and their columns in order."""


def to_dataframes(solution: Solution) -> dict[str, pandas.DataFrame]:
    """``solution`` as tidy :class:`pandas.DataFrame` tables, one per grid: every row one observation,
    every column one variable, its unit in its name.

    * ``samples``: per node and grid point (K+1 rows per node): ``node``, ``sample`` (0..K), ``time_s``
      [s], ``distance_m``, ``x_m``, ``y_m``, ``z_m`` [m], ``speed_mps`` [m/s] (``sample`` 0: the initial
      speed), ``buffer_bits`` [bit];
    * ``intervals``: per node and interval (K rows per node): ``node``, ``interval`` (0..K-1),
      ``start_s``, ``end_s``, ``duration_s`` [s], ``speed_mps`` (the speed flown on the interval)
      [m/s], ``power_W`` [W] and ``rate_bps`` [bit/s] (summed over the node's outgoing links),
      ``thrust_N`` [N];
    * ``links``: per link and interval (K rows per link): ``source``, ``receiver``, ``interval``,
      ``start_s``, ``end_s``, ``duration_s`` [s], ``power_W`` [W], ``rate_bps`` [bit/s],
      ``decoding_rank`` (the source's SIC rank at the receiver, 0 = decoded first; NaN where it
      sends nothing or the receiver hears one transmitter);
    * ``nodes``: per node: ``node``, ``data_bits``, ``delivered_bits``, ``relayed_bits`` [bit],
      ``transmit_J``, ``propulsion_J``, ``extra_propulsion_J`` [J].

    Rows are in the order of the solution's nodes (or links), then in time. The energy of a node's
    transmissions is ``(power_W * duration_s).sum()`` over its ``intervals`` rows.

    Returns
    -------
    dict
        Table name (:data:`TABLES`) -> its frame.

    Raises
    ------
    ImportError
        If pandas is not installed.
    """
    return {table: to_dataframe(solution, table) for table in TABLES}


def to_dataframe(solution: Solution, table: str = "samples") -> pandas.DataFrame:
    """One tidy table of :func:`to_dataframes`: ``samples`` (the default: per node and grid point),
    ``intervals`` (per node and interval), ``links`` (per link and interval) or ``nodes`` (per node).

    Raises
    ------
    ValueError
        If ``table`` is none of those.
    ImportError
        If pandas is not installed.
    """
    if table not in TABLES:
        raise ValueError(f"no table {table!r}: expected one of {', '.join(TABLES)}")
    try:
        import pandas as pd
    except ImportError as error:
        raise ImportError(f"to_dataframe needs pandas: {_INSTALL}") from error
    columns = {"samples": _samples, "intervals": _intervals, "links": _links, "nodes": _nodes}[table](solution)
    return pd.DataFrame(columns, columns=list(TABLES[table]))


def _samples(solution: Solution) -> dict[str, np.ndarray]:
    time_s = np.asarray(solution.time_s, dtype=float)
    nodes = solution.nodes
    position = np.array([np.asarray(node.position_m, dtype=float).reshape(len(time_s), 3) for node in nodes]
                        ).reshape(-1, 3) if nodes else np.zeros((0, 3))
    return {
        "node": np.repeat(np.array([node.id for node in nodes], dtype=object), len(time_s)),
        "sample": np.tile(np.arange(len(time_s)), len(nodes)),
        "time_s": np.tile(time_s, len(nodes)),
        "distance_m": _stacked(node.distance_m for node in nodes),
        "x_m": position[:, 0], "y_m": position[:, 1], "z_m": position[:, 2],
        "speed_mps": _stacked(node.speed_mps for node in nodes),
        "buffer_bits": _stacked(node.buffer_bits for node in nodes),
    }


def _interval_columns(time_s: np.ndarray, rows: int) -> dict[str, np.ndarray]:
    """``interval``, ``start_s``, ``end_s`` and ``duration_s`` of ``rows`` repetitions of the grid ``time_s``."""
    return {"interval": np.tile(np.arange(len(time_s) - 1), rows), "start_s": np.tile(time_s[:-1], rows),
            "end_s": np.tile(time_s[1:], rows), "duration_s": np.tile(np.diff(time_s), rows)}


def _intervals(solution: Solution) -> dict[str, np.ndarray]:
    time_s = np.asarray(solution.time_s, dtype=float)
    nodes = solution.nodes
    return {
        "node": np.repeat(np.array([node.id for node in nodes], dtype=object), len(time_s) - 1),
        **_interval_columns(time_s, len(nodes)),
        "speed_mps": _stacked(np.asarray(node.speed_mps, dtype=float)[1:] for node in nodes),
        "power_W": _stacked(node.power_W for node in nodes),
        "rate_bps": _stacked(node.rate_bps for node in nodes),
        "thrust_N": _stacked(node.thrust_N for node in nodes),
    }


def _links(solution: Solution) -> dict[str, np.ndarray]:
    time_s = np.asarray(solution.time_s, dtype=float)
    links, intervals = solution.links, len(time_s) - 1
    return {
        "source": np.repeat(np.array([link.source for link in links], dtype=object), intervals),
        "receiver": np.repeat(np.array([link.receiver for link in links], dtype=object), intervals),
        **_interval_columns(time_s, len(links)),
        "power_W": _stacked(link.power_W for link in links),
        "rate_bps": _stacked(link.rate_bps for link in links),
        "decoding_rank": decoding_rank(solution).reshape(-1),
    }


def _nodes(solution: Solution) -> dict[str, np.ndarray]:
    columns: dict[str, np.ndarray] = {"node": np.array([node.id for node in solution.nodes], dtype=object)}
    for name in NODE_COLUMNS[1:]:
        columns[name] = np.array([getattr(node, name) for node in solution.nodes], dtype=float)
    return columns


def _stacked(arrays) -> np.ndarray:
    """The 1-D ``arrays`` one after the other, as float (empty for none)."""
    arrays = [np.asarray(array, dtype=float).reshape(-1) for array in arrays]
    return np.concatenate(arrays) if arrays else np.zeros(0)
