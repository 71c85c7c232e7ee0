"""The ``aerocomm`` command line: the only module that knows typer and rich."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import replace
from enum import Enum
from functools import wraps
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
import typer.core

# Start-up imports typer and what defines the options, no more: `aerocomm --help` pays for typer and
# its rich help only. numpy, pydantic and yaml (scenarios, problems, methods), h5py (results),
# matplotlib (figures), casadi (the Ipopt methods), the sweep package and rich's tables and consoles
# (:class:`_DeferredConsole`, :func:`Table`) are imported by the commands that use them
# (tests/test_startup.py checks the import graph).
from aerocomm_cli.errors import (
    AerocommError,
    InfeasibleError,
    ReproductionError,
    ScenarioError,
    SolverError,
    VerificationError,
)
from aerocomm_cli.figure_names import DEFAULT_DPI, DPI_RANGE, FIGURE_FAMILIES, parse_figure_options
from aerocomm_cli.files import FIGURE_FORMATS

if TYPE_CHECKING:
    from rich.table import Table as RichTable

    from aerocomm_cli import compare as comparing
    from aerocomm_cli.capacity import NetworkCapacity
    from aerocomm_cli.drawing import FigureProcess
    from aerocomm_cli.problem import Problem
    from aerocomm_cli.scenario import Scenario
    from aerocomm_cli.solution import Solution


class _DeferredConsole:
    """A :class:`rich.console.Console` built on first use, so that a command that prints no table
    (``solve --json``, ``--version``) never imports rich's console.

    Every attribute is the console's; ``quiet`` is held here until the console is built.

    Parameters
    ----------
    **options
        The keyword arguments of :class:`rich.console.Console`.
    """

    def __init__(self, **options: Any) -> None:
        self.__dict__.update(_options={"quiet": False, **options}, _console=None)

    @property
    def console(self) -> Any:
        """The rich console, built on first use."""
        if self._console is None:
            from rich.console import Console

            self.__dict__["_console"] = Console(**self._options)
        return self._console

    @property
    def quiet(self) -> bool:
        """Whether the console prints nothing."""
        return self._options["quiet"] if self._console is None else self._console.quiet

    def __getattr__(self, name: str) -> Any:
        return getattr(self.console, name)

    def __enter__(self) -> Any:  # rich's Live and Progress hold their console with ``with console:``
        return self.console.__enter__()

    def __exit__(self, *exc_info: Any) -> None:
        self.console.__exit__(*exc_info)

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "quiet" and self._console is None:
            self._options["quiet"] = value
        else:
            setattr(self.console, name, value)


def Table(*args: Any, **kwargs: Any) -> RichTable:  # noqa: N802 - stands for rich's class, imported on first use
    """A :class:`rich.table.Table`; rich's table module is imported by the first command that draws one."""
    from rich.table import Table as RichTable

    return RichTable(*args, **kwargs)


def escape(text: str) -> str:
    """``text`` with rich markup escaped (:func:`rich.markup.escape`, imported on first use)."""
    from rich.markup import escape as escape_markup

    return escape_markup(text)


_UsageError = next(kind for kind in typer.BadParameter.__mro__ if kind.__name__ == "UsageError")
"""Click's UsageError, from whichever click typer uses (recent typers vendor their own)."""


class _Commands(typer.core.TyperGroup):
    """Usage errors (an unknown option, a missing argument) exit 1, as all bad input does
    here: click's own 2 is this tool's code for an infeasible scenario."""

    def make_context(self, *args: Any, **kwargs: Any) -> Any:
        try:
            return super().make_context(*args, **kwargs)
        except _UsageError as error:
            error.exit_code = 1
            raise

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except _UsageError as error:
            error.exit_code = 1
            raise


app = typer.Typer(
    cls=_Commands,
    help="Plan energy-optimal data offloading for networks of UAVs.",
    add_completion=True,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
stdout = _DeferredConsole(soft_wrap=True)
stderr = _DeferredConsole(stderr=True)

FigureFormat = Enum("FigureFormat", {name: name for name in FIGURE_FORMATS}, type=str)
FormatOption = Annotated[FigureFormat, typer.Option("--format", help="Figure file format.")]
FiguresOption = Annotated[list[str], typer.Option(
    "--figures", metavar="NAME,...", help=f"Only these figures (repeatable): {', '.join(FIGURE_FAMILIES)} "
    "(default: those that suit the network; a swarm gets nodes and multiple_access instead of node and mac).")]
DpiOption = Annotated[str | None, typer.Option(
    "--dpi", metavar="N",
    help=f"Figure resolution, {DPI_RANGE[0]} to {DPI_RANGE[1]} dots per inch (default {DEFAULT_DPI}).",
    show_default=False)]
Executor = Enum("Executor", {"local": "local", "dask": "dask"}, type=str)
SetOption = Annotated[
    list[str],
    typer.Option("--set", metavar="KEY=VALUE",
                 help='Override a scenario key: --set nodes.U1.data="60 MB" (repeatable).'),
]


VerboseOption = Annotated[bool, typer.Option(
    "--verbose", "-v", help="Tell what the method does, with the Ipopt log (on stderr: --json stays pure JSON).")]
QuietOption = Annotated[bool, typer.Option(
    "--quiet", "-q", help="Print nothing but errors (and what --json asks for).")]


def _reports_errors(command: Callable[..., Any]) -> Callable[..., Any]:
    """Turn an :class:`AerocommError` into a one-line message on stderr and its exit code;
    give the command ``-v/--verbose`` and ``-q/--quiet`` (:mod:`aerocomm_cli.verbosity`)."""
    import inspect

    from aerocomm_cli import verbosity

    @wraps(command)
    def wrapper(*args: Any, verbose: bool = False, quiet: bool = False, **kwargs: Any) -> Any:
        was_quiet = stdout.quiet
        try:
            if verbose and quiet:
                raise ScenarioError("--quiet", "give at most one of --verbose and --quiet")
            stdout.quiet = quiet
            with verbosity.telling(verbosity.VERBOSE if verbose else verbosity.QUIET if quiet else verbosity.NORMAL):
                return command(*args, **kwargs)
        except AerocommError as error:
            typer.echo(f"error: {error}", err=True)
            raise typer.Exit(error.exit_code) from None
        finally:
            stdout.quiet = was_quiet

    signature = inspect.signature(command, eval_str=True)  # typer reads the wrapper's: the command's and the two
    extra = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=False, annotation=annotation)
             for name, annotation in (("verbose", VerboseOption), ("quiet", QuietOption))]
    wrapper.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=[*signature.parameters.values(), *extra])
    wrapper.__annotations__ = {**command.__annotations__, "verbose": VerboseOption, "quiet": QuietOption}
    return wrapper


