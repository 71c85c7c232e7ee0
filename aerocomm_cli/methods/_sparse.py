"""Sparse linear rows and a flat layout of unknowns, for NLPs assembled from index arrays.

:class:`Layout` hands out index ranges of one unknown vector with their scaled bounds and guess;
:class:`Rows` collects linear rows as triplets and turns them into one sparse CasADi matrix;
:func:`times` and :func:`times_transpose` multiply such a matrix with numpy vectors (to evaluate the
constraints and their Jacobian outside the solver, as a certificate needs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Layout:
    """Where each block of unknowns sits in the NLP's vector, and its scale."""

    size: int = 0
    lower: list = field(default_factory=list)
    upper: list = field(default_factory=list)
    guess: list = field(default_factory=list)

    def add(self, count: int, lower, upper, guess) -> np.ndarray:
        """Append ``count`` unknowns (scaled bounds and guess); returns their indices."""
        indices = np.arange(self.size, self.size + count)
        self.size += count
        for store, values in ((self.lower, lower), (self.upper, upper), (self.guess, guess)):
            store.append(np.broadcast_to(np.asarray(values, dtype=float), (count,)))
        return indices


class Rows:
    """Sparse linear rows ``lower <= sum coefficient * z <= upper``, as triplets."""

    def __init__(self) -> None:
        self.count = 0
        self._rows, self._columns, self._values = [], [], []
        self.lower, self.upper = [], []

    def add(self, rows: int, entries: list[tuple[np.ndarray, np.ndarray]], lower, upper) -> np.ndarray:
        """``rows`` new rows; ``entries`` lists (column indices (rows, c), coefficients (rows, c))."""
        indices = np.arange(self.count, self.count + rows)
        for columns, values in entries:
            columns = np.asarray(columns).reshape(rows, -1)
            values = np.asarray(values, dtype=float)
            values = np.broadcast_to(values if values.ndim == 0 else values.reshape(rows, -1), columns.shape)
            self._rows.append(np.repeat(indices, columns.shape[1]))
            self._columns.append(columns.ravel())
            self._values.append(values.ravel())
        self.lower.append(np.broadcast_to(np.asarray(lower, dtype=float), (rows,)))
        self.upper.append(np.broadcast_to(np.asarray(upper, dtype=float), (rows,)))
        self.count += rows
        return indices

    def matrix(self, columns: int):
        """The rows as a sparse casadi DM (duplicates summed)."""
        import casadi

        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=int)
        cols = np.concatenate(self._columns) if self._columns else np.zeros(0, dtype=int)
        values = np.concatenate(self._values) if self._values else np.zeros(0)
        keep = values != 0
        rows, cols, values = rows[keep], cols[keep], values[keep]
        key = cols.astype(np.int64) * max(self.count, 1) + rows
        key, start = np.unique(key, return_inverse=True)
        summed = np.zeros(len(key))
        np.add.at(summed, start, values)
        cols, rows = np.divmod(key, max(self.count, 1))
        colind = np.searchsorted(cols, np.arange(columns + 1))
        sparsity = casadi.Sparsity(self.count, columns, colind.tolist(), rows.tolist())
        return casadi.DM(sparsity, summed)


def times(matrix, vector: np.ndarray) -> np.ndarray:
    """A casadi DM sparse matrix times a numpy vector."""
    import casadi

    return np.asarray(casadi.mtimes(matrix, casadi.DM(vector))).ravel()


def times_transpose(matrix, vector: np.ndarray, size: int) -> np.ndarray:
    import casadi

    if not len(vector):
        return np.zeros(size)
    return np.asarray(casadi.mtimes(matrix.T, casadi.DM(vector))).ravel()
