"""``make bench``: build and solve times of every method, against a plain Opti baseline.

Not a test: it measures, on this machine, in one run, the median of several
repetitions, and prints a table with ratios to the baseline (and to a conic peer,
CVXPY + Clarabel, where it is installed; it is not a dependency). Writes
``results/bench.json``. Peak resident memory is measured in fresh subprocesses.
"""

from __future__ import annotations

import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from aerocomm_cli import __version__
from aerocomm_cli.methods import METHODS
from aerocomm_cli.problem import build_problem
from aerocomm_cli.scenario import load_scenario
from aerocomm_cli.sweep import load_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
SINGLE = SCENARIOS / "paper_single_node.yaml"
MAC = SCENARIOS / "paper_two_node_mac.yaml"
sys.path.insert(0, str(Path(__file__).parent))
from bench_baseline import opti_single_node  # noqa: E402


def problem_of(path: Path, *overrides: str):
    return build_problem(load_scenario(path, list(overrides))[0])


def median_run(run, repeats: int) -> dict:
    """Median build, solve and wall time of ``run`` (which returns build_s, solve_s, total_J, iterations)."""
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        sample = run()
        sample["wall_s"] = time.perf_counter() - started
        samples.append(sample)
    return {key: statistics.median(s[key] for s in samples) if isinstance(samples[0][key], (int, float)) else
            samples[0][key] for key in samples[0]} | {"repeats": repeats}


def ours(path: Path, method: str, intervals: int, repeats: int) -> dict:
    problem = problem_of(path, f"solver.intervals={intervals}", f"solver.method={method}")

    def run():
        solution = METHODS[method].solve(problem)
        return {"build_s": solution.stats.build_time_s, "solve_s": solution.stats.solve_time_s,
                "total_J": solution.total_J, "iterations": solution.stats.iterations}

    return median_run(run, repeats)


def relay_network(count: int, intervals: int):
    from aerocomm_cli.scenario import scenario_from_dict

    raw = {
        "name": "relay-line", "horizon": "20 min",
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "path_loss_exponent": 1.5},
        "node_defaults": {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB", "altitude": "1000 m",
                          "drag": {"parasitic": 9.26e-4, "induced": 2250}, "speed": "65 km/h"},
        "nodes": [{"id": f"U{i + 1}", "lateral": f"{600 * (i + 1)} m", "data": "4 MB"} for i in range(count)],
        "relaying": True, "solver": {"intervals": intervals},
    }
    return build_problem(scenario_from_dict(raw))


def relay(repeats: int) -> dict:
    problem = relay_network(6, 200)

    def run():
        solution = METHODS["transcription"].solve(problem)
        return {"build_s": solution.stats.build_time_s, "solve_s": solution.stats.solve_time_s,
                "total_J": solution.total_J, "iterations": solution.stats.iterations}

    return median_run(run, repeats)


def sweep_wall(repeats: int) -> dict:
    text = f"base: {SINGLE}\nvary:\n  nodes.U1.data: {{from: 10 MB, to: 78 MB, steps: 18}}\n"

    def run():
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "sweep.yaml"
            path.write_text(text)
            started = time.perf_counter()
            run_sweep(load_sweep(path), Path(folder) / "out", jobs=2)
            return {"build_s": 0.0, "solve_s": time.perf_counter() - started, "total_J": float("nan"),
                    "iterations": 18}

    return median_run(run, repeats)


def baseline(intervals: int) -> dict:
    result = opti_single_node(intervals)
    return {**result, "repeats": 1, "wall_s": result["build_s"] + result["solve_s"]}


# --------------------------------------------------------------------------- the conic peer


def peer_available() -> bool:
    try:
        import clarabel  # noqa: F401
        import cvxpy  # noqa: F401
    except ImportError:
        return False
    return True