@contextmanager
def _about(file: Path) -> Iterator[None]:
    """Attribute scenario errors raised past loading (method choice, capacity) to ``file``."""
    try:
        yield
    except ScenarioError as error:
        raise error.in_source(str(file)) from None


@contextmanager
def _live_status(what: str, delay_s: float = 1.0) -> Iterator[None]:
    """A spinner on stderr with the elapsed time and the method's latest step (:func:`verbosity.latest`),
    shown after ``delay_s`` and gone when the body ends; only on a terminal, and neither quiet nor verbose
    (where the log itself is the progress). rich is imported when the spinner shows: a body done within
    ``delay_s`` never loads it."""
    import threading
    import time

    from aerocomm_cli import verbosity

    if verbosity.level() != verbosity.NORMAL:
        yield
        return
    started = time.monotonic()
    lock = threading.Lock()
    live: Any = None
    done = False

    def start() -> None:
        nonlocal live
        with lock:
            if done or not stderr.is_terminal:
                return
            from rich.live import Live
            from rich.spinner import Spinner
            from rich.text import Text

            spinner = Spinner("dots")

            class _Line:
                def __rich_console__(self, console: Any, options: Any) -> Iterator[Any]:
                    step = verbosity.latest()
                    spinner.text = Text(f"{what} ({time.monotonic() - started:.0f} s)" + (f": {step}" if step else ""))
                    yield spinner

            live = Live(_Line(), console=stderr.console, transient=True, refresh_per_second=8)
            live.start()

    timer = threading.Timer(delay_s, start)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        with lock:
            done = True
            timer.cancel()
            if live is not None and live.is_started:
                live.stop()


def _version(value: bool) -> None:
    if value:
        from aerocomm_cli import __version__

        typer.echo(f"aerocomm {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")] = False,
) -> None:
    """Plan energy-optimal data offloading for networks of UAVs."""


@app.command()
@_reports_errors
def validate(
    files: Annotated[list[Path], typer.Argument(help="Scenario files.", show_default=False)],
    set_: SetOption = [],
) -> None:
    """Check scenario files and print each normalized, in SI units; sweep files: every point."""
    import yaml

    from aerocomm_cli import methods
    from aerocomm_cli.problem import build_problem
    from aerocomm_cli.scenario import load_scenario

    for path in files:
        if _is_sweep_file(path):
            if set_:
                raise ScenarioError("--set", "applies to scenario files; a sweep file sets its points itself")
            from aerocomm_cli import sweep as sweeps

            definition = sweeps.load_sweep(path)
            stdout.print(f"# {path}: a valid sweep of {len(definition.points)} points", markup=False, highlight=False)
            stdout.print(_points_table(definition))
            continue
        scenario, _ = load_scenario(path, set_)
        with _about(path):
            problem = build_problem(scenario)
            methods.choose(problem)
        stdout.print(f"# {path}: valid; SI units (m, s, m/s, bit, kg, W, Hz, N)", markup=False, highlight=False)
        stdout.print(yaml.safe_dump(_normalized(scenario, problem), sort_keys=False).rstrip(), markup=False, highlight=False)


def _is_sweep_file(path: Path) -> bool:
    """A sweep file names a ``base`` scenario and what to ``vary``; a scenario has neither."""
    from aerocomm_cli.scenario import read_yaml_mapping

    return {"base", "vary"} <= set(read_yaml_mapping(path))


def _points_table(definition: Any) -> Table:
    """The points of a sweep, one row each, with the swept values as the sweep file writes them."""
    table = Table(title=escape(f"{definition.name}: {len(definition.points)} points"))
    table.add_column("point", justify="right")
    for axis in definition.axes:
        table.add_column(escape(axis.column), justify="right")
    for point in definition.points:
        table.add_row(str(point.index), *(escape(str(value)) for value in point.shown))
    return table


def _normalized(scenario: Scenario, problem: Problem) -> dict[str, Any]:
    """The scenario with every default resolved, as plain SI numbers (itself a valid scenario)."""
    from aerocomm_cli import geometry
    from aerocomm_cli.scenario.schema import STATIC_NODE_KEYS

    data = scenario.model_dump(mode="json", by_alias=True, exclude_none=True)
    data.pop("access_point", None)
    data["access_points"] = [{"id": ap_id, "position": list(point)} for ap_id, point in problem.access_points]
    data["links"] = [list(link) for link in problem.links]
    data.pop("relaying", None)
    for index, spec in enumerate(problem.nodes):
        node_data = data["nodes"][index]
        if spec.static:
            data["nodes"][index] = {key: value for key, value in node_data.items() if key in STATIC_NODE_KEYS}
            continue
        node_data["initial_speed"] = spec.initial_speed_mps
        if isinstance(spec.path, geometry.Polyline):
            for key in ("altitude", "lateral"):
                node_data.pop(key, None)
            points = [list(point) for point in spec.path.waypoints]
            node_data["path"] = {"from": points[0], "to": points[1]} if len(points) == 2 else {"waypoints": points}
        node_data["drag"] = {"parasitic": spec.parasitic_drag, "induced": spec.induced_drag}
    return data


