"""The one-writer lock: a single run at a time writes to a sweep's folder."""

from __future__ import annotations

import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from aerocomm_cli.errors import OutputError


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
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutputError(f"another sweep is writing to {folder}: wait for it, or use another --output") from None
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
