"""Which figures a solution has, by family, and how they are asked for: without matplotlib.

``aerocomm solve`` and ``aerocomm plot`` check ``--figures`` and ``--dpi`` before they solve or
read anything, so this module imports nothing that draws (:mod:`aerocomm_cli.figures.plots` draws).
The families themselves, and the names of their files, are :data:`aerocomm_cli.io.files.FIGURE_FAMILIES`.
"""

from __future__ import annotations

from collections.abc import Iterable

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.io.files import FIGURE_FAMILIES

PER_NODE_MOST = 8
"""By default a solution of up to this many nodes has a figure per node (``node``); beyond, one
figure of all nodes (``nodes``): 31 figures of a 16-node swarm take three times its solve to draw."""
PER_RECEIVER_MOST = 8
"""By default up to this many receivers of two or more transmitters have figures of their own
(``mac``, ``capacity_region``); beyond, one figure of all of them (``multiple_access``)."""
DPI_RANGE = (50, 600)
"""Resolutions ``--dpi`` accepts [dots per inch]: below 50 the text is unreadable; 600 is print
quality, and a figure of 8.5 x 8 inch already 24 megapixels."""
DEFAULT_DPI = 110
"""The resolution of figures when ``--dpi`` is not given [dots per inch]."""


def default_families(nodes: int, receivers: int, channel: bool = False) -> tuple[str, ...]:
    """The families written when none are asked for, for ``nodes`` nodes and ``receivers`` receivers
    of two or more transmitters: a figure per node and per receiver while there are few
    (:data:`PER_NODE_MOST`, :data:`PER_RECEIVER_MOST`), figures of all of them beyond; with ``channel``
    (a channel other than the paper's free space, or fading) the channel figure too."""
    per_node = ("node",) if nodes <= PER_NODE_MOST else ("nodes",)
    per_receiver = ("mac", "capacity_region") if receivers <= PER_RECEIVER_MOST else ("multiple_access",)
    return (*per_node, "buffers", "geometry", "energy", *per_receiver, *(("channel",) if channel else ()))


def parse_families(texts: Iterable[str]) -> tuple[str, ...] | None:
    """The families of ``--figures NAME,...`` (repeatable), in the order of :data:`FIGURE_FAMILIES`;
    None where none are given (the default, :func:`default_families`).

    Raises
    ------
    ScenarioError
        Naming ``--figures``, for a name that is no family, with the valid ones.
    """
    texts = list(texts)
    if not texts:
        return None
    names = [name.strip() for text in texts for name in text.split(",") if name.strip()]
    if not names:
        raise ScenarioError("--figures", f"expected names of figures: {', '.join(FIGURE_FAMILIES)}")
    unknown = [name for name in names if name not in FIGURE_FAMILIES]
    if unknown:
        raise ScenarioError("--figures", f"no figure {unknown[0]!r}; the figures are {', '.join(FIGURE_FAMILIES)}")
    return tuple(family for family in FIGURE_FAMILIES if family in names)


def parse_figure_options(figures: Iterable[str], dpi: str | None, *, no_plots: bool = False,
                         at: Iterable[str] = ()) -> tuple[tuple[str, ...] | None, int]:
    """``--figures`` and ``--dpi`` of ``solve`` (with its ``--no-plots``) or ``plot`` (with its
    ``--at``): the families (:func:`parse_families`) and the resolution (:func:`parse_dpi`).

    Raises
    ------
    ScenarioError
        For a bad value, or for ``--figures`` with ``--no-plots``, or ``--at`` with figures that
        leave out the capacity regions it is for.
    """
    families, resolution = parse_families(figures), parse_dpi(dpi)
    if no_plots and families:
        raise ScenarioError("--figures", "give at most one of --figures and --no-plots")
    if list(at) and families and "capacity_region" not in families:
        raise ScenarioError("--at", "the instants are those of the capacity-region figures, "
                            "which --figures leaves out")
    return families, resolution


def parse_dpi(text: str | None) -> int:
    """The resolution of ``--dpi N`` [dots per inch]; :data:`DEFAULT_DPI` where not given.

    Raises
    ------
    ScenarioError
        Naming ``--dpi``, for anything but a whole number within :data:`DPI_RANGE`.
    """
    if text is None:
        return DEFAULT_DPI
    low, high = DPI_RANGE
    try:
        dpi = int(text.strip())
    except ValueError:
        raise ScenarioError("--dpi", f"expected a whole number of dots per inch, {low} to {high}, "
                            f"got {text!r}") from None
    if not low <= dpi <= high:
        raise ScenarioError("--dpi", f"expected {low} to {high} dots per inch, got {dpi}")
    return dpi
