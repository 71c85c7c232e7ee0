"""The speeds a node can fly on one step of the world: its envelope, narrowed to the speeds from
which the end of its path can still be reached at the horizon T.

A node flies ``[v_min, v_max]``. On top of that a step may not leave the node where the rest of
its path cannot be flown in the time left within the envelope: then, whatever its speed error, every
flight from a start the plan could fly ends at the end of its path at T, and the last step is
flown at exactly the speed that gets there. A ``final_speed`` fixes the last step's speed and
narrows the rest accordingly.

Two worlds (see :mod:`.world`): equal cells of path, each taking ``cell length / speed``
(:func:`cell_speed_range_mps`), or equal steps of time, each covering ``speed x step``
(:func:`step_speed_range_mps`). All functions are pure.
"""

from __future__ import annotations

import math


def cells_time_range_s(cell_m: float, cells: int, speed_min_mps: float, speed_max_mps: float,
                       final_speed_mps: float | None = None) -> tuple[float, float]:
    """The shortest and longest times [s] to fly ``cells`` cells of ``cell_m`` [m] within the envelope
    [m/s], the last at ``final_speed_mps`` when one is given (0, 0 for no cells). The longest is inf where
    ``speed_min_mps`` is 0 (a rotary node that may hover)."""
    if cells <= 0:
        return 0.0, 0.0
    if final_speed_mps is None:
        return cells * cell_m / speed_max_mps, _longest_time_s(cells * cell_m, speed_min_mps)
    last_s = cell_m / final_speed_mps
    return (cells - 1) * cell_m / speed_max_mps + last_s, _longest_time_s((cells - 1) * cell_m, speed_min_mps) + last_s


def _longest_time_s(distance_m: float, speed_min_mps: float) -> float:
    """The longest time [s] ``distance_m`` [m] takes at the slowest speed: unbounded (inf) for a node that
    may hover (``speed_min_mps`` 0, :meth:`~aerocomm_cli.model.node.NodeSpec.longest_time_s`), which can
    always wait; ``distance_m / speed_min_mps`` otherwise, to the same float."""
    return distance_m / speed_min_mps if speed_min_mps > 0 else math.inf


def steps_distance_range_m(step_s: float, steps: int, speed_min_mps: float, speed_max_mps: float,
                           final_speed_mps: float | None = None) -> tuple[float, float]:
    """The shortest and longest distances [m] flown in ``steps`` steps of ``step_s`` [s] within the
    envelope [m/s], the last at ``final_speed_mps`` when one is given (0, 0 for no steps)."""
    if steps <= 0:
        return 0.0, 0.0
    if final_speed_mps is None:
        return steps * step_s * speed_min_mps, steps * step_s * speed_max_mps
    last_m = step_s * final_speed_mps
    return (steps - 1) * step_s * speed_min_mps + last_m, (steps - 1) * step_s * speed_max_mps + last_m


def cell_speed_range_mps(cell_m: float, cells_left: int, time_left_s: float, speed_min_mps: float,
                         speed_max_mps: float, final_speed_mps: float | None = None) -> tuple[float, float]:
    """The speeds [m/s] the next of ``cells_left`` cells of ``cell_m`` [m] may be flown at, with
    ``time_left_s`` [s] to the horizon: within the envelope, and leaving the other cells a time
    they can be flown in (:func:`cells_time_range_s`). The last cell's range is the one speed
    ``cell_m / time_left_s``.

    From a state the envelope can still finish in time the range is never empty (where rounding
    crosses its ends, it is their midpoint).
    """
    if cells_left <= 1:
        return _within(cell_m / time_left_s, cell_m / time_left_s, speed_min_mps, speed_max_mps)
    earliest_s, latest_s = cells_time_range_s(cell_m, cells_left - 1, speed_min_mps, speed_max_mps, final_speed_mps)
    longest_s, shortest_s = time_left_s - earliest_s, time_left_s - latest_s
    low = cell_m / longest_s if longest_s > 0 else speed_max_mps
    high = cell_m / shortest_s if shortest_s > 0 else speed_max_mps
    return _within(low, high, speed_min_mps, speed_max_mps)


def step_speed_range_mps(step_s: float, steps_left: int, length_left_m: float, speed_min_mps: float,
                         speed_max_mps: float, final_speed_mps: float | None = None) -> tuple[float, float]:
    """The speeds [m/s] the next of ``steps_left`` steps of ``step_s`` [s] may be flown at, with
    ``length_left_m`` [m] of path to its end: within the envelope, and leaving the other steps a
    length they can fly (:func:`steps_distance_range_m`). The last step's range is the one speed
    ``length_left_m / step_s``.

    From a state the envelope can still finish in time the range is never empty (where rounding
    crosses its ends, it is their midpoint).
    """
    if steps_left <= 1:
        return _within(length_left_m / step_s, length_left_m / step_s, speed_min_mps, speed_max_mps)
    shortest_m, longest_m = steps_distance_range_m(step_s, steps_left - 1, speed_min_mps, speed_max_mps,
                                                   final_speed_mps)
    return _within((length_left_m - longest_m) / step_s, (length_left_m - shortest_m) / step_s,
                   speed_min_mps, speed_max_mps)


def flown_speed_mps(commanded_mps: float, error_mps: float, low_mps: float, high_mps: float) -> float:
    """The speed flown [m/s]: the commanded speed plus the speed error, clipped to ``[low, high]``."""
    return min(max(commanded_mps + error_mps, low_mps), high_mps)


def _within(low_mps: float, high_mps: float, speed_min_mps: float, speed_max_mps: float) -> tuple[float, float]:
    """``[low, high]`` clipped to the envelope [m/s]; ends that cross give their midpoint."""
    low = min(max(low_mps, speed_min_mps), speed_max_mps)
    high = min(max(high_mps, speed_min_mps), speed_max_mps)
    if low > high:
        low = high = 0.5 * (low + high)
    return low, high
