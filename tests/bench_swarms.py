"""``make bench-swarms`` (and a quick part of ``make bench``): the structured methods against network size.

Not a test: it measures, on this machine, and prints a table against the swarm targets.
Every solve runs in a fresh process on :func:`aerocomm_cli.scenario.swarms.swarm` (the generator of the
shipped swarm scenarios), so its time and peak memory are its own:

* ``network``, fixed speeds with relaying, 200 intervals, N = 4, 8, 16, 24, 32 (targets: 16 nodes at
  most 10 s, 32 nodes at most 120 s and 4 GB), and ``transcription`` on the same networks while it
  finishes within :data:`TRANSCRIPTION_CAP_S` (the ratio of the two);
* ``mac`` without relaying at 400 intervals, 64 nodes (target at most 10 s);
* free speeds, 8 relaying nodes at 200 intervals (``auto``: the transcription started from the
  fixed-trajectory optimum of ``network``; target at most 60 s);
* without ``--quick`` also N = 48 and 64 with relaying, each capped at 10 minutes: the largest
  network solved in 10 minutes.

The time is that of ``api.solve`` (solve and verification) inside the process; the peak memory is
the process's ``VmHWM``. Writes ``results/bench_swarms.json``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]
TEN_MINUTES_S = 600.0
TRANSCRIPTION_CAP_S = 300.0
CHILD = """
import json, sys, time
from aerocomm_cli import api
from aerocomm_cli.scenario import swarms
options = json.loads(sys.argv[1])
method = options.pop("method")
scenario = api.load(swarms.swarm(**options))
started = time.perf_counter()
solution = api.solve(scenario, method=method)
seconds = time.perf_counter() - started
# VmHWM, not ru_maxrss: Linux carries ru_maxrss over from the forking parent
peak_kB = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(json.dumps({"seconds": seconds, "method": solution.method, "status": solution.status,
                  "certified_global": solution.certified_global, "transmit_J": solution.transmit_J,
                  "total_J": solution.total_J, "duality_gap_J": solution.stats.duality_gap_J,
                  "iterations": solution.stats.iterations, "rounds": solution.stats.rounds,
                  "peak_MB": peak_kB / 1024}))
"""


def run(timeout_s: float, **options) -> dict:
    """Solve one swarm in a fresh process; ``{"timeout": True}`` past ``timeout_s``."""
    try:
        done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(options)], capture_output=True, text=True,
                              timeout=timeout_s, cwd=ROOT, check=False)
    except subprocess.TimeoutExpired:
        return {"timeout": True, "seconds": timeout_s}
    if done.returncode != 0:
        last = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"
        return {"error": last.split("Error: ", 1)[-1]}  # without the exception's class
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    console = Console(width=140)
    rows: list[tuple[str, dict, str]] = []
    sizes = (4, 8, 16, 24, 32) if quick else (4, 8, 16, 24, 32, 48, 64)
    transcription_finishes = True
    for nodes in sizes:
        cap = 120.0 if quick and nodes >= 32 else TEN_MINUTES_S
        measured = run(cap * 1.5, nodes=nodes, relaying=True, intervals=200, method="network")
        target = {16: "<= 10 s", 32: "<= 120 s, 4 GB"}.get(nodes, "")
        rows.append((f"network, {nodes} relaying nodes, K = 200", measured, target))
        if transcription_finishes and nodes <= 16:
            general = run(TRANSCRIPTION_CAP_S, nodes=nodes, relaying=True, intervals=200, method="transcription")
            transcription_finishes = not general.get("timeout")
            if "seconds" in measured and "seconds" in general and not general.get("timeout"):
                general["ratio"] = general["seconds"] / measured["seconds"]
                general["energy_rel"] = general["transmit_J"] / measured["transmit_J"] - 1
            rows.append((f"transcription, {nodes} relaying nodes, K = 200", general, ""))
        if measured.get("timeout") or "error" in measured:
            break
    rows.append(("mac, 64 nodes without relaying, K = 400",
                 run(TEN_MINUTES_S, nodes=64, relaying=False, intervals=400, method="mac"), "<= 10 s"))
    rows.append(("auto, 8 relaying nodes with free speeds, K = 200",
                 run(TEN_MINUTES_S, nodes=8, relaying=True, intervals=200, free_speeds=True, method=None),
                 "<= 60 s"))
    table = Table(title="swarms: time and memory against the number of nodes (each solve in a fresh process)")
    for header in ("case", "time [s]", "peak [MB]", "method", "certified", "transmit [kJ]", "gap [J]", "target",
                   "vs network"):
        table.add_column(header)
    for name, measured, target in rows:
        if measured.get("timeout"):
            table.add_row(name, f"> {measured['seconds']:.0f}", "", "", "", "", "", target, "")
            continue
        if "error" in measured:
            table.add_row(name, "refused" if "memory" in measured["error"] else "error", "", "", "",
                          measured["error"][:120], "", target, "")
            continue
        gap = measured.get("duality_gap_J")
        versus = (f"{measured['ratio']:.1f}x slower, energy {measured['energy_rel']:+.1e}"
                  if "ratio" in measured else "")
        table.add_row(name, f"{measured['seconds']:.2f}", f"{measured['peak_MB']:.0f}", measured["method"],
                      str(measured["certified_global"]), f"{measured['transmit_J'] / 1e3:.4f}",
                      "" if gap is None else f"{gap:.2g}", target, versus)
    console.print(table)
    target = ROOT / "results" / "bench_swarms.json"
    target.parent.mkdir(exist_ok=True)
    target.write_text(json.dumps([{"case": name, "target": goal, **measured} for name, measured, goal in rows],
                                 indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
