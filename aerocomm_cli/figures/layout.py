"""Figures laid out by hand: margins from the texts that set them, labels where they cover nothing.

matplotlib's constrained layout measures every artist of a figure, twice; :func:`fit_column`
measures the few dozen texts that set a stack of axes' margins. :func:`place_labels` puts
annotations beside their points where they cover no marker, no other label and no line.
Both work in display units of a figure drawn by Agg; neither knows what a figure shows
(:mod:`aerocomm_cli.figures.plots` does).
"""

from __future__ import annotations

from typing import NamedTuple

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.text import Text

EDGE_PAD_PT = 4.0
"""Room between what a figure laid out by hand (:func:`fit_column`) shows and its edges, and
between its rows [pt]."""
LABEL_BOX = {"boxstyle": "round", "facecolor": "white", "edgecolor": "none", "alpha": 0.8}
LABEL_BOX_PAD_PT = 1.5
LINE_CLEARANCE_PT = 2.0
"""How far a label keeps from the lines of paths and links [pt], where it can."""
LABEL_DIRECTIONS = ((0, 1), (0, -1), (1, 0), (-1, 0), (0.7, 0.7), (-0.7, 0.7), (0.7, -0.7), (-0.7, -0.7))
"""Where a label may go from its point, in the order tried: above, below, right, left, diagonals."""
_ALIGNED_SHIFT = {"center": 0.0, "left": 0.5, "right": -0.5, "bottom": 0.5, "top": -0.5}
"""Where a label's box lies, aligned so on its anchor, from centred on it [its width or height]:
aligned left, half its width to the right; aligned top, half its height down."""