@app.command()
@_reports_errors
def schema(
    summary: Annotated[bool, typer.Option("--summary", help="Print the JSON Schema of summary.json instead.")] = False,
) -> None:
    """Print the JSON Schema of scenario files (--summary: of summary.json)."""
    from aerocomm_cli.scenario import scenario_json_schema
    from aerocomm_cli.schemas import summary_json_schema

    typer.echo(json.dumps(summary_json_schema() if summary else scenario_json_schema(), indent=2))


@app.command()
@_reports_errors
def solve(
    file: Annotated[Path, typer.Argument(help="Scenario file.", show_default=False)],
    set_: SetOption = [],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON, nothing else.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Do not write figures.")] = False,
    fmt: FormatOption = FigureFormat.png,
    figures: FiguresOption = [],
    dpi: DpiOption = None,
) -> None:
    """Solve a scenario: print a summary, write solution.h5, summary.json and figures."""
    from aerocomm_cli.files import figure_files, folder_name

    families, resolution = parse_figure_options(figures, dpi, no_plots=no_plots)
    with _drawing_ahead(plots=not no_plots) as drawing:
        scenario, solution = _load_and_solve(file, set_, as_json)
        folder = solution.save(output / folder_name(scenario.name), plots=not no_plots, format=fmt.value,
                               drawing=drawing, figures=families, dpi=resolution)
    if as_json:
        typer.echo(json.dumps(solution.summary(), indent=2))
    else:
        stdout.print(_summary_table(solution))
        figures = len(figure_files(folder))
        stdout.print(f"wrote {folder / 'solution.h5'}, {folder / 'summary.json'} and {figures} figures",
                     markup=False, highlight=False)
    _fail_unless_verified(solution, folder / "solution.h5")


def _drawing_ahead(plots: bool) -> AbstractContextManager[FigureProcess | None]:
    """Where figures are drawn and a core is spare, a :class:`~aerocomm_cli.drawing.FigureProcess`
    (matplotlib loads in it while this process solves) that draws them with a process per CPU;
    else a context of ``None`` (the figures are drawn in this process).

    Parameters
    ----------
    plots
        Whether figures are drawn at all.
    """
    cpus = os.cpu_count() or 1
    if not plots or cpus < 2:
        return nullcontext()
    from aerocomm_cli.drawing import FigureProcess

    return FigureProcess(workers=cpus)


@app.command("compare")
@_reports_errors
def compare_command(
    file: Annotated[Path, typer.Argument(help="Scenario file.", show_default=False)],
    set_: SetOption = [],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    as_json: Annotated[bool, typer.Option("--json", help="Print comparison.json, nothing else.")] = False,
) -> None:
    """Solve a scenario and today's policies on its grid: one table, comparison.json and comparison.png."""
    from aerocomm_cli import compare as comparing
    from aerocomm_cli.files import folder_name, write_json

    scenario, optimum = _load_and_solve(file, set_, as_json)
    with _about(file):
        with _live_status(f"solving today's policies for {scenario.name}"):
            result = comparing.compare(optimum.problem, optimum)
    folder = output / folder_name(scenario.name)
    summary = result.summary()
    write_json(folder / "comparison.json", summary)
    from aerocomm_cli.overview_figures import write_comparison_figure

    write_comparison_figure(summary, folder / "comparison.png")
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        stdout.print(_comparison_table(result))
        stdout.print(f"wrote {folder / 'comparison.json'} and {folder / 'comparison.png'}", markup=False,
                     highlight=False)
    _fail_unless_verified(optimum, folder / "comparison.json")


def _comparison_table(result: comparing.Comparison) -> Table:
    """One row per policy (and per node of a network): feasibility, data, energies, the optimum's savings."""
    optimum = result.optimum
    caption = [f"optimal: method {optimum.method} ({_optimality(optimum)}), {len(optimum.time_s) - 1} intervals; the cruise "
               "policies on the same grid. ok: delivers every node's data; data: delivered to access points; "
               "tx: transmit; prop: propulsion; saves: what the optimum saves, of the policy's energy",
               _prices_line(optimum)]
    if result.optimum_above:
        caption.append(f"the (local) optimum spends more than {', '.join(result.optimum_above)}")
    caption += [f"{name}: {note}" for name, note in ((p.name, p.note) for p in result.policies)
                if note and name in ("orthogonal", "no-relaying")]
    table = Table(title=escape(f"{result.scenario}: the optimum against today's policies"),
                  caption=escape("\n".join(caption)),
                  show_edge=False, pad_edge=False)
    for header in ("policy", "ok", "data\n[MB]", "tx\n[kJ]", "prop\n[kJ]", "total\n[kJ]", "saves\ntx",
                   "saves\ntotal"):
        table.add_column(escape(header), justify="left" if header in ("policy", "ok") else "right", no_wrap=True)

    def energy(value: float | None) -> str:
        return "-" if value is None else _kJ(value, 1)

    def share(value: float | None) -> str:
        return "" if value is None else f"{value:.1%}"

    several = len(optimum.nodes) > 1
    for index, policy in enumerate(result.policies):
        if several and index:
            table.add_section()
        savings = result.savings(policy)
        feasible = {True: "yes", False: "[bold red]no[/]", None: "n/a"}[policy.feasible]
        table.add_row(escape(str(policy.name)), feasible,
                      "-" if policy.delivered_bits is None else _MB(policy.delivered_bits, 2),
                      energy(policy.transmit_total_J), energy(policy.propulsion_total_J), energy(policy.total_J),
                      share(savings["transmit"]) if policy.name != "optimal" else "",
                      share(savings["total"]) if policy.name != "optimal" else "")
        if several:
            for node_id in policy.transmit_J:
                table.add_row(escape(f"  {node_id}"), "", "", energy(policy.transmit_J[node_id]),
                              energy(policy.propulsion_J[node_id]), energy(policy.node_total_J(node_id)), "", "")
    return table


