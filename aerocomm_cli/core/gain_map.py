"""Gain maps: a link's channel gain from a table, in place of or on top of the model ``G / d^(2 alpha)``.

A map is what a measured or ray-traced radio map gives (the gain itself), or a
correction of the model (an offset, a change of the path-loss exponent, a table of
dB along the path): the closed-loop simulation's true channel and its estimator's
corrected model are maps too, so every method solves them exactly.

A table runs along the path of the link's *moving end* (its source, or its receiver
when the source is static), as the distance flown along the whole path [m], or on an
x-y grid at the moving end's position. Between points it is linear in dB; beyond the
ends it is constant.

Files (``radio.gain_map``), CSV with a header, or HDF5:

* along a path: columns ``distance [m]`` and ``gain [dB]`` (the gain itself) or
  ``correction [dB]`` (added to the model's gain);
* on an x-y grid: columns ``x [m]``, ``y [m]`` and ``gain [dB]`` or ``correction [dB]``,
  one row per point of a full rectangular grid;
* an optional ``link`` column (``U1->AP``) gives each link its own table; without it
  the table applies to every link.

HDF5: the same as datasets, ``distance_m`` or ``x_m`` and ``y_m`` (the grid's axes), and
``gain_dB`` or ``correction_dB`` (``len(y_m) x len(x_m)`` on a grid), at the root (every
link) or in a group per link named ``U1->AP``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.core.geometry import _is_symbolic, piecewise_linear

_DISTANCE, _X, _Y = "distance [m]", "x [m]", "y [m]"
_GAIN, _CORRECTION = "gain [dB]", "correction [dB]"


def db_to_ratio(decibel: Any) -> Any:
    """``10^(dB / 10)`` [-] (numpy or CasADi)."""
    return 10.0 ** (decibel / 10.0)


def ratio_to_db(ratio: Any) -> Any:
    """``10 log10(ratio)`` [dB]."""
    return 10.0 * np.log10(ratio)


@dataclass(frozen=True, eq=False)
class GainMap:
    """One link's channel gain, from the model and a table.

    ``gain = model * 10^((offset_dB + table_dB) / 10) * (d^2)^(-exponent_offset)``, or with
    ``absolute`` the table alone: ``10^((offset_dB + table_dB) / 10)``; ``model`` is the gain
    of ``G / d^(2 alpha)``, or of the map :attr:`under` this one.

    Attributes
    ----------
    distance_m : ndarray or None
        Table points along the moving end's whole path [m], increasing (a table along the path).
    x_m, y_m : ndarray or None
        The axes of an x-y grid [m], increasing (a table on a grid).
    table_dB : ndarray or None
        The table [dB]: one value per distance, or ``len(y_m) x len(x_m)`` on a grid; None for no table.
    absolute : bool
        The table is the gain itself rather than a correction of the model.
    offset_dB : float
        A constant correction [dB].
    exponent_offset : float
        Added to the path-loss exponent alpha [-].
    under : GainMap or None
        A map applied first (this one corrects it): the scenario's radio map under a
        simulation's errors or an estimator's correction.
    """

    distance_m: np.ndarray | None = None
    x_m: np.ndarray | None = None
    y_m: np.ndarray | None = None
    table_dB: np.ndarray | None = None
    absolute: bool = False
    offset_dB: float = 0.0
    exponent_offset: float = 0.0
    under: GainMap | None = None

    def gain(self, model_gain: Any, squared_distance_m2: Any, along_m: Any, position: tuple[Any, Any, Any]) -> Any:
        """The link's gain [-] where the model gives ``model_gain`` [-].

        Parameters
        ----------
        squared_distance_m2
            ``d^2`` between the link's ends [m^2] (for ``exponent_offset``).
        along_m
            The moving end's distance along its whole path [m] (for a table along a path).
        position
            The moving end's ``(x, y, z)`` [m] (for a table on a grid).
        """
        if self.under is not None:
            model_gain = self.under.gain(model_gain, squared_distance_m2, along_m, position)
        correction_dB = self.offset_dB + self._table_dB(along_m, position)
        if self.absolute:
            return db_to_ratio(correction_dB) + 0.0 * model_gain
        factor = db_to_ratio(correction_dB)
        if self.exponent_offset:
            factor = factor * squared_distance_m2 ** (-self.exponent_offset)
        return model_gain * factor

    def _table_dB(self, along_m: Any, position: tuple[Any, Any, Any]) -> Any:
        if self.table_dB is None:
            return 0.0 * along_m
        if self.distance_m is not None:
            return piecewise_linear(along_m, self.distance_m, self.table_dB)
        return _bilinear(self.x_m, self.y_m, self.table_dB, position[0], position[1])


def _bilinear(x_axis: np.ndarray, y_axis: np.ndarray, table: np.ndarray, x: Any, y: Any) -> Any:
    """Bilinear interpolation on a grid, constant beyond its edges (numpy; CasADi by its interpolant)."""
    if _is_symbolic(x) or _is_symbolic(y):
        import casadi

        lookup = casadi.interpolant("gain_map", "linear", [x_axis, y_axis], np.asarray(table).ravel(order="C"))
        x_in = casadi.fmin(casadi.fmax(x, x_axis[0]), x_axis[-1])
        y_in = casadi.fmin(casadi.fmax(y, y_axis[0]), y_axis[-1])
        return casadi.vertcat(*[lookup(casadi.vertcat(x_in[i], y_in[i])) for i in range(x_in.shape[0])])
    x = np.clip(np.asarray(x, dtype=float), x_axis[0], x_axis[-1])
    y = np.clip(np.asarray(y, dtype=float), y_axis[0], y_axis[-1])
    i = np.clip(np.searchsorted(x_axis, x, side="right") - 1, 0, len(x_axis) - 2)
    j = np.clip(np.searchsorted(y_axis, y, side="right") - 1, 0, len(y_axis) - 2)
    tx = (x - x_axis[i]) / (x_axis[i + 1] - x_axis[i])
    ty = (y - y_axis[j]) / (y_axis[j + 1] - y_axis[j])
    return ((1 - tx) * (1 - ty) * table[j, i] + tx * (1 - ty) * table[j, i + 1]
            + (1 - tx) * ty * table[j + 1, i] + tx * ty * table[j + 1, i + 1])


def read_gain_map(path: str | Path, key: str = "radio.gain_map") -> dict[str | None, GainMap]:
    """The maps in a CSV or HDF5 file, by link name (``U1->AP``), or under None for every link.

    Raises
    ------
    ScenarioError
        Naming ``key`` and what is wrong: a missing or unreadable file, unknown columns,
        non-numeric or non-finite values, axes that do not increase, an incomplete grid.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(key, f"gain map {str(path)!r} does not exist")
    if path.suffix.lower() in (".h5", ".hdf5"):
        return _read_hdf5(path, key)
    return _read_csv(path, key)


