"""What every figure shares: the style, the colours, a few drawing helpers, and how a figure is written.

The figures of a solution (:mod:`aerocomm_cli.figures.plots`) and of many results
(:mod:`aerocomm_cli.figures.overview`, :mod:`aerocomm_cli.figures.simulation`) use matplotlib's
object API (no pyplot), so they run headless. Styling lives in :data:`STYLE` and the colour
helpers here, and nowhere else. Units on the axes are the ones a reader of the paper expects:
minutes, km, km/h, MB, Mbit/s, kJ.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import StepPatch

from aerocomm_cli.figures.names import DEFAULT_DPI
from aerocomm_cli.io.files import FIGURE_FORMATS, atomic_path
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import SENDING_THRESHOLD_REL, LinkTrajectory, Solution
from aerocomm_cli.core.units import S_PER_MIN

FORMATS = FIGURE_FORMATS
STYLE = {
    "figure.dpi": DEFAULT_DPI,
    "savefig.dpi": DEFAULT_DPI,
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 8.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.6,
    "axes.spines.top": False,
}
SIZES = {
    "node": (7.5, 7.0), "buffers": (7.5, 3.8), "geometry": (8.5, 8.0), "energy": (6.5, 2.4), "mac": (7.5, 8.0),
    "capacity_region": (7.8, 5.4), "sweep": (8.5, 8.0), "channel": (8.5, 6.5),
}
"""Figure sizes [inch] by figure; the geometry figure's height is its largest, the energy
figure's its smallest (both grow with what they show)."""
SMALL_FONT = 7.5
"""Font size of annotations and of crowded legends [pt]."""
BOUND = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.8}
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:gray")
PNG_OPTIONS = {"compress_level": 3}
"""How PNGs are compressed: zlib level 3 writes them in about three quarters of the time of
the default (6), about 10 % larger; the pixels are the same."""


POWER_LIMIT_SHOWN = 0.25
"""A power axis reaches up to the power limit, drawn as a dashed line, when the powers reach this
fraction of it; below, the axis follows the powers (a sensor's milliwatts under a 100 W limit
would draw as zero) and the limit is a note in the legend."""


class PowerScale:
    """How a power axis shows powers of peak ``peak_W`` under the limit ``limit_W``: in W, mW or µW,
    up to the limit (:attr:`limit_drawn`) or up to the powers with the limit as a note.

    Parameters
    ----------
    peak_W
        The largest power drawn [W].
    limit_W
        The power limit [W] (a node's ``max_power``, the largest of several).
    """

    def __init__(self, peak_W: float, limit_W: float) -> None:
        self.limit_W = limit_W
        self.limit_drawn = peak_W <= 0 or peak_W >= POWER_LIMIT_SHOWN * limit_W
        shown = max(peak_W, limit_W) if self.limit_drawn else peak_W
        self.unit, self.per_W = next(((unit, per_W) for unit, per_W in (("W", 1.0), ("mW", 1e3))
                                      if shown * per_W >= 1.0 or shown <= 0), ("µW", 1e6))

    @property
    def label(self) -> str:
        """The axis label."""
        return f"transmit power [{self.unit}]"

    def limit_note(self, label: str) -> str:
        """The legend entry of a limit that is not drawn, for a line that would be labelled ``label``."""
        return f"{label}: {self.limit_W:g} W, off the scale"

    def draw_limit(self, axis, label: str, **style) -> None:
        """The limit as a dashed line labelled ``label``, or (not drawn) as a note in the legend."""
        if self.limit_drawn:
            axis.axhline(self.limit_W * self.per_W, **BOUND, **style, label=label)
        else:
            axis.plot([], [], linestyle="none", label=self.limit_note(label))


def style(dpi: int = DEFAULT_DPI) -> dict:
    """:data:`STYLE` at ``dpi`` [dots per inch]."""
    return {**STYLE, "figure.dpi": dpi, "savefig.dpi": dpi}


def new_figure(kind: str, layout: str | None = "constrained") -> Figure:
    """An empty figure of the size of ``kind`` (:data:`SIZES`)."""
    return Figure(figsize=SIZES[kind], layout=layout)


def node_color(index: int) -> str:
    """The colour of the ``index``-th node, in every figure."""
    return COLORS[index % len(COLORS)]


def minutes_of(solution: Solution) -> np.ndarray:
    """The grid points of ``solution`` [min]."""
    return solution.time_s / S_PER_MIN


def outgoing_links(solution: Solution, node_id: str) -> list[LinkTrajectory]:
    """The links out of ``node_id``."""
    return [link for link in solution.links if link.source == node_id]


def incoming_links(solution: Solution, node_id: str) -> list[LinkTrajectory]:
    """The links into ``node_id``."""
    return [link for link in solution.links if link.receiver == node_id]


def carries_data(problem: Problem, link: LinkTrajectory) -> bool:
    """True if the link ever sends (the threshold of the SIC order: solvers leave a few bit/s on idle links)."""
    return bool(np.any(link.rate_bps > SENDING_THRESHOLD_REL * problem.bandwidth_Hz))


def stairs(axis, values: np.ndarray, edges: np.ndarray, **style) -> StepPatch:
    """``axis.stairs(values, edges, baseline=None, **style)``: ``values`` (n,) held between
    ``edges`` (n + 1,), both in the units of the axes, without the data limits that ``stairs``
    computes segment by segment (50 ms for 2000 steps); they are the box of the edges and values."""
    patch = axis.add_artist(StepPatch(values, edges, baseline=None, fill=False, **style))
    axis.update_datalim([(edges[0], np.min(values)), (edges[-1], np.max(values))])
    axis.autoscale_view()
    return patch


def legend_outside(axis, **options) -> None:
    """A legend to the right of the axes: it never covers data."""
    axis.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **options)


def save_figure(make: Callable[[], Figure], target: str | Path, dpi: int = DEFAULT_DPI) -> Path:
    """Draw a figure in the project's style at ``dpi`` [dots per inch] and write it to ``target`` (its
    suffix the format), atomically.

    A PNG is drawn once, which lays the figure out (``savefig`` lays it out in a draw of its
    own first), and compressed with :data:`PNG_OPTIONS`. Its layout (constrained, or by hand,
    :func:`~aerocomm_cli.figures.layout.fit_column`) already fits everything in it: no
    ``bbox_inches="tight"``, which measures the figure in one more draw.
    """
    fmt = Path(target).suffix.lstrip(".") or "png"
    with matplotlib.rc_context(style(dpi)):
        figure = make()
        with atomic_path(target) as temporary:
            if fmt == "png":
                # The canvas that laid the figure out, if any: its renderer holds the texts measured.
                canvas = figure.canvas if isinstance(figure.canvas, FigureCanvasAgg) else FigureCanvasAgg(figure)
                canvas.print_png(temporary, pil_kwargs=PNG_OPTIONS)
            else:
                figure.savefig(temporary, format=fmt)
    return Path(target)
