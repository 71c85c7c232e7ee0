"""Solutions as labelled arrays (xarray) and tidy tables (pandas), for notebooks.

The tables are tidy: one per grid, so that no column mixes grid points with intervals
(:func:`to_dataframes`: ``samples``, ``intervals``, ``links``, ``nodes``).

xarray and pandas are optional (``pip install 'aerocomm_cli[xarray]'``); they are
imported only when these functions are called.

Grids (see :mod:`aerocomm_cli.model.solution`): ``time`` holds the K+1 grid points,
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

from aerocomm_cli.model import variables
from aerocomm_cli.model.variables import decoding_rank
from aerocomm_cli.model.solution import Solution

if TYPE_CHECKING:
    import pandas
    import xarray

_INSTALL = "pip install 'aerocomm_cli[xarray]'"


def interval_midtimes_s(time_s: np.ndarray) -> np.ndarray:
    """The middle of each interval of the grid ``time_s`` (K values) [s]."""
    time_s = np.asarray(time_s, dtype=float)
    return 0.5 * (time_s[1:] + time_s[:-1])


def to_xarray(solution: Solution) -> xarray.Dataset:
    """``solution`` as an :class:`xarray.Dataset`: what ``solution.h5`` holds at its root
    (:mod:`aerocomm_cli.model.variables`).

    Coordinates: ``time`` (K+1 grid points [s]), ``interval`` (K mid-times [s], with
    ``duration(interval)`` [s]), ``node`` (ids), ``link`` (``"S->R"``, with
    ``source(link)`` and ``receiver(link)``), ``xyz`` (``"x"``, ``"y"``, ``"z"``).

    Variables: ``distance``, ``speed``, ``buffer`` (node, time); ``position`` (node,
    time, xyz); ``power``, ``rate``, ``thrust`` (node, interval); ``link_power``,
    ``link_rate`` (link, interval); ``decoding_rank`` (link, interval: the SIC rank of
    the link's source at its receiver, 0 = decoded first; NaN where it sends nothing
    or the receiver has a single transmitter); ``sic_priority`` (link, interval: for
    receivers with two transmitters, the share of the time-sharing in which the source is
    decoded last); per node ``data``, ``delivered``, ``relayed``, ``transmit_energy``,
    ``propulsion_energy``, ``extra_propulsion_energy``. Every variable has ``units`` and
    ``long_name`` attributes; the text coordinates only ``long_name``.

    Attributes: Conventions (CF), title, scenario, status, method, certified_global (0/1),
    total_J, transmit_J, propulsion_J, failures (one per line, empty if verified).

    Raises
    ------
    ImportError
        If xarray is not installed.
    """
    try:
        import xarray as xr
    except ImportError as error:
        raise ImportError(f"to_xarray needs xarray: {_INSTALL}") from error

    def plain(variables):
        return {name: (variable.dims, variable.values, variable.attrs) for name, variable in variables.items()}

    return xr.Dataset(plain(variables.data_variables(solution)),
                      coords=plain(variables.coordinates(solution)),
                      attrs=variables.attributes(solution))


POSITION_COLUMNS = ("x_m", "y_m", "z_m")
"""The columns of a variable on ``xyz`` (the position), one per coordinate [m]."""
_INTERVAL_GRID = ("interval", "start_s", "end_s", "duration_s")
"""The columns that place a row of a table on an interval."""


def _columns(variable: variables.Variable) -> tuple[str, ...]:
    """The columns of ``variable`` in the tables: its field, or one per coordinate on ``xyz``."""
    return POSITION_COLUMNS if "xyz" in variable.dims else (variable.field,)


TABLES = {
    "samples": ("node", "sample", "time_s", *(column for variable in variables.NODE_ARRAYS
                                              if variable.dims[1] == "time" for column in _columns(variable))),
    "intervals": ("node", *_INTERVAL_GRID, "speed_mps", *(variable.field for variable in variables.NODE_ARRAYS
                                                          if variable.dims[1] == "interval")),
    "links": ("source", "receiver", *_INTERVAL_GRID, *(variable.field for variable in variables.LINK_ARRAYS),
              "decoding_rank"),
    "nodes": ("node", *(variable.field for variable in variables.NODE_AMOUNTS)),
}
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
    columns = {
        "node": np.repeat(np.array([node.id for node in nodes], dtype=object), len(time_s)),
        "sample": np.tile(np.arange(len(time_s)), len(nodes)),
        "time_s": np.tile(time_s, len(nodes)),
    }
    for variable in variables.NODE_ARRAYS:
        if variable.dims[1] == "time":
            names = _columns(variable)
            stacked = _stacked(getattr(node, variable.field) for node in nodes).reshape(-1, len(names))
            columns.update(zip(names, stacked.T, strict=True))
    return columns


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
        **{variable.field: _stacked(getattr(node, variable.field) for node in nodes)
           for variable in variables.NODE_ARRAYS if variable.dims[1] == "interval"},
    }


def _links(solution: Solution) -> dict[str, np.ndarray]:
    time_s = np.asarray(solution.time_s, dtype=float)
    links, intervals = solution.links, len(time_s) - 1
    return {
        "source": np.repeat(np.array([link.source for link in links], dtype=object), intervals),
        "receiver": np.repeat(np.array([link.receiver for link in links], dtype=object), intervals),
        **_interval_columns(time_s, len(links)),
        **{variable.field: _stacked(getattr(link, variable.field) for link in links)
           for variable in variables.LINK_ARRAYS},
        "decoding_rank": decoding_rank(solution).reshape(-1),
    }


def _nodes(solution: Solution) -> dict[str, np.ndarray]:
    return {"node": np.array([node.id for node in solution.nodes], dtype=object),
            **{variable.field: np.array([getattr(node, variable.field) for node in solution.nodes], dtype=float)
               for variable in variables.NODE_AMOUNTS}}


def _stacked(arrays) -> np.ndarray:
    """The 1-D ``arrays`` one after the other, as float (empty for none)."""
    arrays = [np.asarray(array, dtype=float).reshape(-1) for array in arrays]
    return np.concatenate(arrays) if arrays else np.zeros(0)
