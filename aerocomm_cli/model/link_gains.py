"""The channel gains of links at the midpoints of a problem's intervals, as the methods plan with them.

Every method holds a link's channel constant over an interval, at its value where the link's ends
are at the interval's midpoint (:mod:`aerocomm_cli.verification.verify` bounds the error between
midpoints).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from aerocomm_cli.model.problem import Problem


def midpoint_gains(problem: Problem, links: Sequence[tuple[str, str]]) -> np.ndarray:
    """Channel gain ``eta`` [-] of each link at the midpoint of each of the problem's K intervals, every
    node at the middle of each of K equal stretches of its path (:meth:`NodeSpec.cell_midpoints_m`;
    a static node at its place): a node at constant speed on the time grid, or the cells of the
    position-domain methods.

    ``eta`` is the problem's channel between the link's ends (:class:`~aerocomm_cli.model.channel.Channel`:
    free space ``G d^(-2 alpha)``, with ``G`` the antenna gain [-], ``d`` the distance between the ends
    [m] and ``alpha`` the path-loss exponent [-], or the probabilistic LoS model, times the outage factor
    under fading), or the gain of the link's gain map where it has one (:meth:`Problem.link_gain`).

    Parameters
    ----------
    problem
        Its nodes, access points, radio and number of intervals K.
    links
        ``(source, receiver)`` pairs; a receiver is an access point or a node.

    Returns
    -------
    np.ndarray
        L x K gains [-], one row per link in the order given.
    """
    K = problem.intervals
    along_m = {node.id: node.cell_midpoints_m(K) for node in problem.nodes}
    gains = np.empty((len(links), K))
    for row, (source, receiver) in enumerate(links):
        gains[row] = problem.link_gain(source, receiver, along_m[source], along_m.get(receiver, 0.0))
    return gains
