"""``mac``: nodes at fixed speeds sending to one or several access points, no relaying. Exact.

Each access point (AP) receives on its own band of ``B`` Hz, with its own noise
``sigma_a^2``: a Gaussian multiple-access channel whose capacity region is the
polymatroid ``sum_{n in S} r_na <= B log2(1 + sum_{n in S} c_na p_na)`` for every
subset ``S`` of the nodes linked to it (``c_na = eta_na / sigma_a^2``, the SNR per
watt). A node may link to any subset of the APs; its powers over its links sum to
at most its ``P_max``, which couples the APs. Data counts as delivered at any AP.

With every trajectory fixed (fixed speeds, static nodes) the problem is convex in
powers and rates. Price each node's data with a multiplier mu_n [J/bit]; the
Lagrangian separates per interval into::

    min_p  sum_{n,a} p_na - sum_a max_{r_a in C_a(p_a)} sum_n mu_n r_na
    over   p_na >= 0,  sum_a p_na <= P_max,n

and over each polymatroid ``C_a`` the weighted sum rate is largest at the corner where
the nodes are decoded in increasing order of mu (the dearest data is decoded last,
interference-free): ``sum_j w_j B log2(1 + X_aj)``, with ``X_aj`` the SNR at AP ``a``
of the j dearest nodes and ``w_j = mu_(j) - mu_(j+1) >= 0``. Each interval is then a
small smooth convex problem in the powers over a product of capped simplices (one
per node), solved for all intervals at once by a two-metric projected Newton method
(Bertsekas): the powers within a margin of a bound that the gradient pushes out take a
gradient step to it, the others a Newton step within the face that they and the
binding power caps define (a KKT system with one multiplier per capped node), along
the projection arc with backtracking; projected-gradient steps where Newton does not
descend. With one AP (or one link per node) the faces are boxes, and the Newton system,
``H_ij = c_i c_j tail_max(i,j)``, is a diagonal scaling of a matrix whose inverse is
tridiagonal: solved in O(N) per interval.

The prices maximize the dual function ``g(mu) = E(p(mu)) - mu . (delivered(mu) - D)``:
concave, its gradient the shortfall ``D - delivered`` and its Hessian
``-dt sum_k R_k dp_k/dmu`` (``R_k`` the corner rates' derivatives in the powers,
``dp_k/dmu`` from the interval's KKT system on its face), analytic. The search is a
Newton ascent on g with backtracking (a trial is screened by its dual value after a
few inner steps, an upper bound, and warm-started by the first-order powers). Two
kinds of kinks need more:

- A node whose powers are all 0 (silent: its price buys nothing yet) moves no other
  node's powers, so g is linear in its price up to where it starts to send, which is
  computed exactly and stepped to; a group whose powers all sit at bounds has no
  curvature and moves by its relative shortfall; the line search prefers steps that
  silence no group.
- Where prices tie the dual is not differentiable: the optimum lies inside a face of
  the capacity regions, the decoding order of the tied nodes time-shared. Groups of
  prices may change places along a step, but a pair that swapped in the last step and
  would swap back stops where the two meet and merges into one group with one price,
  whose total shortfall is smooth. With every group's total delivered, the split of a
  group's data among its nodes is a point of the base polytope of the polymatroid
  ``F(S)`` (the bits the subset ``S`` of the group delivers decoded after the rest of the
  group, summed over intervals and APs), whose vertices are its decoding orders.
  Wolfe's minimum-norm-point algorithm either writes the demands as a convex
  combination of a few orders (the same shares of time in every interval: rates inside
  the face, every demand met) or finds the nodes that no time-sharing serves enough
  (the most violated ``F(S) < D(S)``), which are then priced above the rest of the group.

The point found meets the KKT conditions of a convex problem (``Offload.certified``
where every interval's powers are stationary too): certified global. The decoding
order it implies is the one the paper reports (Section V-B).

The numerical core, :func:`~aerocomm_cli.methods._mac_prices.offload` (the search on the
prices), works on plain arrays (gains, links, limits); :func:`solve` feeds it a
:class:`~aerocomm_cli.model.problem.Problem`. The per-interval power problem is
:mod:`aerocomm_cli.methods._mac_intervals`, the time-sharing of tied prices
:mod:`aerocomm_cli.methods._mac_timesharing`.

Infeasible loads: :func:`aerocomm_cli.limits.check_demand` rejects them beforehand
where it can prove it (exactly with one access point); a load it lets through that no
powers deliver makes the prices grow without bound, a :class:`SolverError`.
"""

from __future__ import annotations

import time

import numpy as np

from aerocomm_cli.model import prices
from aerocomm_cli.methods._mac_prices import Offload, offload
from aerocomm_cli.methods.waterfill import horizon_price_J_per_s
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution
from aerocomm_cli.core.units import BITS_PER_MB

