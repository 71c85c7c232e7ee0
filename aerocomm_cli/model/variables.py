"""A solution as labelled arrays: the one table of the variables ``solution.h5`` stores at its root
(:mod:`aerocomm_cli.io.hdf5`) and :func:`aerocomm_cli.io.frames.to_xarray` returns, and the arrays
themselves.

:data:`VARIABLES` says, once per variable, its name, dimensions, units, CF ``long_name`` and the record
field it is read from; the HDF5 layout, the tidy tables of :func:`aerocomm_cli.io.frames.to_dataframes`,
the per-node part of ``summary.json`` and its schema are derived from it. So
``xarray.open_dataset("solution.h5", engine="h5netcdf")`` and ``solution.to_xarray()`` hold the same
variables. Dimensions (see the grid convention of :mod:`aerocomm_cli.model.solution`):

* ``time``: the K+1 grid points [s]; ``interval``: the K intervals, labelled by their mid-times [s],
  with ``duration`` [s];
* ``node``: the node ids; ``link``: ``"source->receiver"``, with ``source`` and ``receiver``;
* ``xyz``: ``"x"``, ``"y"``, ``"z"``.

The text coordinates (ids, labels) have no ``units`` (CF: text has none); every other variable has
``units`` and ``long_name``. Nothing here needs xarray or h5py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from aerocomm_cli.model.solution import DecodingOrder, Solution

CONVENTIONS = "CF-1.10"
"""The metadata conventions the variables follow (the ``Conventions`` attribute of ``solution.h5``)."""


@dataclass(frozen=True)
class Variable:
    """What is known of one stored variable or coordinate, whatever holds its values.

    Attributes
    ----------
    name : str
        Its name in ``solution.h5`` (format 4, at the root) and in ``Solution.to_xarray()``.
    dims : tuple[str, ...]
        Its dimensions, in order (of :data:`DIMENSIONS`).
    units : str or None
        Its CF ``units`` attribute; None for text, which has none.
    long_name : str
        Its CF ``long_name`` attribute.
    field : str or None
        The field of the record that holds its values, and its column in the tidy tables: of
        :class:`~aerocomm_cli.model.solution.NodeTrajectory` for a variable on ``node``, of
        :class:`~aerocomm_cli.model.solution.LinkTrajectory` on ``link``; None where the values are
        computed from the solution (the coordinates, the decoding).
    description : str
        The sentence, with units, that describes it in ``summary.json``'s schema; empty where
        ``summary.json`` does not hold it.
    comment : str
        Its CF ``comment`` attribute, how to read its values; empty for none.
    axis : str
        Its CF ``axis`` attribute (``T`` for time); empty for none.
    """

    name: str
    dims: tuple[str, ...]
    units: str | None
    long_name: str
    field: str | None = None
    description: str = ""
    comment: str = ""
    axis: str = ""

    def attrs(self) -> dict[str, str]:
        """Its CF attributes: ``units`` (not for text), ``long_name``, and ``axis`` and ``comment`` where set."""
        return {**({"units": self.units} if self.units is not None else {}), "long_name": self.long_name,
                **({"axis": self.axis} if self.axis else {}), **({"comment": self.comment} if self.comment else {})}


VARIABLES: dict[str, Variable] = {variable.name: variable for variable in (
    Variable("time", ("time",), "s", "time at the grid points", axis="T"),
    Variable("interval", ("interval",), "s", "time at the middle of the interval"),
    Variable("node", ("node",), None, "node id"),
    Variable("link", ("link",), None, "link source->receiver"),
    Variable("xyz", ("xyz",), None, "Cartesian coordinate"),
    Variable("duration", ("interval",), "s", "duration of the interval"),
    Variable("source", ("link",), None, "transmitting node of the link"),
    Variable("receiver", ("link",), None, "receiving node or access point of the link"),
    Variable("distance", ("node", "time"), "m", "distance flown along the path", "distance_m"),
    Variable("position", ("node", "time", "xyz"), "m", "position (x, y, z)", "position_m"),
    Variable("speed", ("node", "time"), "m/s", "speed (speed[0] = initial speed; speed[k+1] is flown on interval k)",
             "speed_mps"),
    Variable("buffer", ("node", "time"), "bit", "data in the buffer", "buffer_bits"),
    Variable("power", ("node", "interval"), "W", "transmit power, summed over outgoing links", "power_W"),
    Variable("rate", ("node", "interval"), "bit/s", "transmission rate, summed over outgoing links", "rate_bps"),
    Variable("thrust", ("node", "interval"), "N",
             "thrust (force whose work over the interval is its propulsion energy)", "thrust_N"),
    Variable("data", ("node",), "bit", "data to offload, initially in the buffer", "data_bits",
             "data to offload, initially in the buffer [bit]"),
    Variable("delivered", ("node",), "bit", "data delivered to access points (own and relayed)", "delivered_bits",
             "data it sent to access points, its own and relayed [bit]"),
    Variable("relayed", ("node",), "bit", "data received from other nodes", "relayed_bits",
             "data it received from other nodes [bit]"),
    Variable("transmit_energy", ("node",), "J", "transmit energy", "transmit_J",
             "transmit energy over the node's links [J]"),
    Variable("propulsion_energy", ("node",), "J", "propulsion energy", "propulsion_J",
             "drag work plus the change of kinetic energy [J]; 0 for a static node"),
    Variable("extra_propulsion_energy", ("node",), "J",
             "propulsion energy above flying the path at the one constant speed that fits", "extra_propulsion_J",
             "propulsion above flying the same path at the one constant speed that fits the horizon [J]; 0 for a "
             "static node"),
    Variable("link_power", ("link", "interval"), "W", "transmit power on the link", "power_W"),
    Variable("link_rate", ("link", "interval"), "bit/s", "transmission rate on the link", "rate_bps"),
    Variable("decoding_rank", ("link", "interval"), "1",
             "SIC decoding rank of the source at the receiver (0 = decoded first)",
             comment="0 = decoded first (against the most interference), n-1 = decoded last; NaN where the source "
                     "sends nothing or the receiver hears a single transmitter"),
    Variable("sic_priority", ("link", "interval"), "1",
             "SIC priority of the source at the receiver (share decoded last)",
             comment="receivers with two transmitters: the share of the time-sharing in which the source is "
                     "decoded last; the paper's rho(t), the operating point rho R(1) + (1 - rho) R(2), on the "
                     "link of the receiver's first transmitter and 1 - rho(t) on its second's; NaN elsewhere and "
                     "where not both send"),
)}
"""Every variable and coordinate of a solution, by name, in the order ``solution.h5`` and ``to_xarray()``
list them: the coordinates, then per node its arrays and amounts, then per link its arrays."""

DIMENSIONS = ("time", "interval", "node", "link", "xyz")
"""The coordinates that are dimensions, in order."""
COORDINATES = (*DIMENSIONS, "duration", "source", "receiver")
"""The variables that are coordinates: the dimensions, then ``duration`` (interval), ``source`` and
``receiver`` (link)."""
NODE_ARRAYS = tuple(variable for variable in VARIABLES.values() if variable.dims[0] == "node" and variable.field
                    and len(variable.dims) > 1)
"""The variables on (node, time) or (node, interval), read from a :class:`NodeTrajectory` array."""
NODE_AMOUNTS = tuple(variable for variable in VARIABLES.values() if variable.dims == ("node",) and variable.field)
"""The variables on (node), read from a :class:`NodeTrajectory` amount."""
SUMMARY_NODE_AMOUNTS = tuple(sorted(NODE_AMOUNTS, key=lambda variable: variable.units != "J"))
"""The amounts of a node in ``summary.json``, in its order: the energies [J], then the data [bit]."""
LINK_ARRAYS = tuple(variable for variable in VARIABLES.values() if variable.dims[0] == "link" and variable.field)
"""The variables on (link, interval), read from a :class:`LinkTrajectory` array."""
UNITS: dict[str, str | None] = {name: variable.units for name, variable in VARIABLES.items()}
"""Every variable and coordinate -> its ``units`` attribute (None: text, which has none)."""


@dataclass(frozen=True)
class LabelledArray:
    """One variable's values with its dimensions and attributes (``units``, ``long_name``, ...)."""

    dims: tuple[str, ...]
    values: np.ndarray
    attrs: dict[str, str]


