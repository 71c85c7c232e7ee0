"""The ``aerocomm`` command line, built on :mod:`aerocomm_cli.api` alone: the only package that knows
typer and rich.

:mod:`~aerocomm_cli.cli.app` holds the typer app, its shared options and the exit codes;
:mod:`~aerocomm_cli.cli.console` the consoles, live status and progress bars;
:mod:`~aerocomm_cli.cli.tables` the tables; one module per command or group of close commands
registers them on the app, in the order ``aerocomm --help`` lists them.
"""

from aerocomm_cli.cli.app import app, main
from aerocomm_cli.cli import scenarios, solve, results, capacity, sweep, simulate, reproduce  # noqa: F401  (registers)

__all__ = ["app", "main"]
