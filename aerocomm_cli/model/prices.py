"""Marginal prices of an optimum, and what kind of derivative each one is.

A data price is the derivative of the optimal total energy ``E*`` in one node's data load ``D_n``
[J/bit here, J/MB in a summary], the horizon price its derivative in the horizon ``T`` with the
paths fixed [J/s]. Each method reads them from its multipliers (``docs/compare.md``); this module
says what each number is, per node (``data_kind`` in a summary):

``derivative``
    ``E*`` is differentiable in ``D_n`` there, and the price is ``dE*/dD_n``.
``right_derivative``
    ``D_n = 0``. A load cannot be negative, so only the derivative from above exists:
    ``lim (E*(d) - E*(0)) / d`` as ``d -> 0+``, the energy of the first bit (by the cheapest way it
    can reach an access point). The multiplier of a load of zero is not it: a relay whose buffer
    stays empty has a range of multipliers, down to the derivative from below of a negative load
    (a relay that would have to receive its "missing" data at once), and a node whose links carry
    nothing has a meaningless one. So it is taken from a re-solve at the load :func:`load_step_bits`
    (see below) or, where a method knows it in closed form, from that.
``subgradient``
    ``E*`` has a kink at ``D_n`` (its one-sided derivatives differ: every power at a bound, so
    a range of prices buys the same data). The price is a multiplier between them, and
    ``data_subgradient_J_per_MB`` gives both ``[left, right]`` (``right`` null: no more data fits).
``multiplier``
    A multiplier at a positive load that was not checked for a kink (the Ipopt methods, where
    each check would cost two more solves). ``E*`` is convex in the loads, so it is a subgradient,
    and the derivative wherever ``E*`` is differentiable there: where the data flows, the
    multipliers along its way are unique unless the optimum is degenerate.

Re-solves
---------
``E*`` is convex in each load (the methods solve convex problems, ``transcription`` with free
speeds locally), so a multiplier ``g(D)`` at load ``D`` is non-decreasing in ``D`` and
``g(D - d) <= E*'(D-) <= E*'(D+) <= g(D + d)``. A re-solve at ``D + d`` (with ``d`` =
:func:`load_step_bits`, the load positive there, so the multiplier is pinned by the links that carry
it) gives the derivative from above to within ``d E*''``: at most ``d ln 2 / (B T/K)`` relative
(all of ``d`` in one interval), ``7e-5``. For a two-sided check, re-solves at ``D - d`` and ``D + d``:
a kink where they differ by more than :data:`KINK_REL`. Inside a re-solve (:func:`multipliers_only`)
the prices are the method's multipliers, unchecked: no re-solve starts another.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from aerocomm_cli.errors import AerocommError
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.core.units import BITS_PER_MB

if TYPE_CHECKING:
    from aerocomm_cli.model.solution import Solution

DERIVATIVE = "derivative"
RIGHT_DERIVATIVE = "right_derivative"
SUBGRADIENT = "subgradient"
MULTIPLIER = "multiplier"
KINDS = (DERIVATIVE, RIGHT_DERIVATIVE, SUBGRADIENT, MULTIPLIER)
"""What a data price is (module docstring)."""

LOAD_STEP_SHARE = 1e-4
"""The load step of a re-solve, as a share of what one interval carries at ``log2(1 + SNR) = 1``,
``B T/K`` [-]: small enough that the price moves by at most ``7e-5`` (relative) over it, and well
above the tolerances of the exact methods."""

IPOPT_LOAD_STEP_SHARE = 1e-3
"""The same for the Ipopt methods [-]: at a step of 1e-4 their multipliers were up to 0.3 % off
(the load then rides on rates near the barrier's), at 1e-3 within 0.02 %; the price moves by at most
``7e-4`` over it."""

KINK_REL = 1e-3
"""One-sided prices that differ by more than this share of their magnitude are a kink [-]. Over two
steps of :data:`LOAD_STEP_SHARE` a smooth optimum moves its price by at most ``1.4e-4``."""

_MULTIPLIERS_ONLY: ContextVar[bool] = ContextVar("aerocomm_multipliers_only", default=False)


@dataclass(frozen=True)
class DataPrice:
    """One node's data price.

    Attributes
    ----------
    J_per_bit : float or None
        The price [J/bit]: the derivative, the right derivative at zero load, or at a kink a
        multiplier between the one-sided derivatives; None where the node's data cannot reach an
        access point (or the method has no price).
    kind : str or None
        One of :data:`KINDS`; None with no price.
    left_J_per_bit, right_J_per_bit : float or None
        At a kink, the derivatives from below and from above [J/bit] (``right`` None: the load
        cannot grow, or the method could not solve a larger one).
    """

    J_per_bit: float | None
    kind: str | None
    left_J_per_bit: float | None = None
    right_J_per_bit: float | None = None


def multipliers(problem: Problem, data_J_per_bit: Mapping[str, float | None] | None) -> dict[str, DataPrice]:
    """Each node's multiplier [J/bit] as an unchecked price (kind ``multiplier``; None: no price)."""
    data = data_J_per_bit or {}
    return {node.id: DataPrice(None, None) if data.get(node.id) is None else DataPrice(float(data[node.id]), MULTIPLIER)
            for node in problem.nodes}


def summary(problem: Problem, data: Mapping[str, DataPrice | None] | None, horizon_J_per_s: float | None,
            source: str) -> dict[str, Any]:
    """The ``prices`` mapping of a summary (``docs/outputs.md``).

    Parameters
    ----------
    data
        Per node id, its :class:`DataPrice` (a missing node: no price).
    horizon_J_per_s
        ``dE*/dT`` with the paths fixed [J/s], or None.
    source
        Where the prices come from (``multipliers``).

    Returns
    -------
    ``data_J_per_MB`` [J/MB] and ``data_kind`` per node, ``data_subgradient_J_per_MB`` (``[left,
    right]`` [J/MB] per node at a kink), ``horizon_J_per_s`` [J/s] and ``source``.
    """
    data = data or {}
    prices = {node.id: data.get(node.id) or DataPrice(None, None) for node in problem.nodes}
    return {
        "data_J_per_MB": {node_id: _per_MB(price.J_per_bit) for node_id, price in prices.items()},
        "data_kind": {node_id: price.kind for node_id, price in prices.items()},
        "data_subgradient_J_per_MB": {node_id: [_per_MB(price.left_J_per_bit), _per_MB(price.right_J_per_bit)]
                                      for node_id, price in prices.items() if price.kind == SUBGRADIENT},
        "horizon_J_per_s": None if horizon_J_per_s is None else float(horizon_J_per_s),
        "source": source,
    }


def data_prices(prices: Mapping[str, Any]) -> dict[str, DataPrice]:
    """The per-node prices of a ``prices`` mapping (:func:`summary`) back as :class:`DataPrice` [J/bit];
    a mapping written before the kinds were (no ``data_kind``) has kind ``multiplier``."""
    kinds = prices.get("data_kind") or {}
    intervals = prices.get("data_subgradient_J_per_MB") or {}
    result = {}
    for node_id, value in (prices.get("data_J_per_MB") or {}).items():
        left, right = intervals.get(node_id) or (None, None)
        result[node_id] = DataPrice(_per_bit(value), kinds.get(node_id, None if value is None else MULTIPLIER),
                                    _per_bit(left), _per_bit(right))
    return result


def describe_data(prices: Mapping[str, Any]) -> str:
    """Each node's data price in words, for a table's caption: ``U1 5314.0 J/MB`` (``F 0.0048 J/MB``
    below 1 J/MB); at a kink the interval, ``U1 120.1 to 130.5 J/MB (kink)`` (``U1 at least 120.1 J/MB
    (kink)`` where no more data fits); ``-`` without a price."""
    def shown(value: float) -> str:
        return f"{value:.1f}" if abs(value) >= 1 else f"{value:.2g}"

    words = []
    for node_id, price in data_prices(prices).items():
        if price.J_per_bit is None or not math.isfinite(price.J_per_bit):
            words.append(f"{node_id} - J/MB")
        elif price.kind == SUBGRADIENT and price.left_J_per_bit is not None:
            left = shown(price.left_J_per_bit * BITS_PER_MB)
            words.append(f"{node_id} at least {left} J/MB (kink)" if price.right_J_per_bit is None else
                         f"{node_id} {left} to {shown(price.right_J_per_bit * BITS_PER_MB)} J/MB (kink)")
        else:
            words.append(f"{node_id} {shown(_per_MB(price.J_per_bit))} J/MB")
    return ", ".join(words)


# --------------------------------------------------------------------------- re-solves


@contextmanager
def multipliers_only() -> Iterator[None]:
    """Within this block, methods report their multipliers unchecked (kind ``multiplier``, zero loads
    too) and re-solve nothing: for the re-solves themselves, and for solves whose prices are not used."""
    token = _MULTIPLIERS_ONLY.set(True)
    try:
        yield
    finally:
        _MULTIPLIERS_ONLY.reset(token)


def checking() -> bool:
    """False inside :func:`multipliers_only`."""
    return not _MULTIPLIERS_ONLY.get()


def load_step_bits(problem: Problem, share: float = LOAD_STEP_SHARE) -> float:
    """The load step of a re-solve [bit]: ``share`` of ``B T/K``."""
    return share * problem.bandwidth_Hz * problem.horizon_s / problem.intervals


def warm_then_cold(solve: Callable[..., Solution], warm_start: Solution) -> Callable[[Problem], Solution]:
    """A re-solve for :func:`completed`: ``solve(problem, warm_start=warm_start)``, and where that fails
    (Ipopt, started at a point with idle links, can stop as if infeasible) ``solve(problem)``."""
    def resolve(problem: Problem) -> Solution:
        try:
            return solve(problem, warm_start=warm_start)
        except AerocommError:
            return solve(problem)
    return resolve


def with_load(problem: Problem, node_id: str, data_bits: float) -> Problem:
    """``problem`` with node ``node_id``'s data load set to ``data_bits`` [bit]."""
    return replace(problem, nodes=tuple(replace(node, data_bits=data_bits) if node.id == node_id else node
                                        for node in problem.nodes))


def reaches_access_point(problem: Problem, node_id: str) -> bool:
    """True if some route of links leads from ``node_id`` to an access point."""
    reached = set(problem.access_point_ids)
    grew = True
    while grew and node_id not in reached:
        grew = False
        for source, receiver in problem.links:
            if receiver in reached and source not in reached:
                reached.add(source)
                grew = True
    return node_id in reached


def completed(problem: Problem, solution: Solution, resolve: Callable[[Problem], Solution], *,
              two_sided: bool | Iterable[str] = False, step_share: float = LOAD_STEP_SHARE) -> Solution:
    """``solution`` with its multipliers made into prices of a known kind (module docstring).

    Parameters
    ----------
    problem
        What ``solution`` solves.
    solution
        A method's solution whose ``prices`` hold its multipliers (:func:`multipliers`).
    resolve
        Solves a problem of the same shape by the same method (it is called inside
        :func:`multipliers_only`; ``solution`` makes a good warm start).
    two_sided
        True to check every node with a positive load for a kink by re-solves at ``D -/+ d``, or the
        ids of the nodes to check; the others keep their kind.

        Prices of a kind other than ``multiplier`` are settled (the method knew them) and kept.
    step_share
        ``d`` as a share of ``B T/K`` (:func:`load_step_bits`).

    Returns
    -------
    ``solution`` with ``prices`` replaced: each node with no load and no settled price priced by a
    re-solve at :func:`load_step_bits` (kind ``right_derivative``), each node checked kind
    ``derivative`` or ``subgradient``; a node whose data cannot reach an access point has no price.
    Unchanged inside :func:`multipliers_only`.
    """
    if not checking() or not solution.prices:
        return solution
    step_bits = load_step_bits(problem, step_share)
    checked = {node.id for node in problem.nodes} if two_sided is True else set(two_sided or ())
    data = data_prices(solution.prices)

    def price_at(node_id: str, data_bits: float) -> float | None:
        """The multiplier of ``node_id`` at load ``data_bits`` [J/bit]; None where the method cannot solve
        that load (it does not fit, and the price from above is unbounded; or the method failed)."""
        try:
            with multipliers_only():
                again = resolve(with_load(problem, node_id, data_bits))
        except AerocommError:
            return None
        return data_prices(again.prices).get(node_id, DataPrice(None, None)).J_per_bit

    for node in problem.nodes:
        if not reaches_access_point(problem, node.id):
            data[node.id] = DataPrice(None, None)
        elif data.get(node.id, DataPrice(None, None)).kind not in (None, MULTIPLIER):
            continue
        elif node.data_bits <= 0:
            right = price_at(node.id, step_bits)
            data[node.id] = DataPrice(right, None if right is None else RIGHT_DERIVATIVE)
        elif node.id in checked and data.get(node.id, DataPrice(None, None)).J_per_bit is not None:
            step = min(step_bits, node.data_bits / 2)
            data[node.id] = one_sided(data[node.id].J_per_bit, price_at(node.id, node.data_bits - step),
                                      price_at(node.id, node.data_bits + step))
    return replace(solution, prices=summary(problem, data, solution.prices.get("horizon_J_per_s"),
                                            solution.prices.get("source") or "multipliers"))


def one_sided(value_J_per_bit: float, left_J_per_bit: float | None, right_J_per_bit: float | None) -> DataPrice:
    """The price ``value_J_per_bit`` [J/bit] judged by the prices just below and just above its load:
    a ``derivative`` where they agree to :data:`KINK_REL`, else a ``subgradient`` between them
    (``right`` None: unbounded)."""
    if left_J_per_bit is None:  # the load just below did not solve: nothing to compare with
        return DataPrice(value_J_per_bit, MULTIPLIER)
    scale = max(abs(left_J_per_bit), abs(value_J_per_bit), abs(right_J_per_bit or 0.0), 1e-300)
    if right_J_per_bit is not None and abs(right_J_per_bit - left_J_per_bit) <= KINK_REL * scale:
        return DataPrice(value_J_per_bit, DERIVATIVE)
    return DataPrice(value_J_per_bit, SUBGRADIENT, left_J_per_bit, right_J_per_bit)


def _per_MB(value_J_per_bit: float | None) -> float | None:
    return None if value_J_per_bit is None or not math.isfinite(value_J_per_bit) else float(value_J_per_bit) * BITS_PER_MB


def _per_bit(value_J_per_MB: float | None) -> float | None:
    return None if value_J_per_MB is None else float(value_J_per_MB) / BITS_PER_MB