def _prices_line(solution: Solution) -> str:
    """The marginal prices of a summary, in words."""
    prices = solution.summary()["prices"]
    data = ", ".join(f"{node_id} {'-' if value is None else f'{value:.1f}'} J/MB"
                     for node_id, value in prices["data_J_per_MB"].items())
    horizon = prices["horizon_J_per_s"]
    return (f"marginal prices ({prices['source'] or 'none'}): one more MB of data: {data}; one more second of "
            f"horizon (paths fixed): {'-' if horizon is None else f'{horizon:.2f} J/s'}")


def _load_and_solve(file: Path, overrides: list[str], as_json: bool) -> tuple[Scenario, Solution]:
    """Load and solve ``file``; where it is infeasible or the solver fails, ``--json`` still gets
    the summary's shape (status and why) before the error is reported."""
    from aerocomm_cli import api

    scenario = api.load(file, overrides)
    with _about(file):
        try:
            with _live_status(f"solving {scenario.name}"):
                return scenario, api.solve(scenario)
        except (InfeasibleError, SolverError) as error:
            if as_json:
                status = "infeasible" if isinstance(error, InfeasibleError) else "failed"
                typer.echo(json.dumps({"scenario": scenario.name, "status": status, "message": str(error),
                                       **_limits_of(error)}, indent=2))
            raise


def _limits_of(error: AerocommError) -> dict[str, float]:
    known = {"demand_bits": getattr(error, "demand_bits", None), "limit_bits": getattr(error, "limit_bits", None)}
    return {key: value for key, value in known.items() if value is not None}


def _fail_unless_verified(solution: Solution, where: Path) -> None:
    """Exit 3, naming the failed checks, if the solution did not verify (its files say so too)."""
    if solution.failures:
        raise VerificationError(f"{where}: the result does not verify: " + "; ".join(solution.failures))


@app.command("verify")
@_reports_errors
def verify_command(
    result: Annotated[Path, typer.Argument(help="A solution.h5 file.", show_default=False)],
    tolerance: Annotated[float | None, typer.Option(help="Discretization tolerance (default: the scenario's).")] = None,
    refinement: Annotated[int, typer.Option(min=10, max=1000, help="Sub-intervals per interval of the fine grid.")] = 10,
) -> None:
    """Re-check a result independently of the solver, on a grid 10 times finer."""
    if tolerance is not None and not 0 < tolerance < float("inf"):
        raise ScenarioError("--tolerance", f"expected a positive, finite tolerance, got {tolerance:g}")
    from aerocomm_cli import integrity, verify
    from aerocomm_cli.hdf5 import load_result
    from aerocomm_cli.methods import with_grid_error

    solution, problem = load_result(result)
    file_check = integrity.check_file(result)  # digest, units, totals, summary.json; exit 1 if malformed
    tolerance = tolerance if tolerance is not None else problem.tolerance
    verification = integrity.merged(with_grid_error(problem, solution, verify.verify(
        problem, solution, refinement=refinement, tolerance=tolerance), tolerance), file_check)
    for note in file_check.notes:
        stdout.print(f"note: {note}", markup=False, highlight=False)
    table = Table(title=escape(f"{result}: {'verified' if verification.passed else 'FAILS verification'}"))
    table.add_column("check")
    table.add_column("value", justify="right")
    table.add_column("threshold", justify="right")
    table.add_column("")
    for key, value in verification.metrics.items():
        limit = verification.thresholds.get(key)
        table.add_row(escape(str(key)), "skipped" if value != value else f"{value:.3g}",
                      "" if limit is None else f"{limit:.3g}",
                      "FAIL" if verification.failed(key) else ("ok" if limit is not None else ""))
    stdout.print(table)
    _fail_unless_verified(replace(solution, failures=verification.failures), result)


@app.command()
@_reports_errors
def show(result: Annotated[Path, typer.Argument(help="A solution.h5 file.", show_default=False)]) -> None:
    """Print the summary table of a result file, without solving again."""
    from aerocomm_cli.hdf5 import read_solution

    solution, _ = read_solution(result)
    stdout.print(_summary_table(solution))
    for failure in solution.failures:
        stdout.print(f"failed check: {failure}", markup=False, highlight=False)


