"""How much a run tells the user: set by the command line, read by the methods.

Data flows one way: the command line (or a script) sets the level with :func:`telling`;
the methods only read it (:func:`verbose`) and write their progress lines with :func:`say`,
which go to stderr, so that a command's output on stdout (``--json``) stays pure.
The Ipopt log (``print_level`` 5 when verbose) is sent to stderr the same way.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

QUIET = -1
NORMAL = 0
VERBOSE = 1

_level = NORMAL
_latest = ""


def level() -> int:
    """The current level: :data:`QUIET`, :data:`NORMAL` or :data:`VERBOSE`."""
    return _level


def verbose() -> bool:
    """Whether the methods should show their progress and the Ipopt log."""
    return _level >= VERBOSE


@contextmanager
def telling(new_level: int) -> Iterator[None]:
    """Run the body at ``new_level`` (the previous level is restored afterwards)."""
    global _level, _latest
    previous, _level, _latest = _level, new_level, ""
    try:
        yield
    finally:
        _level, _latest = previous, ""


def latest() -> str:
    """The last progress line (:func:`say`), shown by the command line's live status."""
    return _latest


def say(message: str) -> None:
    """A progress line of a method: on stderr when verbose; kept as :func:`latest` always."""
    global _latest
    _latest = message
    if verbose():
        print(message, file=sys.stderr, flush=True)
