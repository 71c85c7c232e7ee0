"""The command line's consoles, live status and progress bars (rich, imported on first use).

``import aerocomm_cli.cli`` loads no rich: :class:`DeferredConsole` builds its console when a
command first prints, :func:`live_status` imports rich when its spinner shows, and the progress
bars when a sweep or a simulation starts (``tests/test_startup.py`` checks the import graph).
Commands print through :data:`stdout` and :data:`stderr`, looked up on this module when they
print, so that a test can put a console of its own in their place.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


class DeferredConsole:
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


PIPED_WIDTH = 100_000
"""The width of stdout where it is not a terminal: tables take the width they need (rich lays a table
out in the width its columns need, not in the console's)."""
stdout = DeferredConsole(fit_when_piped=True, soft_wrap=True)
stderr = DeferredConsole(stderr=True)


@contextmanager
def live_status(what: str, delay_s: float = 1.0) -> Iterator[None]:
    """A spinner on stderr with the elapsed time and the method's latest step (``verbosity.latest``),
    shown after ``delay_s`` [s] and gone when the body ends; only on a terminal, and neither quiet nor
    verbose (where the log itself is the progress). rich is imported when the spinner shows: a body
    done within ``delay_s`` never loads it."""
    import threading
    import time

    from aerocomm_cli.api import verbosity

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


def sweep_counts(progress: Any, *, zeros: bool = True) -> str:
    """A sweep's outcomes so far (a sweep's ``Progress``), the points of earlier runs by their recorded
    status: "30 solved, 6 infeasible, 0 failed (36 done before)"; without ``zeros`` (the bar, which has
    80 columns to share) no "0 infeasible" or "0 failed"."""
    counts = [f"{progress.optimal} solved"] + [f"{count} {status}" for count, status in (
        (progress.infeasible, "infeasible"), (progress.failed, "failed")) if count or zeros]
    if progress.lost_workers:
        counts.append(f"{progress.lost_workers} workers lost")
    return ", ".join(counts) + (f" ({progress.skipped} done before)" if progress.skipped else "")


def clock(seconds: float) -> str:
    """A duration of ``seconds`` [s], compactly: "4.2 s" below 10 s, "42 s" below a minute, then m:ss,
    and h:mm:ss from an hour on."""
    if seconds < 9.95:
        return f"{seconds:.1f} s"
    if seconds < 59.5:
        return f"{seconds:.0f} s"
    minutes, whole_seconds = divmod(int(round(seconds)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{whole_seconds:02d}" if hours else f"{minutes}:{whole_seconds:02d}"


def sweep_time_text(elapsed_s: float | None, solved: int, pending: int, solved_at_s: float = 0.0) -> str:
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
        return f"took {clock(elapsed_s)}"
    if solved == 0:
        return f"{clock(elapsed_s)} so far"
    left_s = solved_at_s / solved * (pending - solved) - (elapsed_s - solved_at_s)
    return f"{clock(elapsed_s)}, ~{clock(max(left_s, 0.0))} left"


def sweep_bar(name: str, total: int, hidden: bool = False) -> tuple[Any, Any]:
    """The sweep's progress bar on stderr (``hidden`` with --json, and with --quiet) and its task, not started:
    points with a row of ``total``, their outcomes (:func:`sweep_counts`), and the time taken and left
    (:func:`sweep_time_text`; rich's own remaining-time column shows -:--:-- until it has a rate, and
    counts the points of an earlier run as speed)."""
    from rich.progress import BarColumn, MofNCompleteColumn, ProgressColumn, TextColumn
    from rich.progress import Progress as RichProgress
    from rich.text import Text

    from aerocomm_cli.api import verbosity

    class SweepTimeColumn(ProgressColumn):
        def render(self, task: Any) -> Text:
            fields = task.fields
            return Text(sweep_time_text(task.elapsed, fields["solved_now"], fields["pending"], fields["solved_at_s"]),
                        style="progress.elapsed", no_wrap=True)

    bar = RichProgress(TextColumn("{task.description}", markup=False), BarColumn(bar_width=20), MofNCompleteColumn(),
                       TextColumn("{task.fields[counts]}", markup=False), SweepTimeColumn(), console=stderr.console,
                       transient=False, disable=hidden or verbosity.level() == verbosity.QUIET)
    task = bar.add_task(name, total=total, start=False, counts="", solved_now=0, pending=total, solved_at_s=0.0)
    return bar, task


def runs_bar(name: str, total: int, hidden: bool = False) -> tuple[Any, Any]:
    """A progress bar over ``total`` Monte Carlo runs on stderr (``hidden`` with --json, and with --quiet)
    and its task."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    from rich.progress import Progress as RichProgress

    from aerocomm_cli.api import verbosity

    bar = RichProgress(TextColumn("{task.description}", markup=False), BarColumn(bar_width=20), MofNCompleteColumn(),
                       TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(compact=True),
                       console=stderr.console, transient=False,
                       disable=hidden or verbosity.level() == verbosity.QUIET)
    return bar, bar.add_task(name, total=total)