@app.command()
@_reports_errors
def plot(
    result: Annotated[Path, typer.Argument(help="A solution.h5 file.", show_default=False)],
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Folder for the figures "
                                                "(default: next to the file).")] = None,
    fmt: FormatOption = FigureFormat.png,
    at: Annotated[list[str], typer.Option("--at", help='An instant for the capacity-region figures, e.g. "10 min" '
                                          'or "90 s"; a bare number is in minutes (repeatable; default: three '
                                          'where both transmit).')] = [],
    figures: FiguresOption = [],
    dpi: DpiOption = None,
) -> None:
    """Draw the figures of a result file: trajectories, buffers, geometry, energy, MAC and capacity regions."""
    from aerocomm_cli.units import TIME, split_number_unit

    families, resolution = parse_figure_options(figures, dpi, at=at)

    def minutes(text: str) -> float:
        split = split_number_unit(text)
        try:  # bare numbers stay minutes, as --at always took them
            return TIME.parse(text) / 60 if split is None or split[1] else TIME.parse(split[0])
        except ValueError as error:
            raise ScenarioError("--at", str(error)) from None

    at = [minutes(text) for text in at]
    from aerocomm_cli.hdf5 import load_result

    solution, problem = load_result(result)
    horizon_min = solution.time_s[-1] / 60
    outside = [minute for minute in at if not 0 <= minute <= horizon_min]
    if outside:
        raise ScenarioError("--at", f"expected instants within 0..{horizon_min:g} min, got {outside[0]:g}")
    from aerocomm_cli.plots import capacity_region_receivers, require_figures, write_figures

    require_figures(solution, problem, families)
    if at and not capacity_region_receivers(solution):
        raise ScenarioError("--at", "this result has no capacity-region figure "
                            "(no receiver hears two transmitters at once)")
    written = write_figures(solution, problem, output or result.parent, fmt.value, region_minutes=tuple(at),
                            workers=os.cpu_count() or 1, families=families, dpi=resolution)
    for path in written:
        stdout.print(f"wrote {path}", markup=False, highlight=False)


@app.command()
@_reports_errors
def capacity(
    file: Annotated[Path, typer.Argument(help="Scenario file: one node, or a network.", show_default=False)],
    set_: SetOption = [],
    as_json: Annotated[bool, typer.Option("--json", help="Print the limits as JSON, nothing else.")] = False,
) -> None:
    """The most data the horizon allows: for one node, with its speed range and at a fixed speed; for a
    network, the largest scale of all data loads, with the speed ranges and at cruise speeds."""
    from aerocomm_cli.capacity import capacity_summary, network_capacity, single_node_capacity
    from aerocomm_cli.problem import build_problem
    from aerocomm_cli.scenario import load_scenario
    from aerocomm_cli.units import format_data, format_duration, format_speed

    scenario, _ = load_scenario(file, set_)
    with _about(file):
        problem = build_problem(scenario)
        if len(problem.nodes) > 1:
            with _live_status(f"finding the capacity of {problem.name}"):
                limits = network_capacity(problem)
            _network_capacity(problem, limits, as_json)
            return
        with _live_status(f"finding the capacity of {problem.name}"):
            limits = single_node_capacity(problem)
    if as_json:
        typer.echo(json.dumps(capacity_summary(limits), indent=2))
        return
    table = Table(
        title=escape(f"{problem.name}: feasibility limits in {format_duration(problem.horizon_s)}"),
        caption=("both limits are exact (certified global): full power all the way, time spent where the channel "
                 "is best" if limits.variable_speed_certified_global else "with thrust bounds the variable-speed "
                 "limit is a local optimum of the transcription; the fixed-speed limit is exact"),
    )
    for header in ("node", "speed", "max data [MB]", "transmit energy [kJ]"):
        table.add_column(escape(header), justify="left" if header in ("node", "speed") else "right")
    node = problem.nodes[0]
    speeds = f"fixed {format_speed(node.speed_min_mps)}" if node.fixed_speed else (
        f"{format_speed(node.speed_min_mps)}..{format_speed(node.speed_max_mps)}")
    table.add_row(escape(str(limits.node_id)), speeds, _MB(limits.variable_speed_bits, 2),
                  _kJ(limits.variable_speed_transmit_J, 2))
    table.add_row("", f"fixed {format_speed(limits.fixed_speed_mps)}", _MB(limits.fixed_speed_bits, 2),
                  _kJ(limits.fixed_speed_transmit_J, 2))
    stdout.print(table)
    stdout.print(
        f"a free speed profile offloads {limits.gain_percent:.1f}% more than the fixed speed; "
        f"{limits.node_id} is asked for {format_data(node.data_bits)}",
        markup=False, highlight=False,
    )


def _network_capacity(problem: Problem, limits: NetworkCapacity, as_json: bool) -> None:
    from aerocomm_cli.capacity import network_capacity_summary
    from aerocomm_cli.units import format_data, format_duration

    if as_json:
        typer.echo(json.dumps(network_capacity_summary(limits), indent=2))
        return
    table = Table(
        title=escape(f"{problem.name}: largest feasible scale of all data loads in "
                     f"{format_duration(problem.horizon_s)}"),
        caption="at fixed (cruise) speeds the problem is convex: certified global",
    )
    for header in ("speeds", "scale", "optimum"):
        table.add_column(header, justify="right" if header == "scale" else "left")
    for label, scale, certified in (
        ("scenario's ranges", limits.variable_speed_scale, limits.variable_speed_certified_global),
        ("fixed cruise speeds", limits.fixed_speed_scale, True),
    ):
        table.add_row(label, f"{scale:.4f}", "certified global" if certified else "local")
    for node in problem.nodes:
        table.add_row(escape(f"  {node.id}: {format_data(node.data_bits)}"),
                      format_data(node.data_bits * limits.variable_speed_scale), "")
    stdout.print(table)


