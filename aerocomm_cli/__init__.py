"""aerocomm: energy-optimal data offloading for networks of UAVs.

Data flows one way: YAML -> :class:`Scenario` -> :class:`~aerocomm_cli.problem.Problem`
-> a solution method -> :class:`Solution` -> writers (HDF5, summary, figures). The public
API (``docs/api.md``)::

    import aerocomm_cli as ac

    solution = ac.solve(ac.load("scenarios/paper_single_node.yaml"))
    solution.save("results/paper-single-node")
    dataset = ac.read("results/paper-single-node/solution.h5").to_xarray()

Names are imported on first use, so ``import aerocomm_cli`` stays cheap.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("aerocomm_cli")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

_PUBLIC = {
    "load": "aerocomm_cli.api",
    "solve": "aerocomm_cli.api",
    "read": "aerocomm_cli.api",
    "Scenario": "aerocomm_cli.scenario",
    "Solution": "aerocomm_cli.solution",
    "AerocommError": "aerocomm_cli.errors",
    "ScenarioError": "aerocomm_cli.errors",
    "InfeasibleError": "aerocomm_cli.errors",
    "SolverError": "aerocomm_cli.errors",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        return getattr(import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'aerocomm_cli' has no attribute {name!r}")