def peer_single_node(intervals: int) -> dict:
    import cvxpy as cp

    started = time.perf_counter()
    problem = problem_of(SINGLE, f"solver.intervals={intervals}")
    node = problem.nodes[0]
    dq = node.path_length_m / intervals
    snr = problem.gain_to_access_point(node, node.cell_midpoints_m(intervals)) / problem.noise_power_W
    tau = cp.Variable(intervals)
    energy_kJ = cp.Variable(intervals)
    mbit_per_s = problem.bandwidth_Hz / math.log(2) / 1e6
    bits_Mbit = mbit_per_s * -cp.rel_entr(tau, tau + cp.multiply(snr * 1e3, energy_kJ))
    drag_kJ = (node.parasitic_drag * dq**3 * cp.power(tau, -2) + node.induced_drag / dq * cp.square(tau)) / 1e3
    kinetic_kJ = node.mass_kg / 2 * dq**2 * cp.power(tau[intervals - 1], -2) / 1e3
    objective = cp.sum(energy_kJ) + cp.sum(drag_kJ) + kinetic_kJ
    constraints = [cp.sum(tau) == problem.horizon_s, cp.sum(bits_Mbit) >= node.data_bits / 1e6,
                   energy_kJ >= 0, energy_kJ <= node.max_power_W / 1e3 * tau,
                   tau >= dq / node.speed_max_mps, tau <= dq / node.speed_min_mps]
    conic = cp.Problem(cp.Minimize(objective), constraints)
    built = time.perf_counter()
    conic.solve(solver=cp.CLARABEL)
    solved = time.perf_counter()
    total_J = (float(conic.value) - node.mass_kg / 2 * node.initial_speed_mps**2 / 1e3) * 1e3
    return {"build_s": built - started, "solve_s": solved - built, "total_J": total_J, "iterations": 0,
            "status": conic.status}


def peer_mac(intervals: int) -> dict:
    import cvxpy as cp

    started = time.perf_counter()
    problem = problem_of(MAC, f"solver.intervals={intervals}")
    dt = problem.horizon_s / intervals
    mbit_per_s = problem.bandwidth_Hz / math.log(2) / 1e6
    powers, rates, snrs = [], [], []
    for node in problem.nodes:
        snrs.append(problem.gain_to_access_point(node, node.cell_midpoints_m(intervals)) / problem.noise_power_W)
        powers.append(cp.Variable(intervals))
        rates.append(cp.Variable(intervals))
    constraints = []
    for node, p, r, snr in zip(problem.nodes, powers, rates, snrs, strict=True):
        constraints += [p >= 0, p <= node.max_power_W, r >= 0, r <= mbit_per_s * cp.log1p(cp.multiply(snr, p)),
                        cp.sum(r) * dt >= node.data_bits / 1e6]
    constraints.append(rates[0] + rates[1] <= mbit_per_s * cp.log1p(cp.multiply(snrs[0], powers[0])
                                                                   + cp.multiply(snrs[1], powers[1])))
    conic = cp.Problem(cp.Minimize(dt * (cp.sum(powers[0]) + cp.sum(powers[1]))), constraints)
    built = time.perf_counter()
    conic.solve(solver=cp.CLARABEL)
    solved = time.perf_counter()
    propulsion_J = sum(node.cruise_propulsion_J(problem.horizon_s) for node in problem.nodes)  # fixed speeds
    return {"build_s": built - started, "solve_s": solved - built, "total_J": float(conic.value) + propulsion_J,
            "iterations": 0, "status": conic.status}


def peer(run, repeats: int) -> dict:
    return median_run(run, repeats)


# --------------------------------------------------------------------------- memory


MEMORY_PROBE = """
import json, sys
sys.path.insert(0, {tests!r})
from aerocomm_cli import methods
from aerocomm_cli.problem import build_problem
from aerocomm_cli.scenario import load_scenario
import bench
problem = {problem}
methods.solve(problem)
# VmHWM, not ru_maxrss: Linux carries ru_maxrss over from the forking parent.
peak_kB = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(json.dumps(peak_kB / 1024))
"""


