"""The ``aerocomm`` command line: the only module that knows typer and rich."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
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
from aerocomm_cli.figures.names import DEFAULT_DPI, DPI_RANGE, FIGURE_FAMILIES, parse_figure_options
from aerocomm_cli.io.files import FIGURE_FORMATS
from aerocomm_cli.cli import tables
from aerocomm_cli.cli.tables import Table, escape

if TYPE_CHECKING:
    from aerocomm_cli.figures.drawing import FigureProcess
    from aerocomm_cli.model.problem import Problem
    from aerocomm_cli.io.result_folders import Claim
    from aerocomm_cli.scenario import Scenario
    from aerocomm_cli.api import Solution


class _DeferredConsole:
    """A :class:`rich.console.Console` built on first use, so that a command that prints no table
    (``solve --json``, ``--version``) never imports rich's console.

    Every attribute is the console's; ``quiet`` is held here until the console is built.

    Parameters
    ----------
    fit_when_piped
        Where the output is not a terminal (a pipe, a file), print as wide as what is printed needs
        (:data:`PIPED_WIDTH` at most): a table is then never cut to 80 columns with "…".
    **options
        The keyword arguments of :class:`rich.console.Console`.
    """

    def __init__(self, *, fit_when_piped: bool = False, **options: Any) -> None:
        self.__dict__.update(_options={"quiet": False, **options}, _console=None, _fit_when_piped=fit_when_piped)

    @property
    def console(self) -> Any:
        """The rich console, built on first use; its width follows where the output goes now (a command
        run in-process, as tests do, may print to a terminal or not)."""
        if self._console is None:
            from rich.console import Console

            self.__dict__["_console"] = Console(**self._options)
            columns = os.environ.get("COLUMNS", "")
            self.__dict__["_terminal_width"] = self._options.get("width") or (
                int(columns) if columns.isdigit() else None)
        if self._fit_when_piped:  # on a terminal, its width (None: as it is now) or the one COLUMNS gives
            self._console.width = self._terminal_width if self._console.is_terminal else PIPED_WIDTH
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
PIPED_WIDTH = 100_000
"""The width of stdout where it is not a terminal: tables take the width they need (rich lays a table
out in the width its columns need, not in the console's)."""
stdout = _DeferredConsole(fit_when_piped=True, soft_wrap=True)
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
SchedulerFileOption = Annotated[Path | None, typer.Option(
    "--scheduler-file", help="Dask scheduler file (dask scheduler --scheduler-file PATH writes it), instead of "
    "--address.", show_default=False)]


def _check_dask_options(executor: Any, address: str | None, scheduler_file: Path | None) -> None:
    """Refuse --address or --scheduler-file without --executor dask, and the two together."""
    for name, value in (("--address", address), ("--scheduler-file", scheduler_file)):
        if value is not None and executor is not Executor.dask:
            raise ScenarioError(name, "names a Dask scheduler: give --executor dask with it")
    if address is not None and scheduler_file is not None:
        raise ScenarioError("--scheduler-file", "names the scheduler as --address does: give one of them")
SetOption = Annotated[
    list[str],
    typer.Option("--set", metavar="KEY=VALUE",
                 help='Override a scenario key: --set nodes.U1.data="60 MB" (repeatable).'),
]


ForceOption = Annotated[bool, typer.Option(
    "--force", help="Replace the results of another scenario text in the result folder.")]
VerboseOption = Annotated[bool, typer.Option(
    "--verbose", "-v", help="Tell what the method does, with the Ipopt log (on stderr: --json stays pure JSON).")]
QuietOption = Annotated[bool, typer.Option(
    "--quiet", "-q", help="Print nothing but errors (and what --json asks for).")]


def _reports_errors(command: Callable[..., Any]) -> Callable[..., Any]:
    """Turn an :class:`AerocommError` into a one-line message on stderr and its exit code;
    give the command ``-v/--verbose`` and ``-q/--quiet`` (:mod:`aerocomm_cli.core.verbosity`); once a command
    with ``--set`` is done, say what each bare number of it was read as (a failing command says only its
    error)."""
    import inspect

    from aerocomm_cli.core import verbosity

    @wraps(command)
    def wrapper(*args: Any, verbose: bool = False, quiet: bool = False, **kwargs: Any) -> Any:
        was_quiet = stdout.quiet
        try:
            if verbose and quiet:
                raise ScenarioError("--quiet", "give at most one of --verbose and --quiet")
            stdout.quiet = quiet
            with verbosity.telling(verbosity.VERBOSE if verbose else verbosity.QUIET if quiet else verbosity.NORMAL):
                done = command(*args, **kwargs)
                _tell_bare_numbers(kwargs.get("set_") or [])
                return done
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

    from aerocomm_cli.core import verbosity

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
    from aerocomm_cli.model.problem import build_problem
    from aerocomm_cli.scenario import load_scenario

    for path in files:
        if _is_sweep_file(path):
            if set_:
                raise ScenarioError("--set", "applies to scenario files; a sweep file sets its points itself")
            from aerocomm_cli.runs import sweep as sweeps

            definition = sweeps.load_sweep(path)
            stdout.print(f"# {path}: a valid sweep of {len(definition.points)} points", markup=False, highlight=False)
            stdout.print(tables.points_table(definition))
            continue
        scenario, _ = load_scenario(path, set_)
        with _about(path):
            problem = build_problem(scenario)
            methods.choose(problem)
        stdout.print(f"# {path}: valid; SI units (m, s, m/s, bit, kg, W, Hz, N)", markup=False, highlight=False)
        stdout.print(yaml.safe_dump(_normalized(scenario, problem), sort_keys=False).rstrip(), markup=False, highlight=False)


def _warn(warnings: tuple[str, ...]) -> None:
    """One ``warning:`` line per warning on stderr (a result that passed but is less accurate than asked)."""
    for warning in warnings:
        typer.echo(f"warning: {warning}", err=True)


def _tell_bare_numbers(overrides: list[str]) -> None:
    """Say on stderr what each bare number of ``--set`` for a key with units was read as (``nodes.U1.data=60``
    is 60 bit); nothing with --quiet (:mod:`aerocomm_cli.scenario.bare_numbers`)."""
    from aerocomm_cli.core import verbosity

    if not overrides or verbosity.level() == verbosity.QUIET:
        return
    from aerocomm_cli.scenario.bare_numbers import bare_number_notes

    for note in bare_number_notes(overrides):
        typer.echo(note, err=True)


def _is_sweep_file(path: Path) -> bool:
    """A sweep file names a ``base`` scenario and what to ``vary``; a scenario has neither."""
    from aerocomm_cli.scenario import read_yaml_mapping

    return {"base", "vary"} <= set(read_yaml_mapping(path))


def _normalized(scenario: Scenario, problem: Problem) -> dict[str, Any]:
    """The scenario with every default resolved, as plain SI numbers (itself a valid scenario)."""
    from aerocomm_cli.core import geometry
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
    sweep: Annotated[bool, typer.Option("--sweep", help="Print the JSON Schema of sweep files instead.")] = False,
) -> None:
    """Print the JSON Schema of scenario files (--summary: of summary.json; --sweep: of sweep files)."""
    if summary and sweep:
        raise ScenarioError("--sweep", "prints another schema than --summary: give one of them")
    from aerocomm_cli.scenario import scenario_json_schema
    from aerocomm_cli.io.schemas import summary_json_schema
    from aerocomm_cli.runs.sweep.schema import sweep_json_schema

    chosen = summary_json_schema if summary else sweep_json_schema if sweep else scenario_json_schema
    typer.echo(json.dumps(chosen(), indent=2))


