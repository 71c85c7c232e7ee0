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
from collections.abc import Callable, Mapping, Sequence
from importlib import import_module
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aerocomm_cli.errors import ScenarioError

if TYPE_CHECKING:
    from contextlib import AbstractContextManager

    from aerocomm_cli.analysis.capacity import NetworkCapacity, NodeCapacity
    from aerocomm_cli.analysis.compare import Comparison
    from aerocomm_cli.figures.drawing import FigureProcess
    from aerocomm_cli.io.examples import Example
    from aerocomm_cli.io.result_folders import Claim
    from aerocomm_cli.model.problem import Problem
    from aerocomm_cli.runs.reproduce import Row
    from aerocomm_cli.runs.simulation import SimulationResult
    from aerocomm_cli.runs.solution import Solution
    from aerocomm_cli.runs.sweep import Progress, Sweep
    from aerocomm_cli.scenario import Scenario
    from aerocomm_cli.verification.verify import Verification

_NAMES = {
    "load": "aerocomm_cli.scenario.sources",
    "scenario_yaml": "aerocomm_cli.scenario.sources",
    "build_problem": "aerocomm_cli.model.problem",
    "Solution": "aerocomm_cli.runs.solution",
    "describe_data": "aerocomm_cli.model.prices",
    **dict.fromkeys(("BITS_PER_MB", "energy_column", "format_data", "format_duration", "format_speed", "readable"),
                    "aerocomm_cli.core.units"),
    **dict.fromkeys(("DEFAULT_DPI", "DPI_RANGE", "FIGURE_FAMILIES", "parse_figure_options"), "aerocomm_cli.figures.names"),
    **dict.fromkeys(("FIGURE_FORMATS", "figure_files"), "aerocomm_cli.io.files"),
}
"""Names of the API defined in the layers below, by the module that defines them, imported on first use
(so that ``import aerocomm_cli.api``, which every command does, loads neither numpy nor pydantic):
``load`` and ``scenario_yaml`` (:mod:`aerocomm_cli.scenario.sources`), ``build_problem``, the
:class:`~aerocomm_cli.runs.solution.Solution` the API returns, and what a front end prints with
(units, figure options, prices); ``verbosity`` is the module that says how much a command tells."""


