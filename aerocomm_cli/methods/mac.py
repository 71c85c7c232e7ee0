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

The numerical core, :func:`offload`, works on plain arrays (gains, links, limits);
:func:`solve` feeds it a :class:`~aerocomm_cli.model.problem.Problem`.

Infeasible loads: :func:`aerocomm_cli.limits.check_demand` rejects them beforehand
where it can prove it (exactly with one access point); a load it lets through that no
powers deliver makes the prices grow without bound, a :class:`SolverError`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from aerocomm_cli.model import prices
from aerocomm_cli.errors import SolverError
from aerocomm_cli.core.waterfill import full_power_levels_W
from aerocomm_cli.methods.waterfill import horizon_price_J_per_s
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution
from aerocomm_cli.core.units import BITS_PER_MB

NAME = "mac"
_TOLERANCE = 1e-9
"""Largest shortfall (or excess) [-] of the data a group of prices delivers, relative to its demand, where the
search stops (and of a node's, within 10 times this, where the result is certified)."""
_MAX_OUTER = 100
_MAX_INNER = 100
_SCREENING_STEPS = 3
"""Projected Newton steps on a trial point's powers before its dual value, an upper bound until they
converge, is first compared with the line search's target (a trial above it is solved to the end)."""
_STATIONARY = 1e-10
"""An interval's powers are optimal when its projected gradient [-] (each node's step scaled by
its P_max, so unit-free) is below this; relative to 1 + its largest gradient where a node has
several links (the projection onto that node's simplex rounds in proportion)."""
_REGULARIZATION = 1e-9
"""Added to the Newton systems' diagonals [-], relative to their largest entry. The Hessian nearly
vanishes along the powers of tied nodes whose channels (nearly) agree, where rounding would
otherwise move the powers of one against the other by orders of magnitude more than it is."""
_MAX_BISECTIONS = 200
_MAX_BACKTRACKS = 40
_FLAT = 1e-9
"""A group of prices whose delivered data moves by less than this [-] (relative) per relative change
of its price has no curvature for Newton (every power at a bound)."""
_ABOVE_SENDING = 1e-9
"""A silent group's price is raised this far [-] above the price at which it starts to send (and is
raised where it is further below)."""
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
    linked = np.array([[(node.id, ap) in problem.links for ap in aps] for node in nodes], dtype=bool)
    gain = np.zeros((K, len(nodes), len(aps)))
    for i, node in enumerate(nodes):
        midpoints_m = node.cell_midpoints_m(K)
        for a in np.flatnonzero(linked[i]):
            gain[:, i, a] = np.broadcast_to(problem.link_gain(node.id, aps[a], midpoints_m), (K,))
    result = offload(gain, linked, np.array([n.max_power_W for n in nodes]), np.array([n.data_bits for n in nodes]),
                     problem.horizon_s / K, problem.bandwidth_Hz, problem.noise_power_W,
                     start_price_J_per_bit=_start_prices(problem, warm_start))
    elapsed = time.perf_counter() - started
    row = {node.id: i for i, node in enumerate(nodes)}
    column = {ap: a for a, ap in enumerate(aps)}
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
    from above (:func:`_sending_prices`); dE/dT by the envelope theorem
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


@dataclass(frozen=True)
class Offload:
    """What :func:`offload` found.

    Attributes
    ----------
    power_W, rate_bps : np.ndarray
        K x N x A: power [W] and rate [bit/s] of node n to access point a in interval k
        (0 where they are not linked).
    price_J_per_bit : np.ndarray
        The price of each node's data, mu_n [J/bit] (0 for a node without data); nodes whose
        decoding order is time-shared have equal prices.
    outer_iterations, inner_iterations : int
        Steps on the prices (Newton steps, and raises of silent prices to where they send);
        projected Newton steps on the intervals' powers, summed.
    duration_s : float
        Length of every interval [s].
    first_bit_price_J_per_bit : np.ndarray
        Per node without data, the price at which it would start to send [J/bit]: its data's derivative
        from above (NaN for a node with data, or without a link).
    certified : bool
        True when the KKT conditions hold: every demand met, the rates on the face of every
        region the prices select, and every interval's powers stationary (to ``_STATIONARY``).
    """

    power_W: np.ndarray
    rate_bps: np.ndarray
    price_J_per_bit: np.ndarray
    outer_iterations: int
    inner_iterations: int
    duration_s: float
    first_bit_price_J_per_bit: np.ndarray
    certified: bool

    @property
    def energy_J(self) -> float:
        """Total transmit energy [J]."""
        return float(np.sum(self.power_W)) * self.duration_s


@dataclass(frozen=True)
class _Point:
    """The intervals' optimal powers at one set of prices, and what they deliver.

    ``order`` lists the nodes dearest first (decoded last), ties in the order given; ``power``
    and ``rate`` are K x A x N (the rates at the corner of that order); ``bits`` is each node's
    data delivered [bit]; ``dual_J`` the dual function ``E - mu . (bits - D)`` [J].
    """

    mu: np.ndarray
    order: np.ndarray
    power: np.ndarray
    rate: np.ndarray
    bits: np.ndarray
    dual_J: float
    stationary: bool