@app.command()
@_reports_errors
def solve(
    file: Annotated[Path, typer.Argument(help="Scenario file.", show_default=False)],
    set_: SetOption = [],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON, nothing else.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Do not write figures.")] = False,
    fmt: FormatOption = FigureFormat.png,
    force: ForceOption = False,
    figures: FiguresOption = [],
    dpi: DpiOption = None,
) -> None:
    """Solve a scenario: print a summary, write solution.h5, summary.json and figures."""
    from aerocomm_cli.io.files import figure_files
    from aerocomm_cli.io.files import is_solution_file

    families, resolution = parse_figure_options(figures, dpi, no_plots=no_plots)
    with _drawing_ahead(plots=not no_plots) as drawing:
        claim, solution = _load_and_solve(file, set_, as_json, output, is_solution_file, force)
        folder = solution.save(claim.prepare(), plots=not no_plots, format=fmt.value, drawing=drawing,
                               figures=families, dpi=resolution)
    if as_json:
        typer.echo(json.dumps(solution.summary(), indent=2))
    else:
        stdout.print(tables.summary_table(solution.summary(), relaying=_relays(solution)))
        figures = len(figure_files(folder))
        stdout.print(f"wrote {folder / 'solution.h5'}, {folder / 'summary.json'} and {figures} figures",
                     markup=False, highlight=False)
    _fail_unless_verified(solution, folder / "solution.h5")


