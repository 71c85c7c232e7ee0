"""The solution users get: the model's record with its files, figures, checks and tables.

:class:`aerocomm_cli.model.solution.Solution` is a plain record (the trajectories, energies,
status and statistics, and what is derived from them); the methods build it and nothing below
this layer needs more. :class:`Solution` here is that record with the behaviour that reaches
into the layers above the model: :meth:`~Solution.save` (:mod:`aerocomm_cli.io` writes,
:mod:`aerocomm_cli.figures` draws), :meth:`~Solution.verify` (:mod:`aerocomm_cli.verification`),
:meth:`~Solution.plot`, :meth:`~Solution.to_xarray` and the tables (:mod:`aerocomm_cli.io.frames`).
:func:`aerocomm_cli.solve`, :func:`aerocomm_cli.read` and every other public function return it
(``aerocomm_cli.Solution`` names it); :meth:`Solution.of` makes one of a record, and
:func:`dataclasses.replace` keeps the class.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aerocomm_cli.model import solution as record

if TYPE_CHECKING:
    from aerocomm_cli.figures.drawing import FigureProcess
    from aerocomm_cli.verification.verify import Verification


class Solution(record.Solution):
    """The result of one solve (:class:`aerocomm_cli.model.solution.Solution`, its attributes), with
    the methods that write, draw and re-check it."""

    @classmethod
    def of(cls, solution: record.Solution, **changes: Any) -> Solution:
        """``solution`` (a record, or a :class:`Solution`) as a :class:`Solution`, with ``changes`` to its fields."""
        if type(solution) is cls and not changes:
            return solution
        return cls(**{**{f.name: getattr(solution, f.name) for f in fields(solution)}, **changes})

    def save(self, folder: str | Path, *, plots: bool = True, format: str = "png",
             drawing: FigureProcess | None = None, figures: Sequence[str] | None = None,
             dpi: int | None = None) -> Path:
        """Write ``solution.h5``, ``summary.json``, ``scenario.yaml`` (the scenario text) and (``plots``) the
        figures into ``folder``, as one unit.

        The figures are drawn here, one after the other, or by ``drawing``, a
        :class:`~aerocomm_cli.figures.drawing.FigureProcess`: a process started earlier (it loads
        matplotlib meanwhile) that draws them with a process per worker. ``figures``: the figure
        families to write (:data:`~aerocomm_cli.io.files.FIGURE_FAMILIES`; by default those
        that suit the size of the network); ``dpi``: their resolution [dots per inch] (default
        :data:`~aerocomm_cli.figures.names.DEFAULT_DPI`).

        They are written into a temporary folder beside ``folder`` that then takes its place
        (:func:`aerocomm_cli.io.files.atomic_folder`): ``folder`` holds the whole old result or the
        whole new one, even after a crash. The files of an older result go, its figures too;
        other files in the folder stay.

        Returns
        -------
        The folder.

        Raises
        ------
        OutputError
            If any file cannot be written (no permission, a full disk, a folder in the place of a
            file); ``folder`` is then untouched.
        """
        from aerocomm_cli.figures.names import DEFAULT_DPI
        from aerocomm_cli.io.files import atomic_folder, is_solution_file, write_json, write_scenario_record
        from aerocomm_cli.io.hdf5 import write_solution

        folder = Path(folder)
        with atomic_folder(folder, owns=is_solution_file) as new:
            write_solution(new / "solution.h5", self, self.scenario_yaml)
            write_json(new / "summary.json", self.summary())
            if self.scenario_yaml:
                write_scenario_record(new, self.scenario_yaml)
            chosen = {"families": tuple(figures) if figures is not None else None, "dpi": dpi or DEFAULT_DPI}
            if plots and drawing is not None:
                drawing.write_figures(self, self._problem(), new, format, **chosen)
            elif plots:  # matplotlib is imported only to draw
                from aerocomm_cli.figures.plots import write_figures

                write_figures(self, self._problem(), new, format, **chosen)
        return folder

    def verify(self, *, refinement: int = 10, tolerance: float | None = None) -> Verification:
        """Re-check against the problem on a grid ``refinement`` times finer (:func:`aerocomm_cli.verification.verify.verify`);
        ``tolerance`` defaults to the scenario's ``solver.tolerance``."""
        from aerocomm_cli.verification.verify import verify

        problem = self._problem()
        return verify(problem, self, refinement=refinement,
                      tolerance=problem.tolerance if tolerance is None else tolerance)

    def plot(self, name: str | None = None, *, at_min: Sequence[float] = (), figures: Sequence[str] | None = None,
             dpi: int | None = None) -> Any:
        """The figures as matplotlib figures: a mapping name -> figure of the ``figures`` families
        (:data:`~aerocomm_cli.io.files.FIGURE_FAMILIES`; by default those that suit the size of the
        network, as ``save`` writes them), or the one called ``name``, of any family (``geometry``,
        ``buffers``, ``energy``, ``nodes``, ``multiple_access``, ``node_<id>``, ``mac_<receiver>``,
        ``capacity_region_<receiver>``); ``at_min``: instants of the capacity-region figures [min];
        ``dpi``: their resolution [dots per inch]."""
        from aerocomm_cli.figures.names import DEFAULT_DPI, FIGURE_FAMILIES
        from aerocomm_cli.figures.plots import draw, figure_makers

        dpi = dpi or DEFAULT_DPI
        if name is None:
            makers = figure_makers(self, self._problem(), tuple(at_min), tuple(figures) if figures else None)
            return {figure: draw(make, dpi) for figure, make in makers.items()}
        makers = figure_makers(self, self._problem(), tuple(at_min), tuple(FIGURE_FAMILIES))
        if name not in makers:
            raise KeyError(f"no figure {name!r} for this solution (figures: {', '.join(makers)})")
        return draw(makers[name], dpi)

    def to_xarray(self) -> Any:
        """An :class:`xarray.Dataset` (needs the ``xarray`` extra; :func:`aerocomm_cli.io.frames.to_xarray`)."""
        from aerocomm_cli.io.frames import to_xarray

        return to_xarray(self)

    def to_dataframes(self) -> dict[str, Any]:
        """Tidy :class:`pandas.DataFrame` tables by name: ``samples`` (per node and grid point), ``intervals``
        (per node and interval, with ``duration_s``), ``links`` (per link and interval, with ``source`` and
        ``receiver``), ``nodes`` (per node); needs the ``xarray`` extra (:func:`aerocomm_cli.io.frames.to_dataframes`)."""
        from aerocomm_cli.io.frames import to_dataframes

        return to_dataframes(self)

    def to_dataframe(self, table: str = "samples") -> Any:
        """One tidy table of :meth:`to_dataframes`: ``samples`` (the default), ``intervals``, ``links`` or
        ``nodes`` (:func:`aerocomm_cli.io.frames.to_dataframe`)."""
        from aerocomm_cli.io.frames import to_dataframe

        return to_dataframe(self, table)
