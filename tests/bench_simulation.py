"""``make bench`` (second part): the closed loop's replan latency and Monte Carlo throughput.

Not a test: it measures, on this machine, and prints a table against the targets:

* replan latency of the paper's single node at 400 intervals (median at most 5 ms, warm-started)
  and of the two-node MAC (median at most 50 ms), over the replans of one closed-loop run;
* 100 runs of the paper's single node with 10 s replanning on 2 processes (at most 60 s);

and the three policies' aggregates on the shipped closed-loop scenarios. Writes
``results/bench_simulation.json``.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

import aerocomm_cli as ac
from aerocomm_cli import methods
from aerocomm_cli.model.problem import build_problem
from aerocomm_cli.analysis.simulation import run_once, simulate

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"single node replan median [ms]": 5.0, "single node replan median, nominal world (all dual) [ms]": 5.0,
           "two-node MAC replan median [ms]": 50.0,
           "100 runs of the single node, 2 processes [s]": 60.0}


def replan_latency_ms(name: str, runs: int, overrides: tuple[str, ...] = ()) -> list[float]:
    """Every closed-loop replan's wall time [ms] over ``runs`` runs of a shipped scenario."""
    scenario = ac.load(ROOT / "scenarios" / f"{name}.yaml", list(overrides))
    problem = build_problem(scenario)
    nominal = methods.solve(problem)
    latencies = []
    for run in range(runs):
        latencies += run_once(problem, nominal, scenario.simulation, run).flights["closed-loop"].replan_latency_s
    return [1e3 * value for value in latencies]


def main() -> int:
    console = Console(width=120)
    measured: dict[str, float] = {}
    single = replan_latency_ms("closed_loop_single_node", 3)
    measured["single node replan median [ms]"] = statistics.median(single)
    nominal_world = replan_latency_ms("closed_loop_single_node", 1, ("simulation.truth={}", "simulation.measurement_noise=0 dB"))
    measured["single node replan median, nominal world (all dual) [ms]"] = statistics.median(nominal_world)
    mac = replan_latency_ms("closed_loop_two_node_mac", 1)
    measured["two-node MAC replan median [ms]"] = statistics.median(mac)
    started = time.perf_counter()
    result = simulate(ac.load(ROOT / "scenarios" / "closed_loop_single_node.yaml"), runs=100, jobs=2)
    measured["100 runs of the single node, 2 processes [s]"] = time.perf_counter() - started
    table = Table(title="closed loop: latency and throughput")
    for header in ("measure", "ours", "target", ""):
        table.add_column(header)
    for key, value in measured.items():
        table.add_row(key, f"{value:.2f}", f"<= {TARGETS[key]:g}", "ok" if value <= TARGETS[key] else "MISSED")
    console.print(table)
    console.print(f"single node replans: p99 {statistics.quantiles(single, n=100)[98]:.2f} ms, max {max(single):.2f} ms "
                  f"over {len(single)}; MAC: p99 {statistics.quantiles(mac, n=100)[98]:.2f} ms, max {max(mac):.2f} ms "
                  f"over {len(mac)}")
    summaries = {"closed_loop_single_node": result.summary()}
    mac_result = simulate(ac.load(ROOT / "scenarios" / "closed_loop_two_node_mac.yaml"), jobs=2)
    summaries["closed_loop_two_node_mac"] = mac_result.summary()
    for name, summary in summaries.items():
        policies = Table(title=f"{name}: {summary['runs']} runs, seed {summary['seed']}")
        for header in ("policy", "delivered min", "mean", "runs short", "energy mean [kJ]", "p95 [kJ]",
                       "above clairvoyant mean", "p95"):
            policies.add_column(header)
        for policy, entry in summary["policies"].items():
            policies.add_row(policy, f"{entry['delivered_fraction']['min']:.4f}",
                             f"{entry['delivered_fraction']['mean']:.4f}", str(entry["runs_short"]),
                             f"{entry['energy_J']['mean'] / 1e3:.2f}", f"{entry['energy_J']['p95'] / 1e3:.2f}",
                             f"{entry['energy_above_clairvoyant_rel']['mean']:+.2%}",
                             f"{entry['energy_above_clairvoyant_rel']['p95']:+.2%}")
        console.print(policies)
    target = ROOT / "results" / "bench_simulation.json"
    target.parent.mkdir(exist_ok=True)
    target.write_text(json.dumps({"measured": measured, "targets": TARGETS, "summaries": summaries}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
