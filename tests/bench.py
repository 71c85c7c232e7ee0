"""``make bench``: build and solve times of every method, against a plain Opti baseline.

Not a test: it measures, on this machine, in one run, the median of several
repetitions, and prints a table with ratios to the baseline and to a conic peer,
CVXPY + Clarabel on the same convex model (the ``bench`` extra, which ``make bench``
installs; without it the peer rows are left out). Where one of ours solves the same
discrete model as the peer, both optimal energies are printed and must agree to
``AGREEMENT_REL``. Whole processes, what a user waits for, are timed against the start-up
targets of :data:`PROCESS_TARGETS_S`, beside a plain CVXPY + Clarabel script of the same
problem as a process (:func:`bench_baseline.cvxpy_single_node`). Writes ``results/bench.json``.
Peak resident memory is measured in fresh subprocesses.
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
from rich.markup import escape
from rich.table import Table

from aerocomm_cli import __version__
from aerocomm_cli.methods import METHODS
from aerocomm_cli.pipeline import choose
from aerocomm_cli.model.problem import Problem, build_problem
from aerocomm_cli.scenario import load_scenario, scenario_from_dict
from aerocomm_cli.core.polymatroid import subset_masks
from aerocomm_cli.runs.sweep import load_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
SINGLE = SCENARIOS / "paper_single_node.yaml"
MAC = SCENARIOS / "paper_two_node_mac.yaml"
FERRY = SCENARIOS / "ground_sensors_ferry.yaml"
TWO_APS = SCENARIOS / "two_access_points.yaml"
CHAIN = SCENARIOS / "relay_chain.yaml"
AGREEMENT_REL = 1e-4
"""A peer and one of ours that solve the same discrete model must agree to this (relative)."""
sys.path.insert(0, str(Path(__file__).parent))
from bench_baseline import opti_single_node  # noqa: E402

PROCESS_HELP = "process: aerocomm --help"
PROCESS_SOLVE = "process: solve --no-plots --json (2000 intervals)"
PROCESS_FIGURES = "process: solve with figures (2000 intervals)"
PROCESS_PEER = "process: CVXPY+Clarabel script (2000 intervals)"
PROCESS_PYTHON = "process: python -c pass (interpreter alone)"
PROCESS_TARGETS_S = {PROCESS_HELP: 0.2, PROCESS_SOLVE: 0.4, PROCESS_FIGURES: 1.2}
"""Start-up targets: the median wall time of each whole process at most this [s]."""
PROCESS_PEER_SPEEDUP = 3.0
"""``solve --no-plots --json`` as a process at least this many times faster than the peer's script."""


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
    """``method`` may be ``auto``: the method :func:`aerocomm_cli.pipeline.choose` picks."""
    problem = problem_of(path, f"solver.intervals={intervals}", f"solver.method={method}")
    module = choose(problem)

    def run():
        solution = module.solve(problem)
        return {"build_s": solution.stats.build_time_s, "solve_s": solution.stats.solve_time_s,
                "total_J": solution.total_J, "iterations": solution.stats.iterations}

    return median_run(run, repeats)


def relay_network(count: int, intervals: int) -> Problem:
    raw = {
        "name": "relay-line", "horizon": "20 min",
        "radio": {"noise_power": "1e-10 W", "bandwidth": "100 kHz", "path_loss_exponent": 1.5},
        "node_defaults": {"mass": "3 kg", "max_power": "100 W", "buffer": "1 GB", "altitude": "1000 m",
                          "drag": {"parasitic": 9.26e-4, "induced": 2250}, "speed": "65 km/h"},
        "nodes": [{"id": f"U{i + 1}", "lateral": f"{600 * (i + 1)} m", "data": "4 MB"} for i in range(count)],
        "relaying": True, "solver": {"intervals": intervals},
    }
    return build_problem(scenario_from_dict(raw))


def method_run(method: str, problem, repeats: int) -> dict:
    """The median of ``repeats`` solves of ``problem`` by ``method``: build and solve times, energy, iterations."""
    def run():
        solution = METHODS[method].solve(problem)
        return {"build_s": solution.stats.build_time_s, "solve_s": solution.stats.solve_time_s,
                "total_J": solution.total_J, "iterations": solution.stats.iterations}

    return median_run(run, repeats)


