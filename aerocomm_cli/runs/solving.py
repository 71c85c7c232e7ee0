"""A scenario solved: the problem built from it, solved and verified, with the problem and the
scenario text attached to the solution for the files written from it.

:func:`aerocomm_cli.solve` is this with the API's :class:`~aerocomm_cli.runs.solution.Solution`
around the result; sweeps and the reproduction call it directly.
"""

from __future__ import annotations

from dataclasses import replace

from aerocomm_cli import methods
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.model.solution import Solution
from aerocomm_cli.scenario import Scenario
from aerocomm_cli.scenario.sources import scenario_yaml, with_solver_options


def solve_scenario(scenario: Scenario, *, method: str | None = None, intervals: int | None = None,
                   warm_start: Solution | None = None) -> Solution:
    """Solve ``scenario`` and verify the result independently of the solver (:func:`aerocomm_cli.methods.solve`).

    Parameters
    ----------
    scenario
        From :func:`aerocomm_cli.scenario.sources.load`.
    method, intervals
        Override ``solver.method`` and ``solver.intervals`` (in the stored scenario text too).
    warm_start
        A solution of a scenario of the same shape (nodes, links, intervals) to start from.

    Returns
    -------
    Solution
        The plain record, with ``problem`` and ``scenario_yaml`` set.

    Raises
    ------
    ScenarioError, InfeasibleError, SolverError
        As :func:`aerocomm_cli.solve` documents them.
    """
    changes = {key: value for key, value in (("method", method), ("intervals", intervals)) if value is not None}
    if changes:
        scenario = with_solver_options(scenario, changes)
    problem = build_problem(scenario)
    solution = methods.solve(problem, warm_start=warm_start)
    return replace(solution, problem=problem, scenario_yaml=scenario_yaml(scenario))