@app.command()
@_reports_errors
def sweep(
    file: Annotated[Path, typer.Argument(help="Sweep file.", show_default=False)],
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: CPU count).")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    executor: Annotated[Executor, typer.Option(help="Where the points run.")] = Executor.local,
    address: Annotated[str | None, typer.Option(help="Dask scheduler, tcp://HOST:PORT (default: a local cluster).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Solve every point again, forgetting earlier rows.")] = False,
    warm_start: Annotated[bool, typer.Option(help="Start each point from the worker's previous solution.")] = True,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="List and validate the points; solve and write nothing.")]
    = False,
) -> None:
    """Solve a grid of overrides in parallel; one row per point in sweep.csv; resumable."""
    if address is not None and executor is not Executor.dask:
        raise ScenarioError("--address", "is the address of a Dask scheduler: give --executor dask with it")
    from aerocomm_cli import sweep as sweeps
    from aerocomm_cli import verbosity

    definition = sweeps.load_sweep(file)
    if dry_run:  # load_sweep validated every point
        stdout.print(_points_table(definition))
        stdout.print(f"{len(definition.points)} points, every one valid; nothing solved or written",
                     markup=False, highlight=False)
        return
    bar, task = _sweep_bar(definition.name, len(definition.points))
    reported: list[sweeps.Progress] = []

    shown_notes = 0

    def update(progress: sweeps.Progress) -> None:
        nonlocal shown_notes
        if not reported:  # the first report: the output folder exists, the points are starting
            bar.start()
            bar.start_task(task)
        reported[:] = [progress]
        if verbosity.level() == verbosity.NORMAL:  # with -v the log has them already
            for note in progress.notes[shown_notes:]:
                bar.console.print(f"note: {note}", markup=False, highlight=False)
        shown_notes = len(progress.notes)
        pending = progress.total - progress.skipped
        bar.update(task, completed=progress.skipped + progress.done, counts=_sweep_counts(progress, zeros=False),
                   solved_now=progress.done, pending=pending, solved_at_s=bar.tasks[0].elapsed or 0.0)
        if progress.done >= pending:
            bar.stop_task(task)  # the points' time: drawing the figures is not counted

    try:
        folder = sweeps.run_sweep(definition, output, jobs=jobs, executor=executor.value, address=address,
                                  force=force, warm_start=warm_start, on_progress=update)
    finally:
        if bar.live.is_started:
            bar.stop()
    final = reported[-1]  # the bar's last counts: the summary says the same
    stdout.print(f"{final.total} points: {_sweep_counts(final)}; wrote {folder / 'sweep.csv'} and "
                 f"{folder / 'sweep.png'}" + (f" and {folder / 'sweep_savings.png'}" if definition.compare else ""),
                 markup=False, highlight=False)
    if final.failed:
        raise SolverError(f"{final.failed} of {final.total} points failed; their rows in {folder / 'sweep.csv'} "
                          "say why")


def _sweep_counts(progress: Any, *, zeros: bool = True) -> str:
    """A sweep's outcomes so far (a :class:`aerocomm_cli.sweep.Progress`), the points of earlier runs by
    their recorded status: "30 solved, 6 infeasible, 0 failed (36 done before)"; without ``zeros`` (the
    bar, which has 80 columns to share) no "0 infeasible" or "0 failed"."""
    counts = [f"{progress.optimal} solved"] + [f"{count} {status}" for count, status in (
        (progress.infeasible, "infeasible"), (progress.failed, "failed")) if count or zeros]
    if progress.lost_workers:
        counts.append(f"{progress.lost_workers} workers lost")
    return ", ".join(counts) + (f" ({progress.skipped} done before)" if progress.skipped else "")


def _clock(seconds: float) -> str:
    """A duration, compactly: "4.2 s" below 10 s, "42 s" below a minute, then m:ss, and h:mm:ss from an hour on."""
    if seconds < 9.95:
        return f"{seconds:.1f} s"
    if seconds < 59.5:
        return f"{seconds:.0f} s"
    minutes, whole_seconds = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{whole_seconds:02d}" if hours else f"{minutes}:{whole_seconds:02d}"


def _sweep_time_text(elapsed_s: float | None, solved: int, pending: int, solved_at_s: float = 0.0) -> str:
    """The time a sweep's points have taken and, from the first one solved in this run on, about how
    long the rest take at the rate so far (counting down between points), compactly (the bar shares
    80 columns): "3.1 s so far", "12 s, ~30 s left", "took 1:42"; "" before the points start and when
    this run solves none.

    Parameters
    ----------
    elapsed_s
        Time since the points started [s] (None: not started).
    solved
        Points solved in this run so far.
    pending
        Points this run solves (those without a row from an earlier run).
    solved_at_s
        ``elapsed_s`` when the last of the ``solved`` points finished [s].
    """
    if elapsed_s is None or pending == 0:
        return ""
    if solved >= pending:
        return f"took {_clock(elapsed_s)}"
    if solved == 0:
        return f"{_clock(elapsed_s)} so far"
    left_s = solved_at_s / solved * (pending - solved) - (elapsed_s - solved_at_s)
    return f"{_clock(elapsed_s)}, ~{_clock(max(left_s, 0.0))} left"


def _sweep_bar(name: str, total: int) -> tuple[Any, Any]:
    """The sweep's progress bar on stderr (hidden with --quiet) and its task, not started: points with a
    row of ``total``, their outcomes (:func:`_sweep_counts`), and the time taken and left
    (:func:`_sweep_time_text`; rich's own remaining-time column shows -:--:-- until it has a rate, and
    counts the points of an earlier run as speed)."""
    from rich.progress import BarColumn, MofNCompleteColumn, ProgressColumn, TextColumn
    from rich.progress import Progress as RichProgress
    from rich.text import Text

    from aerocomm_cli import verbosity

    class SweepTimeColumn(ProgressColumn):
        def render(self, task: Any) -> Text:
            fields = task.fields
            return Text(_sweep_time_text(task.elapsed, fields["solved_now"], fields["pending"], fields["solved_at_s"]),
                        style="progress.elapsed", no_wrap=True)

    bar = RichProgress(TextColumn("{task.description}", markup=False), BarColumn(bar_width=20), MofNCompleteColumn(),
                       TextColumn("{task.fields[counts]}", markup=False), SweepTimeColumn(), console=stderr.console,
                       transient=False, disable=verbosity.level() == verbosity.QUIET)
    task = bar.add_task(name, total=total, start=False, counts="", solved_now=0, pending=total, solved_at_s=0.0)
    return bar, task


