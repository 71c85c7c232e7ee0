"""The methods' registry: one :class:`~aerocomm_cli.methods.spec.MethodSpec` per method, and its module by name.

Each method is a module with ``NAME``, ``unsuitable(problem) -> str | None`` (why it cannot solve a
problem) and ``solve(problem, warm_start=None) -> Solution``; ``warm_start`` is an earlier solution of
a problem of the same shape (a neighbouring sweep point), used as the initial guess where the method
has one. Adding a method is its module, its spec in :data:`SPECS` at its place in ``auto``'s order, and
its name in the scenario schema's ``solver.method`` (a test holds the two lists equal).
:mod:`aerocomm_cli.pipeline` chooses, solves, verifies and refines.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from importlib import import_module
from types import MappingProxyType, ModuleType

from aerocomm_cli.methods import memory
from aerocomm_cli.methods.spec import MethodSpec

__all__ = ["METHODS", "SPECS", "MethodSpec"]

SPECS: Mapping[str, MethodSpec] = MappingProxyType({spec.name: spec for spec in (
    MethodSpec("waterfill", certifies="always", grid_error=True),
    MethodSpec("dual", certifies="always", grid_error=True),
    # fallbacks: a safety net for mac's price search and network's Ipopt (neither is known to fail where
    # the other succeeds); ferry cannot prove infeasibility, position's Ipopt reports it
    MethodSpec("mac", certifies="may", fallback="transcription", grid_error=True, warm_start_any_grid=True),
    MethodSpec("ferry", certifies="always", fallback="position", grid_error=True),
    MethodSpec("network", certifies="may", fallback="transcription", memory=memory.network_estimate),
    MethodSpec("position", certifies="may"),
    MethodSpec("transcription", certifies="fixed speeds", memory=memory.transcription_estimate),
)})
"""Every method's spec, by name, in the order ``auto`` prefers them."""


class _Methods(Mapping[str, ModuleType]):
    """Method modules by name (:data:`SPECS`), each imported on first use: ``position``,
    ``transcription`` and ``ferry`` need casadi or scipy, which a command that never runs them should
    not load."""

    def __getitem__(self, name: str) -> ModuleType:
        return import_module(SPECS[name].module)

    def __iter__(self) -> Iterator[str]:
        return iter(SPECS)

    def __len__(self) -> int:
        return len(SPECS)

    def __repr__(self) -> str:
        return f"METHODS{tuple(SPECS)}"


METHODS: Mapping[str, ModuleType] = _Methods()
"""Every method's module, by name, in the order ``auto`` prefers them (imported on first use)."""
