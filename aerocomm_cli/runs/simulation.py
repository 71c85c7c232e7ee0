"""The simulation users get: the closed loop's record with its files and figures.

:class:`aerocomm_cli.analysis.simulation.SimulationResult` is a plain record of the runs and the
nominal plan; :class:`SimulationResult` here is that record with :meth:`~SimulationResult.save`,
which writes its files (:mod:`aerocomm_cli.io.simulation_file`) and draws its figures
(:mod:`aerocomm_cli.figures.simulation`) as one unit. :func:`simulate` runs the simulation and
returns it, its nominal plan an :class:`aerocomm_cli.runs.solution.Solution`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from aerocomm_cli.analysis import simulation
from aerocomm_cli.runs.solution import Solution
from aerocomm_cli.scenario import Scenario


class SimulationResult(simulation.SimulationResult):
    """Every run of a simulation and the nominal plan they start from
    (:class:`aerocomm_cli.analysis.simulation.SimulationResult`, its attributes), with :meth:`save`."""

    @classmethod
    def of(cls, result: simulation.SimulationResult) -> SimulationResult:
        """``result`` (a record) as a :class:`SimulationResult`, its nominal plan a :class:`Solution`."""
        values = {f.name: getattr(result, f.name) for f in fields(result)}
        return cls(**{**values, "nominal": Solution.of(result.nominal)})

    def save(self, folder: str | os.PathLike[str], *, figures: bool = True) -> list[str]:
        """Write ``simulation.h5``, ``simulation.json``, ``scenario.yaml`` and (with ``figures``) the figures
        into ``folder`` as one unit (:func:`aerocomm_cli.io.files.atomic_folder`); returns the paths written
        (the files and figures, not ``scenario.yaml``).

        Files of an older simulation in the folder go (its figures too, with ``figures=False``);
        other files stay.

        Raises
        ------
        OutputError
            If any of them cannot be written; the folder is then untouched.
        """
        from aerocomm_cli.io.files import atomic_folder, is_simulation_file
        from aerocomm_cli.io.simulation_file import write_files

        folder = Path(folder)
        with atomic_folder(folder, owns=is_simulation_file) as temporary:
            written = write_files(self, temporary)
            if figures:  # matplotlib is imported only to draw
                from aerocomm_cli.figures.simulation import draw_figures

                written += draw_figures(self, temporary)
        return [str(folder / path.name) for path in written]


def simulate(scenario: Scenario, *, runs: int | None = None, seed: int | None = None, jobs: int | None = 1,
             executor: str = "local", address: str | None = None,
             progress: Callable[[int, int], None] | None = None,
             scheduler_file: str | Path | None = None) -> SimulationResult:
    """:func:`aerocomm_cli.analysis.simulation.simulate` (its parameters and errors), as a :class:`SimulationResult`."""
    return SimulationResult.of(simulation.simulate(scenario, runs=runs, seed=seed, jobs=jobs, executor=executor,
                                                   address=address, progress=progress, scheduler_file=scheduler_file))
