"""Atomic writes: files through a temporary name and a rename, result folders through a swap.

A reader (or a crash, even ``kill -9``) never sees half a file, and never a folder that mixes
the files of two results: an existing file or folder is replaced whole or not at all.
"""

from __future__ import annotations

import ctypes
import errno
import functools
import io
import json
import os
import re
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from aerocomm_cli.errors import OutputError


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_read_umask()
"""Mode of written files: mkstemp creates 0600 files, results should be readable as usual."""


def make_folder(folder: str | Path) -> Path:
    """Create ``folder`` (and its parents) if needed.

    Raises
    ------
    OutputError
        If it cannot be created (a file in the way, no permission).
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create the output folder {folder}: {error.strerror or error}") from None
    return folder


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``target``; rename it onto ``target`` on success.

    On any exception the temporary file is removed and ``target`` is untouched.

    Raises
    ------
    OutputError
        If the folder cannot be created or the file cannot be written.
    """
    target = Path(target)
    make_folder(target.parent)
    try:
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror or error}") from None
    os.close(handle)
    temporary = Path(name)
    os.chmod(temporary, _FILE_MODE)
    try:
        yield temporary
        os.replace(temporary, target)
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror or error}") from None
    finally:
        temporary.unlink(missing_ok=True)


def write_bytes(target: str | Path, data: bytes | memoryview) -> None:
    """Write ``data`` to ``target`` atomically, flushed to the disk before the rename.

    Raises
    ------
    OutputError
        If it cannot be written: no permission, a full disk (ENOSPC) or a file-size limit (EFBIG).
    """
    with atomic_path(target) as temporary, open(temporary, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def write_json(target: str | Path, data: Any) -> None:
    """Write ``data`` as indented JSON, atomically (:func:`write_bytes`)."""
    write_bytes(target, (json.dumps(data, indent=2) + "\n").encode("utf-8"))


@contextmanager
def atomic_hdf5(target: str | Path) -> Iterator[Any]:
    """Yield a new :class:`h5py.File` built in memory; write it to ``target`` (:func:`write_bytes`)
    when the block ends without an exception.

    The HDF5 library never writes to the disk itself: it does not handle a failed write
    (it crashes the process), so a full disk or a file-size limit here is an :class:`OutputError`.
    """
    import h5py

    image = io.BytesIO()
    with h5py.File(image, "w", track_order=True) as handle:  # groups and attributes list in the order written
        yield handle
    write_bytes(target, image.getbuffer())


@contextmanager
def atomic_folder(target: str | Path, owns: Callable[[str], bool]) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``target``; when the block ends without an
    exception, swap it into place, so ``target`` holds either the whole old result or the whole new one.

    The temporary folder is ``.<name>.<pid>.<random>.tmp`` in the same parent. Entries of the
    old folder that ``owns`` does not claim (a user's notes, another command's files) and the
    block did not write are carried over (hard links, else copies); the owned ones go with
    the old result, so no stale file of it survives. Leftovers of interrupted writes of
    ``target`` by dead processes are removed first (an old result set aside and never
    replaced is put back), and so are temporary files of :func:`atomic_path` for owned names in
    the old folder. On an exception nothing is replaced and the temporary folder is removed.
    On Linux the swap is one ``renameat2(RENAME_EXCHANGE)``; elsewhere the old folder is renamed
    aside (``.<name>.<pid>.<random>.old``) and the new one renamed in.

    Parameters
    ----------
    target
        The result folder.
    owns
        Whether an entry name of the folder belongs to the result being written.

    Raises
    ------
    OutputError
        If the folder cannot be written (no permission, a full disk, a file in its place), or
        an owned name in the old folder is a folder the new result does not replace by one.
        ``target`` is then as it was (created empty if it was missing).
    """
    target = Path(os.path.abspath(target))
    if target.is_symlink() and target.is_dir():
        target = target.resolve()
    try:
        if target.parent.is_dir():
            _remove_leftovers(target.parent, target.name)
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror or error}") from None
    make_folder(target)
    try:
        temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent))
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror or error}") from None
    try:
        yield temporary
        _carry_over(target, temporary, owns)
        os.chmod(temporary, stat.S_IMODE(target.stat().st_mode))
        _fsync(temporary)
        here = _working_folder_within(target)
        _swap(temporary, target)
        _fsync(target.parent)
        if here:  # this process was inside the old folder (save(".")): enter the new one
            os.chdir(here)
    except OutputError as error:  # a file of the block: name it where it was going
        raise OutputError(str(error).replace(str(temporary), str(target))) from None
    except OSError as error:
        raise OutputError(f"cannot write {target}: {error.strerror or error}") from None
    finally:
        shutil.rmtree(temporary, ignore_errors=True)  # the new result unused, or the old one swapped out


def _working_folder_within(folder: Path) -> Path | None:
    """This process's working folder if it is ``folder`` or within it, else None."""
    try:
        here = Path.cwd()
    except OSError:  # removed
        return None
    return here if here.is_relative_to(folder) else None


def _remove_leftovers(parent: Path, name: str) -> None:
    """Remove the ``.<name>.<pid>.<random>.tmp`` and ``.old`` folders of dead processes in ``parent``,
    first putting an ``.old`` one back where ``<name>`` is missing (killed between two renames)."""
    leftovers = re.compile(rf"\.{re.escape(name)}\.(\d+)\.\w+\.(tmp|old)")
    for entry in parent.iterdir():
        match = leftovers.fullmatch(entry.name)
        if match is None or _alive(int(match[1])):
            continue
        if match[2] == "old" and not os.path.lexists(parent / name):
            os.rename(entry, parent / name)
        else:
            shutil.rmtree(entry, ignore_errors=True)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (always true on Windows, where ``os.kill`` would end it)."""
    if pid == os.getpid() or sys.platform == "win32":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: alive, another user's
        return True
    return True


def _carry_over(old: Path, new: Path, owns: Callable[[str], bool]) -> None:
    """Link (or copy) into ``new`` the entries of ``old`` that are not owned and not written anew."""
    stale_temporary = re.compile(r"\.(.+)\.\w{8}\.tmp")  # of atomic_path, by a killed process
    for entry in os.scandir(old):
        folder = entry.is_dir(follow_symlinks=False)
        if owns(entry.name) and folder and not (new / entry.name).is_dir():
            raise OutputError(f"cannot replace {old / entry.name}: it is a folder, not a result file; move it away")
        temporary = stale_temporary.fullmatch(entry.name)
        if owns(entry.name) or (temporary and owns(temporary[1])) or os.path.lexists(new / entry.name):
            continue
        if folder:
            shutil.copytree(entry.path, new / entry.name, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(entry.path, new / entry.name)


def _link_or_copy(source: str | Path, destination: str | Path) -> None:
    """Hard-link file ``source`` to ``destination``, or copy it where that fails; a symlink stays one."""
    if not os.path.islink(source):
        try:
            os.link(source, destination)
            return
        except OSError:
            pass
    shutil.copy2(source, destination, follow_symlinks=False)


def _swap(new: Path, target: Path) -> None:
    """Swap folder ``new`` with folder ``target``: the old one ends up at ``new``'s name, or is removed."""
    if not _exchange(new, target):
        aside = new.with_suffix(".old")
        os.rename(target, aside)
        try:
            os.rename(new, target)
        except OSError:
            os.rename(aside, target)
            raise
        shutil.rmtree(aside, ignore_errors=True)


@functools.cache
def _renameat2() -> Callable[..., int] | None:
    """Linux's ``renameat2`` (glibc 2.28 and later), or None."""
    if sys.platform != "linux":
        return None
    try:
        function = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    function.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint)
    function.restype = ctypes.c_int
    return function


