"""aerocomm: energy-optimal data offloading for networks of UAVs.

Data flows one way: YAML -> :class:`Scenario` -> :class:`~aerocomm_cli.model.problem.Problem`
-> a solution method -> :class:`Solution` -> writers (HDF5, summary, figures). The public
API (``docs/api.md``)::

    import aerocomm_cli as ac

    solution = ac.solve(ac.load("scenarios/paper_single_node.yaml"))
    solution.save("results/paper-single-node")
    dataset = ac.read("results/paper-single-node/solution.h5").to_xarray()

``verify``, ``compare``, ``capacity``, ``simulate`` and ``sweep`` do what the commands of their
names do (:mod:`aerocomm_cli.api`, the facade every command is built on). Names (and
``__version__``) are looked up on first use, so ``import aerocomm_cli`` stays cheap (no numpy,
casadi or matplotlib), and ``dir(aerocomm_cli)`` lists them.
"""

from importlib import import_module
from typing import Any

_PUBLIC = {
    "load": "aerocomm_cli.api",
    "solve": "aerocomm_cli.api",
    "read": "aerocomm_cli.api",
    "verify": "aerocomm_cli.api",
    "compare": "aerocomm_cli.api",
    "capacity": "aerocomm_cli.api",
    "simulate": "aerocomm_cli.api",
    "sweep": "aerocomm_cli.api",
    "Scenario": "aerocomm_cli.scenario",
    "Solution": "aerocomm_cli.runs.solution",
    "AerocommError": "aerocomm_cli.errors",
    "ScenarioError": "aerocomm_cli.errors",
    "InfeasibleError": "aerocomm_cli.errors",
    "SolverError": "aerocomm_cli.errors",
}

__all__ = ["__version__", *_PUBLIC]


def _installed_version() -> str:
    """The version pip installed, or ``0.0.0+unknown`` in a source tree that was never installed.

    Read on first use of ``__version__``: ``importlib.metadata`` costs tens of milliseconds at
    start-up, which ``aerocomm --help`` should not pay.
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("aerocomm_cli")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0.0.0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        globals()["__version__"] = found = _installed_version()  # looked up once
        return found
    if name in _PUBLIC:
        return getattr(import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'aerocomm_cli' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public API (which :func:`__getattr__` imports on first use) and the module's dunder names."""
    return sorted({*(name for name in globals() if name.startswith("__")), *__all__})
