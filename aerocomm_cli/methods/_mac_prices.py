"""``mac``'s outer search: the Newton ascent on the prices of data [J/bit].

:func:`offload` is the method's numerical core on plain arrays (gains, links, limits): it starts
from each node's own water level, raises silent prices to where their nodes start to send, takes
Newton steps on the groups of tied prices (their Hessian from
:func:`aerocomm_cli.methods._mac_intervals.price_jacobian`) with backtracking on the dual
function, and splits or merges groups (:mod:`aerocomm_cli.methods._mac_timesharing`) until every
demand is met. The method is described in :mod:`aerocomm_cli.methods.mac`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aerocomm_cli.errors import SolverError
from aerocomm_cli.methods._mac_intervals import MAX_INNER, Point, interval_powers, price_jacobian
from aerocomm_cli.methods._mac_timesharing import TOLERANCE, group_rates, shared_between_twins, time_sharing
from aerocomm_cli.core.waterfill import full_power_levels_W

_MAX_OUTER = 100
_SCREENING_STEPS = 3
"""Projected Newton steps on a trial point's powers before its dual value, an upper bound until they
converge, is first compared with the line search's target (a trial above it is solved to the end)."""
_MAX_BISECTIONS = 200
_MAX_BACKTRACKS = 40
_FLAT = 1e-9
"""A group of prices whose delivered data moves by less than this [-] (relative) per relative change
of its price has no curvature for Newton (every power at a bound)."""
_ABOVE_SENDING = 1e-9
"""A silent group's price is raised this far [-] above the price at which it starts to send (and is
raised where it is further below)."""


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
        region the prices select, and every interval's powers stationary (to ``_mac_intervals._STATIONARY``).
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
        raise SolverError("mac: a node with data has no link to an access point")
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

    def evaluate(mu: np.ndarray, order: np.ndarray, start: np.ndarray, most_steps: int = MAX_INNER
                 ) -> tuple[Point, int]:
        power, steps, stationary = interval_powers(mu, order, snr_per_W, mask, max_power, beta, start,
                                                    most_steps)
        power = shared_between_twins(power, mu, twins, demand, max_power)
        rate = _corner_rates(order, power, snr_per_W, beta)
        bits = rate.sum(axis=(0, 1)) * dt
        dual_J = float(np.sum(power)) * dt - float(mu @ (bits - demand))
        return Point(mu, order, power, rate, bits, dual_J, stationary), steps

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
        if np.all(np.abs(need - got) <= TOLERANCE * need):
            sharing = [time_sharing(m, point, snr_per_W, beta, dt, demand) for m in members]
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
            point = Point(point.mu, order, point.power, rate, rate.sum(axis=(0, 1)) * dt, point.dual_J,
                           point.stationary)
            unsplit = len(members)
            members = _groups(order[:priced], group)
            need = np.array([demand[m].sum() for m in members])
            got = np.array([point.bits[m].sum() for m in members])
        if outer == _MAX_OUTER:
            raise SolverError(f"mac: no prices of data met every demand in {_MAX_OUTER} steps "
                              f"(largest shortfall {np.max(np.abs(need - got) / need):.2e})")
        if np.any(point.mu > ceiling):
            raise SolverError("mac: the prices of data grow without bound")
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
        jacobian, power_per_price = price_jacobian(point, snr_per_W, mask, max_power, beta, dt)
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
            raise SolverError("mac: the prices of a group of tied nodes neither time-share nor split")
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
                raise SolverError(f"mac: no step on the prices of data raises the dual function "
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
            corner = group_rates(m, point, snr_per_W, beta)
            rate[:, :, m] = sum(weight * corner(order) for weight, order in zip(share.weights, share.orders,
                                                                                strict=True))
    bits = rate.sum(axis=(0, 1)) * dt
    met = bool(np.all(np.abs(bits - demand)[sending] <= 10 * TOLERANCE * demand[sending]))
    first_bit = np.full(N, np.nan)
    quiet = np.flatnonzero(~sending & mask.any(0))  # without data, with a link: priced where they would start to send
    if len(quiet):
        groups = [*members, *(np.array([i]) for i in quiet)]
        silent = np.arange(len(groups)) >= len(members)
        group_price = np.array([point.mu[m[0]] for m in members] + [0.0] * len(quiet))
        first_bit[quiet] = _sending_prices(groups, silent, group_price, point, snr_per_W, beta)
    return Offload(point.power.transpose(0, 2, 1), rate.transpose(0, 2, 1), point.mu, outer, inner, dt,
                   first_bit, certified=met and point.stationary)


def _sending_prices(members: list[np.ndarray], silent: np.ndarray, price: np.ndarray, point: Point,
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

    def powers(level_W: float) -> np.ndarray:  # waterfill.band_powers_W, its full-power levels computed once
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
