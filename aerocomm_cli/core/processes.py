"""Processes that aerocomm starts, and that end with the process that started them.

Sweeps and simulations run their points in process pools; ``solve`` and ``plot`` draw their
figures in forked processes (:mod:`aerocomm_cli.figures.drawing`). None of them may outlive its parent:
a parent killed with SIGKILL leaves no process behind.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

FORKING = sys.platform.startswith("linux")
"""Whether processes are started here by fork, with what this one has loaded: on Linux. (macOS
forks, but its system libraries are not safe to use in a forked child; Windows does not fork.)"""

_PR_SET_PDEATHSIG = 1
"""``prctl`` option of Linux: the signal a process gets when the thread that forked it exits."""
_WATCH_S = 0.25
"""How often a process started by :func:`die_with` checks that its parent is still the one that started it [s]."""


def running(pid: int) -> bool:
    """Whether process ``pid`` runs on this host; a zombie (dead, not yet reaped) does not, where
    ``/proc`` tells. On Windows, where ``os.kill`` would end it, every pid is taken to run."""
    if sys.platform == "win32":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's
        return True
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def die_with(parent: int, watch: bool = True) -> None:
    """Make this process die with process ``parent`` that started it (a pool's initializer).

    On Linux the kernel sends it SIGKILL when its parent exits (``PR_SET_PDEATHSIG``); a parent that
    died before that was set sends nothing, so the process then exits at once. With ``watch``,
    everywhere, a thread also ends it within :data:`_WATCH_S` of its parent pid changing (it was
    adopted: its parent died); a process that forks in turn does without (a fork must not meet
    threads). The parent is ``parent``, or a fork server of it that dies with it. Windows needs
    neither: there a worker's queue closes with its parent.
    """
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass  # no prctl: the watcher below ends the process
    started_by = os.getppid()
    if started_by != parent and not running(parent):  # the parent died before the signal was set
        os._exit(1)
    if watch:
        threading.Thread(target=_watch_parent, args=(started_by,), name="aerocomm-watch-parent",
                         daemon=True).start()


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes that die with this one (:func:`die_with`)."""
    return ProcessPoolExecutor(max_workers=workers, initializer=die_with, initargs=(os.getpid(),))


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(_WATCH_S)
    os._exit(1)
