"""Memory budgets: ``solver.memory_limit``, the estimates, and the refusal before building.

A problem whose estimated peak memory exceeds ``solver.memory_limit`` (where it is set, else the
machine's available memory) is refused with exit 1 and one line (the estimate, the budget, what the
estimate depends on), before the method builds anything and with nothing written.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from aerocomm_cli import api
from aerocomm_cli.methods import MethodSpec, memory
from aerocomm_cli.scenario import swarms
from aerocomm_cli.cli import app
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.model.problem import build_problem
from conftest import PAPER_SINGLE, ROOT, one_error_line

runner = CliRunner()


def swarm_file(tmp_path: Path, nodes: int = 4, intervals: int = 20, **solver: object) -> Path:
    """A relaying swarm solved by the transcription, with ``solver`` options, as a scenario file."""
    mapping = swarms.swarm(nodes, relaying=True, intervals=intervals)
    mapping["solver"] = {**mapping.get("solver", {}), "method": "transcription", **solver}
    path = tmp_path / "swarm.yaml"
    path.write_text(yaml.safe_dump(mapping), encoding="utf-8")
    return path


def swarm_problem(nodes: int, intervals: int, relaying: bool = True, **solver: object):
    mapping = swarms.swarm(nodes, relaying=relaying, intervals=intervals)
    mapping["solver"] = {**mapping.get("solver", {}), "method": "transcription", **solver}
    return build_problem(api.load(mapping))


def solve(path: Path, out: Path, *overrides: str):
    """``aerocomm solve`` of ``path`` into ``out`` with ``overrides``, without figures (the budget is the solve's)."""
    args = ["solve", str(path), "--output", str(out), "--no-plots"]
    for override in overrides:
        args += ["--set", override]
    return runner.invoke(app, args)


# --------------------------------------------------------------------------- the refusal


def test_a_relaying_network_over_its_memory_limit_is_refused_before_building(tmp_path, monkeypatch):
    from aerocomm_cli.methods import transcription

    def never(*args, **kwargs):
        raise AssertionError("the transcription built its NLP although the problem is over its memory budget")

    monkeypatch.setattr(transcription, "build", never)
    path = swarm_file(tmp_path, memory_limit="1 MB")
    out = tmp_path / "out"
    line = one_error_line(solve(path, out))
    assert line.startswith(f"error: {path}: solver.memory_limit: transcription would need an estimated "), line
    estimate = memory.format_bytes(memory.transcription_bytes(build_problem(api.load(path))))
    assert f"an estimated {estimate} of memory (16 links x 20 intervals, 860 capacity-region faces)" in line
    assert "more than the budget of 1 MB (solver.memory_limit)" in line
    assert "fewer intervals" in line and "raise solver.memory_limit" in line
    assert not out.exists(), f"a refused run wrote {sorted(out.rglob('*'))}"


def test_the_limit_can_be_set_on_the_command_line(tmp_path):
    path = swarm_file(tmp_path)
    line = one_error_line(solve(path, tmp_path / "out", "solver.memory_limit=2 MB"))
    assert "solver.memory_limit: transcription would need an estimated" in line
    assert "more than the budget of 2 MB (solver.memory_limit)" in line
    assert not (tmp_path / "out").exists()


def test_without_a_limit_the_budget_is_the_available_memory(tmp_path, monkeypatch):
    monkeypatch.setattr(memory, "available_bytes", lambda: 5e6)
    line = one_error_line(solve(swarm_file(tmp_path), tmp_path / "out"))
    assert "more than the 5 MB the machine has available: use fewer intervals" in line
    assert "a machine with more memory" in line
    # an explicit limit is the budget, above what is available too (the user may know of swap)
    result = solve(swarm_file(tmp_path, memory_limit="1 TB"), tmp_path / "out")
    assert result.exit_code in (0, 3) and "memory" not in result.output, result.output  # solved (3: not verified)


def test_a_generous_limit_solves(tmp_path):
    out = tmp_path / "out"
    result = solve(swarm_file(tmp_path, nodes=3, intervals=20, memory_limit="20 GB", tolerance=0.5), out)
    assert result.exit_code == 0, result.output
    summary = json.loads(next(out.rglob("summary.json")).read_text(encoding="utf-8"))
    assert summary["method"] == "transcription"


def test_a_method_without_an_estimate_is_never_refused():
    scenario = api.load(PAPER_SINGLE, ["solver.memory_limit=1 kB"])
    assert scenario.solver.memory_limit == 1e3
    assert api.solve(scenario).status == "optimal"  # dual: no estimate


def test_a_method_is_refused_by_the_estimate_its_spec_names():
    problem = swarm_problem(2, 10, memory_limit=1e9)

    def needing(size_bytes: float) -> MethodSpec:
        return MethodSpec("transcription", certifies="fixed speeds", memory=lambda problem: (size_bytes, "its size"))

    with pytest.raises(ScenarioError) as refused:
        memory.check(problem, needing(3e9))
    assert refused.value.key_path == "solver.memory_limit"
    assert "transcription would need an estimated 3 GB of memory (its size), more than the budget of 1 GB" in str(
        refused.value)
    memory.check(problem, needing(9e8))
    memory.check(problem, MethodSpec("unknown", certifies="may"))  # no estimate: never refused
    with pytest.raises(ScenarioError, match="estimated 1.0004 GB of memory .* more than the budget of 1 GB"):
        memory.check(problem, needing(1.0004e9))  # never the same number on both sides


def test_network_s_estimate_counts_every_link_and_interval():
    size_bytes, size_text = memory.network_estimate(swarm_problem(2, 10))
    assert size_bytes == 200e6 + 2e3 * 4 * 10 and size_text == "4 links x 10 intervals"


# --------------------------------------------------------------------------- the key


@pytest.mark.parametrize(
    ("value", "expected"),
    [(4e9, 4e9), ("4 GB", 4e9), ("500 MB", 5e8), ("8 GiB", 8 * 2**30), ("1e9", 1e9), ("16 Gbit", 2e9)],
)
def test_memory_limit_is_a_memory_size(value, expected):
    mapping = yaml.safe_load(PAPER_SINGLE.read_text(encoding="utf-8"))
    mapping["solver"]["memory_limit"] = value
    assert build_problem(api.load(mapping)).memory_limit_bytes == pytest.approx(expected, rel=1e-12)


def test_memory_limit_is_optional():
    assert build_problem(api.load(PAPER_SINGLE)).memory_limit_bytes is None


@pytest.mark.parametrize(
    ("override", "key_path", "expected"),
    [
        pytest.param("solver.memory_limit=-3 GB", "solver.memory_limit", "expected a positive memory size, got '-3 GB'",
                     id="negative"),
        pytest.param("solver.memory_limit=0", "solver.memory_limit", "expected a positive memory size", id="zero"),
        pytest.param("solver.memory_limit=5 km", "solver.memory_limit",
                     "expected a memory size (a number of bytes or a string like '4 GB'), got '5 km' (a quantity of "
                     "[length])", id="length"),
        pytest.param("solver.memory_limit=plenty", "solver.memory_limit", "expected a memory size", id="word"),
        pytest.param("solver.memory_limit=true", "solver.memory_limit", "expected a memory size", id="boolean"),
        pytest.param("solver.memory_limt=4 GB", "solver.memory_limt", "did you mean 'memory_limit'?", id="misspelt"),
    ],
)
def test_bad_memory_limits_are_one_line_naming_the_key(tmp_path, override, key_path, expected):
    out = tmp_path / "out"
    line = one_error_line(solve(PAPER_SINGLE, out, override))
    assert line.startswith(f"error: {PAPER_SINGLE}: {key_path}: "), line
    assert expected in line
    assert not out.exists()


def test_a_bad_memory_limit_in_a_file_names_the_file_and_the_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(PAPER_SINGLE.read_text(encoding="utf-8").replace(
        "intervals: 400,", "intervals: 400, memory_limit: -3 GB,"), encoding="utf-8")
    assert "memory_limit: -3 GB" in path.read_text(encoding="utf-8")
    line = one_error_line(solve(path, tmp_path / "out"))
    assert line.startswith(f"error: {path}: solver.memory_limit: expected a positive memory size"), line


# --------------------------------------------------------------------------- the estimate


def test_the_estimate_grows_with_intervals_and_links():
    by_intervals = [memory.transcription_bytes(swarm_problem(6, K)) for K in (25, 50, 100, 200)]
    assert by_intervals == sorted(by_intervals) and by_intervals[-1] > 2 * by_intervals[0] - memory.PROCESS_BYTES
    by_links = [memory.transcription_bytes(swarm_problem(n, 50)) for n in (2, 4, 8, 12)]
    assert by_links == sorted(by_links) and len(set(by_links)) == 4
    assert memory.transcription_bytes(swarm_problem(6, 50)) > memory.transcription_bytes(swarm_problem(6, 50, False))
    # every face imposed (all 2^n - 1) costs more than the lazy start once the receivers are large
    assert (memory.transcription_bytes(swarm_problem(8, 50, subset_constraints="all"))
            > memory.transcription_bytes(swarm_problem(8, 50, subset_constraints="lazy")))


def test_16_relaying_nodes_at_400_intervals_are_estimated_beyond_any_workstation():
    problem = swarm_problem(16, 400)
    assert memory.transcription_bytes(problem) > 64e9
    assert memory.transcription_size(problem).startswith("256 links x 400 intervals, 109,200 capacity-region faces")


_CHILD = """
import json, sys
from aerocomm_cli import api
from aerocomm_cli.scenario import swarms
mapping = swarms.swarm(4, relaying=True, intervals=100)
mapping["solver"]["method"] = "transcription"
solution = api.solve(api.load(mapping))
peak = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmHWM"))
print(json.dumps({"peak_bytes": peak, "status": solution.status}))
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads VmHWM from /proc")
def test_the_estimate_is_above_the_measured_peak_and_not_far_above():
    child = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=120, cwd=ROOT,
                           check=True)
    peak = json.loads(child.stdout.splitlines()[-1])["peak_bytes"]
    estimate = memory.transcription_bytes(swarm_problem(4, 100))
    assert peak < estimate < 2.5 * peak, (peak, estimate)


def test_available_memory_is_read_from_proc_meminfo_or_sysconf(monkeypatch):
    available = memory.available_bytes()
    if Path("/proc/meminfo").exists():
        assert available is not None and 0 < available
        reported = next(int(line.split()[1]) * 1024 for line in open("/proc/meminfo") if line.startswith("MemAvailable"))
        assert abs(available - reported) < 0.5 * reported  # it moves while we read

    def unreadable(*args, **kwargs):
        raise OSError("no /proc here")

    monkeypatch.setattr(memory, "open", unreadable, raising=False)
    fallback = memory.available_bytes()
    assert fallback is None or fallback > 0
    monkeypatch.setattr(memory.os, "sysconf", lambda name: (_ for _ in ()).throw(ValueError(name)))
    assert memory.available_bytes() is None


def test_the_estimate_and_the_budget_read_in_decimal_units():
    assert memory.format_bytes(1e6) == "1 MB"
    assert memory.format_bytes(4.25e9) == "4.25 GB"
    assert memory.format_bytes(391e12) == "391 TB"
    assert memory.format_bytes(512) == "512 B"
