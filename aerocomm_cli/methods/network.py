"""``network``: any network on fixed trajectories, relaying or not, exactly, without enumerating faces.

With every speed fixed the positions are data and the problem of :mod:`.transcription` is
convex, but each receiver's capacity region has ``2^n - 1`` faces, and with relaying every node
hears every other. This method uses what the regions are, polymatroids, three times.

**The decoding chain (exact where no power limit binds).** At receiver ``m`` in interval ``k``
write ``a_i = eta_i p_i / sigma^2`` for the received SNR of transmitter ``i`` and sort the
transmitters by channel gain, weakest first: ``sigma_1, ..., sigma_n``; ``T_j`` is the ``j``
weakest. For *any* rates ``r >= 0`` the least total power that carries them is found greedily
(a linear cost ``sum a_i / eta_i`` over the contra-polymatroid ``a(S) >= 2^{r(S)/B} - 1``,
the dearest first): ``a(T_j) = 2^{R_j/B} - 1`` with ``R_j = r(T_j)``, which is successive
decoding with the weakest decoded last and puts ``r`` on a vertex of the region of those powers.
The least power is then a smooth convex function of the rates,
``sum_j (c_j - c_{j+1}) sigma^2 (2^{R_j/B} - 1)`` with ``c_j = 1 / eta_{sigma_j}`` (decreasing),
and the problem without power limits has the rates alone as unknowns (the ``R_j`` are their
prefix sums along each chain) and linear buffers: no capacity constraint at all. Its
optimum is the optimum of the full problem whenever its least powers keep every node within
``P_max`` (it is a relaxation whose answer is feasible). The chains are known in advance: the
gains are data.

**Power limits, and the other faces by an exact oracle.** Where some node would need more than
``P_max``, the problem is solved again with the powers as unknowns, the cumulative SNR
``A_j = A_{j-1} + a_{sigma_j}`` beside ``R_j``, one scalar constraint ``R_j <= B log2(1 + A_j)``
per chain face, and the power limits. The chain is then a relaxation of the region (power of one
transmitter may appear to help another); :func:`aerocomm_cli.core.polymatroid.membership` finds,
exactly and in ``O(n^2)`` per region, the most violated face of every receiver and interval, each
violated face is added where it is violated (with its own cumulative SNR unknown), and the
problem is solved again until no face is violated by more than 1e-7 B.

**Links by their prices (column generation).** With relaying a network of ``N`` nodes has about
``N^2`` links, most of which carry nothing at the optimum. The first round takes each node's links
to access points, to its best neighbour closer to one, and along a route to one
(:func:`~aerocomm_cli.methods._network_data.first_links`); every node that holds or may receive data
keeps its data rows in every round. The multipliers of the solution price every link left out: the
value of a bit moved from its source's buffer to its receiver's, against the marginal energy of
carrying it, that of the receiver's chain with the link inserted at its place by gain
(:func:`~aerocomm_cli.methods._network_oracles.link_prices`). Every left-out link whose marginal
energy falls short of its value somewhere is taken in and the problem solved again, until none is.

**Certificate.** Every unknown has finite bounds, so Ipopt's multipliers give a lower bound on the
optimum of the (relaxed, hence of the full) convex problem: the Lagrangian at the solution plus the
least its linearization can fall over the box, less the most the links left out could still save at
the solution's prices (a link's value less its own least power,
:func:`~aerocomm_cli.methods._network_oracles.link_prices`); links that could save at most 1e-6 of
the energy all together are left out. ``stats.duality_gap_J`` is the distance of the transmit energy
from that bound, in J; ``certified_global`` needs Ipopt's ``Solve_Succeeded``, no violated face, no
improving link left out, and a gap within 1e-5 of the transmit energy. The transmit energy reported
is that of the least powers for the solution's rates (exact on the faces), with rates below 1e-7 B
taken as idle.

Unknowns (scaled to about 1): per link the rate ``r / B``; per relaying node its buffer over
``B T``; with powers also per link ``p / P_max`` and per receiver, interval and chain position
``R_j / B`` and ``A_j`` over its largest value (every chain member at full power). Ipopt orders its
KKT systems with METIS (:mod:`._ipopt`). Buffers and data are those of
:mod:`.transcription`.

The fixed trajectories' data and the first links are :mod:`aerocomm_cli.methods._network_data`, a
round's NLP :mod:`aerocomm_cli.methods._network_nlp`, and the checks of its solution (least powers,
violated faces, link prices) :mod:`aerocomm_cli.methods._network_oracles`.
"""

from __future__ import annotations

import time

import numpy as np

from aerocomm_cli.model import prices
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.methods._ipopt import CERTIFICATE_GAP_REL
from aerocomm_cli.methods._network_data import Face, Network, first_links
from aerocomm_cli.methods._network_nlp import Nlp
from aerocomm_cli.methods._network_oracles import least_powers, link_prices, violated_faces
from aerocomm_cli.methods.guesses import cruise_guess, decisions_of
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats, build_solution

