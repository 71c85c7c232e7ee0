"""Figures of a solution: the paper's Figures 3 and 4, and more, by name; drawn and written.

Plotting reads only a :class:`~aerocomm_cli.model.solution.Solution` and the
:class:`~aerocomm_cli.model.problem.Problem` it solved (both restored from a result
file by :func:`aerocomm_cli.io.hdf5.read_solution`), never solver objects. The figures are
drawn by :mod:`aerocomm_cli.figures.node`, :mod:`aerocomm_cli.figures.geometry`,
:mod:`aerocomm_cli.figures.mac` and :mod:`aerocomm_cli.figures.network`, in the style of
:mod:`aerocomm_cli.figures.base`; this module says which figures a solution has (by family,
:mod:`aerocomm_cli.figures.names`) and writes them, in processes of their own where it can.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

from aerocomm_cli.figures.processes import died, start_drawing_process
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.figures.base import FORMATS, save_figure, style
from aerocomm_cli.io.files import figure_files  # noqa: F401 - re-exported
from aerocomm_cli.figures.channel import channel_figure
from aerocomm_cli.figures.geometry import geometry_figure
from aerocomm_cli.figures.names import DEFAULT_DPI, FIGURE_FAMILIES, PER_NODE_MOST, PER_RECEIVER_MOST, default_families
from aerocomm_cli.figures.mac import capacity_region_figure, capacity_region_receivers, mac_figure, multiple_access
from aerocomm_cli.figures.network import multiple_access_figure, nodes_figure
from aerocomm_cli.figures.node import buffers_figure, energy_figure, node_figure
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.core.processes import FORKING
from aerocomm_cli.model.solution import Solution

__all__ = ["FORMATS", "PER_NODE_MOST", "PER_RECEIVER_MOST", "buffers_figure", "capacity_region_figure", "channel_figure",
           "capacity_region_receivers", "draw", "energy_figure", "figure_makers", "geometry_figure", "mac_figure",
           "multiple_access", "multiple_access_figure", "node_figure", "nodes_figure", "require_figures", "save_figure",
           "write_figures"]


def figure_makers(solution: Solution, problem: Problem, region_minutes: tuple[float, ...] = (),
                  families: tuple[str, ...] | None = None) -> dict[str, Callable[[], Figure]]:
    """The figures of ``families`` that apply to ``solution``, by name, as functions that draw them.

    Parameters
    ----------
    solution, problem
        A solution and the problem it solved.
    region_minutes
        The instants [min] of the capacity-region figures (default: three where both transmit).
    families
        Names of :data:`~aerocomm_cli.figures.names.FIGURE_FAMILIES`; by default those of
        :func:`~aerocomm_cli.figures.names.default_families` (a swarm gets its nodes and receivers
        at a glance instead of a figure each).
    """
    receivers = multiple_access(solution)
    if families is None:
        families = default_families(len(solution.nodes), len(receivers), channel=not problem.channel.default)
    with_region = capacity_region_receivers(solution)
    figures: dict[str, Callable[[], Figure]] = {}
    for family in FIGURE_FAMILIES:  # in this order, whatever the order asked
        if family not in families:
            continue
        if family == "node":
            for node in solution.nodes:
                figures[f"node_{node.id}"] = lambda node_id=node.id: node_figure(solution, problem, node_id)
        elif family == "mac":
            for order in receivers:
                figures[f"mac_{order.receiver}"] = lambda receiver=order.receiver: mac_figure(solution, problem,
                                                                                              receiver)
        elif family == "capacity_region":
            for receiver in with_region:
                figures[f"capacity_region_{receiver}"] = (
                    lambda receiver=receiver: capacity_region_figure(solution, problem, receiver,
                                                                     minutes=region_minutes))
        elif family == "multiple_access":
            if receivers:
                figures[family] = lambda: multiple_access_figure(solution, problem)
        else:
            figures[family] = lambda draw=_WHOLE[family]: draw(solution, problem)
    return figures


def require_figures(solution: Solution, problem: Problem, families: tuple[str, ...] | None) -> None:
    """Check that ``families`` asked for (None: the default) include a figure of ``solution``.

    Raises
    ------
    ScenarioError
        Naming ``--figures``, with the figures the solution has.
    """
    if families and not figure_makers(solution, problem, families=families):
        raise ScenarioError("--figures", f"this result has no figure of {', '.join(families)} "
                            f"(its figures: {', '.join(figure_makers(solution, problem))})")


_WHOLE = {"nodes": nodes_figure, "buffers": buffers_figure, "geometry": geometry_figure, "energy": energy_figure,
          "channel": channel_figure}
"""The families of one figure for the whole solution, by the function that draws it."""


def draw(make: Callable[[], Figure], dpi: int = DEFAULT_DPI) -> Figure:
    """One figure of :func:`figure_makers`, drawn in the project's style at ``dpi`` [dots per inch]."""
    with matplotlib.rc_context(style(dpi)):
        return make()


