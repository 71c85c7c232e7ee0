"""Paths as functions of arc length: static points, polylines (segments) and loiter circles.

A node's position is ``path.coordinates(s)``, ``s`` the distance flown along the path
[m], from 0 at t = 0 to ``path.length_m`` at t = T. Coordinates are ``(x, y, z)`` [m],
z the altitude. :meth:`coordinates` works on floats, numpy arrays and CasADi
expressions alike (the transcription optimizes ``s``), so the problem builder, the
methods, the verification and the figures all use the same geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

Point = tuple[float, float, float]
"""``(x, y, z)`` [m]."""

_CIRCLE_CHORDS_PER_TURN = 720
"""Chords per turn when a circle is approximated by a polyline (distance checks, figures):
the chord error is ``r (1 - cos(pi / 720))``, 1e-5 of the radius (paths that cross still cross)."""


def _is_symbolic(value: Any) -> bool:
    return type(value).__module__.startswith("casadi")


@dataclass(frozen=True)
class Static:
    """A node that does not move (a ground sensor, a mast).

    Attributes
    ----------
    point : Point
        Its position [m].
    """

    point: Point

    @property
    def length_m(self) -> float:
        return 0.0

    def coordinates(self, distance_m: Any) -> tuple[Any, Any, Any]:
        """The point, broadcast to the shape of ``distance_m`` [m]."""
        zero = 0.0 * distance_m
        return tuple(zero + value for value in self.point)

    def polyline(self) -> np.ndarray:
        """The point as a 1 x 3 array [m]."""
        return np.array([self.point], dtype=float)


@dataclass(frozen=True)
class Polyline:
    """Straight segments through ``waypoints``, flown in order (two waypoints: one segment).

    Attributes
    ----------
    waypoints : tuple[Point, ...]
        At least two points, no two consecutive ones equal [m].
    """

    waypoints: tuple[Point, ...]

    @property
    def _vertices(self) -> np.ndarray:
        return np.asarray(self.waypoints, dtype=float)

    @property
    def segment_lengths_m(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self._vertices, axis=0), axis=1)

    @property
    def length_m(self) -> float:
        return float(np.sum(self.segment_lengths_m))

    def coordinates(self, distance_m: Any) -> tuple[Any, Any, Any]:
        """Position after ``distance_m`` [m] along the polyline [m]; clamped to its ends."""
        vertices = self._vertices
        lengths = self.segment_lengths_m
        starts = np.concatenate(([0.0], np.cumsum(lengths)))
        if not _is_symbolic(distance_m):
            s = np.asarray(distance_m, dtype=float)
            return tuple(np.interp(s, starts, vertices[:, axis]) for axis in range(3))
        import casadi

        # x(s) = x_0 + sum_i (x_{i+1} - x_i) clip(s - s_i, 0, L_i) / L_i: piecewise linear, exact.
        along = [casadi.fmin(casadi.fmax(distance_m - starts[i], 0.0), lengths[i]) / lengths[i]
                 for i in range(len(lengths))]
        return tuple(vertices[0, axis] + sum((vertices[i + 1, axis] - vertices[i, axis]) * along[i]
                                             for i in range(len(lengths))) for axis in range(3))

    def polyline(self) -> np.ndarray:
        """The waypoints, n x 3 [m]."""
        return self._vertices


@dataclass(frozen=True)
class Circle:
    """A loiter circle at constant altitude, starting at ``center + radius (cos a0, sin a0)``.

    Attributes
    ----------
    center : tuple[float, float]
        ``(x, y)`` of the centre [m].
    radius_m : float
        > 0 [m].
    altitude_m : float
        z [m].
    start_angle_rad : float
        ``a0``, from the x axis towards the y axis [rad].
    turns : float
        How many times round, > 0 (fractions allowed) [-].
    direction : int
        +1 counter-clockwise (seen from above), -1 clockwise.
    """

    center: tuple[float, float]
    radius_m: float
    altitude_m: float
    start_angle_rad: float = 0.0
    turns: float = 1.0
    direction: int = 1

    @property
    def length_m(self) -> float:
        return 2 * math.pi * self.radius_m * self.turns

    def coordinates(self, distance_m: Any) -> tuple[Any, Any, Any]:
        """Position after ``distance_m`` [m] round the circle [m]."""
        backend = np
        if _is_symbolic(distance_m):
            import casadi as backend
        angle = self.start_angle_rad + self.direction * distance_m / self.radius_m
        return (self.center[0] + self.radius_m * backend.cos(angle),
                self.center[1] + self.radius_m * backend.sin(angle),
                self.altitude_m + 0.0 * distance_m)

    def polyline(self) -> np.ndarray:
        """Points every 1/720 turn, n x 3 [m]."""
        chords = max(8, math.ceil(_CIRCLE_CHORDS_PER_TURN * self.turns))
        return points(self, np.linspace(0.0, self.length_m, chords + 1))


@dataclass(frozen=True)
class Subpath:
    """The rest of a path: ``base`` flown from ``start_m`` for ``length_m`` [m] (a replan's remaining mission).

    Attributes
    ----------
    base : Static | Polyline | Circle
        The whole path.
    start_m : float
        Where on ``base`` the subpath starts [m].
    length_m : float
        Its length [m]; a polyline is clamped at its end.
    """

    base: Static | Polyline | Circle
    start_m: float
    length_m: float

    def coordinates(self, distance_m: Any) -> tuple[Any, Any, Any]:
        """Position after ``distance_m`` [m] along the subpath [m]."""
        return self.base.coordinates(self.start_m + distance_m)

    def base_distance_m(self, distance_m: Any) -> Any:
        """The distance along ``base`` [m] at ``distance_m`` along the subpath [m]."""
        return self.start_m + distance_m

    def polyline(self) -> np.ndarray:
        """Points of the subpath, n x 3 [m]."""
        inside = self.base.polyline()
        if isinstance(self.base, Static):
            return inside
        vertex_m = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(inside, axis=0), axis=1))))
        kept = vertex_m[(vertex_m > self.start_m) & (vertex_m < self.start_m + self.length_m)]
        return points(self.base, np.concatenate(([self.start_m], kept, [self.start_m + self.length_m])))


Path = Static | Polyline | Circle | Subpath


def base_distance_m(path: Path, distance_m: Any) -> Any:
    """The distance along the whole path [m] at ``distance_m`` [m] along ``path`` (a :class:`Subpath` is offset)."""
    return path.base_distance_m(distance_m) if isinstance(path, Subpath) else distance_m


def subpath(path: Path, start_m: float, length_m: float) -> Path:
    """``path`` from ``start_m`` [m] (along the whole path) for ``length_m`` [m]; a static point stays itself."""
    if isinstance(path, Static):
        return path
    if isinstance(path, Subpath):
        return Subpath(path.base, path.start_m + start_m, length_m)
    return Subpath(path, start_m, length_m)


def piecewise_linear(value: Any, breakpoints: np.ndarray, heights: np.ndarray) -> Any:
    """The linear interpolant through ``(breakpoints, heights)`` at ``value``, constant beyond the ends.

    Works on floats, numpy arrays and CasADi expressions alike (for CasADi it is the exact
    sum of clipped ramps, as :meth:`Polyline.coordinates` does).
    """
    breakpoints = np.asarray(breakpoints, dtype=float)
    heights = np.asarray(heights, dtype=float)
    if not _is_symbolic(value):
        return np.interp(np.asarray(value, dtype=float), breakpoints, heights)
    import casadi

    widths = np.diff(breakpoints)
    slopes = np.diff(heights) / widths
    return heights[0] + sum(slopes[i] * casadi.fmin(casadi.fmax(value - breakpoints[i], 0.0), widths[i])
                            for i in range(len(widths)))


def points(path: Path, distance_m: Any) -> np.ndarray:
    """``path.coordinates`` as an array of shape ``distance_m.shape + (3,)`` [m]."""
    return np.stack([np.asarray(c, dtype=float) for c in path.coordinates(np.asarray(distance_m, dtype=float))],
                    axis=-1)


def squared_distance_m2(first: tuple[Any, Any, Any], second: tuple[Any, Any, Any]) -> Any:
    """``|first - second|^2`` of two coordinate triples [m^2] (numpy or CasADi)."""
    return sum((a - b) ** 2 for a, b in zip(first, second, strict=True))


def closest_approach_m(first: np.ndarray, second: np.ndarray) -> float:
    """Smallest distance between two polylines (n x 3 and m x 3 vertex arrays; one vertex
    is a point) [m], exact for straight segments."""
    a0, a1 = _segments(first)
    b0, b1 = _segments(second)
    best = math.inf
    # Chunks of first's segments against all of second's: bounded memory for long circles.
    step = max(1, 250_000 // max(len(b0), 1))
    for begin in range(0, len(a0), step):
        best = min(best, float(np.min(_segment_distances(a0[begin:begin + step], a1[begin:begin + step], b0, b1))))
    return best


def closest_approach_in_time_m(first: np.ndarray, second: np.ndarray) -> float | np.ndarray:
    """Smallest distance between two nodes at the same instants [m].

    ``first`` and ``second`` are their positions on one time grid (n x 3 each, or a stack of such,
    ... x n x 3, for many pairs at once: then one distance per pair); between grid points both move
    straight, so the relative motion is a segment and the smallest distance within each step is
    exact (the origin projected onto the segment).
    """
    relative = np.asarray(first, dtype=float) - np.asarray(second, dtype=float)
    if relative.shape[-2] == 1:
        closest = np.linalg.norm(relative[..., 0, :], axis=-1)
    else:
        start, step = relative[..., :-1, :], np.diff(relative, axis=-2)
        length2 = np.sum(step * step, axis=-1)
        along = np.clip(-np.sum(start * step, axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        closest = np.min(np.linalg.norm(start + along[..., None] * step, axis=-1), axis=-1)
    return float(closest) if np.ndim(closest) == 0 else closest


def _segments(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices, dtype=float)
    if len(vertices) == 1:
        return vertices, vertices
    return vertices[:-1], vertices[1:]


def _segment_distances(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Distances between every segment p0[i]p1[i] and every segment q0[j]q1[j] (n x m) [m].

    The closest points of two segments (Ericson, Real-Time Collision Detection, 5.1.9),
    vectorized; degenerate segments (points) included.
    """
    d1 = (p1 - p0)[:, None, :]
    d2 = (q1 - q0)[None, :, :]
    r = p0[:, None, :] - q0[None, :, :]
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    tiny = 1e-300
    safe_a = np.where(a <= tiny, 1.0, a)
    safe_e = np.where(e <= tiny, 1.0, e)
    denominator = a * e - b * b
    general = denominator > 1e-12 * np.maximum(a * e, tiny)
    s_low = np.where(a <= tiny, 0.0, np.clip(-c / safe_a, 0, 1))  # the closest s when t = 0
    s_high = np.where(a <= tiny, 0.0, np.clip((b - c) / safe_a, 0, 1))  # when t = 1
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denominator, 1.0), 0, 1), 0.0)
    s = np.where(a <= tiny, 0.0, np.where(e <= tiny, s_low, s))
    t = np.where(e <= tiny, 0.0, (b * s + f) / safe_e)
    s = np.where(t < 0, s_low, np.where(t > 1, s_high, s))
    t = np.clip(t, 0, 1)
    closest = r + d1 * s[..., None] - d2 * t[..., None]
    return np.sqrt(np.sum(closest * closest, axis=-1))
