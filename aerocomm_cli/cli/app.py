"""The ``aerocomm`` typer app: its options shared by the commands, and errors turned into exit codes.

Start-up imports typer and what defines the options, no more: ``aerocomm --help`` pays for typer and
its rich help only. :mod:`aerocomm_cli.api` loads what a name needs when it is first used (numpy and
pydantic only for what computes), and rich's tables and consoles are imported by the commands that
use them (``tests/test_startup.py`` checks the import graph).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import Enum
from functools import wraps
from pathlib import Path
from typing import Annotated, Any

import typer
import typer.core

from aerocomm_cli import api
from aerocomm_cli.cli import console
from aerocomm_cli.errors import AerocommError, ScenarioError

_UsageError = next(kind for kind in typer.BadParameter.__mro__ if kind.__name__ == "UsageError")
"""Click's UsageError, from whichever click typer uses (recent typers vendor their own)."""


class Commands(typer.core.TyperGroup):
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
    cls=Commands,
    help="Plan energy-optimal data offloading for networks of UAVs.",
    add_completion=True,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

FigureFormat = Enum("FigureFormat", {name: name for name in api.FIGURE_FORMATS}, type=str)
FormatOption = Annotated[FigureFormat, typer.Option("--format", help="Figure file format.")]
FiguresOption = Annotated[list[str], typer.Option(
    "--figures", metavar="NAME,...", help=f"Only these figures (repeatable): {', '.join(api.FIGURE_FAMILIES)} "
    "(default: those that suit the network; a swarm gets nodes and multiple_access instead of node and mac).")]
DpiOption = Annotated[str | None, typer.Option(
    "--dpi", metavar="N",
    help=f"Figure resolution, {api.DPI_RANGE[0]} to {api.DPI_RANGE[1]} dots per inch (default {api.DEFAULT_DPI}).",
    show_default=False)]
Executor = Enum("Executor", {"local": "local", "dask": "dask"}, type=str)
SchedulerFileOption = Annotated[Path | None, typer.Option(
    "--scheduler-file", help="Dask scheduler file (dask scheduler --scheduler-file PATH writes it), instead of "
    "--address.", show_default=False)]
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


def check_dask_options(executor: Any, address: str | None, scheduler_file: Path | None) -> None:
    """Refuse --address or --scheduler-file without --executor dask, and the two together."""
    for name, value in (("--address", address), ("--scheduler-file", scheduler_file)):
        if value is not None and executor is not Executor.dask:
            raise ScenarioError(name, "names a Dask scheduler: give --executor dask with it")
    if address is not None and scheduler_file is not None:
        raise ScenarioError("--scheduler-file", "names the scheduler as --address does: give one of them")


def reports_errors(command: Callable[..., Any]) -> Callable[..., Any]:
    """Turn an :class:`AerocommError` into a one-line message on stderr and its exit code;
    give the command ``-v/--verbose`` and ``-q/--quiet`` (``aerocomm_cli.api.verbosity``); once a command
    with ``--set`` is done, say what each bare number of it was read as (a failing command says only its
    error)."""
    import inspect

    @wraps(command)
    def wrapper(*args: Any, verbose: bool = False, quiet: bool = False, **kwargs: Any) -> Any:
        was_quiet = console.stdout.quiet
        try:
            if verbose and quiet:
                raise ScenarioError("--quiet", "give at most one of --verbose and --quiet")
            console.stdout.quiet = quiet
            from aerocomm_cli.api import verbosity

            with verbosity.telling(verbosity.VERBOSE if verbose else verbosity.QUIET if quiet else verbosity.NORMAL):
                done = command(*args, **kwargs)
                tell_bare_numbers(kwargs.get("set_") or [])
                return done
        except AerocommError as error:
            typer.echo(f"error: {error}", err=True)
            raise typer.Exit(error.exit_code) from None
        finally:
            console.stdout.quiet = was_quiet

    signature = inspect.signature(command, eval_str=True)  # typer reads the wrapper's: the command's and the two
    extra = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=False, annotation=annotation)
             for name, annotation in (("verbose", VerboseOption), ("quiet", QuietOption))]
    wrapper.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=[*signature.parameters.values(), *extra])
    wrapper.__annotations__ = {**command.__annotations__, "verbose": VerboseOption, "quiet": QuietOption}
    return wrapper


@contextmanager
def about(file: Path) -> Iterator[None]:
    """Attribute scenario errors raised past loading (method choice, capacity) to ``file``."""
    try:
        yield
    except ScenarioError as error:
        raise error.in_source(str(file)) from None


def warn(warnings: tuple[str, ...]) -> None:
    """One ``warning:`` line per warning on stderr (a result that passed but is less accurate than asked)."""
    for warning in warnings:
        typer.echo(f"warning: {warning}", err=True)


def tell_bare_numbers(overrides: list[str]) -> None:
    """Say on stderr what each bare number of ``--set`` for a key with units was read as (``nodes.U1.data=60``
    is 60 bit); nothing with --quiet (:func:`aerocomm_cli.api.bare_number_notes`)."""
    from aerocomm_cli import api

    if not overrides or api.verbosity.level() == api.verbosity.QUIET:
        return
    for note in api.bare_number_notes(overrides):
        typer.echo(note, err=True)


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