def _read_csv(path: Path, key: str) -> dict[str | None, GainMap]:
    try:
        with open(path, encoding="utf-8", newline="") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise ScenarioError(key, f"cannot read gain map {str(path)!r}: {error}") from None
    if not rows:
        raise ScenarioError(key, f"gain map {str(path)!r} has no rows")
    columns = set(rows[0])
    value_column = _GAIN if _GAIN in columns else _CORRECTION if _CORRECTION in columns else None
    axes = (_DISTANCE,) if _DISTANCE in columns else (_X, _Y) if {_X, _Y} <= columns else None
    allowed = {_DISTANCE, _X, _Y, _GAIN, _CORRECTION, "link"}
    unknown = sorted(str(column) for column in columns - allowed)
    if value_column is None or axes is None or unknown:
        raise ScenarioError(key, f"gain map {str(path)!r} has columns {sorted(map(str, columns))}: expected "
                            f"'{_DISTANCE}' or '{_X}' and '{_Y}', with '{_GAIN}' or '{_CORRECTION}', "
                            "and optionally 'link'")
    by_link: dict[str | None, list[dict[str, str]]] = {}
    for row in rows:
        by_link.setdefault(row.get("link") or None, []).append(row)
    maps = {}
    for link, link_rows in by_link.items():
        numbers = {column: _numbers(path, key, column, [row[column] for row in link_rows])
                   for column in (*axes, value_column)}
        absolute = value_column == _GAIN
        if axes == (_DISTANCE,):
            maps[link] = _along_path(path, key, numbers[_DISTANCE], numbers[value_column], absolute)
        else:
            maps[link] = _on_grid(path, key, numbers[_X], numbers[_Y], numbers[value_column], absolute)
    return maps