def _exchange(first: Path, second: Path) -> bool:
    """Swap two existing paths in one step (``RENAME_EXCHANGE``); False where the system cannot."""
    renameat2 = _renameat2()
    if renameat2 is None:
        return False
    at_cwd, rename_exchange = -100, 2
    if renameat2(at_cwd, os.fsencode(first), at_cwd, os.fsencode(second), rename_exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):  # an old kernel, a file system without it
        return False
    raise OSError(code, os.strerror(code), str(second))


def _fsync(folder: Path) -> None:
    """Flush ``folder``'s entries to the disk, where folders can be opened (not on Windows)."""
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


FIGURE_FAMILIES = {
    "node": "the paper's Fig. 3 for each node (node_<id>)",
    "nodes": "every node's transmit power, data rate and speed at a glance",
    "buffers": "the data each node holds",
    "geometry": "top and side views of the paths and links",
    "energy": "energy per node",
    "mac": "the paper's Fig. 4 for each receiver of two or more transmitters (mac_<receiver>)",
    "multiple_access": "every receiver of two or more transmitters at a glance",
    "capacity_region": "the capacity region of each receiver of two transmitters (capacity_region_<receiver>)",
    "channel": "every link's planned gain along the flight, with the channel model (by default where radio.channel "
               "or radio.fading is set)",
}
"""The figure families a solution may have, named as their files are: the name of ``--figures`` and
what it draws. A family whose description names ``<id>`` or ``<receiver>`` has one figure per node
or receiver, named so."""
PER_ID = ("node", "mac", "capacity_region")
"""The families of one figure per node or receiver, ``<family>_<id>``."""
FIGURE_FORMATS = ("png", "pdf", "svg")
"""File formats of figures (:func:`aerocomm_cli.figures.plots.write_figures`); here, away from matplotlib,
so that ``--help`` and ``solve --no-plots`` do not import it."""