def peak_memory_MB(problem_expression: str) -> float:
    code = MEMORY_PROBE.format(tests=str(Path(__file__).parent), problem=problem_expression)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    return float(result.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- main


def main() -> int:
    console = Console(width=150)
    rows: list[dict] = []

    def add(case: str, who: str, measured: dict) -> None:
        rows.append({"case": case, "method": who, **measured})
        console.print(f"  {case:28} {who:26} {measured['wall_s']:9.4f} s", highlight=False)

    console.print("measuring (median of repeats; the Opti baseline once per size)...")
    for intervals in (500, 2000):
        add(f"single node, {intervals}", "baseline: Opti, loop, SI", baseline(intervals))
    have_peer = peer_available()
    for intervals in (500, 2000, 8000):
        case = f"single node, {intervals}"
        add(case, "dual (exact)", ours(SINGLE, "dual", intervals, 7))
        add(case, "position (Ipopt)", ours(SINGLE, "position", intervals, 3))
        add(case, "transcription (Ipopt)", ours(SINGLE, "transcription", intervals, 3 if intervals < 8000 else 1))
        if have_peer:
            add(case, "peer: CVXPY + Clarabel", peer(lambda k=intervals: peer_single_node(k), 3))
    for intervals in (600, 2400):
        case = f"two-node MAC, {intervals}"
        add(case, "mac (exact)", ours(MAC, "mac", intervals, 5))
        add(case, "transcription (Ipopt)", ours(MAC, "transcription", intervals, 3))
        if have_peer:
            add(case, "peer: CVXPY + Clarabel", peer(lambda k=intervals: peer_mac(k), 3))
    add("6-node relay network, 200", "transcription (Ipopt)", relay(3))
    add("18-point data sweep", "sweep, --jobs 2", sweep_wall(3))

    memory = {
        "single node, 8000, dual": peak_memory_MB(
            "build_problem(load_scenario(bench.SINGLE, ['solver.intervals=8000'])[0])"),
        "6-node relay network, 200": peak_memory_MB("bench.relay_network(6, 200)"),
    }

    reference = {row["case"]: row["wall_s"] for row in rows if row["method"].startswith("baseline")}
    peers = {row["case"]: row["wall_s"] for row in rows if row["method"].startswith("peer")}
    table = Table(title=f"aerocomm {__version__} on {os.cpu_count()} cores: build + solve, median wall time")
    for header in ("case", "method", "build [s]", "solve [s]", "total [s]", "vs baseline", "vs peer",
                   "energy [kJ]"):
        table.add_column(header, justify="left" if header in ("case", "method") else "right")
    for row in rows:
        base = reference.get(row["case"])
        other = peers.get(row["case"])
        row["speedup_vs_baseline"] = base / row["wall_s"] if base and not row["method"].startswith("baseline") else None
        row["speedup_vs_peer"] = other / row["wall_s"] if other and not row["method"].startswith("peer") else None
        table.add_row(
            row["case"], row["method"], f"{row['build_s']:.4f}", f"{row['solve_s']:.4f}", f"{row['wall_s']:.4f}",
            f"{row['speedup_vs_baseline']:.0f}x" if row["speedup_vs_baseline"] else "",
            f"{row['speedup_vs_peer']:.1f}x" if row["speedup_vs_peer"] else "",
            f"{row['total_J'] / 1e3:.3f}" if np.isfinite(row["total_J"]) else "",
        )
    console.print(table)
    for what, megabytes in memory.items():
        console.print(f"peak resident memory, {what}: {megabytes:.0f} MB", highlight=False)
    if not have_peer:
        console.print("(the conic peer is not installed: pip install cvxpy clarabel to time it too)")
    report = {
        "aerocomm_version": __version__, "python": platform.python_version(), "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "rows": rows, "peak_memory_MB": memory,
        "peer_installed": have_peer, "max_rss_of_this_run_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    target = ROOT / "results" / "bench.json"
    target.parent.mkdir(exist_ok=True)
    target.write_text(json.dumps(report, indent=2, default=float) + "\n")
    console.print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
