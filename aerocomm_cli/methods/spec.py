"""What the pipeline and the verification know of a method before importing it: its :class:`MethodSpec`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from aerocomm_cli.model.problem import Problem

MemoryEstimate = Callable[[Problem], tuple[float, str]]
"""``estimate(problem) -> (peak resident memory [byte], what it depends on, in words)``."""


@dataclass(frozen=True)
class MethodSpec:
    """One method's registration (:data:`aerocomm_cli.methods.SPECS`).

    Attributes
    ----------
    name : str
        What ``solver.method`` calls it: its module's ``NAME`` and a solution's ``method``.
    certifies : {"always", "may", "fixed speeds"}
        When its solutions are ``certified_global``: every one (an exact method); ``may``, where it
        converges fully (a convex one, by its duality gap); ``fixed speeds``, only where no node has
        a speed range (convex there, a local optimum otherwise).
    fallback : str or None
        With ``solver.method: auto``, the method that solves the same problems where this one fails.
    grid_error : bool
        Whether a solve is repeated on other grids to bound its grid error (the methods without
        Ipopt, cheap enough; :func:`aerocomm_cli.verification.grid_error.grid_error_rel`).
    warm_start_any_grid : bool
        Whether a solution on another grid is a warm start for it (its start reads only the data prices):
        the grid-error bound's solves on other grids then start from the solution (the optimum does not
        depend on the start; they take a third of the time on the 64-node MAC).
    memory : callable or None
        Its peak memory estimate (:data:`MemoryEstimate`), checked against the budget before it solves
        (:func:`aerocomm_cli.methods.memory.check`); None: never refused.
    module : str
        The module with ``NAME``, ``unsuitable`` and ``solve``; ``aerocomm_cli.methods.<name>`` when empty.
    """

    name: str
    certifies: Literal["always", "may", "fixed speeds"]
    fallback: str | None = None
    grid_error: bool = False
    warm_start_any_grid: bool = False
    memory: MemoryEstimate | None = None
    module: str = ""

    def __post_init__(self) -> None:
        if not self.module:
            object.__setattr__(self, "module", f"aerocomm_cli.methods.{self.name}")
