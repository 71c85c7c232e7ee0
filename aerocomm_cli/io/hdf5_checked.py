"""Checked reads of the parts of a result file: an attribute or dataset of the expected type and
shape, or :class:`BadPart` naming it (``/speed``, ``/@node_ids``) and what was expected.

:func:`aerocomm_cli.io.hdf5.read_solution` turns a :class:`BadPart` into a one-line
:class:`~aerocomm_cli.errors.ScenarioError`.
"""

from __future__ import annotations

import h5py
import numpy as np


class BadPart(Exception):
    """A dataset or attribute of a result file that is missing or of the wrong shape or type.

    Parameters
    ----------
    where
        The HDF5 path of the dataset (``/speed``, ``/speed (node U1)``) or attribute (``/@failures``).
    expected
        What was expected, and what was found, in one line.
    """

    def __init__(self, where: str, expected: str) -> None:
        super().__init__(f"{where}: {expected}")
        self.where, self.expected = where, expected


def attribute(item: h5py.Group | h5py.Dataset, name: str) -> object:
    """The attribute ``name`` of ``item``; :class:`BadPart` if it is missing or unreadable."""
    where = f"{item.name.rstrip('/')}@{name}" if item.name != "/" else f"/@{name}"
    if name not in item.attrs:
        raise BadPart(where, "missing attribute")
    try:
        return item.attrs[name]
    except (OSError, TypeError, ValueError) as error:
        raise BadPart(where, f"unreadable attribute ({type(error).__name__})") from None


def text(value: object, where: str) -> str:
    """``value`` (an HDF5 attribute) as text; :class:`BadPart` unless it is one string."""
    if isinstance(value, bytes):
        try:
            return value.decode("utf-8")
        except UnicodeDecodeError:
            raise BadPart(where, "expected UTF-8 text") from None
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "OSU":
        return text(value[()], where)
    raise BadPart(where, f"expected text, got {kind(value)}")


def texts(value: object, where: str) -> tuple[str, ...]:
    """``value`` (an HDF5 attribute) as a tuple of strings; :class:`BadPart` unless it is a 1-D list of strings
    (an empty list may be stored as an empty float array)."""
    values = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if values is None or values.ndim != 1 or (values.dtype.kind not in "OSU" and values.size):
        raise BadPart(where, f"expected a list of names, got {kind(value)}")
    return tuple(text(item, where) for item in values.tolist())


def number(value: object, where: str, integer: bool = False) -> float:
    """``value`` (an HDF5 attribute) as one finite number; :class:`BadPart` otherwise."""
    values = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if values is None or values.size != 1 or values.dtype.kind not in "biuf":
        raise BadPart(where, f"expected a number, got {kind(value)}")
    found = float(values.reshape(()))
    if not np.isfinite(found) or (integer and found != int(found)):
        raise BadPart(where, f"expected a finite {'integer' if integer else 'number'}, got {found!r}")
    return found


def kind(value: object) -> str:
    """What ``value`` is, for a message: "text", "a 2-D array of float64 (3, 4)"."""
    if isinstance(value, (str, bytes)):
        return "text"
    array = np.asarray(value)
    return f"a {array.ndim}-D array of {array.dtype} {array.shape}" if array.ndim else f"a {array.dtype} scalar"


def array(group: h5py.Group, name: str, shape: tuple[int, ...], meaning: str, finite: bool = True,
          rows: tuple[str, str] | None = None) -> np.ndarray:
    """The dataset ``name`` of ``group`` as float64 of ``shape``; :class:`BadPart` if it is missing, not
    numeric, of another shape or (``finite``) holds NaN or infinity.

    ``rows``: what the first axis is and its labels (``("node", ("U1", "U2"))``), to name the row that
    holds a NaN (``/speed (node U1)``)."""
    where = f"{group.name.rstrip('/')}/{name}"
    item = group.get(name)
    if not isinstance(item, h5py.Dataset):
        raise BadPart(where, f"missing dataset, expected {meaning}")
    if item.dtype.kind not in "biuf":
        raise BadPart(where, f"expected numbers ({meaning}), got {item.dtype} values")
    if item.shape != shape:
        raise BadPart(where, f"expected shape {shape} ({meaning}), got {item.shape}")
    values = np.asarray(item[()], dtype=float)
    if finite and not np.all(np.isfinite(values)):
        if rows is not None:
            row_kind, labels = rows
            finite_rows = np.all(np.isfinite(values.reshape(len(labels), -1)), axis=1)
            bad = int(np.flatnonzero(~finite_rows)[0])
            where = f"{where} ({row_kind} {labels[bad]})"
        raise BadPart(where, f"expected finite numbers ({meaning}), got NaN or infinity")
    return values


def names(group: h5py.Group, name: str, count: int | None, meaning: str) -> tuple[str, ...]:
    """The 1-D text dataset ``name`` of ``group`` (of ``count`` items, if given) as strings; :class:`BadPart`
    if it is missing, not text, of another length, or has repeated items."""
    where = f"{group.name.rstrip('/')}/{name}"
    item = group.get(name)
    if not isinstance(item, h5py.Dataset) or item.ndim != 1:
        raise BadPart(where, f"expected a 1-D dataset of {meaning}" + (
            f", got shape {item.shape}" if isinstance(item, h5py.Dataset) else ", missing"))
    if item.dtype.kind not in "OSU" or (count is not None and item.shape != (count,)):
        expected = f"{count} " if count is not None else ""
        raise BadPart(where, f"expected {expected}{meaning} as text, got {item.shape[0]} {item.dtype} values")
    return tuple(text(value, where) for value in item[()].tolist())


def group(parent: h5py.Group, name: str) -> h5py.Group:
    """The group ``name`` of ``parent``; :class:`BadPart` if it is missing or not a group."""
    item = parent.get(name)
    if not isinstance(item, h5py.Group):
        raise BadPart(f"{parent.name.rstrip('/')}/{name}", "missing group")
    return item


def check_value(value: object, where: str) -> float:
    """A ``/check`` attribute: a number, NaN where a check was skipped."""
    values = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if values is None or values.size != 1 or values.dtype.kind not in "biuf":
        raise BadPart(where, f"expected a number, got {kind(value)}")
    return float(values.reshape(()))