MAC_64 = "mac, 64 nodes, 400 intervals"
SWARM_TARGETS_S = {MAC_64: 10.0}
"""Swarm targets: the median wall time of each solve at most this [s] on the 2-core machine."""


def mac_64() -> Problem:
    """The shipped ``scenarios/mac_64.yaml``, from its generator (:mod:`aerocomm_cli.scenario.swarms`)."""
    from aerocomm_cli.scenario import swarms

    return build_problem(scenario_from_dict(swarms.swarm(**swarms.SHIPPED["mac_64.yaml"])))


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


def peer_single_node(problem) -> dict:
    import cvxpy as cp

    started = time.perf_counter()
    intervals = problem.intervals
    node = problem.nodes[0]
    dq = node.path_length_m / intervals
    snr = problem.link_gain(node.id, "AP", node.cell_midpoints_m(intervals)) / problem.noise_power_W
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
    return {"build_s": built - started, "solve_s": solved - built, "total_J": total_J,
            "iterations": int(conic.solver_stats.num_iters or 0), "status": conic.status}


def peer_mac(problem) -> dict:
    import cvxpy as cp

    started = time.perf_counter()
    intervals = problem.intervals
    dt = problem.horizon_s / intervals
    mbit_per_s = problem.bandwidth_Hz / math.log(2) / 1e6
    powers, rates, snrs = [], [], []
    for node in problem.nodes:
        snrs.append(problem.link_gain(node.id, "AP", node.cell_midpoints_m(intervals)) / problem.noise_power_W)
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
            "iterations": int(conic.solver_stats.num_iters or 0), "status": conic.status}


PEER_UNITS = {"time_s": 1.0, "energy_J": 1e3, "bits": 1e6}
"""Units of the position-domain peer's unknowns: seconds, kJ and Mbit, as the single-node peer's.
(In ours' O(1) units, ``tau / (T/K)`` etc., Clarabel 0.11 stops with InsufficientProgress on the
two-access-point node at 400 cells; in these it reaches ``optimal`` on every case here.)"""


