"""Recompute the paper's feasibility limits and fail if they leave their tolerance.

Run by ``make check-limits`` (and so by ``make test`` and CI). Prints the numbers the
paper publishes ("up to 78 MB", "approximately 56 MB", 120.00 kJ), the independent
reference each is checked against (tests/reference.py: the paper rounds), and ours.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import reference as ref

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_single_node.yaml"
FIXED = ROOT / "scenarios" / "paper_single_node_fixed_speed.yaml"

# (what, as the paper publishes it, reference, json key, scale to the paper's unit, relative tolerance)
CHECKS = [
    ("max data, 30..100 km/h [MB]", "78", ref.VARIABLE_SPEED_CAPACITY_BITS / ref.MB, "variable_speed_bits", ref.MB,
     0.005),
    ("max data, fixed 65 km/h [MB]", "about 56", ref.FIXED_SPEED_CAPACITY_BITS / ref.MB, "fixed_speed_bits", ref.MB,
     0.002),
    ("transmit energy at that limit [kJ]", "120.00", ref.FIXED_SPEED_CAPACITY_TRANSMIT_J / ref.KJ,
     "solved_transmit_J", ref.KJ, 0.001),
]


def aerocomm(*args: str) -> dict:
    command = [sys.executable, "-m", "aerocomm_cli", *args, "--json"]
    return json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)


def main() -> int:
    limits = aerocomm("capacity", str(SCENARIO))["nodes"]["U1"]
    # The energy at the limit, from water-filling a load a millionth below it (not from its definition P_max T).
    with tempfile.TemporaryDirectory() as scratch:
        just_below = aerocomm("solve", str(FIXED), "--set", f"nodes.U1.data={limits['fixed_speed_bits'] * (1 - 1e-6)}",
                              "--no-plots", "--output", scratch)
    limits["solved_transmit_J"] = just_below["energy_J"]["transmit"]
    failures = 0
    print(f"{'limit':38} {'paper':>9} {'reference':>10} {'ours':>9} {'rel. diff':>10} {'tolerance':>10}")
    for what, published, reference, key, scale, tolerance in CHECKS:
        ours = limits[key] / scale
        difference = ours / reference - 1
        ok = abs(difference) <= tolerance
        failures += not ok
        print(f"{what:38} {published:>9} {reference:10.2f} {ours:9.2f} {difference:+10.2%} {tolerance:10.1%} "
              f"{'ok' if ok else 'FAIL'}")
    gain = limits["gain_percent"]
    failures += gain < 30
    print(f"{'gain of a free speed profile [%]':38} {'>= 30':>9} {'':10} {gain:9.1f} {'':10} {'':10} "
          f"{'ok' if gain >= 30 else 'FAIL'}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
