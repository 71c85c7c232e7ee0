"""The optimum against today's policies, on the optimum's own grid.

Every baseline is evaluated exactly on the solver's grid (K intervals of ``T/K`` at cruise
speed, the channel of each link at the interval's midpoint, as the methods use it; for
fly-hover-communicate the same K cells of the path, each link's channel at a cell's midpoint),
never approximated by an optimizer:

``cruise-full-power``
    Every node flies its path at the one constant speed that covers it in the horizon and
    transmits at ``max_power`` from t = 0 until its data is delivered (a partial last interval
    counts the time it needs). Several nodes on one receiver are decoded by successive
    interference cancellation in the optimum's order (:func:`decoding_orders`); a node that
    stops no longer interferes, so the others' rates rise from that instant on. With relays,
    data counts as delivered when it reaches an access point: a relay transmits at full power
    from t = 0 until it has forwarded everything it holds and will receive (it stops once its
    buffer is empty and every node sending to it has stopped); it forwards what it holds, and
    what arrives when its buffer is empty (at most its full-power rate); a full buffer accepts
    no more than it forwards.
``cruise-constant-power``
    Cruise speed, and one constant power per node over the whole horizon: the least that
    delivers its data by T. With several nodes on a receiver, decoded in the optimum's order
    (SIC), the least powers are the limit of the monotone iteration "each node's least power
    given the others'" started from zero (bisection per node; the rates fall with the others'
    powers, so the iteration rises to the least powers that deliver). With relays, the least
    powers are not unique (a source can send harder so that its relay need not, or the other
    way round): every node that sends then transmits the same fraction of its ``max_power``, the
    least fraction that empties every buffer by T (relays forward what they hold, as above).
``cruise-waterfill``
    Cruise speed, optimal powers: the paper's fixed trajectory, solved by :func:`aerocomm_cli.pipeline.solve`
    on :meth:`Problem.at_cruise_speeds` (water-filling for one node, the MAC prices for several).
``fly-hover-communicate`` (one rotary node collecting and delivering)
    The design of Zeng, Xu and Zhang (IEEE TWC 2019), where the scenario has exactly one moving
    node Q, Q is a rotary node free to vary its speed with ``speed.min`` 0 (it can hover), and
    every link ends at Q from a static node or starts at Q and ends at an access point (no other
    links); left out otherwise. Q flies its whole path of length L at its maximum-range speed
    ``V_mr``, the speed of least energy per metre ``P(V) / V`` in its speed range (where
    ``P(V) = V P'(V)``; 18.3 m/s, 8.83 J/m for the reference aircraft), in ``L / V_mr``, and hovers
    the rest, ``H = T - L / V_mr``, at its stops: one per link that carries data (a sensor with data;
    Q's link to an access point if it has anything to deliver), at the midpoint of the grid cell of
    Q's path where that link's gain is largest (the first on a tie); Q's delivery stop in the cell,
    at or after that of the last collection stop, where the best of its access-point gains is
    largest, on that link. Stop i needs ``t_i = D_i / r_i`` at ``max_power``, with ``D_i`` its
    transmitter's data (Q's own and all it collects at the delivery stop) and
    ``r_i = B log2(1 + eta_i P_max / sigma^2)``; H is split in proportion, ``h_i = H t_i / sum t``,
    and the transmitter sends only while Q hovers there, at ``p_i = (2^(D_i / (B h_i)) - 1) sigma^2 / eta_i``
    (at most ``P_max`` exactly when ``sum t <= H``); nothing is sent in flight. Energies: Q's
    propulsion ``L / V_mr P(V_mr) + H P(0)``, each transmitter's ``p_i h_i``, static nodes' propulsion
    0 (a rotary node has no kinetic term). Infeasible where ``L / V_mr > T`` (it delivers nothing;
    Q spends ``T P(V_mr)`` flying the horizon) or ``sum t > H`` (every transmitter at ``P_max`` over
    ``h_i``: it delivers ``H / sum t`` of each stop's data). :mod:`.fly_hover`.
``orthogonal`` (two or more nodes, no relaying)
    Each access point's band split equally among the n nodes linked to it: a sub-band of B/n
    with noise sigma^2/n per node, no SIC. Each node then solves its own one-node problem on its
    sub-band(s), at the scenario's speeds (water-filling, or ``dual`` with a speed range: exact).
``no-relaying`` (scenarios that relay)
    The scenario with only the links to access points (:meth:`Problem.without_relaying`),
    solved as the scenario is. A node left without a link to an access point cannot deliver:
    the policy is infeasible, and what the others deliver is solved with its data removed.
``optimal``
    The scenario as given.

Where a node has several links: a node whose used links (those the optimum spends energy on)
all end at access points splits its power over all of its access-point bands by water-filling
in each interval (as :func:`aerocomm_cli.limits.full_power_rate_bps`, interference ignored);
any other node splits it over its used links in the shares of the optimum's energy on them.

A cruise policy's propulsion is the drag work at cruise speed plus the kinetic energy of going
from the initial speed to cruise, computed as every solution's is
(:func:`aerocomm_cli.model.solution.propulsion_J`); where the scenario fixes v(T), the change from
cruise to it at the end is counted too (m/2 (v(T)^2 - v_c^2)).

A baseline that cannot deliver the data is infeasible, reported with the most it delivers:
full-power and constant-power policies at ``max_power`` (what they deliver by T); the solved
policies at their limit (one node: full power everywhere, :func:`aerocomm_cli.limits.max_data_bits`;
a network: the largest common scale of the loads, :func:`aerocomm_cli.pipeline.network_capacity`).

The work is split over :mod:`.records` (:class:`PolicyResult`, :class:`Comparison`),
:mod:`.policies` (the baselines), :mod:`.cruise` (the cruise policies' network and buffers) and
:mod:`.fly_hover` (fly-hover-communicate's flight and stops).
"""