def peer_position_domain(problem) -> dict:
    """The position-domain model of :mod:`aerocomm_cli.methods.position`, term by term, in CVXPY.

    One node free to vary its speed and the others static (cell times ``tau_k`` unknown), or
    every node at a fixed speed or static (``tau_k = T/K``: then it is the transcription's
    fixed-speed model). Gains at the cell midpoints of every node's path; per link and cell
    the energy ``e`` and bits ``b``; every face of every receiver's capacity region as the
    perspective ``tau B log2(1 + sum eta e / (tau sigma^2)) = B/ln2 * -rel_entr(tau, tau + x)``
    (an exponential cone per cell); power caps; decode-and-forward buffers by the same sparse
    recursion; drag ``C1 dq^3 / tau^2 + C2 tau^2 / dq``; kinetic ``m/2 (dq/tau_K)^2 - m/2 v0^2``.
    """
    import cvxpy as cp

    started = time.perf_counter()
    tu, eu, bu = PEER_UNITS["time_s"], PEER_UNITS["energy_J"], PEER_UNITS["bits"]
    cells = problem.intervals
    free = [node for node in problem.nodes if not node.fixed_speed]
    if len(free) > 1 or (free and len(problem.moving_nodes) > 1):
        raise ValueError("the position-domain peer solves one free node among static ones, or fixed speeds")
    distance_m = {node.id: node.cell_midpoints_m(cells) for node in problem.nodes}  # zeros when static
    snr_per_unit = {link: np.broadcast_to(problem.link_gain(link[0], link[1], distance_m[link[0]],
                                                            distance_m.get(link[1], 0.0)), (cells,))
                    * eu / tu / problem.noise_power_W for link in problem.links}
    bits_per_unit_time = tu * problem.bandwidth_Hz / math.log(2) / bu
    constraints = []
    fixed_J = 0.0
    if free:
        (mover,) = free
        cell_m = mover.path_length_m / cells
        lower = np.full(cells, cell_m / mover.speed_max_mps / tu)
        upper = np.full(cells, cell_m / mover.speed_min_mps / tu)
        if mover.final_speed_mps is not None:
            lower[-1] = upper[-1] = cell_m / mover.final_speed_mps / tu
        tau = cp.Variable(cells)
        constraints += [cp.sum(tau) == problem.horizon_s / tu, tau >= lower, tau <= upper]
        propulsion_kJ = (mover.parasitic_drag * cell_m**3 / tu**2 * cp.sum(cp.power(tau, -2))
                         + mover.induced_drag * tu**2 / cell_m * cp.sum_squares(tau)
                         + mover.mass_kg / 2 * (cell_m / tu) ** 2 * cp.power(tau[cells - 1], -2)) / 1e3
        fixed_J -= mover.mass_kg / 2 * mover.initial_speed_mps**2
    else:
        tau = np.full(cells, problem.horizon_s / cells / tu)
        propulsion_kJ = 0.0
    fixed_J += sum(node.cruise_propulsion_J(problem.horizon_s) for node in problem.moving_nodes if node.fixed_speed)
    energy = {link: cp.Variable(cells, nonneg=True) for link in problem.links}
    bits = {link: cp.Variable(cells, nonneg=True) for link in problem.links}
    for node in problem.nodes:
        outgoing = problem.outgoing(node.id)
        if outgoing:
            constraints.append(sum(energy[link] for link in outgoing) <= node.max_power_W * tu / eu * tau)
    for receiver in problem.receivers:
        incoming = problem.incoming(receiver)
        for mask in subset_masks(len(incoming)):
            members = [link for link, chosen in zip(incoming, mask, strict=True) if chosen]
            received = sum(cp.multiply(snr_per_unit[link], energy[link]) for link in members)
            constraints.append(sum(bits[link] for link in members)
                               <= bits_per_unit_time * -cp.rel_entr(tau, tau + received))
    for node in problem.nodes:
        sent = sum((bits[link] for link in problem.outgoing(node.id)), np.zeros(cells))
        incoming = problem.incoming(node.id)
        if not incoming:
            constraints.append(cp.sum(sent) == node.data_bits / bu)
            continue
        held = cp.Variable(cells)  # the buffer after each cell, by the recursion (not a dense cumsum)
        previous = cp.hstack([np.array([node.data_bits / bu]), held[: cells - 1]])
        constraints += [held == previous + sum(bits[link] for link in incoming) - sent,
                        held >= 0, held <= node.buffer_bits / bu, held[cells - 1] == 0]
    transmit_kJ = eu / 1e3 * sum(cp.sum(energy[link]) for link in problem.links)
    conic = cp.Problem(cp.Minimize(transmit_kJ + propulsion_kJ), constraints)
    built = time.perf_counter()
    try:
        conic.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:  # reported as a disagreement, not a crash of the whole bench
        pass
    solved = time.perf_counter()
    stats = conic.solver_stats
    clarabel_s = float(stats.solve_time or 0.0) if stats is not None else float("nan")
    solved_ok = conic.status in cp.settings.SOLUTION_PRESENT
    return {"build_s": built - started, "solve_s": solved - built,
            "total_J": float(conic.value) * 1e3 + fixed_J if solved_ok else float("nan"),
            "iterations": int(stats.num_iters or 0) if stats is not None else 0,
            "status": conic.status or "solver_error", "clarabel_s": clarabel_s,
            "canonicalize_s": (solved - built) - clarabel_s}


def peer(path: Path, intervals: int, model, repeats: int) -> dict:
    """Median wall time of ``model(problem)`` (CVXPY expressions, canonicalization, Clarabel);
    the Problem is built outside the timed part, as for ours."""
    problem = problem_of(path, f"solver.intervals={intervals}")
    return median_run(lambda: model(problem), repeats)


# --------------------------------------------------------------------------- whole processes


def _aerocomm() -> list[str]:
    """The ``aerocomm`` console script beside this interpreter, or ``python -m aerocomm_cli``."""
    script = Path(sys.executable).with_name("aerocomm")
    return [str(script)] if script.exists() else [sys.executable, "-m", "aerocomm_cli"]


def _process_environment(bytecode_folder: Path) -> dict[str, str]:
    """The environment of timed processes: bytecode cached as after an install (written to
    ``bytecode_folder``, not into the source tree, even where ``PYTHONDONTWRITEBYTECODE`` is set)."""
    environment = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPYCACHEPREFIX": str(bytecode_folder)}
    environment.pop("PYTHONDONTWRITEBYTECODE", None)
    return environment