@app.command()
@_reports_errors
def simulate(
    file: Annotated[Path, typer.Argument(help="Scenario file with a simulation section.", show_default=False)],
    set_: SetOption = [],
    runs: Annotated[int | None, typer.Option("--runs", min=1, help="Monte Carlo runs (default: simulation.runs).",
                                             show_default=False)] = None,
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Seed (default: simulation.seed).",
                                             show_default=False)] = None,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: CPU count).")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    executor: Annotated[Executor, typer.Option(help="Where the runs go.")] = Executor.local,
    address: Annotated[str | None, typer.Option(help="Dask scheduler, tcp://HOST:PORT (default: a local cluster).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the aggregates as JSON, nothing else.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Do not write figures.")] = False,
) -> None:
    """Fly the plan blindly, re-plan it closed loop, and compare both with the clairvoyant optimum over
    Monte Carlo worlds; write simulation.h5, simulation.json and figures."""
    if address is not None and executor is not Executor.dask:
        raise ScenarioError("--address", "is the address of a Dask scheduler: give --executor dask with it")
    from aerocomm_cli import api, simulation
    from aerocomm_cli.files import folder_name

    scenario = api.load(file, set_)
    if scenario.simulation is None:
        raise ScenarioError("simulation", "the scenario has no simulation section (replan_every, runs, seed, truth, "
                            "estimator): see docs/simulation.md", str(file))
    total = runs or scenario.simulation.runs
    slow = any(not node.fixed_speed for node in api.build_problem(scenario).nodes) and len(scenario.nodes) > 1
    bar, task = _runs_bar(f"{scenario.name}" + (" (free-speed network: Ipopt replans, slow)" if slow else ""), total,
                          hidden=as_json)
    with _about(file), bar:
        result = simulation.simulate(scenario, runs=runs, seed=seed, jobs=jobs, executor=executor.value,
                                     address=address, progress=lambda done, _: bar.update(task, completed=done))
    folder = output / folder_name(scenario.name)
    result.save(folder, figures=not no_plots)
    summary = result.summary()
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    stdout.print(_simulation_table(summary))
    latency = summary["replan_latency_s"]
    stdout.print(f"replans: median {latency['median'] * 1e3:.2f} ms, p99 {latency['p99'] * 1e3:.2f} ms, max "
                 f"{latency['max'] * 1e3:.2f} ms over {latency['count']}; wrote {folder / 'simulation.h5'}, "
                 f"{folder / 'simulation.json'}" + ("" if no_plots else " and 3 figures"), markup=False,
                 highlight=False)


def _runs_bar(name: str, total: int, hidden: bool = False) -> tuple[Any, Any]:
    """A progress bar over Monte Carlo runs on stderr (``hidden`` with --json, and with --quiet)."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    from rich.progress import Progress as RichProgress

    from aerocomm_cli import verbosity

    bar = RichProgress(TextColumn("{task.description}", markup=False), BarColumn(bar_width=20), MofNCompleteColumn(),
                       TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(compact=True),
                       console=stderr.console, transient=False,
                       disable=hidden or verbosity.level() == verbosity.QUIET)
    return bar, bar.add_task(name, total=total)


def _simulation_table(summary: dict[str, Any]) -> Table:
    from aerocomm_cli.units import J_PER_KJ

    table = Table(title=f"{escape(summary['scenario'])}: {summary['runs']} runs, seed {summary['seed']}, re-planning "
                        f"every {summary['replan_every_s']:g} s ({summary['estimator']})",
                  caption=escape("delivered: fraction of the data, least-mean over runs; energy: total [kJ]; above: "
                                 "energy above the clairvoyant optimum of the same run"))
    for header in ("policy", "delivered", "short", "energy", "p95", "above", "p95 ", "replans"):
        table.add_column(header, justify="left" if header == "policy" else "right", no_wrap=True)
    for policy, entry in summary["policies"].items():
        above = entry["energy_above_clairvoyant_rel"]
        table.add_row(escape(str(policy)),
                      f"{entry['delivered_fraction']['min']:.1%}-{entry['delivered_fraction']['mean']:.1%}",
                      str(entry["runs_short"]), f"{entry['energy_J']['mean'] / J_PER_KJ:.1f}",
                      f"{entry['energy_J']['p95'] / J_PER_KJ:.1f}", f"{above['mean']:+.1%}", f"{above['p95']:+.1%}",
                      f"{entry['replans']['mean']:.0f}")
    return table


@app.command()
@_reports_errors
def reproduce(
    scenarios: Annotated[Path | None, typer.Option(
        "--scenarios", help="Folder with the paper's scenarios (default: the examples shipped with aerocomm).",
        show_default=False)] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for reproduction.md and figures/.")] = Path(
        "results"),
) -> None:
    """Solve the paper's Section V and write reproduction.md: every published number next to ours."""
    from aerocomm_cli import report

    with _live_status("solving the paper's Section V"):
        rows = report.reproduce(scenarios, output)
    table = Table(title="Faqir, Kerrigan, Gündüz (CDC 2017), Section V: paper vs aerocomm")
    for header in ("case: quantity", "paper", "aerocomm", "diff.", ""):
        table.add_column(header)
    for row in rows:
        difference = f"{row.relative_difference:+.2%}" if row.relative_difference is not None else ""
        table.add_row(escape(f"{row.case}: {row.quantity}"), escape(row.paper), escape(row.ours), difference,
                      "ok" if row.ok else "[bold red]off[/]")
    stdout.print(table)
    stdout.print(f"wrote {output / 'reproduction.md'} and {output / 'figures'}", markup=False, highlight=False)
    off = [f"{row.case}: {row.quantity}" for row in rows if not row.ok]
    if off:
        raise ReproductionError(f"outside tolerance: {'; '.join(off)}")


