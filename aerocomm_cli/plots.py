"""Figures of a solution: the paper's Figures 3 and 4, and more, by name; drawn and written.

Plotting reads only a :class:`~aerocomm_cli.solution.Solution` and the
:class:`~aerocomm_cli.problem.Problem` it solved (both restored from a result
file by :func:`aerocomm_cli.hdf5.read_solution`), never solver objects. The figures are
drawn by :mod:`aerocomm_cli.node_figures`, :mod:`aerocomm_cli.geometry_figures` and
:mod:`aerocomm_cli.mac_figures`, in the style of :mod:`aerocomm_cli.figure_base`; this module
says which figures a solution has and writes them, in processes of their own where it can.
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

from aerocomm_cli.drawing import died, start_drawing_process
from aerocomm_cli.figure_base import FORMATS, STYLE, save_figure
from aerocomm_cli.files import figure_files  # noqa: F401 - re-exported
from aerocomm_cli.geometry_figures import geometry_figure
from aerocomm_cli.mac_figures import capacity_region_figure, capacity_region_receivers, mac_figure, multiple_access
from aerocomm_cli.node_figures import buffers_figure, energy_figure, node_figure
from aerocomm_cli.problem import Problem
from aerocomm_cli.processes import FORKING
from aerocomm_cli.solution import Solution

__all__ = ["FORMATS", "buffers_figure", "capacity_region_figure", "capacity_region_receivers", "draw",
           "energy_figure", "figure_makers", "geometry_figure", "mac_figure", "node_figure", "save_figure",
           "write_figures"]


def figure_makers(solution: Solution, problem: Problem,
                  region_minutes: tuple[float, ...] = ()) -> dict[str, Callable[[], Figure]]:
    """Every figure that applies to ``solution``, by name, as a function that draws it.

    ``region_minutes``: the instants [min] of the capacity-region figures (default: three
    in the first half of the time both transmit).
    """
    figures: dict[str, Callable[[], Figure]] = {}
    for node in solution.nodes:
        figures[f"node_{node.id}"] = lambda node_id=node.id: node_figure(solution, problem, node_id)
    figures["buffers"] = lambda: buffers_figure(solution, problem)
    figures["geometry"] = lambda: geometry_figure(solution, problem)
    figures["energy"] = lambda: energy_figure(solution, problem)
    with_region = capacity_region_receivers(solution)
    for order in multiple_access(solution):
        figures[f"mac_{order.receiver}"] = lambda receiver=order.receiver: mac_figure(solution, problem, receiver)
        if order.receiver in with_region:
            figures[f"capacity_region_{order.receiver}"] = (
                lambda receiver=order.receiver: capacity_region_figure(solution, problem, receiver,
                                                                       minutes=region_minutes)
            )
    return figures


def draw(make: Callable[[], Figure]) -> Figure:
    """One figure of :func:`figure_makers`, drawn in the project's style."""
    with matplotlib.rc_context(STYLE):
        return make()


def write_figures(solution: Solution, problem: Problem, folder: str | Path, fmt: str = "png",
                  region_minutes: tuple[float, ...] = (), workers: int = 1) -> list[Path]:
    """Write every figure that applies to ``solution`` into ``folder`` (:func:`save_figure`).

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
    makers = figure_makers(solution, problem, region_minutes)
    targets = {name: Path(folder) / f"{name}.{fmt}" for name in makers}
    workers = min(workers, len(makers))
    pool = None
    if workers > 1 and FORKING:
        try:
            pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                       initializer=start_drawing_process, initargs=(os.getpid(),))
        except OSError:  # no semaphores for its queues (a container without /dev/shm)
            pass
    if pool is None:
        return [save_figure(make, targets[name]) for name, make in makers.items()]
    try:
        tasks = [pool.submit(_write_figure, solution, problem, region_minutes, name, target)
                 for name, target in targets.items()]
        return [task.result() for task in tasks]
    except BrokenProcessPool:
        raise died(folder) from None
    finally:  # after an error (or Ctrl-C), the figures not begun are not drawn
        pool.shutdown(cancel_futures=True)


def _write_figure(solution: Solution, problem: Problem, region_minutes: tuple[float, ...], name: str,
                  target: Path) -> Path:
    """One task of :func:`write_figures`: the figure ``name`` written to ``target``."""
    return save_figure(figure_makers(solution, problem, region_minutes)[name], target)