def process_walls(commands: dict[str, list[str]], environment: dict[str, str], repeats: int = 5) -> dict[str, dict]:
    """Median wall time of each whole process (interpreter start-up and imports included): what a
    user waits for. One untimed run of each first writes the bytecode; then the commands take turns,
    ``repeats`` rounds, so that a busy spell of the machine falls on all of them alike. ``total_J`` is
    read from the JSON a process prints (``energy_J.total`` of a summary, or ``total_J``), where it prints one."""
    walls: dict[str, list[float]] = {name: [] for name in commands}
    printed: dict[str, float] = {}
    for round_ in range(repeats + 1):
        for name, command in commands.items():
            started = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True, check=True, cwd=ROOT, env=environment)
            if round_:  # round 0 writes the bytecode
                walls[name].append(time.perf_counter() - started)
            printed[name] = _printed_total_J(done.stdout)
    nan = float("nan")
    return {name: {"build_s": nan, "solve_s": nan, "total_J": printed[name], "iterations": nan,
                   "wall_s": statistics.median(walls[name]), "repeats": repeats} for name in commands}


def _printed_total_J(stdout: str) -> float:
    try:
        printed = json.loads(stdout)
    except ValueError:
        return float("nan")
    total = printed.get("energy_J", {}).get("total") if "energy_J" in printed else printed.get("total_J")
    return float(total) if isinstance(total, (int, float)) else float("nan")


def processes(scratch: Path, have_peer: bool) -> list[tuple[str, str, dict]]:
    """Whole processes, median of 5 each, in one run: ``aerocomm --help``, ``solve --no-plots --json``
    and ``solve`` with its figures at 2000 intervals, the peer's script of the same problem, and the
    interpreter alone (the floor of every process, for reading the others on this machine)."""
    solve = [*_aerocomm(), "solve", str(SINGLE), "--set", "solver.intervals=2000", "--json", "-o", str(scratch)]
    commands = {
        PROCESS_PYTHON: ("reference", [sys.executable, "-c", "pass"]),
        PROCESS_HELP: ("whole process", [*_aerocomm(), "--help"]),
        PROCESS_SOLVE: ("whole process, dual", [*solve, "--no-plots"]),
        PROCESS_FIGURES: ("whole process, dual", solve),
    }
    if have_peer:
        script = [sys.executable, str(Path(__file__).with_name("bench_baseline.py")), "cvxpy", "2000"]
        commands[PROCESS_PEER] = ("peer: CVXPY + Clarabel, script", script)
    measured = process_walls({case: command for case, (_, command) in commands.items()},
                             _process_environment(scratch / "bytecode"))
    return [(case, who, measured[case]) for case, (who, _) in commands.items()]


def process_verdicts(rows: list[dict]) -> list[str]:
    """Each whole process against its target, and ``solve --no-plots --json`` against the peer's script."""
    walls = {row["case"]: row["wall_s"] for row in rows if row["case"].startswith("process: ")}
    lines = [f"{case}: {walls[case]:.3f} s, target <= {target:g} s: " + ("met" if walls[case] <= target else "MISSED")
             for case, target in PROCESS_TARGETS_S.items() if case in walls]
    if PROCESS_SOLVE in walls and PROCESS_PEER in walls:
        speedup = walls[PROCESS_PEER] / walls[PROCESS_SOLVE]
        lines.append(f"{PROCESS_SOLVE}: {speedup:.1f}x faster than the peer's script ({walls[PROCESS_PEER]:.3f} s), "
                     f"target >= {PROCESS_PEER_SPEEDUP:g}x: " + ("met" if speedup >= PROCESS_PEER_SPEEDUP else "MISSED"))
    return lines


# --------------------------------------------------------------------------- memory


