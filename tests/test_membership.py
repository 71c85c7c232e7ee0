"""The exact capacity-region check (aerocomm_cli/core/polymatroid.py) against enumerating every face,
its use in the verification, and the guards that keep 17..64 nodes from enumerating 2^n faces."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

import aerocomm_cli as ac
from aerocomm_cli import limits
from aerocomm_cli.core import polymatroid
from aerocomm_cli.verification import verify
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.methods import _transcription_faces, transcription
from aerocomm_cli.core.physics import capacity_bps
from aerocomm_cli.core.polymatroid import subset_masks
from aerocomm_cli.model.problem import build_problem
from conftest import SCENARIOS

BANDWIDTH_HZ = 1e5
SCALES = (0.9, 1.0, 1.1)
"""Inside, on and outside the region: a point of its dominant face scaled."""


def enumerated(rates: np.ndarray, snr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The largest excess over every non-empty face, and each transmitter's tightest ratio, by enumeration."""
    masks = subset_masks(len(rates))
    bounds, sums = capacity_bps(masks @ snr, BANDWIDTH_HZ), masks @ rates
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sums > 0, bounds / sums, np.inf)
    return np.max(sums - bounds, axis=0), np.array([np.min(ratio[masks[:, i]], axis=0) for i in range(len(rates))])