def __getattr__(name: str) -> Any:
    if name == "verbosity":
        return import_module("aerocomm_cli.core.verbosity")
    if name in _NAMES:
        return getattr(import_module(_NAMES[name]), name)
    raise AttributeError(f"module 'aerocomm_cli.api' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_NAMES, "verbosity"})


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
    from aerocomm_cli.pipeline import solve_scenario
    from aerocomm_cli.runs.solution import Solution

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
    from aerocomm_cli.runs.solution import Solution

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
    from aerocomm_cli.verification.grid_error import with_grid_error

    if tolerance is not None and not 0 < tolerance < float("inf"):
        raise ScenarioError("tolerance", f"expected a positive, finite tolerance, got {tolerance:g}", "verify()")
    from aerocomm_cli.model import solution as record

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
    verification = with_grid_error(problem, solution, verify_solution(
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

    from aerocomm_cli.model import solution as record
    from aerocomm_cli.runs.solution import Solution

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
    from aerocomm_cli.model.problem import build_problem

    return capacity_of(build_problem(scenario))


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


# ---- What the other commands do, for the command line and any other front end; the light names it
# needs (figure options, units, verbosity) are in _NAMES above.


def bare_number_notes(overrides: Sequence[str]) -> list[str]:
    """What each bare number of ``overrides`` for a key with units is read as (``nodes.U1.data=60`` is
    60 bit), one line each; none for an override that states its unit."""
    from aerocomm_cli.scenario.bare_numbers import bare_number_notes as notes

    return notes(overrides)


def normalized(scenario: Scenario) -> dict[str, Any]:
    """The scenario with every default resolved, as plain SI numbers (m, s, m/s, bit, kg, W, Hz, N),
    as ``aerocomm validate`` prints it: itself a valid scenario.

    Raises
    ------
    ScenarioError
        If the scenario cannot be flown or no method solves it.
    """
    from aerocomm_cli.model.normalized import normalized_scenario

    from aerocomm_cli import pipeline
    from aerocomm_cli.model.problem import build_problem

    problem = build_problem(scenario)
    pipeline.choose(problem)
    return normalized_scenario(scenario, problem)


def json_schema(of: str = "scenario") -> dict[str, Any]:
    """The JSON Schema of scenario files (``of="scenario"``), of ``summary.json`` (``"summary"``) or of
    sweep files (``"sweep"``)."""
    if of == "summary":
        from aerocomm_cli.io.schemas import summary_json_schema as schema
    elif of == "sweep":
        from aerocomm_cli.runs.sweep.schema import sweep_json_schema as schema
    else:
        from aerocomm_cli.scenario import scenario_json_schema as schema
    return schema()


def is_sweep_file(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a sweep file: it names a ``base`` scenario and what to ``vary``; a scenario has neither."""
    from aerocomm_cli.scenario import read_yaml_mapping

    return {"base", "vary"} <= set(read_yaml_mapping(Path(path)))


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Load a sweep file and validate every point of it (:func:`aerocomm_cli.runs.sweep.load_sweep`)."""
    from aerocomm_cli.runs.sweep import load_sweep as load_sweep_file

    return load_sweep_file(path)


def run_sweep(definition: Sweep, output: str | os.PathLike[str] = "results", **options: Any) -> Path:
    """Solve every point of ``definition`` not yet in ``output/<name>/sweep.csv``, as ``aerocomm sweep``
    does; returns the sweep's folder. ``options`` are those of :func:`aerocomm_cli.runs.sweep.run_sweep`
    (``jobs``, ``executor``, ``address``, ``scheduler_file``, ``force``, ``warm_start``, ``on_progress``)."""
    from aerocomm_cli.runs.sweep import run_sweep as run

    return run(definition, output, **options)


def sweep_summary(definition: Sweep, folder: Path, final: Progress) -> dict[str, Any]:
    """The ``sweep --json`` mapping: the sweep, its files, the outcome counts of ``final`` (the last
    progress :func:`run_sweep` reported) and every row of ``sweep.csv``, typed."""
    from aerocomm_cli.runs.sweep import typed_rows

    figures = ["sweep.png"] + (["sweep_savings.png"] if definition.compare else [])
    return {"sweep": definition.name, "folder": str(folder), "table": str(folder / "sweep.csv"),
            "figures": [str(folder / name) for name in figures],
            "points": final.total, "solved": final.optimal, "infeasible": final.infeasible, "failed": final.failed,
            "done_before": final.skipped, "rows": typed_rows(definition, folder / "sweep.csv")}


def claim_folder(output: str | os.PathLike[str], scenario: Scenario, overrides: Sequence[str], *, writes: str,
                 force: bool = False) -> Claim:
    """The result folder of ``scenario`` (with ``overrides``) under ``output``, claimed for the files of
    ``writes`` (``"solution"``, ``"comparison"`` or ``"simulation"``) before any work is done
    (:mod:`aerocomm_cli.io.result_folders`); ``claim.prepare()`` makes it.

    Raises
    ------
    OutputError
        If the folder holds results of another scenario text and ``force`` is not given.
    """
    from aerocomm_cli.io import files
    from aerocomm_cli.io.result_folders import claim, result_folder
    from aerocomm_cli.scenario.sources import scenario_yaml

    owns = {"solution": files.is_solution_file, "comparison": files.is_comparison_file,
            "simulation": files.is_simulation_file}[writes]
    return claim(result_folder(output, scenario.name, overrides), scenario_yaml(scenario), owns, force=force)


def drawing_ahead(plots: bool) -> AbstractContextManager[FigureProcess | None]:
    """Where figures are drawn and a core is spare, a :class:`~aerocomm_cli.figures.drawing.FigureProcess`
    (matplotlib loads in it while this process solves) that draws them with a process per CPU;
    else a context of ``None`` (the figures are drawn in this process). ``plots``: whether figures are
    drawn at all."""
    from contextlib import nullcontext

    cpus = os.cpu_count() or 1
    if not plots or cpus < 2:
        return nullcontext()
    from aerocomm_cli.figures.drawing import FigureProcess

    return FigureProcess(workers=cpus)


def save_comparison(summary: Mapping[str, Any], claim: Claim) -> Path:
    """Write ``comparison.json`` (``summary``, from :func:`compare`) and ``comparison.png`` into the claimed
    folder (:func:`claim_folder`), both or neither, with the scenario they compare; returns the folder."""
    from aerocomm_cli.figures.overview import write_comparison_figure
    from aerocomm_cli.io.files import atomic_folder, is_comparison_file, write_json, write_scenario_record

    folder = claim.prepare()
    with atomic_folder(folder, owns=is_comparison_file) as temporary:
        write_json(temporary / "comparison.json", summary)
        write_comparison_figure(summary, temporary / "comparison.png")
        write_scenario_record(temporary, claim.scenario_text)
    return folder


def read_mapping(path: str | os.PathLike[str]) -> tuple[str, dict[str, Any]]:
    """The kind of a result file (``solution``, ``summary``, ``comparison``, ``simulation``,
    ``simulation-summary``) and its summary mapping, as ``aerocomm show --json`` prints it
    (:func:`aerocomm_cli.io.results.read_mapping`)."""
    from aerocomm_cli.io.results import read_mapping as read_result_mapping

    return read_result_mapping(path)


def plot_file(result: str | os.PathLike[str], folder: str | os.PathLike[str] | None = None, fmt: str = "png", *,
              at: Sequence[str] = (), figures: Sequence[str] = (), dpi: str | None = None) -> list[Path]:
    """Draw the figures of a result file, as ``aerocomm plot`` does; returns the files written
    (:func:`aerocomm_cli.figures.result_files.draw_result_file`: ``at`` the capacity-region instants,
    ``figures`` and ``dpi`` the families and resolution [dots per inch] of a solution's figures)."""
    from aerocomm_cli.figures.result_files import draw_result_file

    return draw_result_file(Path(result), None if folder is None else Path(folder), fmt, at=at, figures=figures,
                            dpi=dpi)


def capacity_of(problem: Problem) -> NodeCapacity | NetworkCapacity:
    """:func:`capacity` of a problem already built (:func:`build_problem`)."""
    from aerocomm_cli.analysis.capacity import network_capacity, single_node_capacity

    return network_capacity(problem) if len(problem.nodes) > 1 else single_node_capacity(problem)


def capacity_summary(limits: NodeCapacity | NetworkCapacity) -> dict[str, object]:
    """The ``capacity --json`` mapping of a node's or a network's limits (:func:`capacity`)."""
    from aerocomm_cli.analysis.capacity import NodeCapacity, capacity_summary as node_summary, network_capacity_summary

    return node_summary(limits) if isinstance(limits, NodeCapacity) else network_capacity_summary(limits)


def reproduce(scenarios: Path | None, output: Path) -> list[Row]:
    """Solve the paper's Section V and write ``reproduction.md`` and ``figures/`` into ``output``, as
    ``aerocomm reproduce`` does; one row per published number, next to ours (``scenarios``: the folder
    of the paper's scenarios, default the shipped examples)."""
    from aerocomm_cli.runs.reproduce import reproduce as reproduce_paper

    return reproduce_paper(scenarios, output)


def examples() -> list[Example]:
    """The example scenarios and sweeps shipped with aerocomm, each with its name and description."""
    from aerocomm_cli.io.examples import examples as shipped

    return shipped()


def find_example(name: str) -> Example:
    """The shipped example called ``name``, as :func:`examples` lists it.

    Raises
    ------
    ScenarioError
        If there is none of that name (the message names the examples).
    """
    from aerocomm_cli.io.examples import find

    return find(name)


def copy_example(name: str, folder: str | os.PathLike[str] = ".") -> Path:
    """Copy the shipped example ``name`` into ``folder`` (a sweep into ``folder/sweeps/``, with its base
    scenario); returns the file written. Never overwrites a file (:class:`~aerocomm_cli.errors.OutputError`)."""
    from aerocomm_cli.io.examples import copy

    return copy(name, folder)
