"""The one-writer lock: a single run at a time writes to a sweep's folder.

The lock is ``<folder>/.lock``, locked by the process that runs the sweep and by no other: its
descriptor is not inherited across ``exec`` (PEP 446) and is closed in every child forked while it is
held (the pool's workers), so that it ends with its owner. The file records the owner's pid and host.
A lock that is held although its owner is no longer running (a forked child of it, of an older
aerocomm, still holds it) is taken over: the file is replaced by a new one, under a lock of the folder
itself, that every run takes while it locks, so that two runs never both take it.
"""

from __future__ import annotations

import os
import socket
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from aerocomm_cli.errors import OutputError
from aerocomm_cli.core.processes import running
from aerocomm_cli.core.verbosity import say

_HELD: set[int] = set()
"""Descriptors of the locks this process holds: a forked child closes its copies (:func:`_forget`)."""


def _forget() -> None:
    """In a forked child: close the inherited lock descriptors (closing them leaves the parent's locks held)."""
    for descriptor in _HELD:
        try:
            os.close(descriptor)
        except OSError:
            pass
    _HELD.clear()


if hasattr(os, "register_at_fork"):  # not on Windows, which does not fork
    os.register_at_fork(after_in_child=_forget)


def _try_lock(descriptor: int) -> None:
    """Lock ``descriptor`` exclusively without waiting: ``fcntl.flock`` on POSIX, ``msvcrt.locking`` of
    its first byte on Windows (chosen here, at call time: importing this module needs neither).

    Raises
    ------
    OSError
        If another process holds it, or it cannot be locked.
    """
    if sys.platform == "win32":
        import msvcrt

        os.lseek(descriptor, 0, os.SEEK_SET)
        msvcrt.locking(descriptor, msvcrt.LK_NBLCK, 1)
    else:
        import fcntl

        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)


def _unlock(descriptor: int) -> None:
    if sys.platform == "win32":
        import msvcrt

        os.lseek(descriptor, 0, os.SEEK_SET)
        msvcrt.locking(descriptor, msvcrt.LK_UNLCK, 1)
    else:
        import fcntl

        fcntl.flock(descriptor, fcntl.LOCK_UN)


def _owner(descriptor: int) -> int | None:
    """The pid recorded in a lock file, when it is of a process of this host; None for an empty or
    unreadable file (Windows does not let another process read a locked byte), or another host's."""
    try:
        os.lseek(descriptor, 0, os.SEEK_SET)
        fields = os.read(descriptor, 300).decode("utf-8", "replace").split()
    except OSError:
        return None
    if len(fields) != 2 or not fields[0].isdecimal() or fields[1] != socket.gethostname():
        return None
    return int(fields[0])


def _record(descriptor: int, text: str) -> None:
    """Write ``text`` as the lock file's content; the owner's pid is only a hint: a failure is ignored."""
    try:
        os.ftruncate(descriptor, 0)
        os.lseek(descriptor, 0, os.SEEK_SET)
        os.write(descriptor, text.encode("utf-8"))
    except OSError:
        pass


def _open(path: Path) -> int:
    """A descriptor of the lock file ``path``, created if need be.

    Raises
    ------
    OutputError
        If it cannot be opened for writing, or it is no regular file (a folder in its place).
    """
    try:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_BINARY", 0), 0o644)
    except OSError as error:
        raise OutputError(f"cannot lock {path.parent}: {path}: {error.strerror or error}") from None
    if not stat.S_ISREG(os.fstat(descriptor).st_mode):
        os.close(descriptor)
        raise OutputError(f"cannot lock {path.parent}: {path} is not a file; remove it")
    return descriptor


@contextmanager
def _folder_locked(folder: Path) -> Iterator[bool]:
    """Lock ``folder`` itself for the body, waiting for it: the runs that lock its ``.lock`` do it one at a
    time. Yields whether it is locked: not on Windows, nor where a folder cannot be locked (NFS)."""
    descriptor = None
    if sys.platform != "win32":
        import fcntl

        try:
            descriptor = os.open(folder, os.O_RDONLY)
            _HELD.add(descriptor)
            fcntl.flock(descriptor, fcntl.LOCK_EX)
        except OSError:
            if descriptor is not None:
                _HELD.discard(descriptor)
                os.close(descriptor)
            descriptor = None
    try:
        yield descriptor is not None
    finally:
        if descriptor is not None:
            _HELD.discard(descriptor)
            os.close(descriptor)  # unlocks it


def _replace(path: Path) -> int:
    """Put a new lock file, locked, in place of ``path`` (whose lock someone else holds); its descriptor."""
    descriptor, name = tempfile.mkstemp(prefix=".lock.", suffix=".tmp", dir=path.parent)
    try:
        _try_lock(descriptor)  # a new file: nobody else has it
        os.chmod(name, 0o644)
        os.replace(name, path)
    except OSError as error:
        os.close(descriptor)
        Path(name).unlink(missing_ok=True)
        raise OutputError(f"cannot lock {path.parent}: {path}: {error.strerror or error}") from None
    return descriptor


@contextmanager
def _only_writer(folder: Path) -> Iterator[str]:
    """Hold an exclusive lock on ``folder`` for the run: two runs of one sweep would solve every point twice.

    Yields a note for the user (it also goes to :func:`aerocomm_cli.core.verbosity.say`): empty, or that the
    lock of a run that is no longer running was taken over.

    Raises
    ------
    OutputError
        If another run holds it, or ``.lock`` cannot be opened (a folder in its place, no permission).
    """
    path = folder / ".lock"
    note = ""
    with _folder_locked(folder) as serialized:
        descriptor = _open(path)
        try:
            owner = _owner(descriptor)
            try:
                _try_lock(descriptor)
            except OSError:
                if owner is None or not serialized or running(owner):
                    held_by = f" (pid {owner})" if owner is not None else ""
                    raise OutputError(f"another sweep is writing to {folder}{held_by}: wait for it, or use "
                                      "another --output") from None
                replaced = _replace(path)
                os.close(descriptor)
                descriptor = replaced
                note = (f"took over the lock of {folder}: the sweep that held it (pid {owner}) is no longer running "
                        "(a process it started still holds the old lock file)")
            else:
                if owner is not None and owner != os.getpid() and not running(owner):
                    note = f"resuming {folder}: the sweep that wrote it (pid {owner}) ended without finishing"
            _HELD.add(descriptor)
            _record(descriptor, f"{os.getpid()} {socket.gethostname()}\n")
        except BaseException:
            _HELD.discard(descriptor)
            os.close(descriptor)
            raise
    if note:
        say(note)
    try:
        yield note
    finally:
        _record(descriptor, "")  # the run ended: nobody's lock
        _unlock(descriptor)
        _HELD.discard(descriptor)
        os.close(descriptor)
