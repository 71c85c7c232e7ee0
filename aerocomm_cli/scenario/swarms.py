"""Swarm scenarios: ``N`` UAVs on parallel and crossing tracks around one access point.

The shipped ``scenarios/swarm_16_relaying.yaml``, ``swarm_32_relaying.yaml`` and ``mac_64.yaml``
are written by ``python -m aerocomm_cli.scenario.swarms scenarios`` (``make swarms``), and the benchmarks
build the same networks at every size from :func:`swarm`. Everything is a function of ``N`` and
the seed alone, so the files are reproducible (a test regenerates them and compares).

The layout (the paper's radio and airframe, 1 km up, a fixed 65 km/h, 20 minutes):

* about two thirds of the nodes fly parallel tracks along x, 1.5 km apart to either side of the
  access point, each shifted along x by a random fraction of its track;
* the others fly straight tracks that cross those 1 km higher, each 100 m above the one before
  (no two UAVs meet), at a random heading within 30 degrees of y, through a random point within
  8 km of the access point.

With relaying, loads grow with the square of the distance of a node's track from the access
point: far nodes carry much data over poor direct links, near nodes little, so that relaying
through the near ones is worth it (1.5 MB per node on average). Without relaying (``mac_64``)
they fall with that square instead, so that every node can deliver its own (0.5 MB on average).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml

HORIZON_S = 1200.0
SPEED_MPS = 65.0 / 3.6
ALTITUDE_M = 1000.0
CROSSING_ALTITUDE_M = 2000.0
CROSSING_STEP_M = 100.0
TRACK_SPACING_M = 1500.0
CROSSING_HEADING_DEG = 30.0
CROSSING_REACH_M = 8000.0


def swarm(nodes: int, *, relaying: bool, seed: int = 0, intervals: int = 200, load_MB: float | None = None,
          tolerance: float | None = None, free_speeds: bool = False) -> dict:
    """The scenario mapping of a swarm of ``nodes`` UAVs (module docstring).

    Parameters
    ----------
    nodes : int
        The number of UAVs, at least 1.
    relaying : bool
        Every node may relay for every other (``relaying: true``), or each sends to the access
        point only.
    seed : int
        Of the random offsets and headings.
    intervals : int
        ``solver.intervals``.
    tolerance : float, optional
        ``solver.tolerance`` (default: the schema's).
    free_speeds : bool
        Let every node vary its speed between 30 and 100 km/h (starting and, on average, flying
        65 km/h) instead of flying a fixed 65 km/h.
    load_MB : float, optional
        The total data [MB]; default ``1.5 * nodes`` MB with relaying and ``0.5 * nodes`` without,
        spread by distance (module docstring).

    Returns
    -------
    dict
        A scenario, as ``yaml.safe_dump`` writes it.
    """
    if nodes < 1:
        raise ValueError(f"a swarm needs at least one node, got {nodes}")
    rng = np.random.default_rng(seed)
    length_m = HORIZON_S * SPEED_MPS
    parallel = max(1, round(2 * nodes / 3))
    entries, reach_m = [], []
    for index in range(parallel):
        side = 1 if index % 2 == 0 else -1
        lateral_m = side * TRACK_SPACING_M * (index // 2 + 1)
        shift_m = rng.uniform(-0.25, 0.25) * length_m
        start, end = (-length_m / 2 + shift_m, length_m / 2 + shift_m)
        if index % 4 >= 2:  # every other pair flies the other way
            start, end = end, start
        entries.append({"path": {"from": [_km(start), _km(lateral_m), _km(ALTITUDE_M)],
                                 "to": [_km(end), _km(lateral_m), _km(ALTITUDE_M)]}})
        reach_m.append(abs(lateral_m))
    for crossing in range(nodes - parallel):
        altitude_m = CROSSING_ALTITUDE_M + CROSSING_STEP_M * crossing
        heading = np.deg2rad(90.0 + rng.uniform(-CROSSING_HEADING_DEG, CROSSING_HEADING_DEG))
        centre = rng.uniform(-CROSSING_REACH_M, CROSSING_REACH_M, size=2)
        direction = np.array([np.cos(heading), np.sin(heading)])
        start, end = centre - direction * length_m / 2, centre + direction * length_m / 2
        entries.append({"path": {"from": [_km(start[0]), _km(start[1]), _km(altitude_m)],
                                 "to": [_km(end[0]), _km(end[1]), _km(altitude_m)]}})
        # the closest approach of the track to the access point (at the origin)
        reach_m.append(float(abs(direction[0] * centre[1] - direction[1] * centre[0])))
    total_MB = (1.5 if relaying else 0.5) * nodes if load_MB is None else load_MB
    # relaying: the far nodes carry the most; without, the near ones (the far ones could not deliver it)
    weight = (np.maximum(np.asarray(reach_m), TRACK_SPACING_M) / TRACK_SPACING_M) ** (2 if relaying else -2)
    loads_MB = total_MB * weight / weight.sum()
    for number, (entry, load) in enumerate(zip(entries, loads_MB, strict=True), start=1):
        entry.update({"id": f"U{number}", "data": f"{load:.3f} MB"})
    kind = "relaying" if relaying else "MAC"
    return {
        "name": f"swarm-{nodes}-{'relaying' if relaying else 'mac'}",
        "description": f"A swarm of {nodes} UAVs on parallel and crossing tracks, {kind}, "
                       f"generated by python -m aerocomm_cli.scenario.swarms (seed {seed})",
        "horizon": "20 min",
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "antenna_gain": 1, "path_loss_exponent": 1.5},
        "node_defaults": {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB",
                          "drag": {"parasitic": 9.26e-4, "induced": 2250},
                          **({"speed": {"min": "30 km/h", "max": "100 km/h"}, "initial_speed": "65 km/h"}
                             if free_speeds else {"speed": "65 km/h"})},
        "nodes": [{"id": entry["id"], "path": entry["path"], "data": entry["data"]} for entry in entries],
        "relaying": relaying,
        "solver": {"method": "auto", "intervals": intervals,
                   **({"tolerance": tolerance} if tolerance is not None else {})},
    }


def _km(metres: float) -> str:
    return f"{metres:.6f} m"


SHIPPED = {
    "swarm_16_relaying.yaml": dict(nodes=16, relaying=True, intervals=200, tolerance=0.005),
    "swarm_32_relaying.yaml": dict(nodes=32, relaying=True, intervals=200, tolerance=0.005),
    "mac_64.yaml": dict(nodes=64, relaying=False, intervals=400),
}
"""The shipped swarm files and the arguments of :func:`swarm` that write them."""


def render(name: str) -> str:
    """The text of the shipped file ``name`` (a key of :data:`SHIPPED`)."""
    header = (f"# Generated by `python -m aerocomm_cli.scenario.swarms scenarios` (make swarms): do not edit.\n"
              f"# {__doc__.splitlines()[0]}\n")
    if SHIPPED[name]["relaying"]:
        header += ("# Relay links between UAVs passing each other change gain fast and the optimum sends where\n"
                   "# they are closest: at 200 intervals the verified discretization error is about 0.2 %.\n")
    return header + yaml.safe_dump(swarm(**SHIPPED[name]), sort_keys=False, width=120, default_flow_style=None)


def main(argv: list[str]) -> int:
    """Write the shipped swarm files into the folder ``argv[0]``."""
    if len(argv) != 1:
        print("usage: python -m aerocomm_cli.scenario.swarms FOLDER", file=sys.stderr)
        return 2
    folder = Path(argv[0])
    for name in SHIPPED:
        (folder / name).write_text(render(name), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
