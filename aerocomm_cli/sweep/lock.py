"""The one-writer lock: a single run at a time writes to a sweep's folder."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from aerocomm_cli.errors import OutputError


def _try_lock(lock: IO[bytes]) -> None:
    """Lock ``lock`` exclusively without waiting: ``fcntl.flock`` on POSIX, ``msvcrt.locking`` of
    its first byte on Windows (chosen here, at call time: importing this module needs neither).

    Raises
    ------
    OSError
        If another process holds it.
    """
    if sys.platform == "win32":
        import msvcrt

        lock.seek(0)
        msvcrt.locking(lock.fileno(), msvcrt.LK_NBLCK, 1)
    else:
        import fcntl

        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)


def _unlock(lock: IO[bytes]) -> None:
    if sys.platform == "win32":
        import msvcrt

        lock.seek(0)
        msvcrt.locking(lock.fileno(), msvcrt.LK_UNLCK, 1)
    else:
        import fcntl

        fcntl.flock(lock, fcntl.LOCK_UN)


@contextmanager
def _only_writer(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` for the run: two runs of one sweep would solve every point twice.

    Raises
    ------
    OutputError
        If another run holds it.
    """
    with open(folder / ".lock", "a+b") as lock:
        try:
            _try_lock(lock)
        except OSError:
            raise OutputError(f"another sweep is writing to {folder}: wait for it, or use another --output") from None
        try:
            yield
        finally:
            _unlock(lock)