def write_figures(solution: Solution, problem: Problem, folder: str | Path, fmt: str = "png",
                  region_minutes: tuple[float, ...] = (), workers: int = 1, families: tuple[str, ...] | None = None,
                  dpi: int = DEFAULT_DPI) -> list[Path]:
    """Write the figures of ``families`` that apply to ``solution`` into ``folder`` (:func:`save_figure`).

    Parameters
    ----------
    solution, problem
        A solution and the problem it solved.
    folder
        Where the figures go, as ``<name>.<fmt>``.
    fmt
        ``png``, ``pdf`` or ``svg`` (:data:`FORMATS`).
    region_minutes
        The instants of the capacity-region figures [min], as in :func:`figure_makers`.
    workers
        Figures drawn at once: above 1, by processes forked from this one (matplotlib is loaded
        already), a figure per task, as drawing is most of what a short ``solve`` does. They die
        with this process, and at Ctrl-C. Where this process cannot fork (not Linux), or no pool
        of processes can be made, they are drawn here one after the other. Forking a process that
        runs threads (Jupyter, Dask) can deadlock the child: there, keep 1.
    families
        The figure families to write, as in :func:`figure_makers` (by default those that suit the
        size of the network).
    dpi
        Resolution [dots per inch]: of PNGs, and of what PDFs and SVGs hold as images.

    Returns
    -------
    The paths written, in the order of :func:`figure_makers`.

    Raises
    ------
    OutputError
        If a figure cannot be written, or a drawing process dies.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    makers = figure_makers(solution, problem, region_minutes, families)
    targets = {name: Path(folder) / f"{name}.{fmt}" for name in makers}
    workers = min(workers, len(makers))
    pool = None
    if workers > 1 and FORKING:
        try:  # the processes start with the solution in memory: a task is a figure's name
            pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                       initializer=_start_drawing,
                                       initargs=(os.getpid(), solution, problem, region_minutes, families))
        except OSError:  # no semaphores for its queues (a container without /dev/shm)
            pass
    if pool is None:
        return [save_figure(make, targets[name], dpi=dpi) for name, make in makers.items()]
    try:
        tasks = [pool.submit(_write_figure, name, target, dpi) for name, target in targets.items()]
        return [task.result() for task in tasks]
    except BrokenProcessPool:
        raise died(folder) from None
    finally:  # after an error (or Ctrl-C), the figures not begun are not drawn
        pool.shutdown(cancel_futures=True)


_drawn: dict[str, Callable[[], Figure]] = {}
"""In a process of :func:`write_figures`' pool: the figures it may be asked to draw, by name."""


def _start_drawing(parent: int, solution: Solution, problem: Problem, region_minutes: tuple[float, ...],
                   families: tuple[str, ...] | None) -> None:
    """A process of :func:`write_figures`' pool: die with ``parent``, and know the figures it draws."""
    start_drawing_process(parent)
    _drawn.update(figure_makers(solution, problem, region_minutes, families))


def _write_figure(name: str, target: Path, dpi: int) -> Path:
    """One task of :func:`write_figures`: the figure ``name`` written to ``target``."""
    return save_figure(_drawn[name], target, dpi=dpi)
