"""A drawing process started ahead: matplotlib loads while the solve runs.

matplotlib takes about 0.4 s to import, as long as a short solve takes from start to end, and
the second core has nothing to do meanwhile. ``aerocomm solve`` forks a :class:`FigureProcess`
before it reads the scenario: the process loads :mod:`aerocomm_cli.plots` while this one reads,
solves and writes ``solution.h5``, then draws the figures it is given, in processes of its own
(:func:`aerocomm_cli.plots.write_figures`). This module does not import matplotlib.
"""

from __future__ import annotations

import multiprocessing
import pickle
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aerocomm_cli.errors import OutputError

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

    from aerocomm_cli.problem import Problem
    from aerocomm_cli.solution import Solution


class FigureProcess:
    """A process, forked on construction, that loads matplotlib and then draws one set of figures.

    Where this process cannot fork (not Linux) nothing is started, and :meth:`write_figures`
    draws here. Use it as a context manager, or :meth:`close` it: a process never asked to draw
    is stopped, whatever it is loading.

    Parameters
    ----------
    workers
        Processes that then draw the figures at once (:func:`aerocomm_cli.plots.write_figures`).
    """

    def __init__(self, workers: int = 1) -> None:
        self.workers = workers
        self._process: Any = None
        self._connection: Connection | None = None
        if sys.platform == "linux":  # fork: the process starts with what this one has loaded
            context = multiprocessing.get_context("fork")
            self._connection, theirs = context.Pipe()
            # not a daemon: it forks the processes that draw
            process = context.Process(target=_serve, args=(theirs, self._connection), name="aerocomm-figures")
            try:
                process.start()
            except OSError:  # no process to spare (a process limit, no memory): draw here
                self._connection.close()
                self._connection = None
            else:
                self._process = process
            theirs.close()

    def write_figures(self, solution: Solution, problem: Problem, folder: str | Path, fmt: str = "png",
                      region_minutes: tuple[float, ...] = ()) -> list[Path]:
        """:func:`aerocomm_cli.plots.write_figures` with :attr:`workers`, in the process started ahead.

        Raises
        ------
        OutputError
            If a figure cannot be written, or the drawing process dies.
        """
        task = (solution, problem, folder, fmt, region_minutes, self.workers)
        if self._process is None:
            return _write_figures(*task)
        if self._connection is None:
            raise RuntimeError("a FigureProcess draws once")
        connection, self._connection = self._connection, None
        try:
            connection.send(task)
            failed, value = connection.recv()
        except (EOFError, OSError):
            raise OutputError(f"cannot write the figures into {folder}: the drawing process died") from None
        finally:
            connection.close()
            self._process.join()
        if failed:
            raise value
        return value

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


def _write_figures(solution: Solution, problem: Problem, folder: str | Path, fmt: str,
                   region_minutes: tuple[float, ...], workers: int) -> list[Path]:
    from aerocomm_cli.plots import write_figures

    return write_figures(solution, problem, folder, fmt, region_minutes, workers=workers)


def _serve(mine: Connection, parents: Connection) -> None:
    """The drawing process: load matplotlib, wait for one task, draw it, send back the paths or the error.

    Ctrl-C is the parent's to handle (it stops this process); a parent that dies closes the pipe,
    which ends the wait, or the reply.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parents.close()
    import aerocomm_cli.plots  # noqa: F401 - what this process is for: the 0.4 s import, ahead

    try:
        task = mine.recv()
        try:
            reply = (False, _write_figures(*task))
        except Exception as error:  # noqa: BLE001 - raised again in the parent
            reply = (True, error)
        try:
            mine.send(reply)
        except pickle.PicklingError:
            mine.send((True, RuntimeError(f"drawing the figures failed: {reply[1]!r}")))
    except (EOFError, OSError):  # the parent is gone
        pass