NAME = "network"
_MAX_ROUNDS = 20
_IDLE_RATE = 1e-7
"""Rates below this fraction of B are idle (0) in the solution."""
_NEGLIGIBLE_SAVING_REL = 1e-6
"""Links that would save at most this fraction of the energy (all together) are left out: the
certificate counts what they could save."""
_PRICE_TOLERANCE_REL = 1e-7
"""A left-out link is taken in where its marginal energy falls short of its value by this fraction of
the energy of a unit of power over an interval."""


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    free = [node.id for node in problem.nodes if not node.fixed_speed]
    if free:
        return (f"it solves fixed trajectories only, and {', '.join(free)} "
                f"{'has' if len(free) == 1 else 'have'} a speed range")
    return None


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """The minimum-energy offload on fixed trajectories, certified global (module docstring).

    ``warm_start``: a solution of the same shape, the first initial guess.

    Raises
    ------
    ScenarioError
        If a node has a speed range.
    LocalInfeasibilityError
        If Ipopt finds the data cannot be delivered.
    SolverError
        If Ipopt fails.
    """
    reason = unsuitable(problem)
    if reason is not None:
        raise ScenarioError("nodes", f"{NAME} cannot solve this scenario: {reason}")
    started = time.perf_counter()
    network = Network(problem)
    if warm_start is not None:
        guess = decisions_of(problem, warm_start)
    else:
        guess = cruise_guess(problem)
    power = np.array([guess.power_W[link] for link in network.links]) / network.max_power_W[:, None]
    rate = np.array([guess.rate_bps[link] for link in network.links]) / problem.bandwidth_Hz
    # the objective in units of the first guess's energy, so that Ipopt's tolerance is relative to it
    network.energy_scale_J = max(float(np.sum(power * network.max_power_W[:, None])) * network.dt_s, 1.0)
    faces: list[Face] = []
    network.restrict(first_links(network))
    iterations, build_time_s = 0, 0.0
    new, improving, saving = [], np.zeros(len(network.links), dtype=bool), np.zeros_like(power)
    with_powers = False  # first without power limits: where none binds, that is the optimum
    for rounds in range(1, _MAX_ROUNDS + 1):
        begin = time.perf_counter()
        nlp = Nlp(network, faces, power, rate, with_powers)
        build_time_s += time.perf_counter() - begin
        result = nlp.solve()
        iterations += max(result.iterations, 0)
        if not result.converged and not network.active.all() and result.status == "infeasible":
            network.restrict(np.ones(len(network.links), dtype=bool))  # the left-out links were needed
            continue
        result.require_converged(NAME)
        solved_power, rate = nlp.link_values(result)
        # An interior point leaves every idle rate a hair above 0, where the weak links it sits on
        # would cost power to carry it: below 1e-7 B a rate is taken as 0.
        rate = np.where(rate < _IDLE_RATE, 0.0, rate)
        power, over = least_powers(network, rate)
        if over.any() and not with_powers:
            with_powers = True  # some node would need more than P_max: solve with the limits
            continue
        power[:, over] = solved_power[:, over]
        new = violated_faces(network, power, rate, faces)
        faces += new
        reduced, saving = link_prices(network, nlp, result, rate)
        weight = nlp.unit_weight[:, None]
        improving = ~network.active & np.any(reduced < -_PRICE_TOLERANCE_REL * weight, axis=1)
        if saving[improving].sum() <= _NEGLIGIBLE_SAVING_REL * nlp.objective_value(result.x):
            improving[:] = False  # what they could save is within the certificate's tolerance
        if not new and not improving.any():
            break
        if improving.any():
            network.restrict(network.active | improving)
    transmit_J = float(np.sum(power * network.max_power_W[:, None]) * network.dt_s)
    left_out = ~network.active
    # what the links left out could still save, to first order, at the prices of the solution
    left_out_J = -float(np.sum(saving[left_out])) * network.energy_scale_J
    # |energy - dual bound|: the idle rates set to 0 leave the data short by ~1e-8, so the energy may
    # fall a hair below the bound
    gap_J = abs(transmit_J - nlp.lower_bound_J(result) - left_out_J)
    converged = not new and not improving.any() and result.status == "optimal"
    certified = converged and gap_J <= CERTIFICATE_GAP_REL * max(transmit_J, 1.0)
    stats = SolverStats(
        "ipopt", result.return_status, iterations, build_time_s, time.perf_counter() - started - build_time_s,
        problem.intervals, rounds=rounds, face_constraints=nlp.face_constraints, duality_gap_J=gap_J,
    )
    K = problem.intervals
    speeds = {node.id: np.full(K + 1, node.cruise_speed_mps(problem.horizon_s)) for node in problem.nodes}
    for node in problem.nodes:
        speeds[node.id][0] = node.initial_speed_mps
    solution = build_solution(
        problem, method=NAME, certified_global=certified, time_s=np.linspace(0.0, problem.horizon_s, K + 1),
        speeds_mps=speeds,
        link_power_W={link: np.clip(power[i] * network.max_power_W[i], 0.0, network.max_power_W[i])
                      for i, link in enumerate(network.links)},
        link_rate_bps={link: np.maximum(rate[i], 0.0) * problem.bandwidth_Hz for i, link in enumerate(network.links)},
        stats=stats, prices=prices.summary(problem, prices.multipliers(problem, nlp.data_prices_J_per_bit(result)),
                                           None, "multipliers"),
    )
    # a node without data: its buffer's multiplier is degenerate; priced by a re-solve with a small load
    return prices.completed(problem, solution, prices.warm_then_cold(solve, solution),
                            step_share=prices.IPOPT_LOAD_STEP_SHARE)
