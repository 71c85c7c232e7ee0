"""The exceptions aerocomm raises on purpose.

The command line catches :class:`AerocommError` only; each subclass carries the
exit code of its class of failure, so a user's mistake never shows a traceback.
"""

from __future__ import annotations


class AerocommError(Exception):
    """Root of every error aerocomm raises deliberately."""

    exit_code = 1


class ScenarioError(AerocommError):
    """Bad input: a scenario, sweep or override that is malformed or unphysical.

    Parameters
    ----------
    key_path
        Dotted path of the offending key (``nodes.U1.speed.min``), or ``""``
        when the error concerns the whole file.
    message
        What was expected, in one line.
    source
        The file (or ``--set``) the input came from, for the message prefix.
    """

    exit_code = 1

    def __init__(self, key_path: str, message: str, source: str | None = None):
        self.key_path = key_path
        self.message = message
        self.source = source
        where = ": ".join(part for part in (source, key_path) if part)
        super().__init__(f"{where}: {message}" if where else message)

    def __reduce__(self) -> tuple:
        """Pickled by its parts (it crosses from the processes that solve and draw to the command)."""
        return type(self), (self.key_path, self.message, self.source)

    def in_source(self, source: str) -> ScenarioError:
        """This error, attributed to ``source`` unless it already names one."""
        return self if self.source else ScenarioError(self.key_path, self.message, source)


class OutputError(AerocommError):
    """An output file or folder cannot be written (a file in the way, no permission, disk full)."""

    exit_code = 1


class InfeasibleError(AerocommError):
    """The scenario is valid but no trajectory satisfies it.

    The message says how far off it is (demand against capacity); where they are
    known, ``demand_bits`` and ``limit_bits`` [bit] give the same as numbers.
    """

    exit_code = 2

    def __init__(self, message: str, demand_bits: float | None = None, limit_bits: float | None = None):
        super().__init__(message)
        self.demand_bits = demand_bits
        self.limit_bits = limit_bits


class SolverError(AerocommError):
    """A numerical method failed; its result must not be used."""

    exit_code = 3


class LocalInfeasibilityError(SolverError):
    """Ipopt found an NLP locally infeasible: not a proof where the problem is non-convex.

    :func:`aerocomm_cli.pipeline.solve` turns it into an :class:`InfeasibleError` that
    gives demand against capacity, or into a plain :class:`SolverError`.
    """


class VerificationError(AerocommError):
    """A result failed its independent verification; its files are marked so."""

    exit_code = 3


class ReproductionError(AerocommError):
    """A published number of the paper is no longer reproduced within its tolerance."""

    exit_code = 3