def fit_column(figure: Figure, rows: list, twins: list | None = None, heading=None, ratios=None,
               legend_outside: bool = False, fixed_pt: dict[int, float] | None = None,
               widths: dict[int, float] | None = None, space_pt: dict[int, float] | None = None) -> None:
    """Place ``rows`` (axes stacked from the top down, as wide as each other), their ``twins``
    (``twinx`` axes, or None) and the figure's title ``heading`` by hand, from the texts that set
    the margins: tick labels (as the axes' locators and formatters give them), axis labels,
    titles and a legend to the right of the first row (``legend_outside``: ``loc="upper left"`` at
    ``bbox_to_anchor=(1.02, 1)``).

    Constrained layout finds the same margins in two passes over every artist of the figure, a
    third of its time; this measures a few dozen texts. ``ratios``: the rows' heights relative
    to each other (equal by default); ``fixed_pt``: rows of a fixed height [pt] instead (a colour
    bar); ``widths``: rows narrower than the others, centred under them [fraction of their
    width]; ``space_pt``: more room above some rows [pt]. The figure has no layout engine.
    """
    renderer = FigureCanvasAgg(figure).get_renderer()
    to_pt = 72.0 / figure.dpi
    width, height = figure.get_size_inches() * 72.0
    twins = twins or [None] * len(rows)
    ratios = np.ones(len(rows)) if ratios is None else np.asarray(ratios, dtype=float)
    fixed_pt, widths, space_pt = fixed_pt or {}, widths or {}, space_pt or {}
    rc = matplotlib.rcParams
    y_tick = rc["ytick.major.size"] + rc["ytick.major.pad"]

    def size(text) -> tuple[float, float]:  # [pt]
        if text is None or not text.get_visible() or not text.get_text():
            return 0.0, 0.0
        box = text.get_window_extent(renderer)
        return box.width * to_pt, box.height * to_pt

    def label(axis) -> float:  # room for an axis label across its axis [pt]
        extent = size(axis.label)[0 if axis.axis_name == "y" else 1]
        return extent + axis.labelpad if extent else 0.0

    def ticks(axis) -> tuple[list, float]:
        """The axis' labelled ticks as (fraction along it, width, height [pt]), and its offset text's height."""
        shown = axis.get_tick_params()
        if not shown.get("labelbottom" if axis.axis_name == "x" else "labelleft", True) \
                and not shown.get("labelright", False):
            return [], 0.0
        start, end = axis.get_view_interval()
        locations = np.asarray(axis.get_majorticklocs(), dtype=float)
        tolerance = 1e-9 * abs(end - start)
        locations = locations[(locations >= min(start, end) - tolerance) & (locations <= max(start, end) + tolerance)]
        formatter = axis.get_major_formatter()
        font = rc[f"{axis.axis_name}tick.labelsize"]
        labelled = []
        for location, text in zip(locations, formatter.format_ticks(locations), strict=True):
            w, h = tick_size(text, font)
            labelled.append(((location - start) / (end - start) if end != start else 0.5, w, h))
        offset = formatter.get_offset() if hasattr(formatter, "get_offset") else ""
        return labelled, tick_size(offset, font)[1] if offset else 0.0

    measured: dict = {}

    def tick_size(text: str, font) -> tuple[float, float]:  # [pt], measured once in both passes below
        if (text, font) not in measured:
            measured[text, font] = size(Text(0, 0, text, fontproperties=FontProperties(size=font), figure=figure))
        return measured[text, font]

    def widest(axis) -> tuple[float, float]:  # widest tick label and offset text height [pt]
        labelled, offset = ticks(axis)
        return max((w for _, w, _ in labelled), default=0.0), offset

    legend = rows[0].get_legend() if legend_outside else None
    legend_width = legend.get_window_extent(renderer).width * to_pt if legend is not None else 0.0
    heading_height = size(heading)[1]
    for _ in range(2):  # the ticks follow the axes' lengths: measured again where the axes end up
        left, right = EDGE_PAD_PT, 0.0 if legend is not None else EDGE_PAD_PT
        above, below = [], []  # room above and below each row [pt]
        overhangs = []  # texts centred on the rows: (where, as a fraction of their width; width [pt])
        for index, (axis, twin) in enumerate(zip(rows, twins, strict=True)):
            tick_width, offset = widest(axis.yaxis)
            left = max(left, EDGE_PAD_PT + label(axis.yaxis) + tick_width + (y_tick if tick_width else 0.0))
            if twin is not None:
                twin_width, twin_offset = widest(twin.yaxis)
                right = max(right, EDGE_PAD_PT + label(twin.yaxis) + twin_width + (y_tick if twin_width else 0.0))
                offset = max(offset, twin_offset)
            title_width, title_height = size(axis.title)
            above.append((title_height + rc["axes.titlepad"] if title_height else 0.0) + offset
                         + space_pt.get(index, 0.0))
            x_ticks, x_offset = ticks(axis.xaxis)
            tick_height = max((h for _, _, h in x_ticks), default=0.0)
            below.append(rc["xtick.major.size"] + (tick_height + rc["xtick.major.pad"] if tick_height else 0.0)
                         + label(axis.xaxis) + x_offset)
            share = widths.get(index, 1.0)
            overhangs += [(0.5, title_width)] + [(0.5 + share * (fraction - 0.5), w) for fraction, w, _ in x_ticks]
        top = EDGE_PAD_PT + (heading_height + EDGE_PAD_PT if heading_height else 0.0) + above[0]
        gaps = [below[index - 1] + EDGE_PAD_PT + above[index] for index in range(1, len(rows))]
        bottom = EDGE_PAD_PT + below[-1]

        def across() -> float:  # the rows' width [pt]; a legend to the right starts at 1.02 of it
            if legend is None:
                return width - left - right
            return (width - left - right - legend_width - EDGE_PAD_PT) / 1.02

        for _ in range(50):  # titles and end tick labels wider than their room reach into the margins
            span = across()
            needs_left = EDGE_PAD_PT + max(0.5 * w - at * span for at, w in overhangs)
            needs_right = EDGE_PAD_PT + max(0.5 * w - (1 - at) * span for at, w in overhangs)
            has_right = width - left - span
            if needs_left <= left + 1e-6 and needs_right <= has_right + 1e-6:
                break
            left = max(left, needs_left)
            right += max(0.0, needs_right - has_right)
        span = across()
        free = height - top - bottom - sum(gaps) - sum(fixed_pt.values())
        shares = np.array([0.0 if index in fixed_pt else ratio for index, ratio in enumerate(ratios)])
        heights = [fixed_pt.get(index, free * shares[index] / shares.sum()) for index in range(len(rows))]
        y = height - top
        for index, (axis, twin) in enumerate(zip(rows, twins, strict=True)):
            y -= gaps[index - 1] if index else 0.0
            share = widths.get(index, 1.0)
            position = [(left + 0.5 * (1 - share) * span) / width, (y - heights[index]) / height,
                        share * span / width, heights[index] / height]
            for each in (axis, twin):
                if each is not None:
                    each.set_position(position)
            y -= heights[index]
    if heading is not None:
        heading.set_y(1.0 - EDGE_PAD_PT / height)


class Label(NamedTuple):
    """A label to place next to ``point`` (data coordinates), at least ``clearance`` [pt] away.

    ``owner``: the index of the label's own marker, which it does not avoid (the clearance keeps
    it off); ``directions``: where it may go from its point, in the order tried.
    """

    point: np.ndarray
    text: str
    color: str
    clearance: float
    owner: int | None = None
    directions: tuple[tuple[float, float], ...] = LABEL_DIRECTIONS


