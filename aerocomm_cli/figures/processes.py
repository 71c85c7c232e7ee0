"""The processes that draw figures (:mod:`aerocomm_cli.figures.drawing` starts them ahead,
:func:`aerocomm_cli.figures.plots.write_figures` in pools): how each starts, and the error when one dies.
This module does not import matplotlib.
"""

from __future__ import annotations

import signal
from pathlib import Path

from aerocomm_cli.core.processes import die_with
from aerocomm_cli.errors import OutputError


def died(folder: str | Path) -> OutputError:
    """The error of a process drawing the figures for ``folder`` that died."""
    return OutputError(f"cannot write the figures into {folder}: a process drawing them died")


def start_drawing_process(parent: int) -> None:
    """In a process that draws, forked by ``parent``: die with it, and at Ctrl-C, silently.

    Ctrl-C reaches every process of the terminal's group; the parent reports it, the others
    end without a traceback of their own (SIGINT's default action).
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    die_with(parent, watch=False)
