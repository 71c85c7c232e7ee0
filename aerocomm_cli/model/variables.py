"""A solution as labelled arrays: the variables, dimensions, units and names that ``solution.h5`` stores
at its root (:mod:`aerocomm_cli.io.hdf5`) and :func:`aerocomm_cli.io.frames.to_xarray` returns.

One description serves both, so ``xarray.open_dataset("solution.h5", engine="h5netcdf")`` and
``solution.to_xarray()`` hold the same variables. Dimensions (see the grid convention of
:mod:`aerocomm_cli.model.solution`):

* ``time``: the K+1 grid points [s]; ``interval``: the K intervals, labelled by their mid-times [s],
  with ``duration`` [s];
* ``node``: the node ids; ``link``: ``"source->receiver"``, with ``source`` and ``receiver``;
* ``xyz``: ``"x"``, ``"y"``, ``"z"``.

The text coordinates (ids, labels) have no ``units`` (CF: text has none); every other variable has
``units`` and ``long_name``. Nothing here needs xarray or h5py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from aerocomm_cli.model.solution import NodeTrajectory, Solution

CONVENTIONS = "CF-1.10"
"""The metadata conventions the variables follow (the ``Conventions`` attribute of ``solution.h5``)."""

NODE_ARRAYS = {
    "distance": "distance_m",
    "position": "position_m",
    "speed": "speed_mps",
    "buffer": "buffer_bits",
    "power": "power_W",
    "rate": "rate_bps",
    "thrust": "thrust_N",
}
"""Variable on (node, time) or (node, interval) -> :class:`NodeTrajectory` array attribute (units and grid
from ``NodeTrajectory.ARRAY_UNITS``)."""
NODE_SCALARS = {
    "data": ("data_bits", "bit", "data to offload, initially in the buffer"),
    "delivered": ("delivered_bits", "bit", "data delivered to access points (own and relayed)"),
    "relayed": ("relayed_bits", "bit", "data received from other nodes"),
    "transmit_energy": ("transmit_J", "J", "transmit energy"),
    "propulsion_energy": ("propulsion_J", "J", "propulsion energy"),
    "extra_propulsion_energy": (
        "extra_propulsion_J", "J", "propulsion energy above flying the path at the one constant speed that fits",
    ),
}
"""Variable on (node) -> (:class:`NodeTrajectory` attribute, units, long_name)."""
LINK_ARRAYS = {"link_power": ("power_W", "W"), "link_rate": ("rate_bps", "bit/s")}
"""Variable on (link, interval) -> (:class:`~aerocomm_cli.model.solution.LinkTrajectory` attribute, units)."""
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
"""Array variable -> its ``long_name``."""
DECODING_COMMENTS = {
    "decoding_rank": "0 = decoded first (against the most interference), n-1 = decoded last; NaN where the "
                     "source sends nothing or the receiver hears a single transmitter",
    "sic_priority": "receivers with two transmitters: the share of the time-sharing in which the source is "
                    "decoded last; the paper's rho(t), the operating point rho R(1) + (1 - rho) R(2), on the "
                    "link of the receiver's first transmitter and 1 - rho(t) on its second's; NaN elsewhere and "
                    "where not both send",
}
"""The decoding variables (on (link, interval), units ``1``) -> their ``comment``: how to read the values."""

UNITS: dict[str, str | None] = {
    "time": "s", "interval": "s", "duration": "s", "node": None, "link": None, "xyz": None, "source": None,
    "receiver": None,
    **{name: NodeTrajectory.ARRAY_UNITS[field][0] for name, field in NODE_ARRAYS.items()},
    **{name: units for name, (_, units, _) in NODE_SCALARS.items()},
    **{name: units for name, (_, units) in LINK_ARRAYS.items()},
    **dict.fromkeys(DECODING_COMMENTS, "1"),
}
"""Every variable and coordinate -> its ``units`` attribute (None: text, which has none)."""


@dataclass(frozen=True)
class Variable:
    """One labelled array: its dimensions, values and attributes (``units``, ``long_name``, ...)."""

    dims: tuple[str, ...]
    values: np.ndarray
    attrs: dict[str, str]


def coordinates(solution: Solution) -> dict[str, Variable]:
    """The coordinates of ``solution``: the dimensions ``time``, ``interval``, ``node``, ``link``, ``xyz``,
    then ``duration`` (interval), ``source`` and ``receiver`` (link)."""
    time_s = np.asarray(solution.time_s, dtype=float)
    links = solution.links
    return {
        "time": Variable(("time",), time_s, {"units": "s", "long_name": "time at the grid points", "axis": "T"}),
        "interval": Variable(("interval",), 0.5 * (time_s[1:] + time_s[:-1]),
                             {"units": "s", "long_name": "time at the middle of the interval"}),
        "node": Variable(("node",), _texts(node.id for node in solution.nodes), {"long_name": "node id"}),
        "link": Variable(("link",), _texts(link.name for link in links), {"long_name": "link source->receiver"}),
        "xyz": Variable(("xyz",), _texts(("x", "y", "z")), {"long_name": "Cartesian coordinate"}),
        "duration": Variable(("interval",), np.diff(time_s), {"units": "s", "long_name": "duration of the interval"}),
        "source": Variable(("link",), _texts(link.source for link in links),
                           {"long_name": "transmitting node of the link"}),
        "receiver": Variable(("link",), _texts(link.receiver for link in links),
                             {"long_name": "receiving node or access point of the link"}),
    }


DIMENSIONS = ("time", "interval", "node", "link", "xyz")
"""The coordinates that are dimensions, in order."""


def data_variables(solution: Solution) -> dict[str, Variable]:
    """The data variables of ``solution``: per node its arrays (:data:`NODE_ARRAYS`) and amounts
    (:data:`NODE_SCALARS`), per link its power and rate (:data:`LINK_ARRAYS`) and the SIC decoding
    (:data:`DECODING_COMMENTS`)."""
    points, intervals = len(solution.time_s), len(solution.time_s) - 1
    nodes, links = solution.nodes, solution.links
    variables = {}
    for name, attribute in NODE_ARRAYS.items():
        units, grid = NodeTrajectory.ARRAY_UNITS[attribute]
        dims = ("node", "time" if grid == "nodes" else "interval") + (("xyz",) if name == "position" else ())
        shape = (len(nodes), points if grid == "nodes" else intervals) + ((3,) if name == "position" else ())
        values = np.array([getattr(node, attribute) for node in nodes], dtype=float).reshape(shape)
        variables[name] = Variable(dims, values, {"units": units, "long_name": LONG_NAMES[name]})
    for name, (attribute, units, long_name) in NODE_SCALARS.items():
        values = np.array([getattr(node, attribute) for node in nodes], dtype=float)
        variables[name] = Variable(("node",), values, {"units": units, "long_name": long_name})
    for name, (attribute, units) in LINK_ARRAYS.items():
        values = np.array([getattr(link, attribute) for link in links], dtype=float).reshape(len(links), intervals)
        variables[name] = Variable(("link", "interval"), values, {"units": units, "long_name": LONG_NAMES[name]})
    variables["decoding_rank"] = Variable(("link", "interval"), decoding_rank(solution), {
        "units": "1", "long_name": "SIC decoding rank of the source at the receiver (0 = decoded first)",
        "comment": DECODING_COMMENTS["decoding_rank"]})
    variables["sic_priority"] = Variable(("link", "interval"), sic_priority(solution), {
        "units": "1", "long_name": "SIC priority of the source at the receiver (share decoded last)",
        "comment": DECODING_COMMENTS["sic_priority"]})
    return variables


def attributes(solution: Solution) -> dict[str, Any]:
    """The global attributes of ``solution``'s dataset: ``Conventions``, ``title``, scenario, status, method,
    certified_global (0/1), total_J, transmit_J, propulsion_J, failures (one per line, empty if verified)."""
    return {
        "Conventions": CONVENTIONS,
        "title": f"aerocomm result: {solution.scenario}",
        "scenario": solution.scenario,
        "status": solution.status,
        "method": solution.method,
        "certified_global": np.int8(solution.certified_global),
        "total_J": float(solution.total_J),
        "transmit_J": float(solution.transmit_J),
        "propulsion_J": float(solution.propulsion_J),
        "failures": "\n".join(solution.failures),
    }


def decoding_rank(solution: Solution) -> np.ndarray:
    """Per link and interval (L x K), its source's SIC rank at its receiver: 0 = decoded first; NaN where it
    sends nothing or the receiver hears a single transmitter."""
    rank = np.full((len(solution.links), len(solution.time_s) - 1), np.nan)
    for order in solution.decoding:
        for column, row in enumerate(_rows(solution, order)):
            if row is not None:
                rank[row] = order.rank[:, column]
    return rank


def sic_priority(solution: Solution) -> np.ndarray:
    """Per link and interval (L x K), for receivers with two transmitters, the share of the time-sharing in
    which its source is decoded last: rho(t) for the first transmitter, 1 - rho(t) for the second; NaN
    elsewhere (see :data:`DECODING_COMMENTS`)."""
    priority = np.full((len(solution.links), len(solution.time_s) - 1), np.nan)
    for order in solution.decoding:
        rows = _rows(solution, order)
        if order.rho is not None and len(rows) == 2 and None not in rows:
            priority[rows[0]] = order.rho
            priority[rows[1]] = 1.0 - np.asarray(order.rho, dtype=float)
    return priority


def _rows(solution: Solution, order) -> list[int | None]:
    """The row (link index) of each of ``order``'s transmitters' links to its receiver (None: no such link)."""
    row = {(link.source, link.receiver): index for index, link in enumerate(solution.links)}
    return [row.get((transmitter, order.receiver)) for transmitter in order.transmitters]


def _texts(values) -> np.ndarray:
    return np.array(list(values), dtype=object)
