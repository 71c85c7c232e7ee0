"""Reading the trajectories of result files of formats 2 and 3: a group per node, link and receiver.

Layout (format 3; format 2 is the same without the dimension scales, ``long_name`` and the
version attributes, and stores ``certified_global`` as an HDF5 enum)::

    /                 attrs: node_ids (in order), link_names, decoding_receivers, ...
    /time             the K+1 grid points [s]
    /interval         the K interval mid-times [s]; attribute duration_s (K)
    /nodes/<id>/      distance, speed, buffer (K+1), position (K+1 x 3), power, rate, thrust (K);
                      group attrs data_bits, delivered_bits, relayed_bits, transmit_J, propulsion_J,
                      extra_propulsion_J (the names of format 4's variables on (node, ...) and of the
                      :class:`NodeTrajectory` fields of its amounts)
    /links/<S->R>/    power, rate (K); group attrs source, receiver
    /decoding/<rx>/   attrs transmitters; rank (K x n), rho (K; two transmitters only)

Files of format 4 (:mod:`aerocomm_cli.io.hdf5`) hold the same arrays at the root instead.
"""

from __future__ import annotations

import h5py

from aerocomm_cli.model.variables import LINK_ARRAYS, NODE_AMOUNTS, NODE_ARRAYS
from aerocomm_cli.io.hdf5_checked import BadPart, array, attribute, group, number, text, texts
from aerocomm_cli.model.solution import DecodingOrder, LinkTrajectory, NodeTrajectory

LINK_DATASETS = {variable.name.removeprefix("link_"): variable for variable in LINK_ARRAYS}
"""Dataset name in a link's group (format 4's name without ``link_``) -> its variable."""


def read_groups(file: h5py.File, points: int
                ) -> tuple[tuple[NodeTrajectory, ...], tuple[LinkTrajectory, ...], tuple[DecodingOrder, ...]]:
    """The nodes, links and decoding orders stored in ``file`` (format 2 or 3) on a grid of ``points`` points.

    Raises
    ------
    BadPart
        Naming the group, dataset or attribute that is missing or of the wrong shape or type.
    """
    intervals = points - 1
    grid = {"time": ((points,), f"one value per point of /time: {points}"),
            "interval": ((intervals,), f"one value per interval of /time: {intervals}")}
    nodes_group = group(file, "nodes")
    nodes = []
    node_ids = texts(attribute(file, "node_ids"), "/@node_ids")
    if len(set(node_ids)) != len(node_ids):
        raise BadPart("/@node_ids", "expected distinct node ids")
    for node_id in node_ids:
        node_group = group(nodes_group, node_id)
        arrays = {}
        for variable in NODE_ARRAYS:
            shape, meaning = grid[variable.dims[1]]
            if "xyz" in variable.dims:
                shape, meaning = (points, 3), f"x, y, z at each point of /time: {points} x 3"
            arrays[variable.field] = array(node_group, variable.name, shape, meaning)
        amounts = {amount.field: number(attribute(node_group, amount.field), f"{node_group.name}@{amount.field}")
                   for amount in NODE_AMOUNTS}
        nodes.append(NodeTrajectory(id=node_id, **arrays, **amounts))
    links = []
    links_group = file.get("links")
    for name in texts(attribute(file, "link_names"), "/@link_names"):
        if not isinstance(links_group, h5py.Group):
            raise BadPart("/links", "missing group")
        link_group = group(links_group, name)
        links.append(LinkTrajectory(text(attribute(link_group, "source"), f"{link_group.name}@source"),
                                    text(attribute(link_group, "receiver"), f"{link_group.name}@receiver"),
                                    **{variable.field: array(link_group, dataset, *grid["interval"])
                                       for dataset, variable in LINK_DATASETS.items()}))
    decoding = []
    for receiver in texts(attribute(file, "decoding_receivers"), "/@decoding_receivers"):
        receiver_group = group(group(file, "decoding"), receiver)
        transmitters = texts(attribute(receiver_group, "transmitters"), f"{receiver_group.name}@transmitters")
        rank = array(receiver_group, "rank", (intervals, len(transmitters)),
                     f"one row per interval of /time and a column per transmitter: {intervals} x "
                     f"{len(transmitters)}", finite=False)
        rho = (array(receiver_group, "rho", (intervals,), grid["interval"][1], finite=False)
               if "rho" in receiver_group else None)
        decoding.append(DecodingOrder(receiver, transmitters, rank, rho))
    return tuple(nodes), tuple(links), tuple(decoding)


def expected_units(file: h5py.File) -> dict[str, str]:
    """The ``units`` attribute of every array of a format 2 or 3 ``file``, by HDF5 path (no leading ``/``)."""
    expected = {"time": "s", "interval": "s", "xyz": "1"}
    for node_id in file.attrs["node_ids"]:
        expected.update({f"nodes/{node_id}/{variable.name}": variable.units for variable in NODE_ARRAYS})
    for name in file.attrs["link_names"]:
        expected.update({f"links/{name}/{dataset}": variable.units for dataset, variable in LINK_DATASETS.items()})
    for receiver in file.attrs["decoding_receivers"]:
        expected.update({f"decoding/{receiver}/{dataset}": "1" for dataset in ("transmitter", "rank", "rho")
                         if dataset in file["decoding"][str(receiver)]})
    return expected


def node_energies(file: h5py.File) -> list[tuple[float, float]]:
    """``(transmit_J, propulsion_J)`` of every node of a format 2 or 3 ``file``, as stored."""
    return [(float(attrs["transmit_J"]), float(attrs["propulsion_J"]))
            for attrs in (file["nodes"][str(node_id)].attrs for node_id in file.attrs["node_ids"])]