def _relays(solution: Solution) -> bool:
    """Whether a node of ``solution`` may receive: its table then shows what each relayed and sent on to APs."""
    ids = {node.id for node in solution.nodes}
    return any(node.relayed_bits > 0 for node in solution.nodes) or any(link.receiver in ids for link in solution.links)


def _drawing_ahead(plots: bool) -> AbstractContextManager[FigureProcess | None]:
    """Where figures are drawn and a core is spare, a :class:`~aerocomm_cli.figures.drawing.FigureProcess`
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
    from aerocomm_cli.figures.drawing import FigureProcess

    return FigureProcess(workers=cpus)


@app.command("compare")
@_reports_errors
def compare_command(
    file: Annotated[Path, typer.Argument(help="Scenario file.", show_default=False)],
    set_: SetOption = [],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    as_json: Annotated[bool, typer.Option("--json", help="Print comparison.json, nothing else.")] = False,
    force: ForceOption = False,
) -> None:
    """Solve a scenario and today's policies on its grid: one table, comparison.json and comparison.png."""
    from aerocomm_cli.analysis import compare as comparing
    from aerocomm_cli.io.files import write_json
    from aerocomm_cli.io.files import is_comparison_file

    claim, optimum = _load_and_solve(file, set_, as_json, output, is_comparison_file, force)
    with _about(file):
        with _live_status(f"solving today's policies for {optimum.scenario}"):
            result = comparing.compare(optimum.problem, optimum)
    folder = claim.prepare()
    summary = result.summary()
    from aerocomm_cli.io.files import atomic_folder, write_scenario_record
    from aerocomm_cli.figures.overview import write_comparison_figure

    with atomic_folder(folder, owns=is_comparison_file) as temporary:  # both files, or neither
        write_json(temporary / "comparison.json", summary)
        write_comparison_figure(summary, temporary / "comparison.png")
        write_scenario_record(temporary, claim.scenario_text)
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        stdout.print(tables.comparison_table(summary))
        stdout.print(f"wrote {folder / 'comparison.json'} and {folder / 'comparison.png'}", markup=False,
                     highlight=False)
    _fail_unless_verified(optimum, folder / "comparison.json")


def _claim_folder(output: Path, scenario: Scenario, overrides: list[str], owns: Callable[[str], bool],
                  force: bool) -> Claim:
    """The result folder of ``scenario`` (with ``overrides``) for a command writing the files ``owns``
    claims (:mod:`aerocomm_cli.io.result_folders`), checked before any work is done."""
    from aerocomm_cli import api
    from aerocomm_cli.io.result_folders import claim, result_folder

    return claim(result_folder(output, scenario.name, overrides), api.scenario_yaml(scenario), owns, force=force)