from __future__ import annotations

import time
from dataclasses import replace

from aerocomm_cli import pipeline
from aerocomm_cli.analysis.compare.fly_hover import FlyHoverPlan, Stop, fly_hover_communicate, fly_hover_node, fly_hover_plan
from aerocomm_cli.analysis.compare.policies import (
    cruise_constant_power,
    cruise_full_power,
    cruise_propulsion_J,
    cruise_waterfill,
    no_relaying,
    optimal,
    orthogonal,
)
from aerocomm_cli.analysis.compare.records import POLICIES, Comparison, PolicyResult
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, decoding_orders

__all__ = ["POLICIES", "Comparison", "FlyHoverPlan", "PolicyResult", "Stop", "compare", "cruise_constant_power",
           "cruise_full_power", "cruise_propulsion_J", "cruise_waterfill", "fly_hover_communicate", "fly_hover_node",
           "fly_hover_plan", "no_relaying", "orthogonal"]


def compare(problem: Problem, optimum: Solution | None = None) -> Comparison:
    """Solve ``problem`` (unless its ``optimum`` is given) and evaluate every baseline that applies.

    Raises
    ------
    InfeasibleError, SolverError
        If the optimum itself is infeasible or fails (a baseline never raises these: it is
        reported as infeasible, with the most it delivers).
    """
    started = time.perf_counter()
    if optimum is None:
        optimum = pipeline.solve(problem)
    intervals = len(optimum.time_s) - 1  # with solver.intervals: auto, the grid the optimum ended on
    grid = replace(problem, intervals=intervals, refine=False)
    if not optimum.decoding:
        optimum = replace(optimum, decoding=decoding_orders(grid, optimum))
    policies = [optimal(grid, optimum), cruise_waterfill(grid, optimum), cruise_constant_power(grid, optimum),
                cruise_full_power(grid, optimum)]
    if fly_hover_node(problem) is not None:
        policies.append(fly_hover_communicate(grid))
    if len(problem.nodes) >= 2 and not problem.relaying:
        policies.append(orthogonal(grid))
    if problem.relaying:
        policies.append(no_relaying(grid))
    return Comparison(problem.name, optimum, tuple(policies), time.perf_counter() - started)