NAME = "mac"
_AT_BOUND_REL = 1e-9
"""A power within this share of its node's cap of 0 or of the cap sits at that bound [-]."""


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    if len(problem.nodes) < 2:
        return "it solves two or more nodes"
    if problem.relaying:
        return "it solves links to access points alone, the scenario has links between nodes (relaying)"
    free = [node.id for node in problem.nodes if not node.fixed_speed]
    if free:
        return f"it needs fixed speeds, {', '.join(free)} may vary speed"
    return None


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Least transmit energy for every node to deliver its data over the access points' bands."""
    started = time.perf_counter()
    K = problem.intervals
    nodes, aps = problem.nodes, problem.access_point_ids
    row = {node.id: i for i, node in enumerate(nodes)}
    column = {ap: a for a, ap in enumerate(aps)}
    linked = np.array([[(node.id, ap) in problem.links for ap in aps] for node in nodes], dtype=bool)
    gain = np.zeros((K, len(nodes), len(aps)))
    for (source, access_point), link_gain in zip(problem.links, midpoint_gains(problem, problem.links), strict=True):
        gain[:, row[source], column[access_point]] = link_gain
    result = offload(gain, linked, np.array([n.max_power_W for n in nodes]), np.array([n.data_bits for n in nodes]),
                     problem.horizon_s / K, problem.bandwidth_Hz, problem.noise_power_W,
                     start_price_J_per_bit=_start_prices(problem, warm_start))
    elapsed = time.perf_counter() - started
    speeds = {n.id: np.full(K + 1, n.cruise_speed_mps(problem.horizon_s)) for n in nodes}
    solution = build_solution(
        problem, method=NAME, certified_global=result.certified, time_s=np.linspace(0.0, problem.horizon_s, K + 1),
        speeds_mps=speeds,
        link_power_W={(s, r): result.power_W[:, row[s], column[r]] for s, r in problem.links},
        link_rate_bps={(s, r): result.rate_bps[:, row[s], column[r]] for s, r in problem.links},
        stats=SolverStats("newton-multipliers", "converged" if result.certified else "converged, powers not stationary",
                          result.outer_iterations, 0.0, elapsed, K, inner_iterations=result.inner_iterations),
        prices=_prices(problem, result),
    )
    # a node whose every power sits at a bound may be at a kink (a range of prices buys its data): re-solves tell
    return prices.completed(problem, solution, prices.warm_then_cold(solve, solution), two_sided=True)


def _start_prices(problem: Problem, warm_start: Solution | None) -> np.ndarray | None:
    """The data prices [J/bit] of an earlier solution of the same nodes (a neighbouring sweep point, or
    the plan a replan revises), or None."""
    if warm_start is None or tuple(node.id for node in warm_start.nodes) != tuple(n.id for n in problem.nodes):
        return None
    prices = (warm_start.prices or {}).get("data_J_per_MB") or {}
    return np.array([prices.get(node.id) or 0.0 for node in problem.nodes]) / BITS_PER_MB


def _prices(problem: Problem, result: Offload) -> dict:
    """dE/dD_n = mu_n (the Lagrangian is E - sum_n mu_n (delivered_n - D_n)), a derivative where some power
    of node n lies strictly between 0 and its cap (what it delivers then grows with its price), else
    unchecked (kind ``multiplier``); without data the price at which it starts to send, the derivative
    from above (:func:`aerocomm_cli.methods._mac_prices._sending_prices`); dE/dT by the envelope theorem
    (:func:`aerocomm_cli.methods.waterfill.horizon_price_J_per_s`)."""
    mu = result.price_J_per_bit
    horizon = horizon_price_J_per_s(problem, {node.id: float(mu[i]) for i, node in enumerate(problem.nodes)},
                                    result.power_W.transpose(1, 2, 0), result.rate_bps.transpose(1, 2, 0))
    total_W = result.power_W.sum(axis=2)  # K x N
    cap_W = np.array([node.max_power_W for node in problem.nodes])
    inside = np.any((result.power_W > _AT_BOUND_REL * cap_W[None, :, None])
                    & (total_W < (1 - _AT_BOUND_REL) * cap_W)[:, :, None], axis=(0, 2))
    data = {}
    for i, node in enumerate(problem.nodes):
        if node.data_bits > 0:
            data[node.id] = prices.DataPrice(float(mu[i]), prices.DERIVATIVE if inside[i] else prices.MULTIPLIER)
        elif np.isfinite(result.first_bit_price_J_per_bit[i]):
            data[node.id] = prices.DataPrice(float(result.first_bit_price_J_per_bit[i]), prices.RIGHT_DERIVATIVE)
    return prices.summary(problem, data, horizon, "multipliers")