def place_labels(axis, renderer, requests: list[Label], markers: list, lines: list, fontsize: float) -> None:
    """Annotate each label next to its point, in ``fontsize`` [pt].

    Its directions are tried at growing distances; the first spot inside the axes that covers
    no marker other than its own (``(point, radius [pt])``), no label placed before and no line
    (``(start, end)`` segments) wins, else the one that covers the fewest (a marker or a label
    counts as ten lines). Every spot of a label is scored at once (a swarm's top view has 300
    labels, 700 boxes and 200 lines).
    """
    to_pixels = axis.figure.dpi / 72
    pad = LABEL_BOX_PAD_PT * to_pixels
    marker_boxes = np.zeros((len(markers), 4))  # x0, y0, x1, y1 [pixel]
    for index, (point, radius) in enumerate(markers):
        x, y = axis.transData.transform(point)
        half = radius * to_pixels
        marker_boxes[index] = (x - half, y - half, x + half, y + half)
    placed = np.zeros((0, 4))
    segments = (axis.transData.transform(np.reshape(lines, (-1, 2))).reshape(-1, 2, 2) if lines
                else np.zeros((0, 2, 2)))
    frame = axis.get_window_extent(renderer)
    for request in requests:
        label = axis.annotate(request.text, tuple(request.point), textcoords="offset points", xytext=(0, 0),
                              ha="center", va="center", fontsize=fontsize, color=request.color,
                              bbox={**LABEL_BOX, "pad": LABEL_BOX_PAD_PT / fontsize},
                              in_layout=False, annotation_clip=False)
        centred = label.get_window_extent(renderer)  # measured once: each spot moves it, at the same size
        width, height = centred.width, centred.height
        others = marker_boxes if request.owner is None else np.delete(marker_boxes, request.owner, axis=0)
        taken = np.concatenate((placed, others))
        spots = []  # in the order tried: offset [pt], alignments, box [pixel]
        for distance in (request.clearance + 2, request.clearance + 7, request.clearance + 14):
            for dx, dy in request.directions:
                horizontal = "center" if abs(dx) < 0.3 else "left" if dx > 0 else "right"
                vertical = "center" if abs(dy) < 0.3 else "bottom" if dy > 0 else "top"
                x0 = centred.x0 + dx * distance * to_pixels + _ALIGNED_SHIFT[horizontal] * width
                y0 = centred.y0 + dy * distance * to_pixels + _ALIGNED_SHIFT[vertical] * height
                spots.append(((dx * distance, dy * distance), horizontal, vertical,
                              (x0 - pad, y0 - pad, x0 + width + pad, y0 + height + pad)))
        boxes = np.array([box for *_, box in spots])
        inside = ((frame.x0 <= boxes[:, 0]) & (boxes[:, 2] <= frame.x1)
                  & (frame.y0 <= boxes[:, 1]) & (boxes[:, 3] <= frame.y1))
        covered = np.sum((boxes[:, None, 0] <= taken[None, :, 2]) & (taken[None, :, 0] <= boxes[:, None, 2])
                         & (boxes[:, None, 1] <= taken[None, :, 3]) & (taken[None, :, 1] <= boxes[:, None, 3]),
                         axis=1)
        cost = np.where(inside, 0, 1000) + 10 * covered + crossings(segments, boxes, LINE_CLEARANCE_PT * to_pixels)
        label.xyann, horizontal, vertical, box = spots[int(np.argmin(cost))]  # the first of the least
        label.set_horizontalalignment(horizontal)
        label.set_verticalalignment(vertical)
        placed = np.concatenate((placed, [box]))


def crossings(segments: np.ndarray, boxes: np.ndarray, margin: float) -> np.ndarray:
    """How many of the segments (n x 2 x 2, display coordinates) pass through each box (m x 4:
    x0, y0, x1, y1) grown by ``margin`` (Liang-Barsky clipping); m counts."""
    # Only a segment whose own box meets the boxes' span can pass through one of them.
    low_end, high_end = np.minimum(segments[:, 0], segments[:, 1]), np.maximum(segments[:, 0], segments[:, 1])
    near = ((low_end[:, 0] <= boxes[:, 2].max() + margin) & (high_end[:, 0] >= boxes[:, 0].min() - margin)
            & (low_end[:, 1] <= boxes[:, 3].max() + margin) & (high_end[:, 1] >= boxes[:, 1].min() - margin))
    segments = segments[near]
    if not len(segments):
        return np.zeros(len(boxes), dtype=int)
    start, step = segments[:, 0], segments[:, 1] - segments[:, 0]
    x0, y0, x1, y1 = (boxes[:, [side]] for side in range(4))  # m x 1, against the n segments
    low, high = np.zeros((len(boxes), len(segments))), np.ones((len(boxes), len(segments)))
    hit = np.ones((len(boxes), len(segments)), dtype=bool)
    for p, q in ((-step[:, 0], start[:, 0] - (x0 - margin)), (step[:, 0], (x1 + margin) - start[:, 0]),
                 (-step[:, 1], start[:, 1] - (y0 - margin)), (step[:, 1], (y1 + margin) - start[:, 1])):
        p = np.broadcast_to(p, q.shape)
        parallel = p == 0
        hit &= ~(parallel & (q < 0))
        ratio = np.divide(q, p, out=np.zeros_like(q), where=~parallel)
        low = np.where(~parallel & (p < 0), np.maximum(low, ratio), low)
        high = np.where(~parallel & (p > 0), np.minimum(high, ratio), high)
    return np.sum(hit & (low <= high), axis=1)
