"""The public API: load a scenario, solve it, read a result back, and what the other commands do.

Every command (``solve``, ``sweep``, ``reproduce``, ...) is built on :func:`load`,
:func:`solve` and :func:`read` and on the methods of the :class:`~aerocomm_cli.runs.solution.Solution`
they return (``save``, ``summary``, ``verify``, ``plot``, ``to_xarray``, ``to_dataframes``,
``to_dataframe``): the model's plain record with the behaviour of the layers above it;
:func:`verify`, :func:`compare`, :func:`capacity`, :func:`simulate` and :func:`sweep` do what the
commands of those names do, and return what they print::

    import aerocomm_cli as ac

    scenario = ac.load("scenarios/paper_single_node.yaml", ["nodes.U1.data=60 MB"])
    solution = ac.solve(scenario, intervals=800)
    print(solution.total_J, solution.certified_global)
    solution.save("results/paper")
    again = ac.read("results/paper/solution.h5")
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from aerocomm_cli import methods
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.model import solution as record
from aerocomm_cli.runs.solution import Solution
from aerocomm_cli.runs.solving import solve_scenario
from aerocomm_cli.scenario import Scenario
from aerocomm_cli.scenario.sources import load, scenario_yaml  # noqa: F401 - part of the API

if TYPE_CHECKING:
    from aerocomm_cli.analysis.capacity import NetworkCapacity, NodeCapacity
    from aerocomm_cli.analysis.compare import Comparison
    from aerocomm_cli.runs.simulation import SimulationResult
    from aerocomm_cli.verification.verify import Verification


def solve(scenario: Scenario, *, method: str | None = None, intervals: int | None = None,
          warm_start: Solution | None = None) -> Solution:
    """Solve a scenario, and verify the result independently of the solver.

    Parameters
    ----------
    scenario
        From :func:`load`.
    method, intervals
        Override ``solver.method`` and ``solver.intervals``.
    warm_start
        A solution of a scenario of the same shape (nodes, links, intervals) to start from.

    Returns
    -------
    Solution
        With its status (``optimal``, or ``failed`` when it does not verify), method,
        ``certified_global``, solver statistics and the verification; ``save``,
        ``summary``, ``plot`` and ``to_xarray`` work on it.

    Raises
    ------
    ScenarioError
        If the scenario cannot be flown or the method cannot solve it.
    InfeasibleError
        If the data exceeds what the mission can offload (demand and limit in the message).
    SolverError
        If the method fails.
    """
    return Solution.of(solve_scenario(scenario, method=method, intervals=intervals, warm_start=warm_start))


def read(path: str | os.PathLike[str]) -> Solution:
    """Read a ``solution.h5`` written by :meth:`Solution.save` (or ``aerocomm solve``).

    The problem is rebuilt from the scenario stored in the file (:func:`aerocomm_cli.io.hdf5.load_result`,
    the one read path of a ``solution.h5``).

    Raises
    ------
    ScenarioError
        If the file is missing, not an aerocomm result, or its nodes and links are not those of its
        stored scenario.
    """
    from aerocomm_cli.io.hdf5 import load_result

    solution, _ = load_result(path)
    return Solution.of(solution)


def verify(result: str | os.PathLike[str] | Solution, *, refinement: int = 10,
           tolerance: float | None = None) -> Verification:
    """Re-check a result independently of the solver, as ``aerocomm verify`` does.

    Parameters
    ----------
    result
        A ``solution.h5`` (its seal, units and totals, the ``summary.json`` beside it, and the
        solution), or a :class:`Solution` (the solution only).
    refinement
        Sub-intervals per interval of the fine grid the channel is checked on.
    tolerance
        The largest discretization error that passes (default: the scenario's ``solver.tolerance``).

    Returns
    -------
    Verification
        Every metric with its threshold, the failed checks and what was not checked (``notes``);
        ``summary()`` is the ``verify --json`` mapping.

    Raises
    ------
    ScenarioError
        If the tolerance is not positive and finite, or the file is not a result (one line naming the part).
    """
    from aerocomm_cli.io import integrity
    from aerocomm_cli.verification.verify import verify as verify_solution

    if tolerance is not None and not 0 < tolerance < float("inf"):
        raise ScenarioError("tolerance", f"expected a positive, finite tolerance, got {tolerance:g}", "verify()")
    if isinstance(result, record.Solution):
        solution, problem, file_check = result, result._problem(), None
    else:
        from aerocomm_cli.io.hdf5 import load_result
        from aerocomm_cli.io.results import FILE_OF_KIND, kind_of

        kind = kind_of(result, expected="a solution.h5")
        if kind != "solution":
            raise ScenarioError("", f"expected a solution.h5 to re-check, got a {FILE_OF_KIND[kind]}", str(result))
        solution, problem = load_result(result)
        file_check = integrity.check_file(result, solution)  # digest, units, totals, summary.json
    tolerance = problem.tolerance if tolerance is None else tolerance
    verification = methods.with_grid_error(problem, solution, verify_solution(
        problem, solution, refinement=refinement, tolerance=tolerance), tolerance)
    return verification if file_check is None else integrity.merged(verification, file_check)


def compare(source: Scenario | Solution) -> Comparison:
    """The optimum against today's policies on its own grid, as ``aerocomm compare`` computes it.

    Parameters
    ----------
    source
        A scenario (from :func:`load`; it is solved first) or a solution (from :func:`solve` or :func:`read`).

    Returns
    -------
    Comparison
        One :class:`~aerocomm_cli.analysis.compare.PolicyResult` per policy; ``summary()`` is ``comparison.json``.

    Raises
    ------
    InfeasibleError, SolverError
        If the optimum itself is infeasible or fails (a policy never raises: it is reported infeasible).
    """
    from aerocomm_cli.analysis.compare import compare as compare_policies

    optimum = Solution.of(source) if isinstance(source, record.Solution) else solve(source)
    return compare_policies(optimum._problem(), optimum)


def capacity(scenario: Scenario) -> NodeCapacity | NetworkCapacity:
    """The most data the horizon allows, as ``aerocomm capacity`` finds it.

    Returns
    -------
    NodeCapacity or NetworkCapacity
        For one node, the most data with its speed range and at the fixed speed that flies its path
        in the horizon; for a network, the largest scale of all data loads at the scenario's speeds
        and at cruise speeds.
    """
    from aerocomm_cli.analysis.capacity import network_capacity, single_node_capacity

    problem = build_problem(scenario)
    return network_capacity(problem) if len(problem.nodes) > 1 else single_node_capacity(problem)


def simulate(scenario: Scenario, *, runs: int | None = None, seed: int | None = None,
             jobs: int | None = 1, executor: str = "local", address: str | None = None,
             scheduler_file: str | os.PathLike[str] | None = None,
             progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Fly the plan blindly, re-plan it closed loop, and the clairvoyant optimum through Monte Carlo
    worlds, as ``aerocomm simulate`` does (:func:`aerocomm_cli.analysis.simulation.simulate`).

    Parameters
    ----------
    scenario
        With a ``simulation`` section.
    runs, seed
        Override ``simulation.runs`` and ``simulation.seed``.
    jobs
        Processes (``local``) or workers (a local Dask cluster); 1 runs in this one.
    executor, address, scheduler_file
        ``local`` (a process pool) or ``dask``: the scheduler at ``address``, or the one the
        scheduler file names, or a local cluster.
    progress
        Called with (runs done, runs) after every run.

    Returns
    -------
    SimulationResult
        ``summary()`` is ``simulation.json``; ``save(folder)`` writes its files and figures.
    """
    from aerocomm_cli.runs.simulation import simulate as simulate_runs

    return simulate_runs(scenario, runs=runs, seed=seed, jobs=jobs, executor=executor, address=address,
                         progress=progress, scheduler_file=scheduler_file)


def sweep(source: str | os.PathLike[str], output: str | os.PathLike[str] = "results", *, jobs: int | None = None,
          force: bool = False) -> Path:
    """Solve every point of a sweep file, as ``aerocomm sweep`` does; returns the folder of its ``sweep.csv``.

    Parameters
    ----------
    source
        The sweep file (``base``, ``vary``).
    output
        The folder the sweep's folder goes in.
    jobs
        Worker processes (default: the CPU count).
    force
        Solve every point again, forgetting the rows of an earlier run.
    """
    from aerocomm_cli.runs.sweep import load_sweep, run_sweep

    return run_sweep(load_sweep(source), output, jobs=jobs, force=force)