def _numbers(path: Path, key: str, column: str, texts: list[str | None]) -> np.ndarray:
    try:
        values = np.array([float(text) for text in texts])  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ScenarioError(key, f"gain map {str(path)!r}: column '{column}' must hold numbers") from None
    if not np.all(np.isfinite(values)):
        raise ScenarioError(key, f"gain map {str(path)!r}: column '{column}' holds a non-finite value")
    return values


def _along_path(path: Path, key: str, distance_m: np.ndarray, table_dB: np.ndarray, absolute: bool) -> GainMap:
    order = np.argsort(distance_m, kind="stable")
    distance_m, table_dB = distance_m[order], table_dB[order]
    if len(distance_m) < 2 or np.any(np.diff(distance_m) <= 0):
        raise ScenarioError(key, f"gain map {str(path)!r}: needs at least two distinct distances, each once")
    return GainMap(distance_m=distance_m, table_dB=table_dB, absolute=absolute)


def _on_grid(path: Path, key: str, x_m: np.ndarray, y_m: np.ndarray, values_dB: np.ndarray,
             absolute: bool) -> GainMap:
    x_axis, y_axis = np.unique(x_m), np.unique(y_m)
    if len(x_axis) < 2 or len(y_axis) < 2 or len(values_dB) != len(x_axis) * len(y_axis):
        raise ScenarioError(key, f"gain map {str(path)!r}: the x-y points must form a full grid of at least "
                            f"2 x 2, each point once ({len(values_dB)} rows for {len(x_axis)} x values and "
                            f"{len(y_axis)} y values)")
    table = np.full((len(y_axis), len(x_axis)), np.nan)
    table[np.searchsorted(y_axis, y_m), np.searchsorted(x_axis, x_m)] = values_dB
    if np.any(np.isnan(table)):
        raise ScenarioError(key, f"gain map {str(path)!r}: a point of the x-y grid is given twice, another is missing")
    return GainMap(x_m=x_axis, y_m=y_axis, table_dB=table, absolute=absolute)


def _read_hdf5(path: Path, key: str) -> dict[str | None, GainMap]:
    import h5py

    try:
        with h5py.File(path, "r") as handle:
            groups = [(name, handle[name]) for name in handle if isinstance(handle[name], h5py.Group)]
            if not groups:
                groups = [(None, handle)]
            return {name: _hdf5_map(path, key, group) for name, group in groups}
    except OSError as error:
        raise ScenarioError(key, f"cannot read gain map {str(path)!r}: {error}") from None


def _hdf5_map(path: Path, key: str, group: Any) -> GainMap:
    names = set(group)
    value_name = "gain_dB" if "gain_dB" in names else "correction_dB" if "correction_dB" in names else None
    if value_name is None:
        raise ScenarioError(key, f"gain map {str(path)!r}: {group.name} needs a dataset 'gain_dB' or 'correction_dB'")

    def read(name: str) -> np.ndarray:
        try:
            values = np.asarray(group[name][()], dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError(key, f"gain map {str(path)!r}: {group.name}/{name} must hold numbers") from None
        if not np.all(np.isfinite(values)):
            raise ScenarioError(key, f"gain map {str(path)!r}: {group.name}/{name} holds a non-finite value")
        return values

    absolute = value_name == "gain_dB"
    values = read(value_name)
    if "distance_m" in names:
        distance_m = read("distance_m")
        if distance_m.ndim != 1 or values.shape != distance_m.shape:
            raise ScenarioError(key, f"gain map {str(path)!r}: {group.name}/{value_name} must have the shape of "
                                "distance_m")
        return _along_path(path, key, distance_m, values, absolute)
    if {"x_m", "y_m"} <= names:
        x_axis, y_axis = read("x_m"), read("y_m")
        if (x_axis.ndim != 1 or y_axis.ndim != 1 or values.shape != (len(y_axis), len(x_axis))
                or len(x_axis) < 2 or len(y_axis) < 2 or np.any(np.diff(x_axis) <= 0) or np.any(np.diff(y_axis) <= 0)):
            raise ScenarioError(key, f"gain map {str(path)!r}: {group.name} needs increasing axes x_m, y_m of at "
                                f"least 2 points and {value_name} of shape (len(y_m), len(x_m))")
        return GainMap(x_m=x_axis, y_m=y_axis, table_dB=values, absolute=absolute)
    raise ScenarioError(key, f"gain map {str(path)!r}: {group.name} needs 'distance_m', or 'x_m' and 'y_m'")