examples_app = typer.Typer(cls=_Commands, add_completion=False, pretty_exceptions_enable=False)
app.add_typer(examples_app, name="examples")


@examples_app.callback(invoke_without_command=True)
@_reports_errors
def examples_list(ctx: typer.Context) -> None:
    """List the example scenarios and sweeps shipped with aerocomm; `examples copy NAME` copies one out."""
    if ctx.invoked_subcommand is not None:
        return
    from aerocomm_cli import examples as shipped

    table = Table(title="Examples shipped with aerocomm", caption="copy one out: aerocomm examples copy NAME [DIR]")
    table.add_column("name", no_wrap=True)
    table.add_column("description")
    for example in shipped.examples():
        table.add_row(escape(example.name), escape(example.description))
    stdout.print(table)


@examples_app.command("copy")
@_reports_errors
def examples_copy(
    name: Annotated[str, typer.Argument(metavar="NAME", help="The example's name, as `aerocomm examples` lists it.",
                                        show_default=False)],
    folder: Annotated[Path, typer.Argument(metavar="DIR", help="Folder to copy it into (created if needed).")] = Path(
        "."),
) -> None:
    """Copy a shipped example into a folder, the current one by default; never overwrites a file.

    A sweep goes to DIR/sweeps/, with the scenario its base: names next to that folder."""
    from aerocomm_cli import examples as shipped

    example = shipped.find(name)
    target = shipped.copy(example.name, folder)
    base = f", with its base scenario {folder / example.base}" if example.base else ""
    stdout.print(f"wrote {target}{base}; run it: aerocomm {'sweep' if example.is_sweep else 'solve'} {target}",
                 markup=False, highlight=False)


def _kJ(energy_J: float, decimals: int = 3) -> str:
    """Energy in kJ for tables; round-off below a microjoule shows as 0."""
    from aerocomm_cli.units import J_PER_KJ

    return f"{(energy_J if abs(energy_J) > 1e-6 else 0.0) / J_PER_KJ:.{decimals}f}"


def _MB(bits: float, decimals: int = 3) -> str:
    """Data in MB for tables."""
    from aerocomm_cli.units import BITS_PER_MB

    return f"{bits / BITS_PER_MB:.{decimals}f}"


def _optimality(solution: Solution) -> str:
    """What a solution claims: a certified global optimum (within its duality gap, where the method
    proves one) or a local one."""
    gap_J = solution.stats.duality_gap_J
    gap = f", duality gap {gap_J:.2g} J" if gap_J is not None else ""
    return ("certified global optimum" if solution.certified_global else "local optimum") + gap


def _summary_table(solution: Solution) -> Table:
    optimum = _optimality(solution)
    stats = solution.stats
    table = Table(
        title=escape(f"{solution.scenario}: {solution.status}"),
        caption=escape(
            f"method {solution.method} ({optimum}); {stats.solver} {stats.return_status}, "
            f"{stats.iterations} iterations, {stats.solve_time_s:.3f} s solve, {stats.intervals} intervals\n"
            + _prices_line(solution)
        ),
    )
    relaying = any(node.relayed_bits > 0 for node in solution.nodes) or any(
        link.receiver in {node.id for node in solution.nodes} for link in solution.links)
    columns = {
        "node": lambda n: n.id,
        "data\n[MB]": lambda n: _MB(n.data_bits),
        "relayed\n[MB]": lambda n: _MB(n.relayed_bits),
        "to APs\n[MB]" if relaying else "delivered\n[MB]": lambda n: _MB(n.delivered_bits),
        "transmit\n[kJ]": lambda n: _kJ(n.transmit_J),
        "propulsion\n[kJ]": lambda n: _kJ(n.propulsion_J),
        "extra\nprop.\n[kJ]": lambda n: _kJ(n.extra_propulsion_J),
        "total\n[kJ]": lambda n: _kJ(n.total_J),
    }
    if not relaying:
        del columns["relayed\n[MB]"]
    for header in columns:
        table.add_column(escape(header), justify="left" if header == "node" else "right")
    for node in solution.nodes:
        table.add_row(*(escape(str(cell(node))) for cell in columns.values()))
    if len(solution.nodes) > 1:
        table.add_section()
        totals = {
            "node": "all",
            "data\n[MB]": _MB(sum(n.data_bits for n in solution.nodes)),
            "to APs\n[MB]" if relaying else "delivered\n[MB]": _MB(sum(n.delivered_bits for n in solution.nodes)),
            "transmit\n[kJ]": _kJ(solution.transmit_J),
            "propulsion\n[kJ]": _kJ(solution.propulsion_J),
            "extra\nprop.\n[kJ]": _kJ(sum(n.extra_propulsion_J for n in solution.nodes)),
            "total\n[kJ]": _kJ(solution.total_J),
        }
        table.add_row(*(totals.get(header, "") for header in columns))
    return table


def main() -> None:
    """Console-script entry point.

    numpy's OpenBLAS runs on one thread in an ``aerocomm`` process, unless ``OPENBLAS_NUM_THREADS``
    says otherwise: the arrays here are vectors and sparse systems, where OpenBLAS's thread pool
    only costs (20 ms of every start-up, and threads that spin on the core a figure or sweep worker
    needs), and a sweep's processes would each start one per core. The transcription, ``network``
    and ``mac`` take the same time either way (measured on the bench's 6-node relay network and
    64-node MAC).

    Once the command is done (or fails), what is still alive is frozen out of the garbage collector
    (:func:`gc.freeze`): the collections the interpreter runs as it exits then skip the objects numpy,
    pydantic and h5py made, a tenth of a second of a short command. Every file is closed by then, and
    Python does not promise finalizers at exit anyway.
    """
    import gc

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # read once, when numpy is first imported
    try:
        app()
    finally:
        gc.freeze()
