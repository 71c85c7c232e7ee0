"""Solutions as labelled arrays (xarray) and tidy tables (pandas), for notebooks.

xarray and pandas are optional (``pip install 'aerocomm_cli[xarray]'``); they are
imported only when these functions are called.

Grids (see :mod:`aerocomm_cli.solution`): ``time`` holds the K+1 grid points,
``interval`` the K intervals, labelled by their mid-times; quantities constant on an
interval (powers, rates, thrust) live on ``interval``, the others on ``time``.

Example::

    from aerocomm_cli.hdf5 import read_solution
    from aerocomm_cli.frames import to_xarray, to_dataframe

    solution, _ = read_solution("out/paper-two-node-mac/solution.h5")
    ds = to_xarray(solution)
    ds.power.sel(node="U1").plot()
    (ds.link_power * ds.duration).sum("interval")  # transmit energy per link [J]
    to_dataframe(solution).query("kind == 'node' and grid == 'time'")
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

COLUMNS = (
    "kind", "id", "grid", "time_s",
    "distance_m", "x_m", "y_m", "z_m", "speed_mps", "buffer_bits", "power_W", "rate_bps", "thrust_N",
)
"""The columns of :func:`to_dataframe`, in order."""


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
        ("link", "interval"), _decoding_rank(solution, intervals),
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


def _decoding_rank(solution: Solution, intervals: int) -> np.ndarray:
    """Per link and interval, its source's SIC rank at its receiver (NaN where there is no order)."""
    rank = np.full((len(solution.links), intervals), np.nan)
    row = {(link.source, link.receiver): index for index, link in enumerate(solution.links)}
    for order in solution.decoding:
        for column, transmitter in enumerate(order.transmitters):
            index = row.get((transmitter, order.receiver))
            if index is not None:
                rank[index] = order.rank[:, column]
    return rank


def to_dataframe(solution: Solution) -> pandas.DataFrame:
    """``solution`` as a tidy :class:`pandas.DataFrame`: one row per node or link and sample.

    Per node, K+1 rows with ``grid == "time"`` (the grid points: distance, x, y, z,
    speed, buffer), then K rows with ``grid == "interval"`` at the intervals' mid-times
    (power, rate, thrust); per link, K ``"interval"`` rows (power, rate). Columns are
    :data:`COLUMNS`: ``kind`` (``"node"`` or ``"link"``), ``id`` (node id or
    ``"S->R"``), ``grid``, ``time_s``, then one per quantity with its unit in the
    name; NaN where a quantity does not apply to the row.

    Raises
    ------
    ImportError
        If pandas is not installed.
    """
    try:
        import pandas as pd
    except ImportError as error:
        raise ImportError(f"to_dataframe needs pandas: {_INSTALL}") from error

    time_s = np.asarray(solution.time_s, dtype=float)
    midtimes_s = interval_midtimes_s(time_s)
    blocks = []
    for node in solution.nodes:
        position = np.asarray(node.position_m, dtype=float).reshape(len(time_s), 3)
        blocks.append(_block("node", node.id, "time", time_s, distance_m=node.distance_m, x_m=position[:, 0],
                             y_m=position[:, 1], z_m=position[:, 2], speed_mps=node.speed_mps,
                             buffer_bits=node.buffer_bits))
        blocks.append(_block("node", node.id, "interval", midtimes_s, power_W=node.power_W,
                             rate_bps=node.rate_bps, thrust_N=node.thrust_N))
    for link in solution.links:
        blocks.append(_block("link", link.name, "interval", midtimes_s, power_W=link.power_W,
                             rate_bps=link.rate_bps))
    columns = {
        name: np.concatenate([block[name] for block in blocks]) if blocks else np.array([])
        for name in COLUMNS
    }
    return pd.DataFrame(columns, columns=list(COLUMNS))


def _block(kind: str, identifier: str, grid: str, time_s: np.ndarray, **values: np.ndarray) -> dict[str, np.ndarray]:
    """The columns of one node's or link's rows on one grid; NaN for the quantities not given."""
    rows = len(time_s)
    block: dict[str, np.ndarray] = {
        "kind": np.full(rows, kind, dtype=object),
        "id": np.full(rows, identifier, dtype=object),
        "grid": np.full(rows, grid, dtype=object),
        "time_s": np.asarray(time_s, dtype=float),
    }
    for name in COLUMNS[4:]:
        block[name] = np.asarray(values[name], dtype=float) if name in values else np.full(rows, np.nan)
    return block