def dominant_face_point(snr: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A time-sharing of three random SIC vertices (each transmitter decoded seeing those after it)."""
    rates = np.zeros_like(snr)
    for weight in rng.dirichlet(np.ones(3)):
        order = rng.permutation(len(snr))  # decoded first .. last
        suffix = capacity_bps(np.cumsum(snr[order][::-1])[::-1], BANDWIDTH_HZ)  # f(order[k:])
        rates[order] += weight * (suffix - np.append(suffix[1:], 0.0))
    return rates


def random_regions(n: int, columns: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rates and SNRs (n x columns), gains spanning six decades, some transmitters silent or idle;
    and each column's scale of its dominant-face point (NaN where idle transmitters moved it)."""
    rng = np.random.default_rng(seed)
    snr = 10.0 ** rng.uniform(-3.0, 3.0, (n, columns))
    snr[rng.random((n, columns)) < 0.1] = 0.0  # no power
    scale = np.resize(np.array(SCALES), columns)
    rates = np.array([dominant_face_point(snr[:, c], rng) for c in range(columns)]).T * scale
    idle = rng.random((n, columns)) < 0.05
    rates[idle] = 0.0  # the point moves inside
    scale[idle.any(axis=0)] = np.nan  # where the point lies is not asserted below
    return rates, snr, scale


@pytest.mark.parametrize("n", range(1, 13))
def test_the_exact_check_agrees_with_enumeration(n):
    rates, snr, scale = random_regions(n, 90, seed=n)
    found = polymatroid.membership(rates, snr, BANDWIDTH_HZ)
    excess, tightest = enumerated(rates, snr)
    largest_bps = capacity_bps(np.sum(snr, axis=0), BANDWIDTH_HZ)  # f(V): the largest bound
    tolerance = 1e-9 * np.maximum(largest_bps, 1.0)
    assert np.all(np.abs(found.excess_bps - excess) <= tolerance)
    # The face returned is one with that excess.
    own = np.sum(rates * found.members, axis=0) - capacity_bps(np.sum(snr * found.members, axis=0), BANDWIDTH_HZ)
    assert np.all(np.abs(own - found.excess_bps) <= tolerance)
    assert np.all(found.members.any(axis=0))
    finite = np.isfinite(tightest)
    assert np.array_equal(np.isfinite(found.tightest), finite)
    assert np.allclose(found.tightest[finite], tightest[finite], rtol=1e-9, atol=0.0)
    # Inside, on and outside the region (silent transmitters may leave a face with no slack inside).
    assert np.all(found.excess_bps[scale == 0.9] <= tolerance[scale == 0.9])
    assert np.all(np.abs(found.excess_bps[scale == 1.0]) <= tolerance[scale == 1.0])
    assert np.all(found.excess_bps[(scale == 1.1) & (largest_bps > 0)] > 0.0)


def test_one_region_and_edge_cases():
    snr = np.array([2.0, 0.0, 5.0, 0.0])
    rates = np.array([1e4, 3e3, 0.0, 0.0])  # the second sends without power: its own face is violated
    found = polymatroid.membership(rates, snr, BANDWIDTH_HZ)
    excess, tightest = enumerated(rates[:, None], snr[:, None])
    assert found.excess_bps.shape == () and found.members.shape == (4,)
    assert found.excess_bps == pytest.approx(excess[0], rel=1e-12)
    assert found.excess_bps >= 3e3 and found.members[1]
    assert np.array_equal(found.tightest, tightest[:, 0])
    assert found.tightest[1] == 0.0
    with pytest.raises(ValueError, match="one shape"):
        polymatroid.membership(rates, snr[:3], BANDWIDTH_HZ)


def test_64_transmitters_without_enumerating():
    rng = np.random.default_rng(64)
    snr = 10.0 ** rng.uniform(-3.0, 3.0, (64, 5))
    rates = np.array([dominant_face_point(snr[:, c], rng) for c in range(5)]).T
    found = polymatroid.membership(rates, snr, BANDWIDTH_HZ)
    assert np.all(np.abs(found.excess_bps) <= 1e-9 * capacity_bps(snr.sum(axis=0), BANDWIDTH_HZ))
    found = polymatroid.membership(1.01 * rates, snr, BANDWIDTH_HZ)
    assert np.all(found.excess_bps > 0) and np.all(found.members.all(axis=0))  # the full set, most violated


# --------------------------------------------------------------------------- in the verification


def mac_network(count: int, intervals: int, method: str) -> dict:
    """``count`` nodes at fixed speeds on parallel tracks, all sending to the one access point."""
    raw = yaml.safe_load((SCENARIOS / "paper_two_node_mac.yaml").read_text(encoding="utf-8"))
    raw["nodes"] = [{"id": f"U{i + 1}", "lateral": f"{300 * i} m", "data": f"{0.2 * (i + 1):.1f} MB"}
                    for i in range(count)]
    raw["solver"] = {"method": method, "intervals": intervals, "tolerance": 0.05}
    return raw


@pytest.fixture(scope="module")
def fourteen_at_one_ap():
    # mac's price search does not converge on this network; the transcription solves it (lazy
    # faces) in about a second at 20 intervals.
    return ac.solve(ac.load(mac_network(14, 20, "transcription")))


def test_verify_checks_14_transmitters_exactly_as_enumeration_does(fourteen_at_one_ap, monkeypatch):
    solution = fourteen_at_one_ap
    assert solution.status == "optimal", solution.failures
    # Spoil one interval: U3 claims 5% more than it sends there at most, so a capacity region is violated.
    busiest = np.argmax(solution.link("U3", "AP").rate_bps)
    spoiled = replace(solution, links=tuple(
        replace(link, rate_bps=link.rate_bps * np.where(np.arange(20) == busiest, 1.05, 1.0)) if link.source == "U3"
        else link for link in solution.links))
    results = {}
    for name, limit in (("enumerated", 14), ("exact", verify.ENUMERATED_TRANSMITTERS)):
        with monkeypatch.context() as patch:
            patch.setattr(verify, "ENUMERATED_TRANSMITTERS", limit)
            if name == "exact":  # the new path never enumerates the 14 transmitters' faces
                def refuse(count, _masks=subset_masks):
                    assert count <= limit, f"{count} transmitters enumerated"
                    return _masks(count)
                patch.setattr(verify, "subset_masks", refuse)
            results[name] = (solution.verify(), spoiled.verify())
    for enumerated_check, exact_check in zip(results["enumerated"], results["exact"], strict=True):
        assert exact_check.metrics.keys() == enumerated_check.metrics.keys()
        for key, value in enumerated_check.metrics.items():
            assert exact_check.metrics[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
        assert exact_check.failures == enumerated_check.failures
    passed, failed = results["exact"]
    assert passed.passed
    assert any(failure.startswith("capacity region violated: rate ") and "U3" in failure and "-> AP at t = "
               in failure for failure in failed.failures), failed.failures


# --------------------------------------------------------------------------- no 2^n faces for 17..64 nodes


@pytest.fixture
def no_enumeration_above_16(monkeypatch):
    """Any enumeration of more than 16 items' subsets fails the test."""
    def refuse(count, _masks=subset_masks):
        assert count <= 16, f"the subsets of {count} items enumerated"
        return _masks(count)
    for module in (limits, _transcription_faces, verify):
        monkeypatch.setattr(module, "subset_masks", refuse)


def test_20_fixed_speed_nodes_check_only_each_node_alone(no_enumeration_above_16):
    problem = build_problem(ac.load(mac_network(20, 50, "auto")))
    limits.check_demand(problem)  # feasible: each node alone fits
    assert limits.fixed_speed_load_scale(problem) is None  # only the joint limit could tell


def test_the_transcription_refuses_20_transmitters_at_a_receiver(no_enumeration_above_16):
    problem = build_problem(ac.load(mac_network(20, 50, "auto")))
    reason = transcription.unsuitable(problem)
    assert reason is not None and "2^20 - 1 for the 20 transmitters at AP" in reason and "use mac" in reason
    with pytest.raises(ScenarioError, match=r"^nodes: transcription cannot solve this scenario: .*2\^20 - 1"):
        transcription.fixed_speed_load_scale(problem)  # the network capacity's path, without choose()
    assert transcription.unsuitable(build_problem(ac.load(mac_network(16, 50, "auto")))) is None
