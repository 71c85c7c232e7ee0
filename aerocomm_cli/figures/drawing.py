"""A drawing process started ahead: matplotlib loads while the solve runs.

matplotlib takes about 0.4 s to import, as long as a short solve takes from start to end, and
the second core has nothing to do meanwhile. ``aerocomm solve`` forks a :class:`FigureProcess`
before it reads the scenario: the process loads :mod:`aerocomm_cli.figures.plots` while this one reads,
solves and writes ``solution.h5``, then draws the figures it is given, in processes of its own
(:func:`aerocomm_cli.figures.plots.write_figures`). This module does not import matplotlib.

Every process here dies with its parent (:func:`aerocomm_cli.core.processes.die_with`), and Ctrl-C
ends them at once and silently: the parent alone reports it.
"""

from __future__ import annotations

import multiprocessing
import os
import traceback
from multiprocessing.connection import wait
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aerocomm_cli.errors import AerocommError
from aerocomm_cli.figures.names import DEFAULT_DPI
from aerocomm_cli.core.processes import FORKING
from aerocomm_cli.figures.processes import died, start_drawing_process

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

    from aerocomm_cli.model.problem import Problem
    from aerocomm_cli.model.solution import Solution


class FigureProcess:
    """A process, forked on construction, that loads matplotlib and then draws one set of figures.

    Where this process cannot fork (not Linux) nothing is started, and :meth:`write_figures`
    draws here. Use it as a context manager, or :meth:`close` it: a process never asked to draw
    is stopped, whatever it is loading. Forking a process that runs threads (a Jupyter kernel,
    a Dask client) can deadlock the child: there, draw in the process itself.

    Parameters
    ----------
    workers
        Processes that then draw the figures at once (:func:`aerocomm_cli.figures.plots.write_figures`).
    """

    def __init__(self, workers: int = 1) -> None:
        self.workers = workers
        self._drawn = False
        self._process: Any = None
        self._connection: Connection | None = None
        if FORKING:  # the process starts with what this one has loaded
            context = multiprocessing.get_context("fork")
            self._connection, theirs = context.Pipe()
            # not a daemon: it forks the processes that draw
            process = context.Process(target=_serve, args=(theirs, self._connection, os.getpid()),
                                      name="aerocomm-figures")
            try:
                process.start()
            except OSError:  # no process to spare (a process limit, no memory): draw here
                self._connection.close()
                self._connection = None
            else:
                self._process = process
            theirs.close()

    def write_figures(self, solution: Solution, problem: Problem, folder: str | Path, fmt: str = "png",
                      region_minutes: tuple[float, ...] = (), families: tuple[str, ...] | None = None,
                      dpi: int = DEFAULT_DPI) -> list[Path]:
        """:func:`aerocomm_cli.figures.plots.write_figures` with :attr:`workers`, in the process started ahead.

        Raises
        ------
        OutputError
            If a figure cannot be written, or a process that draws dies.
        RuntimeError
            If it has drawn before: a FigureProcess draws one set of figures.
        """
        if self._drawn:
            raise RuntimeError("a FigureProcess draws one set of figures")
        self._drawn = True
        task = (solution, problem, folder, fmt, region_minutes, self.workers, families, dpi)
        if self._process is None:
            return _write_figures(*task)
        connection, self._connection = self._connection, None
        try:
            connection.send(task)  # waits for the process to read it, once it has loaded matplotlib
            # the reply, or the process's end: a process that dies leaves its pipe open in those it forked
            replied = connection in wait([connection, self._process.sentinel])
            reply = connection.recv() if replied else None
        except (EOFError, OSError):  # the process died
            reply = None
        except BaseException:  # Ctrl-C: the drawing stops with this process, whatever it was at
            self._process.terminate()
            raise
        finally:
            connection.close()
            self._process.join()
        if reply is None:
            raise died(folder)
        failed, value, remote_traceback = reply
        if not failed:
            return value
        if isinstance(value, AerocommError):
            raise value
        raise value from _RemoteTraceback(remote_traceback)

    def close(self) -> None:
        """Stop the process if it was never asked to draw; wait for it otherwise."""
        if self._process is None:
            return
        if self._connection is not None:  # never asked: it may still be loading matplotlib
            self._connection.close()
            self._connection = None
            self._process.terminate()
        self._process.join()

    def __enter__(self) -> FigureProcess:
        return self

    def __exit__(self, *exception: object) -> None:
        self.close()


class _RemoteTraceback(Exception):
    """The traceback of an error in the drawing process, as its cause in this one."""

    def __str__(self) -> str:
        return f"\n{self.args[0]}"


def _write_figures(solution: Solution, problem: Problem, folder: str | Path, fmt: str,
                   region_minutes: tuple[float, ...], workers: int, families: tuple[str, ...] | None,
                   dpi: int) -> list[Path]:
    from aerocomm_cli.figures.plots import write_figures

    return write_figures(solution, problem, folder, fmt, region_minutes, workers=workers, families=families, dpi=dpi)


def _serve(mine: Connection, parents: Connection, parent: int) -> None:
    """The drawing process: load matplotlib, wait for one task, draw it, send back the paths or the
    error (with its traceback: a bug is shown where it happened). A parent that dies closes the pipe,
    which ends the wait or the reply, and kills this process."""
    start_drawing_process(parent)
    parents.close()
    import aerocomm_cli.figures.plots  # noqa: F401 - what this process is for: the 0.4 s import, ahead

    try:
        task = mine.recv()
    except (EOFError, OSError):  # never asked
        return
    try:
        reply = (False, _write_figures(*task), None)
    except Exception as error:  # noqa: BLE001 - raised again in the parent
        reply = (True, error, traceback.format_exc())
    try:
        mine.send(reply)
    except (EOFError, OSError):  # the parent is gone
        pass
    except Exception:  # noqa: BLE001 - an error that does not pickle: its text does
        mine.send((True, RuntimeError(f"{type(reply[1]).__name__}: {reply[1]}"), reply[2]))
