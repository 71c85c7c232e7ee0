"""Reading the trajectories of result files of formats 2 and 3: a group per node, link and receiver.

Layout (format 3; format 2 is the same without the dimension scales, ``long_name`` and the
version attributes, and stores ``certified_global`` as an HDF5 enum)::

    /                 attrs: node_ids (in order), link_names, decoding_receivers, ...
    /time             the K+1 grid points [s]
    /interval         the K interval mid-times [s]; attribute duration_s (K)
    /nodes/<id>/      distance, speed, buffer (K+1), position (K+1 x 3), power, rate, thrust (K);
                      group attrs data_bits, delivered_bits, relayed_bits, transmit_J, propulsion_J,
                      extra_propulsion_J
    /links/<S->R>/    power, rate (K); group attrs source, receiver
    /decoding/<rx>/   attrs transmitters; rank (K x n), rho (K; two transmitters only)

Files of format 4 (:mod:`aerocomm_cli.io.hdf5`) hold the same arrays at the root instead.
"""

from __future__ import annotations

import h5py

from aerocomm_cli.model.variables import NODE_ARRAYS
from aerocomm_cli.io.hdf5_checked import BadPart, array, attribute, group, number, text, texts
from aerocomm_cli.model.solution import DecodingOrder, LinkTrajectory, NodeTrajectory

NODE_DATASETS = NODE_ARRAYS
"""Dataset name in a node's group -> :class:`NodeTrajectory` attribute (the names of format 4's variables)."""
LINK_UNITS = {"power": "W", "rate": "bit/s"}
"""Dataset name in a link's group -> its ``units`` attribute."""
NODE_AMOUNTS = ("data_bits", "delivered_bits", "relayed_bits", "transmit_J", "propulsion_J", "extra_propulsion_J")
"""The attributes of a node's group (and the :class:`NodeTrajectory` fields of the same names)."""


def read_groups(file: h5py.File, points: int
                ) -> tuple[tuple[NodeTrajectory, ...], tuple[LinkTrajectory, ...], tuple[DecodingOrder, ...]]:
    """The nodes, links and decoding orders stored in ``file`` (format 2 or 3) on a grid of ``points`` points.

    Raises
    ------
    BadPart
        Naming the group, dataset or attribute that is missing or of the wrong shape or type.
    """
    intervals = points - 1
    grid = {"nodes": ((points,), f"one value per point of /time: {points}"),
            "intervals": ((intervals,), f"one value per interval of /time: {intervals}")}
    nodes_group = group(file, "nodes")
    nodes = []
    node_ids = texts(attribute(file, "node_ids"), "/@node_ids")
    if len(set(node_ids)) != len(node_ids):
        raise BadPart("/@node_ids", "expected distinct node ids")
    for node_id in node_ids:
        node_group = group(nodes_group, node_id)
        arrays = {}
        for dataset, field in NODE_DATASETS.items():
            shape, meaning = grid[NodeTrajectory.ARRAY_UNITS[field][1]]
            if dataset == "position":
                shape, meaning = (points, 3), f"x, y, z at each point of /time: {points} x 3"
            arrays[field] = array(node_group, dataset, shape, meaning)
        amounts = {name: number(attribute(node_group, name), f"{node_group.name}@{name}") for name in NODE_AMOUNTS}
        nodes.append(NodeTrajectory(id=node_id, **arrays, **amounts))
    links = []
    links_group = file.get("links")
    for name in texts(attribute(file, "link_names"), "/@link_names"):
        if not isinstance(links_group, h5py.Group):
            raise BadPart("/links", "missing group")
        link_group = group(links_group, name)
        shape, meaning = grid["intervals"]
        links.append(LinkTrajectory(text(attribute(link_group, "source"), f"{link_group.name}@source"),
                                    text(attribute(link_group, "receiver"), f"{link_group.name}@receiver"),
                                    array(link_group, "power", shape, meaning),
                                    array(link_group, "rate", shape, meaning)))
    decoding = []
    for receiver in texts(attribute(file, "decoding_receivers"), "/@decoding_receivers"):
        receiver_group = group(group(file, "decoding"), receiver)
        transmitters = texts(attribute(receiver_group, "transmitters"), f"{receiver_group.name}@transmitters")
        rank = array(receiver_group, "rank", (intervals, len(transmitters)),
                     f"one row per interval of /time and a column per transmitter: {intervals} x "
                     f"{len(transmitters)}", finite=False)
        rho = (array(receiver_group, "rho", (intervals,), grid["intervals"][1], finite=False)
               if "rho" in receiver_group else None)
        decoding.append(DecodingOrder(receiver, transmitters, rank, rho))
    return tuple(nodes), tuple(links), tuple(decoding)


def expected_units(file: h5py.File) -> dict[str, str]:
    """The ``units`` attribute of every array of a format 2 or 3 ``file``, by HDF5 path (no leading ``/``)."""
    expected = {"time": "s", "interval": "s", "xyz": "1"}
    for node_id in file.attrs["node_ids"]:
        expected.update({f"nodes/{node_id}/{dataset}": NodeTrajectory.ARRAY_UNITS[field][0]
                         for dataset, field in NODE_DATASETS.items()})
    for name in file.attrs["link_names"]:
        expected.update({f"links/{name}/{dataset}": units for dataset, units in LINK_UNITS.items()})
    for receiver in file.attrs["decoding_receivers"]:
        expected.update({f"decoding/{receiver}/{dataset}": "1" for dataset in ("transmitter", "rank", "rho")
                         if dataset in file["decoding"][str(receiver)]})
    return expected


def node_energies(file: h5py.File) -> list[tuple[float, float]]:
    """``(transmit_J, propulsion_J)`` of every node of a format 2 or 3 ``file``, as stored."""
    return [(float(attrs["transmit_J"]), float(attrs["propulsion_J"]))
            for attrs in (file["nodes"][str(node_id)].attrs for node_id in file.attrs["node_ids"])]