def offload(gain: np.ndarray, linked: np.ndarray, max_power_W: np.ndarray, demand_bits: np.ndarray,
            duration_s: float, bandwidth_Hz: float, noise_power_W: float | np.ndarray,
            start_price_J_per_bit: np.ndarray | None = None) -> Offload:
    """The least-energy powers and rates that deliver every node's data to the access points.

    Parameters
    ----------
    gain
        Channel gain ``eta`` of node n to access point a in interval k [-], K x N x A.
    linked
        N x A, True where node n may send to access point a (entries of ``gain`` elsewhere
        are ignored).
    max_power_W
        Each node's power limit, summed over its links [W] (N values).
    demand_bits
        Each node's data ``D_n`` [bit] (N values, 0 for a node without data).
    duration_s
        Length of every interval [s].
    bandwidth_Hz
        ``B`` of every access point's band [Hz].
    noise_power_W
        ``sigma^2`` [W], one for all access points or one each (A values).
    start_price_J_per_bit
        Prices to start the search from (an earlier, neighbouring solution's), N values; by
        default each node's own water level as if alone.

    Raises
    ------
    SolverError
        If the price search does not converge (the prices grow without bound: no powers
        deliver the loads), or a node with data has no link.
    """
    gain = np.asarray(gain, dtype=float)
    K, N, A = gain.shape
    linked = np.broadcast_to(np.asarray(linked, dtype=bool), (N, A))
    noise = np.broadcast_to(np.asarray(noise_power_W, dtype=float), (A,))
    snr_per_W = np.where(linked, gain / noise, 0.0).transpose(0, 2, 1).copy()  # K x A x N
    mask = linked.T.copy()  # A x N
    max_power = np.asarray(max_power_W, dtype=float)
    demand = np.asarray(demand_bits, dtype=float)
    scalar_beta = bandwidth_Hz / math.log(2)
    beta = np.full(A, scalar_beta)
    sending = demand > 0
    if np.any(sending & ~mask.any(0)):
        raise SolverError(f"{NAME}: a node with data has no link to an access point")
    dt = float(duration_s)
    priced = int(sending.sum())  # the priced nodes lead the order; the others (price 0) follow
    signature = np.concatenate((snr_per_W.reshape(K * A, N), max_power[None, :])).T
    _, likeness = np.unique(signature, axis=0, return_inverse=True)
    twins = [alike for alike in (np.flatnonzero(sending & (likeness.ravel() == t)) for t in range(N))
             if len(alike) > 1]  # nodes with the same gains, links and power limit

    def indicator_of(members: list[np.ndarray]) -> np.ndarray:
        """N x groups, 1 where a node belongs to a group: group prices times it are node prices."""
        indicator = np.zeros((N, len(members)))
        for g, m in enumerate(members):
            indicator[m, g] = 1.0
        return indicator

    def evaluate(mu: np.ndarray, order: np.ndarray, start: np.ndarray, most_steps: int = _MAX_INNER
                 ) -> tuple[_Point, int]:
        power, steps, stationary = _interval_powers(mu, order, snr_per_W, mask, max_power, beta, start,
                                                    most_steps)
        power = _shared_between_twins(power, mu, twins, demand, max_power)
        rate = _corner_rates(order, power, snr_per_W, beta)
        bits = rate.sum(axis=(0, 1)) * dt
        dual_J = float(np.sum(power)) * dt - float(mu @ (bits - demand))
        return _Point(mu, order, power, rate, bits, dual_J, stationary), steps

    # Start: each node's own water level, as if alone on its bands.
    mu = np.zeros(N)
    power = np.zeros((K, A, N))
    for i in np.flatnonzero(sending):
        rows = np.flatnonzero(mask[:, i])
        alone, level_W = _alone(1.0 / snr_per_W[:, rows, i].T, max_power[i], demand[i], scalar_beta, dt)
        power[:, rows, i] = alone.T
        mu[i] = level_W / scalar_beta
    if start_price_J_per_bit is not None and np.all(np.asarray(start_price_J_per_bit)[sending] > 0):
        mu = np.where(sending, np.asarray(start_price_J_per_bit, dtype=float), 0.0)
    group = np.where(sending, np.unique(mu, return_inverse=True)[1], -1)  # equal prices start as one group
    point, inner = evaluate(mu, _order(mu), power)
    ceiling = mu.max() * 1e9 if priced else 1.0  # beyond this price no power is left to buy data
    outer = 0
    unsplit = 0  # the number of groups before a split, 0 when there was none
    swapped: set[frozenset] = set()  # the pairs of groups (their labels) that changed places in the last step
    while True:
        members = _groups(point.order[:priced], group)
        need = np.array([demand[m].sum() for m in members])
        got = np.array([point.bits[m].sum() for m in members])
        if np.all(np.abs(need - got) <= _TOLERANCE * need):
            sharing = [_time_sharing(m, point, snr_per_W, beta, dt, demand) for m in members]
            if all(share.met for share in sharing):
                break
            # Where no time-sharing meets a group's demands, the nodes it serves too little are priced
            # above the others (the most violated face, from the nearest split's shortfalls).
            blocks = [[m] if share.met else [m[share.short < 0], m[share.short >= 0]]
                      for m, share in zip(members, sharing, strict=True)]
            order = np.concatenate([*(m for b in blocks for m in b), point.order[priced:]])
            swapped = set()
            for upper, lower in (b for b in blocks if len(b) == 2):
                group[lower] = group.max() + 1
                swapped.add(frozenset((int(group[upper[0]]), int(group[lower[0]]))))
            rate = _corner_rates(order, point.power, snr_per_W, beta)
            point = _Point(point.mu, order, point.power, rate, rate.sum(axis=(0, 1)) * dt, point.dual_J,
                           point.stationary)
            unsplit = len(members)
            members = _groups(order[:priced], group)
            need = np.array([demand[m].sum() for m in members])
            got = np.array([point.bits[m].sum() for m in members])
        if outer == _MAX_OUTER:
            raise SolverError(f"{NAME}: no prices of data met every demand in {_MAX_OUTER} steps "
                              f"(largest shortfall {np.max(np.abs(need - got) / need):.2e})")
        if np.any(point.mu > ceiling):
            raise SolverError(f"{NAME}: the prices of data grow without bound")
        outer += 1
        price = np.array([point.mu[m[0]] for m in members])
        silent = np.array([not np.any(point.power[:, :, m]) for m in members])
        sending_price = np.where(silent, 0.0, price)
        if silent.any():
            sending_price[silent] = _sending_prices(members, silent, price, point, snr_per_W, beta)
        if np.any(sending_price > price * (1 + _ABOVE_SENDING)):
            # No power buys their data yet: raise each such price to where its node starts to send. None
            # of them sends before, so none moves another's powers: the dual grows by sum D (rise).
            mu = indicator_of(members) @ np.maximum(price, sending_price * (1 + _ABOVE_SENDING))
            point, steps = evaluate(mu, _order(mu, point.order), point.power)
            inner += steps
            swapped = set()
            continue
        jacobian, power_per_price = _price_jacobian(point, snr_per_W, mask, max_power, beta, dt)
        indicator = indicator_of(members)
        direction = _newton_direction(indicator.T @ jacobian @ indicator, need - got, need, price)
        while True:  # a split that Newton would undo at once is merged back
            undone = np.flatnonzero((price[:-1] == price[1:]) & (direction[:-1] < direction[1:]))
            if not len(undone):
                break
            g = undone[0]
            group[members[g + 1]] = group[members[g][0]]
            members[g] = np.concatenate((members[g], members.pop(g + 1)))
            indicator[:, g] += indicator[:, g + 1]
            indicator = np.delete(indicator, g + 1, axis=1)
            price, need, got = (np.delete(x, g + 1) for x in (price, need, got))
            direction = _newton_direction(indicator.T @ jacobian @ indicator, need - got, need, price)
        if len(members) == unsplit:
            raise SolverError(f"{NAME}: the prices of a group of tied nodes neither time-share nor split")
        unsplit = 0
        # Groups may change places along the step (the dual is concave along it, so backtracking on it
        # holds across the kinks), but a pair that swapped in the last step and would swap back stops
        # where the two meet, and merges: their optimum ties, on the kink between them.
        label = [int(group[m[0]]) for m in members]
        meetings = {(i, j): (price[i] - price[j]) / (direction[j] - direction[i])
                    for i in range(len(members)) for j in range(i + 1, len(members))
                    if direction[j] > direction[i] and frozenset((label[i], label[j])) in swapped}
        step = min(1.0, min(meetings.values(), default=np.inf))
        slope_J = float((need - got) @ direction)
        slack_J = 1e-13 * (float(np.sum(point.power)) * dt + float(point.mu @ demand))
        ascent = None  # the longest step that raises the dual enough but silences a group: (point, merging, step)
        for _ in range(_MAX_BACKTRACKS):
            trial_price = price + step * direction
            merging = sorted(pair for pair, meeting in meetings.items() if meeting <= step * (1 + 1e-12))
            for i, j in merging:  # prices that meet become one
                trial_price[j] = trial_price[i]
            mu = indicator @ trial_price
            predicted = point.power + power_per_price @ (mu - point.mu)  # first order: a warm start
            trial, steps = evaluate(mu, _order(mu, point.order), predicted, _SCREENING_STEPS)
            inner += steps
            armijo_J = point.dual_J + 1e-4 * step * slope_J - slack_J
            if not trial.stationary and trial.dual_J >= armijo_J:  # any powers bound the dual from above
                trial, steps = evaluate(mu, trial.order, trial.power)
                inner += steps
            raises = trial.dual_J >= armijo_J
            if raises and all(np.any(trial.power[:, :, m]) for m in members):
                break  # (no group is silent here: Newton's model is not left behind)
            if raises and ascent is None:
                ascent = (trial, merging, step)
            if ascent is not None and (not raises or step < ascent[2] / 2**8):
                trial, merging = ascent[:2]  # the shorter steps silence a group too, or descend
                break
            step /= 2
        else:
            if ascent is None:
                raise SolverError(f"{NAME}: no step on the prices of data raises the dual function "
                                  f"(largest shortfall {np.max(np.abs(need - got) / need):.2e})")
            trial, merging = ascent[:2]
        for i, j in merging:
            group[members[j]] = group[members[i][0]]
        position = np.empty(N, dtype=int)
        position[trial.order] = np.arange(N)
        rank = position[[m[0] for m in members]]
        swapped = {frozenset((label[i], label[j])) for i in range(len(members)) for j in range(i + 1, len(members))
                   if rank[i] > rank[j] and (i, j) not in merging}
        point = trial
    rate = point.rate.copy()
    for m, share in zip(members, sharing, strict=True):
        if len(m) > 1:  # the group's decoding orders, time-shared by Wolfe's weights in every interval
            corner = _group_rates(m, point, snr_per_W, beta)
            rate[:, :, m] = sum(weight * corner(order) for weight, order in zip(share.weights, share.orders,
                                                                                strict=True))
    bits = rate.sum(axis=(0, 1)) * dt
    met = bool(np.all(np.abs(bits - demand)[sending] <= 10 * _TOLERANCE * demand[sending]))
    first_bit = np.full(N, np.nan)
    quiet = np.flatnonzero(~sending & mask.any(0))  # without data, with a link: priced where they would start to send
    if len(quiet):
        groups = [*members, *(np.array([i]) for i in quiet)]
        silent = np.arange(len(groups)) >= len(members)
        group_price = np.array([point.mu[m[0]] for m in members] + [0.0] * len(quiet))
        first_bit[quiet] = _sending_prices(groups, silent, group_price, point, snr_per_W, beta)
    return Offload(point.power.transpose(0, 2, 1), rate.transpose(0, 2, 1), point.mu, outer, inner, dt,
                   first_bit, certified=met and point.stationary)