def _load_and_solve(file: Path, overrides: list[str], as_json: bool, output: Path, owns: Callable[[str], bool],
                    force: bool) -> tuple[Claim, Solution]:
    """Load ``file``, claim its result folder (:func:`_claim_folder`) and solve it; where it is infeasible
    or the solver fails, ``--json`` still gets the summary's shape (status and why) before the error is
    reported."""
    from aerocomm_cli import api

    scenario = api.load(file, overrides)
    claim = _claim_folder(output, scenario, overrides, owns, force)
    with _about(file):
        try:
            with _live_status(f"solving {scenario.name}"):
                return claim, api.solve(scenario)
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
    """Say each warning on stderr; exit 3, naming the failed checks, if the solution did not verify (its
    files say so too)."""
    _warn(solution.warnings)
    if solution.failures:
        raise VerificationError(f"{where}: the result does not verify: " + "; ".join(solution.failures))


@app.command("verify")
@_reports_errors
def verify_command(
    result: Annotated[Path, typer.Argument(help="A solution.h5 file.", show_default=False)],
    tolerance: Annotated[float | None, typer.Option(help="Discretization tolerance (default: the scenario's).")] = None,
    refinement: Annotated[int, typer.Option(min=10, max=1000, help="Sub-intervals per interval of the fine grid.")] = 10,
    as_json: Annotated[bool, typer.Option("--json", help="Print the checks as JSON, nothing else.")] = False,
) -> None:
    """Re-check a result independently of the solver, on a grid 10 times finer."""
    if tolerance is not None and not 0 < tolerance < float("inf"):
        raise ScenarioError("--tolerance", f"expected a positive, finite tolerance, got {tolerance:g}")
    from aerocomm_cli import api

    verification = api.verify(result, refinement=refinement, tolerance=tolerance)
    report = {"file": str(result), **verification.summary()}
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        for note in verification.notes:
            stdout.print(f"note: {note}", markup=False, highlight=False)
        stdout.print(tables.verification_table(report))
    _warn(verification.warnings)
    if verification.failures:
        raise VerificationError(f"{result}: the result does not verify: " + "; ".join(verification.failures))


ResultArgument = Annotated[Path, typer.Argument(
    help="A result: solution.h5, simulation.h5, summary.json, comparison.json or simulation.json.",
    show_default=False)]


@app.command()
@_reports_errors
def show(
    result: ResultArgument,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result's summary as JSON, nothing else.")] = False,
) -> None:
    """Print the summary table of a result file (a solve, a comparison or a simulation), without solving again."""
    from aerocomm_cli.io.results import read_mapping

    kind, summary = read_mapping(result)
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    try:
        table = tables.TABLE_OF_KIND[kind](summary)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as error:  # right keys, edited contents
        detail = " ".join(f"{type(error).__name__}: {error}".split())[:200]
        raise ScenarioError("", f"expected a {kind} written by aerocomm ({detail})", str(result)) from None
    stdout.print(table)
    checks = summary.get("verification", {}) if kind in ("solution", "summary") else {}
    for failure in checks.get("failures", []):
        stdout.print(f"failed check: {failure}", markup=False, highlight=False)
    for warning in checks.get("warnings", []):
        stdout.print(f"warning: {warning}", markup=False, highlight=False)