MEMORY_PROBE = """
import json, sys
sys.path.insert(0, {tests!r})
from aerocomm_cli import pipeline
from aerocomm_cli.model.problem import Problem, build_problem
from aerocomm_cli.scenario import load_scenario, scenario_from_dict
import bench
problem = {problem}
pipeline.solve(problem)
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
    console = Console(width=176)
    rows: list[dict] = []

    def add(case: str, who: str, measured: dict, same_model: bool = False) -> None:
        """``same_model``: this method solves the same discrete model as the case's peer (energies must agree)."""
        rows.append({"case": case, "method": who, "same_model_as_peer": same_model, **measured})
        console.print(f"  {case:50} {who:32} {measured['wall_s']:9.4f} s", highlight=False)

    console.print("measuring (median of repeats; the Opti baseline once per size)...")
    for intervals in (500, 2000):
        add(f"single node, {intervals}", "baseline: Opti, loop, SI", baseline(intervals))
    have_peer = peer_available()
    for intervals in (500, 2000, 8000):
        case = f"single node, {intervals}"
        add(case, "dual (exact)", ours(SINGLE, "dual", intervals, 7), same_model=True)
        add(case, "position (Ipopt)", ours(SINGLE, "position", intervals, 3), same_model=True)
        add(case, "transcription (Ipopt)", ours(SINGLE, "transcription", intervals, 3 if intervals < 8000 else 1))
        if have_peer:
            add(case, "peer: CVXPY + Clarabel", peer(SINGLE, intervals, peer_single_node, 3))
    for intervals in (600, 2400):
        case = f"two-node MAC, {intervals}"
        add(case, "mac (exact)", ours(MAC, "mac", intervals, 5), same_model=True)
        add(case, "transcription (Ipopt)", ours(MAC, "transcription", intervals, 3), same_model=True)
        if have_peer:
            add(case, "peer: CVXPY + Clarabel", peer(MAC, intervals, peer_mac, 3))
    for intervals in (400, 1600):  # two static sensors, one relay free to vary its speed
        case = f"ferry, 2 sensors, {intervals}"
        add(case, "ferry (interior point)", ours(FERRY, "ferry", intervals, 5), same_model=True)
        add(case, "position (Ipopt)", ours(FERRY, "position", intervals, 3), same_model=True)
        if have_peer:
            add(case, "peer: CVXPY + Clarabel", peer(FERRY, intervals, peer_position_domain, 3))
    for intervals in (400, 2000):  # one node free to vary its speed, two bands
        case = f"two access points, {intervals}"
        add(case, "dual (exact)", ours(TWO_APS, "dual", intervals, 7), same_model=True)
        if have_peer:
            add(case, "peer: CVXPY + Clarabel", peer(TWO_APS, intervals, peer_position_domain, 3))
    case = "relay chain (3 hops), 200"  # fixed speeds: auto picks the transcription
    add(case, "auto = transcription", ours(CHAIN, "auto", 200, 3), same_model=True)
    if have_peer:
        add(case, "peer: CVXPY + Clarabel", peer(CHAIN, 200, peer_position_domain, 3))
    add("6-node relay network, 200", "transcription (Ipopt)", method_run("transcription", relay_network(6, 200), 3))
    add(MAC_64, "mac (exact)", method_run("mac", mac_64(), 3))
    add("18-point data sweep", "sweep, --jobs 2", sweep_wall(3))
    with tempfile.TemporaryDirectory() as scratch:  # whole processes, start-up included (median of 5)
        for case, who, measured in processes(Path(scratch), have_peer):
            add(case, who, measured)

    memory = {
        "single node, 8000, dual": peak_memory_MB(
            "build_problem(load_scenario(bench.SINGLE, ['solver.intervals=8000'])[0])"),
        "6-node relay network, 200": peak_memory_MB("bench.relay_network(6, 200)"),
    }

    reference = {row["case"]: row["wall_s"] for row in rows if row["method"].startswith("baseline")}
    peer_rows = {row["case"]: row for row in rows if row["method"].startswith("peer")}
    if PROCESS_PEER in peer_rows:  # the solving processes against the peer's script, as processes
        peer_rows.update({case: peer_rows[PROCESS_PEER] for case in (PROCESS_SOLVE, PROCESS_FIGURES)})
    table = Table(title=f"aerocomm {__version__} on {os.cpu_count()} cores: build + solve, median wall time",
                  caption="peer: build = CVXPY expressions, solve = canonicalization + Clarabel (problem.solve); "
                          "vs peer = peer time / ours; vs peer energy = (ours - peer) / peer; process: a whole "
                          "process, start-up included, against the peer's script as a process, and its target")
    for header in ("case", "method", "build [s]", "solve [s]", "total [s]", "iter", "vs baseline", "vs peer",
                   "energy [kJ]", "vs peer energy", "target"):
        table.add_column(escape(header), justify="left" if header in ("case", "method") else "right")
    for row in rows:
        base = reference.get(row["case"])
        other = peer_rows.get(row["case"])
        is_peer = row["method"].startswith("peer")
        row["speedup_vs_baseline"] = base / row["wall_s"] if base and not row["method"].startswith("baseline") else None
        row["speedup_vs_peer"] = other["wall_s"] / row["wall_s"] if other and not is_peer else None
        row["energy_rel_vs_peer"] = ((row["total_J"] - other["total_J"]) / abs(other["total_J"])
                                     if other and not is_peer and np.isfinite(row["total_J"]) else None)
        row["target_s"] = PROCESS_TARGETS_S.get(row["case"], SWARM_TARGETS_S.get(row["case"]))
        target = "" if row["target_s"] is None else f"<= {row['target_s']:g} s" + (
            f", >= {PROCESS_PEER_SPEEDUP:g}x" if row["case"] == PROCESS_SOLVE else "")
        table.add_row(
            row["case"], row["method"], *(f"{row[key]:.4f}" if np.isfinite(row[key]) else "" for key in
                                          ("build_s", "solve_s")), f"{row['wall_s']:.4f}",
            f"{row['iterations']:.0f}" if np.isfinite(row["iterations"]) else "",
            f"{row['speedup_vs_baseline']:.0f}x" if row["speedup_vs_baseline"] else "",
            f"{row['speedup_vs_peer']:.1f}x" if row["speedup_vs_peer"] else "",
            f"{row['total_J'] / 1e3:.3f}" if np.isfinite(row["total_J"]) else "",
            f"{row['energy_rel_vs_peer']:+.1e}" if row["energy_rel_vs_peer"] is not None else "",
            target,
        )
    console.print(table)
    for line in process_verdicts(rows):
        console.print(escape(line), highlight=False)
    disagreements = 0
    if peer_rows:
        console.print(f"agreement with the peer where both solve the same discrete model (tolerance {AGREEMENT_REL:g} "
                      "relative); peer time split into CVXPY canonicalization + Clarabel:", highlight=False)
    for row in rows:
        other = peer_rows.get(row["case"])
        if not (other and row["same_model_as_peer"]):
            continue
        relative = row["energy_rel_vs_peer"]
        agree = relative is not None and abs(relative) <= AGREEMENT_REL  # NaN (a failed peer) disagrees
        disagreements += not agree
        split = (f" = {other['canonicalize_s']:.3f} + {other['clarabel_s']:.3f} s, {other['iterations']} iterations"
                 if "clarabel_s" in other else "")
        console.print(
            f"  {row['case']:28} {row['method']:22} {row['total_J']:14.6f} J   peer {other['total_J']:14.6f} J "
            f"({other['status']}{split})   {relative if relative is not None else float('nan'):+.2e}  "
            + ("agree" if agree else "[bold red]DISAGREE[/]"), highlight=False)
    for what, megabytes in memory.items():
        console.print(f"peak resident memory, {what}: {megabytes:.0f} MB", highlight=False)
    if not have_peer:
        console.print("(the conic peer is not installed: pip install -e '.[bench]' to time it too)")
    report = {
        "aerocomm_version": __version__, "python": platform.python_version(), "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "rows": rows, "peak_memory_MB": memory,
        "peer_installed": have_peer, "peer_disagreements": disagreements, "process_verdicts": process_verdicts(rows),
        "max_rss_of_this_run_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    target = ROOT / "results" / "bench.json"
    target.parent.mkdir(exist_ok=True)
    target.write_text(json.dumps(report, indent=2, default=float) + "\n")
    console.print(f"wrote {target}")
    if disagreements:  # one of the two is wrong: a bug to find, not a timing to report
        console.print(f"[bold red]{disagreements} result(s) disagree with the peer[/]")
        return 1
    return 0


def processes_only() -> int:
    """``python tests/bench.py --processes``: the whole-process rows alone, against their targets (a quick
    check of start-up; ``make bench`` measures them with everything else and writes ``results/bench.json``)."""
    console = Console(width=176)
    with tempfile.TemporaryDirectory() as scratch:
        rows = [{"case": case, "method": who, **measured} for case, who, measured in
                processes(Path(scratch), peer_available())]
    for row in rows:
        energy = f"{row['total_J'] / 1e3:.3f} kJ" if np.isfinite(row["total_J"]) else ""
        console.print(f"  {row['case']:50} {row['method']:32} {row['wall_s']:9.4f} s  {energy}", highlight=False)
    for line in process_verdicts(rows):
        console.print(escape(line), highlight=False)
    return 0


if __name__ == "__main__":
    sys.exit(processes_only() if sys.argv[1:] == ["--processes"] else main())