def _shared_between_twins(power: np.ndarray, mu: np.ndarray, twins: list[np.ndarray], demand: np.ndarray,
                          max_power: np.ndarray) -> np.ndarray:
    """The powers (K x A x N) with each set of tied twins' powers shared in proportion to their data.

    Twins (the same gains, links and power limit: mirror-image tracks) with the same price enter
    every interval's problem through the sum of their powers alone; how they split it is left to
    rounding, and the split decides which time-sharing of their decoding orders can meet their
    demands. In proportion to the demands, it can wherever any split can (to first order in the
    SNR); where a share would exceed the power limit, the split is kept.
    """
    power = power.copy()
    for alike in twins:
        for price in np.unique(mu[alike]):
            tied = alike[mu[alike] == price]
            if len(tied) < 2:
                continue
            share = demand[tied] / demand[tied].sum()
            shared = power[:, :, tied].sum(axis=2, keepdims=True) * share
            fits = np.all(shared.sum(axis=1) <= max_power[tied] * (1 + 1e-12), axis=1)  # per interval
            power[np.ix_(fits, np.arange(power.shape[1]), tied)] = shared[fits]
    return power


def _sending_prices(members: list[np.ndarray], silent: np.ndarray, price: np.ndarray, point: _Point,
                    snr_per_W: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """The price [J/bit] at which each silent group (no power in any interval) starts to send.

    A silent node's price moves no other node's powers (it adds no interference, and the weights
    it shifts multiply equal terms), so up to that price the dual function grows linearly with it.
    Node n, silent, sends in interval k at AP a once ``c_nka beta_a T(m) > 1``, with
    ``T(m) = integral_0^m dl / (1 + X(l))`` and ``X(l)`` the SNR of the nodes priced above ``l``:
    piecewise linear in ``m``, inverted here segment by segment between the other groups' prices.
    """
    level = np.append(price[~silent], 0.0)  # the other groups' prices, descending, then 0
    K, A, _ = snr_per_W.shape
    received = [np.sum(snr_per_W[:, :, m] * point.power[:, :, m], axis=2)
                for m, quiet in zip(members, silent, strict=True) if not quiet]
    slope = 1 / (1 + np.cumsum(np.stack(received, axis=2), axis=2)) if received else np.ones((K, A, 0))
    # T at each level (K x A x levels): T(level_j) = T(level_j+1) + (level_j - level_j+1) slope_j
    reach = np.concatenate((np.cumsum(((level[:-1] - level[1:]) * slope)[..., ::-1], axis=2)[..., ::-1],
                            np.zeros((K, A, 1))), axis=2)
    slope = np.concatenate((slope, np.ones((K, A, 1))), axis=2)  # (a last segment that no target uses)
    rising = []
    for m in (m for m, quiet in zip(members, silent, strict=True) if quiet):
        with np.errstate(divide="ignore"):
            target = 1 / (snr_per_W[:, :, m] * beta[None, :, None])  # K x A x members: the T that makes it send
        beyond = level[0] + target - reach[:, :, :1]  # above every other price, T grows at slope 1
        if not received:  # no group sends (start prices below every demand): nothing to lie within
            rising.append(float(np.min(beyond)))
            continue
        segment = np.sum(reach[:, :, :, None] > target[:, :, None, :], axis=2) - 1  # level_j+1 <= price < level_j
        j = np.maximum(segment, 0)
        reached, rate = np.take_along_axis(reach, j + 1, axis=2), np.take_along_axis(slope, j, axis=2)
        within = level[j + 1] + (target - reached) / rate
        rising.append(float(np.min(np.where(segment < 0, beyond, within))))
    return np.array(rising)


def _newton_direction(reduced: np.ndarray, shortfall_bits: np.ndarray, need_bits: np.ndarray,
                      price: np.ndarray) -> np.ndarray:
    """The Newton step on the groups' prices [J/bit], in relative steps ``delta`` (price times 1 + delta):
    ``H delta = gradient`` with ``H = diag(price) reduced diag(price)`` [J], the dual function's
    Hessian in the logarithms of the prices (positive semidefinite), and ``gradient = price * shortfall``.

    A group whose powers all sit at a bound (0 or the cap) in every interval delivers the same
    for a while whatever its price: the dual function is linear in its price, with no curvature
    for Newton. Its price moves by its relative shortfall instead (at most -50 % or +100 %),
    which the line search then shortens where the bound comes off. Where rounding leaves the
    Newton step no ascent (nearly flat groups), Levenberg-Marquardt damping by
    ``lambda price * demand`` [J], lambda growing from 1e-12, makes it one.
    """
    hessian = reduced * price[:, None] * price[None, :]
    hessian = (hessian + hessian.T) / 2
    gradient_J = shortfall_bits * price
    scale_J = price * need_bits
    flat = np.diag(hessian) <= _FLAT * scale_J
    step = np.where(flat, np.clip(shortfall_bits / need_bits, -0.5, 1.0), 0.0)
    curved = np.flatnonzero(~flat)
    if len(curved):
        system, right = hessian[np.ix_(curved, curved)], gradient_J[curved]
        for damping in (0.0, 1e-12, 1e-9, 1e-6, 1e-3, 1.0):
            try:
                step[curved] = np.linalg.solve(system + damping * np.diag(scale_J[curved]), right)
            except np.linalg.LinAlgError:
                continue
            if right @ step[curved] > 0:
                break
    # No price moves by more than a factor 10 at once: just above the price where a node starts to send,
    # what it delivers grows faster than linearly and Newton overshoots by orders of magnitude. Each
    # such component is cut alone, where that keeps an ascent; else the whole step.
    clipped = np.clip(step, -0.9, 9.0)
    if gradient_J @ clipped <= 0:
        clipped = step / max(1.0, float(np.max(np.maximum(step / 9.0, -step / 0.9))))
    return clipped * price


def _groups(order: np.ndarray, group: np.ndarray) -> list[np.ndarray]:
    """The nodes of ``order`` (dearest first) in runs of one group each."""
    labels = group[order]
    return np.split(order, np.flatnonzero(labels[1:] != labels[:-1]) + 1) if len(order) else []


def _alone(noise_over_gain_W: np.ndarray, max_power_W: float, data_bits: float, beta: float,
           duration_s: float) -> tuple[np.ndarray, float]:
    """Water-filling of one node alone on its bands (A_n x K): powers and water level [W] that deliver
    ``data_bits``, or full power and the level that gives it."""
    full_W = full_power_levels_W(noise_over_gain_W, max_power_W)

    def powers(level_W: float) -> np.ndarray:  # core.waterfill.band_powers_W, its full-power levels computed once
        return np.maximum(np.minimum(level_W, full_W) - noise_over_gain_W, 0.0)

    def bits_of(level_W: float) -> float:
        return duration_s * beta * float(np.sum(np.log1p(powers(level_W) / noise_over_gain_W)))

    high_W = float(np.max(full_W))
    if bits_of(np.inf) <= data_bits:
        return powers(np.inf), high_W
    low_W = 0.0
    for _ in range(_MAX_BISECTIONS):
        level_W = 0.5 * (low_W + high_W)
        if bits_of(level_W) < data_bits:
            low_W = level_W
        else:
            high_W = level_W
        if high_W - low_W <= 1e-12 * high_W:
            break
    return powers(high_W), high_W


def _order(mu: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Node indices, dearest data first (decoded last); equal prices in their ``previous`` order."""
    if previous is None:
        return np.argsort(-mu, kind="stable")
    return previous[np.argsort(-mu[previous], kind="stable")]


def _corner_rates(order: np.ndarray, power: np.ndarray, snr_per_W: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Rates at the corner of each AP's capacity region where ``order`` is decoded last to first [bit/s],
    K x A x N."""
    cumulative = np.cumsum(snr_per_W[:, :, order] * power[:, :, order], axis=2)
    corner = beta[:, None] * np.diff(np.log1p(cumulative), axis=2, prepend=0.0)
    rate = np.empty_like(power)
    rate[:, :, order] = corner
    return rate


def _group_rates(members: np.ndarray, point: _Point, snr_per_W: np.ndarray, beta: np.ndarray):
    """The rates of a group of tied nodes at each of its corners: a function of an order of the members
    (decoded last to first) that gives their rates [bit/s], K x A x len(members), in ``members``'
    order. The nodes priced above the group interfere with it, those below do not."""
    first = int(np.flatnonzero(point.order == members[0])[0])
    above = point.order[:first]
    interference = np.sum(snr_per_W[:, :, above] * point.power[:, :, above], axis=2)  # K x A
    received = snr_per_W[:, :, members] * point.power[:, :, members]
    column = {node: j for j, node in enumerate(members)}

    def rates(decoded_last_first: np.ndarray) -> np.ndarray:
        columns = np.array([column[node] for node in decoded_last_first])
        cumulative = interference[..., None] + np.cumsum(received[..., columns], axis=2)
        corner = beta[None, :, None] * np.diff(np.log1p(cumulative), axis=2,
                                               prepend=np.log1p(interference)[..., None])
        out = np.empty_like(corner)
        out[..., columns] = corner
        return out

    return rates


class _Sharing(NamedTuple):
    """How a group of tied nodes shares its decoding orders (:func:`_time_sharing`).

    Attributes
    ----------
    met : bool
        True when the shares meet every member's demand (to ``_TOLERANCE``).
    weights : np.ndarray
        The share of time of each order in every interval [-] (sum 1).
    orders : list of np.ndarray
        Those orders (the members, decoded last to first).
    short : np.ndarray
        What the shares deliver minus the demands, in shares of each demand [-] (negative: a node
        no time-sharing serves enough).
    """

    met: bool
    weights: np.ndarray
    orders: list
    short: np.ndarray


def _time_sharing(members: np.ndarray, point: _Point, snr_per_W: np.ndarray, beta: np.ndarray, dt: float,
                  demand: np.ndarray) -> _Sharing:
    """Wolfe's minimum-norm-point algorithm: the time-sharing of a tied group's decoding orders nearest
    its demands.

    What the group delivers over all its decoding orders is the base polytope of a polymatroid (the
    sum over intervals and APs of each region's), whose vertices are the orders (the greedy
    algorithm: sorting by a weight gives the vertex that maximizes it). Measured in shares of each
    node's demand [-], the point nearest the demands (scaled to what the group delivers in total)
    is found as a convex combination of a few vertices. A single group (one member) is its own
    vertex.
    """
    rates = _group_rates(members, point, snr_per_W, beta)
    need = demand[members]
    target = float(point.bits[members].sum()) / float(need.sum())  # every member's share, the group's total met

    def vertex(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        order = members[np.argsort(-weights / need, kind="stable")]
        return rates(order).sum(axis=(0, 1)) * dt / need, order

    order = point.order[np.isin(point.order, members)]
    x = point.bits[members] / need  # the vertex of the order the point has
    points, orders, weights = [x], [order], np.ones(1)
    tolerance = 0.1 * _TOLERANCE * target
    for _ in range(20 * len(members) + 50):
        if np.max(np.abs(x - target)) <= tolerance:
            break
        q, order = vertex(target - x)
        if (target - x) @ (q - x) <= 0.25 * tolerance**2:
            break  # x is the nearest point: the demands lie outside
        points.append(q)
        orders.append(order)
        weights = np.append(weights, 0.0)
        while True:  # the nearest point of the hull of ``points``: of their affine hull, or towards it
            differences = np.reshape(points[1:], (-1, len(members))) - points[0]
            coefficients = np.linalg.lstsq(differences.T, target - points[0], rcond=None)[0]
            affine = np.concatenate(([1 - coefficients.sum()], coefficients))
            if np.all(affine > 0):
                weights = affine
                break
            falling = (affine <= 0) & (weights > affine)
            theta = float(np.min(weights[falling] / (weights[falling] - affine[falling]))) if falling.any() else 0.0
            weights = (1 - theta) * weights + theta * affine
            keep = weights > 1e-15
            keep[np.flatnonzero(falling)[np.argmin(weights[falling])] if falling.any() else -1] = False
            points = [p for p, k in zip(points, keep, strict=True) if k]
            orders = [o for o, k in zip(orders, keep, strict=True) if k]
            weights = weights[keep] / weights[keep].sum()
        nearer = weights @ np.array(points)
        if np.linalg.norm(nearer - target) >= np.linalg.norm(x - target):
            break  # no nearer point in floating point
        x = nearer
    return _Sharing(bool(np.max(np.abs(x - target)) <= tolerance), weights, orders, x - target)


def _project(y: np.ndarray, cap: np.ndarray, mask: np.ndarray, coupled: bool) -> np.ndarray:
    """Euclidean projection of powers (K x A x N) onto ``{p >= 0 on links, 0 off them, sum_a p_an <= cap_n}``.

    Without ``coupled`` (no node with two links) that is clipping to ``[0, cap]``.
    """
    if not coupled:
        clipped = np.clip(y, 0.0, cap)
        return clipped if mask.all() else np.where(mask, clipped, 0.0)
    y = np.where(mask, np.maximum(y, 0.0), 0.0)
    over = y.sum(axis=1) > cap  # K x N
    if not over.any():
        return y
    ranked = -np.sort(-y, axis=1)
    levels = (np.cumsum(ranked, axis=1) - cap) / np.arange(1, y.shape[1] + 1)[:, None]
    last = np.maximum(np.sum(ranked > levels, axis=1) - 1, 0)
    level = np.take_along_axis(levels, last[:, None, :], axis=1)
    return np.where(over[:, None, :], np.maximum(y - level, 0.0), y)


def _per_interval(x: np.ndarray) -> np.ndarray:
    """K x A x N as K x (A N), for reductions per interval."""
    return x.reshape(len(x), -1)


def _objective(x: np.ndarray, c: np.ndarray, bw: np.ndarray) -> np.ndarray:
    """Per interval: ``sum p - sum_a sum_j w_j beta_a ln(1 + X_aj)`` (x, c in price order)."""
    return _per_interval(x).sum(axis=1) - _per_interval(np.log1p(np.cumsum(c * x, axis=2))) @ bw.ravel()


def _backtrack(p, step, g, c, bw, base, slack, cap, links, coupled, tries) -> tuple[np.ndarray, np.ndarray]:
    """Armijo backtracking along the projection arc ``P(p + t step)``, t = 1, 1/2, ...: per interval the
    first point that decreases the objective enough (``p`` where none does), and the intervals where
    none did."""
    chosen = p.copy()
    rows = np.arange(len(p))
    t = 1.0
    for _ in range(tries):
        trial = _project(p[rows] + t * step[rows], cap, links, coupled)
        decrease = np.minimum(_per_interval(g[rows] * (trial - p[rows])).sum(axis=1), 0.0)
        accept = _objective(trial, c[rows], bw) <= base[rows] + 1e-4 * decrease + slack[rows]
        chosen[rows[accept]] = trial[accept]
        rows = rows[~accept]
        if not len(rows):
            break
        t /= 2
    return chosen, rows


def _sorted(mu: np.ndarray, order: np.ndarray, snr_per_W, mask, max_power, beta):
    """The intervals' problem in ``order`` (dearest first): SNR per watt, links, caps, and the
    weights ``beta_a w_j`` [W s/bit * bit/s] of ``ln(1 + X_aj)``."""
    weight = mu[order] - np.append(mu[order][1:], 0.0)
    return snr_per_W[:, :, order], mask[:, order], max_power[order], beta[:, None] * weight


def _gradient(c: np.ndarray, p: np.ndarray, bw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cumulative SNRs ``X`` and the objective's gradient in the powers (in price order), K x A x N."""
    cumulative = np.cumsum(c * p, axis=2)
    return cumulative, 1 - c * np.cumsum((bw / (1 + cumulative))[..., ::-1], axis=2)[..., ::-1]


def _face(p, g, links, cap, coupled, margin_W=0.0) -> tuple[np.ndarray, np.ndarray]:
    """The working set: the powers held at a bound (``fixed``, K x A x N: within ``margin_W`` [W] of 0,
    or of the cap without several links, with the gradient pushing out) and the nodes whose cap binds
    with a positive multiplier estimate (``capped``, K x N, only where a node has several links)."""
    if not coupled:
        return (~links | ((p <= margin_W) & (g > 0)) | ((p >= cap - margin_W) & (g < 0)),
                np.zeros((len(p), p.shape[2]), dtype=bool))
    positive = p > 0
    used = positive.sum(axis=1)
    price = -np.sum(np.where(positive, g, 0.0), axis=1) / np.maximum(used, 1)  # of the cap, estimated
    capped = (p.sum(axis=1) >= cap * (1 - 1e-12)) & (used > 0) & (price > 0)
    fixed = ~links | ((p <= margin_W) & (g + np.where(capped, price, 0.0)[:, None, :] > 0))
    return fixed, capped & np.any(~fixed, axis=1)


def _face_solve(c, cumulative, bw, fixed, capped, coupled, right) -> np.ndarray:
    """Solve the Newton (KKT) system of each interval on its face for ``right`` (K x A x N x m):
    the Hessian of the objective on the free powers, one equality per capped node; 0 on fixed powers.

    ``H_ij = c_i c_j tail_max(i,j)`` per AP, ``tail_j = sum_{l >= j} beta w_l / (1 + X_l)^2``, and
    ``tail`` does not increase along the price order, so ``tail_max(i,j) = min(tail_i, tail_j)``.
    Regularized by ``_REGULARIZATION`` of its largest diagonal entry.
    """
    count, A, N = c.shape
    tail = np.cumsum((bw / (1 + cumulative) ** 2)[..., ::-1], axis=2)[..., ::-1]
    free = ~fixed & (c > 0)
    if not coupled:
        return _box_face_solve(c, tail, free, right)
    c_free = np.where(free, c, 0.0)
    hessian = np.minimum(tail[..., :, None], tail[..., None, :]) * c_free[..., :, None] * c_free[..., None, :]
    diagonal = np.arange(N)
    curvature = hessian[..., diagonal, diagonal]
    regularized = curvature + _REGULARIZATION * curvature.max(axis=-1, keepdims=True) + 1e-300
    hessian[..., diagonal, diagonal] = np.where(free, regularized, 1.0)  # identity rows for fixed powers
    size, columns, eye = A * N, right.shape[-1], np.eye(N)
    kkt = np.zeros((count, size + N, size + N))
    kkt[:, :size, :size] = (hessian[:, :, :, None, :] * np.eye(A)[None, :, None, :, None]).reshape(count, size, size)
    cap_rows = (np.where(capped[:, None, :] & free, 1.0, 0.0)[..., None] * eye).reshape(count, size, N)
    kkt[:, :size, size:] = cap_rows
    kkt[:, size:, :size] = cap_rows.transpose(0, 2, 1)
    kkt[:, size:, size:] = np.where(capped, 0.0, 1.0)[:, :, None] * eye
    stacked = np.concatenate((np.where(free[..., None], right, 0.0).reshape(count, size, columns),
                              np.zeros((count, N, columns))), axis=1)
    solution = np.linalg.solve(kkt, stacked)[:, :size].reshape(count, A, N, columns)
    return np.where(free[..., None], solution, 0.0)


def _box_face_solve(c: np.ndarray, tail: np.ndarray, free: np.ndarray, right: np.ndarray) -> np.ndarray:
    """:func:`_face_solve` where no node has two links (the faces are boxes): O(N) per interval and AP.

    On the free powers (in price order) ``H = D_c (T + Delta) D_c``, ``T_ab = tail_max(a,b)`` and
    ``Delta`` the regularization. With ``U`` the upper triangle of ones, ``T = U S U^T``, ``S`` the
    (non-negative) decrements of ``tail`` from one free power to the next; so ``y = c x`` solves
    ``(T + Delta) y = right / c`` where ``w = U^T y`` (prefix sums of y) solves the tridiagonal
    ``(S + U^-1 Delta U^-T) w = U^-1 right / c``: the Thomas algorithm, positive definite, no pivoting.
    """
    count, A, N = c.shape
    columns = right.shape[-1]
    ahead = np.argsort(~free, axis=2, kind="stable")  # the free powers first, in price order
    valid = np.arange(N) < free.sum(axis=2)[..., None]
    c_free = np.where(valid, np.take_along_axis(c, ahead, axis=2), 1.0)
    tail_free = np.where(valid, np.take_along_axis(tail, ahead, axis=2), 0.0)
    after = np.zeros((count, A, 1))
    decrement = tail_free - np.concatenate((tail_free[..., 1:], after), axis=2)
    curvature = np.where(valid, c_free**2 * tail_free, 0.0)  # the diagonal of H
    delta = np.where(valid, (_REGULARIZATION * curvature.max(axis=2, keepdims=True) + 1e-300) / c_free**2, 0.0)
    coupling = np.concatenate((delta[..., 1:], after), axis=2)  # -M_l,l+1 = -M_l+1,l
    diagonal = np.where(valid, decrement + delta + coupling, 1.0)
    scaled = np.where(valid[..., None], np.take_along_axis(right, ahead[..., None], axis=2) / c_free[..., None], 0.0)
    rhs = scaled - np.concatenate((scaled[:, :, 1:], np.zeros((count, A, 1, columns))), axis=2)
    # Thomas, the position axis first for contiguous rows.
    diagonal, coupling = np.moveaxis(diagonal, 2, 0).copy(), np.moveaxis(coupling, 2, 0).copy()
    prefix = np.moveaxis(rhs, 2, 0).copy()  # N x K x A x columns, becomes w
    ratio = np.empty_like(diagonal)
    ratio[0] = -coupling[0] / diagonal[0]
    prefix[0] /= diagonal[0][..., None]
    for position in range(1, N):
        pivot = diagonal[position] + coupling[position - 1] * ratio[position - 1]
        ratio[position] = -coupling[position] / pivot
        prefix[position] += coupling[position - 1][..., None] * prefix[position - 1]
        prefix[position] /= pivot[..., None]
    for position in range(N - 2, -1, -1):
        prefix[position] -= ratio[position][..., None] * prefix[position + 1]
    prefix = np.moveaxis(prefix, 0, 2)
    y = prefix - np.concatenate((np.zeros((count, A, 1, columns)), prefix[:, :, :-1]), axis=2)
    x_free = np.where(valid[..., None], y / c_free[..., None], 0.0)
    solution = np.zeros_like(x_free)
    np.put_along_axis(solution, ahead[..., None], x_free, axis=2)
    return solution


def _interval_powers(mu, order, snr_per_W, mask, max_power, beta, start, most_steps=_MAX_INNER
                     ) -> tuple[np.ndarray, int, bool]:
    """Per interval: min sum p - sum_a sum_j w_j beta_a ln(1 + X_aj) over each node's capped simplex.

    Two-metric projected Newton: the working set holds the powers within a margin of a bound
    (the projected gradient's size, at most 1 % of the cap) that the gradient, shifted by the
    node's cap multiplier, pushes out, and the caps that bind with a positive multiplier
    estimate; those powers take a gradient step, the others the Newton step of the quadratic
    model in that face (a KKT system with one row per capped node, :func:`_face_solve`), and the
    step follows the projection arc with backtracking; where that finds no descent, a
    projected-gradient step with backtracking. Arrays are K x A x N, the nodes in ``order``
    (dearest first); only intervals not yet stationary are iterated, for at most ``most_steps``.
    Returns the powers, the iterations and whether every interval became stationary.
    """
    c_all, links, cap, bw = _sorted(mu, order, snr_per_W, mask, max_power, beta)
    scale_W = np.where(cap > 0, cap, 1.0)
    coupled = bool(np.any(links.sum(axis=0) > 1))
    p_all = _project(start[:, :, order], cap, links, coupled)
    todo = np.arange(len(p_all))
    steps, stationary = 0, False
    for steps in range(1, most_steps + 1):
        c, p = c_all[todo], p_all[todo]
        cumulative, g = _gradient(c, p, bw)
        moved = _per_interval(np.abs(_project(p - g * scale_W, cap, links, coupled) - p) / scale_W).max(axis=1)
        if coupled:  # the projection onto a simplex rounds in proportion to the gradient
            moved /= 1 + _per_interval(np.abs(np.where(links, g, 0.0))).max(axis=1)
        done = moved <= _STATIONARY
        if done.all():
            stationary = True
            break
        keep = ~done
        todo, c, p, g, cumulative = todo[keep], c[keep], p[keep], g[keep], cumulative[keep]
        # Bertsekas' two-metric projection: the powers within a margin of a bound that the gradient pushes
        # out take a gradient step (to the bound), the others a Newton step in their face.
        margin_W = np.minimum(1e-2, moved[keep])[:, None, None] * scale_W
        fixed, capped = _face(p, g, links, cap, coupled, margin_W)
        direction = _face_solve(c, cumulative, bw, fixed, capped, coupled, -g[..., None])[..., 0]
        # No step longer than the caps: the Hessian nearly vanishes along the powers of tied nodes whose
        # channels nearly agree, where the Newton step would run far out of the box.
        direction /= np.maximum(_per_interval(np.abs(direction) / scale_W).max(axis=1), 1.0)[:, None, None]
        outward = (g > 0) if coupled else True  # (a zero power under a binding cap may have g < 0: it stays)
        direction = np.where(fixed & links & outward, -g * scale_W, direction)
        base = _objective(p, c, bw)
        total = _per_interval(p).sum(axis=1)
        slack = 1e-14 * (total + np.abs(total - base))  # the rounding of its two terms, which nearly cancel
        chosen, stuck = _backtrack(p, direction, g, c, bw, base, slack, cap, links, coupled, 30)
        if len(stuck):  # no Newton descent: a projected-gradient step, also by backtracking
            chosen[stuck] = _backtrack(p[stuck], -g[stuck] * scale_W, g[stuck], c[stuck], bw, base[stuck],
                                       slack[stuck], cap, links, coupled, 60)[0]
        p_all[todo] = chosen
    power = np.empty_like(p_all)
    power[:, :, order] = p_all
    return power, steps, stationary


def _price_jacobian(point: _Point, snr_per_W, mask, max_power, beta, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``d bits_n / d mu_m`` [bit per J/bit], N x N, symmetric positive semidefinite: minus the Hessian
    of the dual function, ``dt sum_k R_k dp_k/dmu`` with ``R_k = d r_k / d p_k`` (the corner rates'
    derivatives) and ``dp_k/dmu`` from the interval's KKT system on its face (the envelope theorem:
    the powers' stationarity ``1 - R_k^T mu = 0`` moves with mu by ``R_k^T``). One-sided where prices
    tie: the ties broken as in ``point.order``. Also ``dp_kan / dmu_m`` [W per J/bit], K x A x N x N, to
    predict the powers at other prices."""
    order = point.order
    c, links, cap, bw = _sorted(point.mu, order, snr_per_W, mask, max_power, beta)
    p = point.power[:, :, order]
    coupled = bool(np.any(links.sum(axis=0) > 1))
    cumulative, g = _gradient(c, p, bw)
    fixed, capped = _face(p, g, links, cap, coupled)
    K, A, N = c.shape
    inverse = 1 / (1 + cumulative)
    previous = np.concatenate((np.ones((K, A, 1)), inverse[..., :-1]), axis=2)
    # rate_j = sum_a beta_a (ln(1 + X_aj) - ln(1 + X_a,j-1)); d rate_j / d p_ai, K x A x N(i) x N(j)
    below = np.triu(np.ones((N, N)), 1)  # [i, j] = 1 where i < j (i dearer, decoded later)
    derivative = beta[None, :, None, None] * c[..., :, None] * (
        np.eye(N) * inverse[..., None, :] + below * (inverse - previous)[..., None, :])
    sensitivity = _face_solve(c, cumulative, bw, fixed, capped, coupled, derivative)  # dp_ai / dmu_j
    sorted_jacobian = dt * np.matmul(derivative.swapaxes(-1, -2), sensitivity).sum(axis=(0, 1))
    jacobian = np.empty((N, N))
    jacobian[np.ix_(order, order)] = sorted_jacobian
    power_per_price = np.empty_like(sensitivity)
    power_per_price[:, :, order[:, None], order[None, :]] = sensitivity
    return jacobian, power_per_price