@app.command()
@_reports_errors
def plot(
    result: Annotated[Path, typer.Argument(help="A result: solution.h5, simulation.h5 or comparison.json.",
                                           show_default=False)],
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Folder for the figures "
                                                "(default: next to the file).")] = None,
    fmt: FormatOption = FigureFormat.png,
    at: Annotated[list[str], typer.Option("--at", help='An instant for the capacity-region figures, e.g. "10 min" '
                                          'or "90 s"; a bare number is in minutes (repeatable; default: three '
                                          'where both transmit).')] = [],
    figures: FiguresOption = [],
    dpi: DpiOption = None,
) -> None:
    """Draw the figures of a result file: of a solve (trajectories, buffers, geometry, energy, MAC and capacity
    regions), a comparison (comparison.png) or a simulation (fan chart, energy, data delivered)."""
    from aerocomm_cli.io.results import FILE_OF_KIND, kind_of

    kind = kind_of(result)
    if kind != "solution" and at:
        raise ScenarioError("--at", f"applies to the capacity-region figures of a solution.h5, not to a "
                            f"{FILE_OF_KIND[kind]}")
    if kind != "solution" and (figures or dpi is not None):
        raise ScenarioError("--figures" if figures else "--dpi", f"applies to the figures of a solution.h5, not to a "
                            f"{FILE_OF_KIND[kind]}")
    families, resolution = parse_figure_options(figures, dpi, at=at)
    folder = output or result.parent
    if kind == "comparison":
        from aerocomm_cli.figures.overview import write_comparison_figure
        from aerocomm_cli.io.results import read_mapping

        _, comparison = read_mapping(result)
        try:
            written = [write_comparison_figure(comparison, folder / f"comparison.{fmt.value}")]
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as error:  # a comparison.json edited
            detail = " ".join(f"{type(error).__name__}: {error}".split())[:200]
            raise ScenarioError("", f"expected a comparison written by aerocomm ({detail})", str(result)) from None
    elif kind == "simulation":
        from aerocomm_cli.figures.simulation import draw_figures
        from aerocomm_cli.io.simulation_file import read_result

        written = draw_figures(read_result(result), folder, fmt.value)
    elif kind in ("summary", "simulation-summary"):
        beside = "solution.h5" if kind == "summary" else "simulation.h5"
        raise ScenarioError("", f"a {FILE_OF_KIND[kind]} holds no trajectories to draw: plot the {beside} beside it",
                            str(result))
    else:
        written = _solution_figures(result, folder, fmt.value, at, families, resolution)
    for path in written:
        stdout.print(f"wrote {path}", markup=False, highlight=False)


def _solution_figures(result: Path, folder: Path, fmt: str, at: list[str], families: tuple[str, ...] | None,
                      resolution: int) -> list[Path]:
    """Draw the figures of a ``solution.h5`` into ``folder``: ``at`` the capacity-region instants as given,
    ``families`` and ``resolution`` those of ``--figures`` and ``--dpi``."""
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


@app.command()
@_reports_errors
def capacity(
    file: Annotated[Path, typer.Argument(help="Scenario file: one node, or a network.", show_default=False)],
    set_: SetOption = [],
    as_json: Annotated[bool, typer.Option("--json", help="Print the limits as JSON, nothing else.")] = False,
) -> None:
    """The most data the horizon allows: for one node, with its speed range and at a fixed speed; for a
    network, the largest scale of all data loads, with the speed ranges and at cruise speeds."""
    from aerocomm_cli.analysis.capacity import capacity_summary, network_capacity, network_capacity_summary, single_node_capacity
    from aerocomm_cli.model.problem import build_problem
    from aerocomm_cli.scenario import load_scenario
    from aerocomm_cli.core.units import format_data

    scenario, _ = load_scenario(file, set_)
    with _about(file):
        problem = build_problem(scenario)
        with _live_status(f"finding the capacity of {problem.name}"):
            network = len(problem.nodes) > 1
            limits = network_capacity(problem) if network else single_node_capacity(problem)
    if as_json:
        typer.echo(json.dumps(network_capacity_summary(limits) if network else capacity_summary(limits), indent=2))
        return
    if network:
        stdout.print(tables.network_capacity_table(problem, limits))
        return
    stdout.print(tables.node_capacity_table(problem, limits))
    stdout.print(
        f"a free speed profile offloads {limits.gain_percent:.1f}% more than the fixed speed; "
        f"{limits.node_id} is asked for {format_data(problem.nodes[0].data_bits)}",
        markup=False, highlight=False,
    )