_FIGURE_NAMES = re.compile("(" + "|".join(f"{family}_.+" if family in PER_ID else family for family in FIGURE_FAMILIES)
                           + r")\.(" + "|".join(FIGURE_FORMATS) + ")")


def is_figure(name: str) -> bool:
    """Whether a file name is one :func:`aerocomm_cli.figures.plots.write_figures` may write."""
    return _FIGURE_NAMES.fullmatch(name) is not None


SCENARIO_RECORD = "scenario.yaml"
"""The file of a result folder that holds the scenario text of its results, after overrides; every
writer of a result (solution, comparison, simulation) writes it with its files."""


def is_solution_file(name: str) -> bool:
    """Whether a file name is one of the files a solution's save writes (:meth:`~aerocomm_cli.runs.solution.Solution.save`)."""
    return name in ("solution.h5", "summary.json", SCENARIO_RECORD) or is_figure(name)


def is_comparison_file(name: str) -> bool:
    """Whether a file name is one of the files ``compare`` writes."""
    return name in ("comparison.json", "comparison.png", SCENARIO_RECORD)


_SIMULATION_FILES = re.compile(r"simulation(\.h5|\.json|_\w+\.png)")


def is_simulation_file(name: str) -> bool:
    """Whether a file name is one of the files ``simulate`` writes."""
    return name == SCENARIO_RECORD or _SIMULATION_FILES.fullmatch(name) is not None


def write_scenario_record(folder: str | Path, scenario_text: str) -> None:
    """Write :data:`SCENARIO_RECORD` into ``folder`` (a result's temporary folder, :func:`atomic_folder`)."""
    write_bytes(Path(folder) / SCENARIO_RECORD, scenario_text.encode("utf-8"))


def figure_files(folder: str | Path) -> list[Path]:
    """The figures :func:`aerocomm_cli.figures.plots.write_figures` may have written into ``folder`` (by their names)."""
    folder = Path(folder)
    return sorted(path for path in folder.glob("*") if is_figure(path.name)) if folder.is_dir() else []
