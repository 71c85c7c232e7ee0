"""aerocomm: energy-optimal data offloading for networks of UAVs.

Data flows one way: YAML -> :class:`~aerocomm_cli.scenario.Scenario` ->
:class:`~aerocomm_cli.problem.Problem` -> a solution method ->
:class:`~aerocomm_cli.solution.Solution` -> writers (HDF5, summary, tables).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("aerocomm_cli")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