@app.command()
@_reports_errors
def sweep(
    file: Annotated[Path, typer.Argument(help="Sweep file.", show_default=False)],
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes (default: CPU count).")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for results.")] = Path("results"),
    executor: Annotated[Executor, typer.Option(help="Where the points run.")] = Executor.local,
    address: Annotated[str | None, typer.Option(help="Dask scheduler, tcp://HOST:PORT (default: a local cluster).")] = None,
    scheduler_file: SchedulerFileOption = None,
    force: Annotated[bool, typer.Option("--force", help="Solve every point again, forgetting earlier rows.")] = False,
    warm_start: Annotated[bool, typer.Option(help="Start each point from the worker's previous solution.")] = True,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="List and validate the points; solve and write nothing.")]
    = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the outcome and every row as JSON, nothing else.")]
    = False,
) -> None:
    """Solve a grid of overrides in parallel; one row per point in sweep.csv; resumable."""
    _check_dask_options(executor, address, scheduler_file)
    from aerocomm_cli.runs import sweep as sweeps
    from aerocomm_cli.core import verbosity

    definition = sweeps.load_sweep(file)
    if dry_run:  # load_sweep validated every point
        if as_json:
            typer.echo(json.dumps({"sweep": definition.name, "points": [
                {"point": point.index, "key": point.key, "values": definition.cells(point)}
                for point in definition.points]}, indent=2))
            return
        stdout.print(tables.points_table(definition))
        stdout.print(f"{len(definition.points)} points, every one valid; nothing solved or written",
                     markup=False, highlight=False)
        return
    bar, task = _sweep_bar(definition.name, len(definition.points), hidden=as_json)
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
                                  scheduler_file=scheduler_file, force=force, warm_start=warm_start,
                                  on_progress=update)
    finally:
        if bar.live.is_started:
            bar.stop()
    final = reported[-1]  # the bar's last counts: the summary says the same
    if as_json:
        typer.echo(json.dumps(_sweep_report(definition, folder, final), indent=2))
    else:
        stdout.print(f"{final.total} points: {_sweep_counts(final)}; wrote {folder / 'sweep.csv'} and "
                     f"{folder / 'sweep.png'}" + (f" and {folder / 'sweep_savings.png'}" if definition.compare else ""),
                     markup=False, highlight=False)
    if final.failed:
        raise SolverError(f"{final.failed} of {final.total} points failed; their rows in {folder / 'sweep.csv'} "
                          "say why")


def _sweep_report(definition: Any, folder: Path, final: Any) -> dict[str, Any]:
    """The ``sweep --json`` mapping: the sweep, its files, the outcome counts and every row of sweep.csv."""
    from aerocomm_cli.runs import sweep as sweeps

    figures = ["sweep.png"] + (["sweep_savings.png"] if definition.compare else [])
    return {"sweep": definition.name, "folder": str(folder), "table": str(folder / "sweep.csv"),
            "figures": [str(folder / name) for name in figures],
            "points": final.total, "solved": final.optimal, "infeasible": final.infeasible, "failed": final.failed,
            "done_before": final.skipped, "rows": sweeps.typed_rows(definition, folder / "sweep.csv")}