def coordinates(solution: Solution) -> dict[str, LabelledArray]:
    """The coordinates of ``solution`` (:data:`COORDINATES`)."""
    time_s = np.asarray(solution.time_s, dtype=float)
    links = solution.links
    values = {
        "time": time_s,
        "interval": 0.5 * (time_s[1:] + time_s[:-1]),
        "node": _texts(node.id for node in solution.nodes),
        "link": _texts(link.name for link in links),
        "xyz": _texts(("x", "y", "z")),
        "duration": np.diff(time_s),
        "source": _texts(link.source for link in links),
        "receiver": _texts(link.receiver for link in links),
    }
    return {name: LabelledArray(VARIABLES[name].dims, values[name], VARIABLES[name].attrs()) for name in COORDINATES}


def data_variables(solution: Solution) -> dict[str, LabelledArray]:
    """The data variables of ``solution``: per node its arrays (:data:`NODE_ARRAYS`) and amounts
    (:data:`NODE_AMOUNTS`), per link its power and rate (:data:`LINK_ARRAYS`) and the SIC decoding
    (:func:`decoding_rank`, :func:`sic_priority`)."""
    sizes = {"time": len(solution.time_s), "interval": len(solution.time_s) - 1, "node": len(solution.nodes),
             "link": len(solution.links), "xyz": 3}
    values = {"decoding_rank": decoding_rank(solution), "sic_priority": sic_priority(solution)}
    for variable in NODE_ARRAYS + NODE_AMOUNTS + LINK_ARRAYS:
        records = solution.nodes if variable.dims[0] == "node" else solution.links
        values[variable.name] = np.array([getattr(record, variable.field) for record in records], dtype=float
                                         ).reshape(tuple(sizes[dim] for dim in variable.dims))
    return {name: LabelledArray(variable.dims, values[name], variable.attrs())
            for name, variable in VARIABLES.items() if name not in COORDINATES}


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
    elsewhere (the ``comment`` of ``VARIABLES["sic_priority"]``)."""
    priority = np.full((len(solution.links), len(solution.time_s) - 1), np.nan)
    for order in solution.decoding:
        rows = _rows(solution, order)
        if order.rho is not None and len(rows) == 2 and None not in rows:
            priority[rows[0]] = order.rho
            priority[rows[1]] = 1.0 - np.asarray(order.rho, dtype=float)
    return priority


def _rows(solution: Solution, order: DecodingOrder) -> list[int | None]:
    """The row (link index) of each of ``order``'s transmitters' links to its receiver (None: no such link)."""
    row = {(link.source, link.receiver): index for index, link in enumerate(solution.links)}
    return [row.get((transmitter, order.receiver)) for transmitter in order.transmitters]


def _texts(values) -> np.ndarray:
    return np.array(list(values), dtype=object)
