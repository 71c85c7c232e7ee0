"""The figures of a result file, drawn again from the file alone: what ``aerocomm plot`` writes.

A ``solution.h5`` gets the figures of its solve, a ``comparison.json`` its ``comparison.png``, a
``simulation.h5`` its fan chart, energies and data delivered (:mod:`aerocomm_cli.io.results`
tells the kinds apart).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.figures.names import parse_figure_options
from aerocomm_cli.io.results import FILE_OF_KIND, kind_of


def draw_result_file(result: Path, folder: Path | None = None, fmt: str = "png", *, at: Sequence[str] = (),
                     figures: Sequence[str] = (), dpi: str | None = None) -> list[Path]:
    """Draw the figures of a result file.

    Parameters
    ----------
    result
        A ``solution.h5``, ``simulation.h5`` or ``comparison.json``.
    folder
        Where the figures go (default: the result's folder).
    fmt
        The figure file format: ``png``, ``pdf`` or ``svg``.
    at
        Instants for the capacity-region figures of a solution, as ``--at`` takes them: ``"10 min"``,
        ``"90 s"``, or a bare number of minutes (default: three where both transmit).
    figures, dpi
        ``--figures`` and ``--dpi``: the families of a solution's figures and their resolution [dots per inch].

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ScenarioError
        Naming the option, where ``at``, ``figures`` or ``dpi`` do not apply to the file or are out
        of range, and for a file that holds nothing to draw (a ``summary.json``, a ``simulation.json``).
    """
    kind = kind_of(result)
    if kind != "solution" and at:
        raise ScenarioError("--at", f"applies to the capacity-region figures of a solution.h5, not to a "
                            f"{FILE_OF_KIND[kind]}")
    if kind != "solution" and (figures or dpi is not None):
        raise ScenarioError("--figures" if figures else "--dpi", f"applies to the figures of a solution.h5, not to a "
                            f"{FILE_OF_KIND[kind]}")
    families, resolution = parse_figure_options(figures, dpi, at=at)
    folder = folder or result.parent
    if kind == "comparison":
        from aerocomm_cli.figures.overview import write_comparison_figure
        from aerocomm_cli.io.results import read_mapping

        _, comparison = read_mapping(result)
        try:
            return [write_comparison_figure(comparison, folder / f"comparison.{fmt}")]
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as error:  # a comparison.json edited
            detail = " ".join(f"{type(error).__name__}: {error}".split())[:200]
            raise ScenarioError("", f"expected a comparison written by aerocomm ({detail})", str(result)) from None
    if kind == "simulation":
        from aerocomm_cli.figures.simulation import draw_figures
        from aerocomm_cli.io.simulation_file import read_result

        return draw_figures(read_result(result), folder, fmt)
    if kind in ("summary", "simulation-summary"):
        beside = "solution.h5" if kind == "summary" else "simulation.h5"
        raise ScenarioError("", f"a {FILE_OF_KIND[kind]} holds no trajectories to draw: plot the {beside} beside it",
                            str(result))
    return _solution_figures(result, folder, fmt, at, families, resolution)


def _solution_figures(result: Path, folder: Path, fmt: str, at: Sequence[str], families: tuple[str, ...] | None,
                      resolution: int) -> list[Path]:
    """Draw the figures of a ``solution.h5`` into ``folder``: ``at`` the capacity-region instants as given,
    ``families`` and ``resolution`` [dots per inch] those of ``--figures`` and ``--dpi``."""
    from aerocomm_cli.core.units import TIME, split_number_unit

    def minutes(text: str) -> float:
        split = split_number_unit(text)
        try:  # bare numbers stay minutes, as --at always took them
            return TIME.parse(text) / 60 if split is None or split[1] else TIME.parse(split[0])
        except ValueError as error:
            raise ScenarioError("--at", str(error)) from None

    at_min = [minutes(text) for text in at]
    from aerocomm_cli.io.hdf5 import load_result

    solution, problem = load_result(result)
    horizon_min = solution.time_s[-1] / 60
    outside = [minute for minute in at_min if not 0 <= minute <= horizon_min]
    if outside:
        raise ScenarioError("--at", f"expected instants within 0..{horizon_min:g} min, got {outside[0]:g}")
    from aerocomm_cli.figures.plots import capacity_region_receivers, require_figures, write_figures

    require_figures(solution, problem, families)
    if at_min and not capacity_region_receivers(solution):
        raise ScenarioError("--at", "this result has no capacity-region figure "
                            "(no receiver hears two transmitters at once)")
    return write_figures(solution, problem, folder, fmt, region_minutes=tuple(at_min), workers=os.cpu_count() or 1,
                         families=families, dpi=resolution)