def _sweep_counts(progress: Any, *, zeros: bool = True) -> str:
    """A sweep's outcomes so far (a :class:`aerocomm_cli.runs.sweep.Progress`), the points of earlier runs by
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


def _sweep_bar(name: str, total: int, hidden: bool = False) -> tuple[Any, Any]:
    """The sweep's progress bar on stderr (``hidden`` with --json, and with --quiet) and its task, not started:
    points with a row of ``total``, their outcomes (:func:`_sweep_counts`), and the time taken and left
    (:func:`_sweep_time_text`; rich's own remaining-time column shows -:--:-- until it has a rate, and
    counts the points of an earlier run as speed)."""
    from rich.progress import BarColumn, MofNCompleteColumn, ProgressColumn, TextColumn
    from rich.progress import Progress as RichProgress
    from rich.text import Text

    from aerocomm_cli.core import verbosity

    class SweepTimeColumn(ProgressColumn):
        def render(self, task: Any) -> Text:
            fields = task.fields
            return Text(_sweep_time_text(task.elapsed, fields["solved_now"], fields["pending"], fields["solved_at_s"]),
                        style="progress.elapsed", no_wrap=True)

    bar = RichProgress(TextColumn("{task.description}", markup=False), BarColumn(bar_width=20), MofNCompleteColumn(),
                       TextColumn("{task.fields[counts]}", markup=False), SweepTimeColumn(), console=stderr.console,
                       transient=False, disable=hidden or verbosity.level() == verbosity.QUIET)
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
    scheduler_file: SchedulerFileOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the aggregates as JSON, nothing else.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Do not write figures.")] = False,
    force: ForceOption = False,
) -> None:
    """Fly the plan blindly, re-plan it closed loop, and compare both with the clairvoyant optimum over
    Monte Carlo worlds; write simulation.h5, simulation.json and figures."""
    _check_dask_options(executor, address, scheduler_file)
    from aerocomm_cli import api
    from aerocomm_cli.io.files import is_simulation_file

    scenario = api.load(file, set_)
    if scenario.simulation is None:
        raise ScenarioError("simulation", "the scenario has no simulation section (replan_every, runs, seed, truth, "
                            "estimator): see docs/simulation.md", str(file))
    claim = _claim_folder(output, scenario, set_, is_simulation_file, force)
    total = runs or scenario.simulation.runs
    slow = any(not node.fixed_speed for node in api.build_problem(scenario).nodes) and len(scenario.nodes) > 1
    bar, task = _runs_bar(f"{scenario.name}" + (" (free-speed network: Ipopt replans, slow)" if slow else ""), total,
                          hidden=as_json)
    with _about(file), bar:
        result = api.simulate(scenario, runs=runs, seed=seed, jobs=jobs, executor=executor.value,
                                     address=address, scheduler_file=scheduler_file,
                                     progress=lambda done, _: bar.update(task, completed=done))
    folder = claim.prepare()
    result.save(folder, figures=not no_plots)
    summary = result.summary()
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    stdout.print(tables.simulation_table(summary))
    latency = summary["replan_latency_s"]
    stdout.print(f"replans: median {latency['median'] * 1e3:.2f} ms, p99 {latency['p99'] * 1e3:.2f} ms, max "
                 f"{latency['max'] * 1e3:.2f} ms over {latency['count']}; wrote {folder / 'simulation.h5'}, "
                 f"{folder / 'simulation.json'}" + ("" if no_plots else " and 3 figures"), markup=False,
                 highlight=False)


def _runs_bar(name: str, total: int, hidden: bool = False) -> tuple[Any, Any]:
    """A progress bar over Monte Carlo runs on stderr (``hidden`` with --json, and with --quiet)."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    from rich.progress import Progress as RichProgress

    from aerocomm_cli.core import verbosity

    bar = RichProgress(TextColumn("{task.description}", markup=False), BarColumn(bar_width=20), MofNCompleteColumn(),
                       TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(compact=True),
                       console=stderr.console, transient=False,
                       disable=hidden or verbosity.level() == verbosity.QUIET)
    return bar, bar.add_task(name, total=total)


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
    from aerocomm_cli.runs import reproduce

    with _live_status("solving the paper's Section V"):
        rows = reproduce.reproduce(scenarios, output)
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
    from aerocomm_cli.io import examples as shipped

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
    from aerocomm_cli.io import examples as shipped

    example = shipped.find(name)
    target = shipped.copy(example.name, folder)
    base = f", with its base scenario {folder / example.base}" if example.base else ""
    stdout.print(f"wrote {target}{base}; run it: aerocomm {example.command} {target}",
                 markup=False, highlight=False)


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
