"""``transcription``: direct transcription of the paper's general problem, up to 16 transmitters per receiver.

K intervals of ``dt = T/K`` on one time grid. Unknowns per interval k:

* per node with a free speed: the speed ``v_{k+1}`` the interval is flown at
  (``v_0`` is the scenario's initial speed; ``v_K`` the final speed where the scenario
  fixes it), the distance ``q_{k+1}`` flown along its path by the interval's end,
  and with thrust bounds the thrust ``F_k``;
* per link n->m (to an access point or to a node): power ``p_nm``
  and rate ``r_nm``;
* per node: the buffer ``s_{k+1}``.

Constraints:

* ``q_{k+1} = q_k + dt v_{k+1}``, ``q_0 = 0`` and ``q_K`` the path's length; positions are
  the path's coordinates at ``q`` (:mod:`aerocomm_cli.core.geometry`), static nodes stay put;
* thrust: ``F_k = Omega(v_{k+1}) + m (v_{k+1}^2 - v_k^2) / (2 v_{k+1} dt)``, the force
  balance discretized so that ``sum F v dt`` equals the thrust-eliminated energy;
* ``sum_m p_nm <= P_max`` per node;
* per receiver m and every non-empty subset S of its transmitters (the faces of
  the capacity region), at the interval's midpoint positions:
  ``sum_{n in S} r_nm <= B log2(1 + sum_{n in S} eta_nm p_nm / sigma^2)``;
* ``s_{k+1} = s_k + dt (received - sent)``, ``0 <= s <= M``, ``s_0 = D``, ``s_K = 0``:
  decode-and-forward, a node forwards only what it holds (a node that receives on no
  link only drains: ``sum sent dt = D``).

Objective: ``sum (p + v Omega(v)) dt + m/2 (v_K^2 - v_0^2)`` summed over nodes, or
``sum F v dt`` for thrust-bounded nodes. With every speed fixed the positions are
data and the problem is convex (certified global). A free speed makes the rate
constraints non-convex in the positions: the solve starts from the fixed-speed
optimum, optionally from further speed profiles (``solver.multistart``), and the
best optimum is reported as local.

Faces: a receiver with n transmitters has 2^n - 1, so a receiver may have at most
:data:`MAX_TRANSMITTERS` (16; more is refused up front). With ``subset_constraints``
``lazy`` the NLP starts with the singletons and the full set at every interval;
then every face is checked at every interval of the solution, and each violated
one is added at the intervals where it is violated, until none is.

Scaling: speeds by v(0), positions by the path length, powers by P_max, rates by
B, buffers by the largest load; objective in kJ.

The NLP of a round is assembled by :mod:`aerocomm_cli.methods._transcription_nlp`, its faces
chosen and checked by :mod:`aerocomm_cli.methods._transcription_faces`, and its points (guesses,
solutions) are :mod:`aerocomm_cli.methods.guesses`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from aerocomm_cli.model import prices
from aerocomm_cli.errors import AerocommError, ScenarioError
from aerocomm_cli.limits import max_data_bits
from aerocomm_cli.methods._ipopt import CERTIFICATE_GAP_REL, METIS, NlpResult
from aerocomm_cli.methods.guesses import (Decisions, cruise_guess, decisions_of, perturbed_guess,
                                                           to_solution)
from aerocomm_cli.methods._transcription_faces import face_constraints, initial_faces, violated_faces
from aerocomm_cli.methods._transcription_nlp import ENERGY_SCALE_J, build, structure_key
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.model.solution import Solution, SolverStats

NAME = "transcription"
_MAX_ROUNDS = 30
MAX_TRANSMITTERS = 16
"""The most transmitters a receiver may have: its ``2^n - 1`` faces are enumerated at every
interval (imposed, or checked for violation with lazy faces)."""


def unsuitable(problem: Problem) -> str | None:
    """Why this method cannot solve ``problem``, or None if it can."""
    counts = {receiver: len(problem.incoming(receiver)) for receiver in problem.receivers}
    crowded = max(counts, key=counts.get, default=None)
    if crowded is None or counts[crowded] <= MAX_TRANSMITTERS:
        return None
    n = counts[crowded]
    fixed = all(node.fixed_speed for node in problem.nodes)
    hint = ("; use network" if problem.relaying else "; use mac") if fixed else ""
    return (f"it enumerates the 2^n - 1 capacity-region faces of each receiver at every interval: 2^{n} - 1 for "
            f"the {n} transmitters at {crowded}, at most {MAX_TRANSMITTERS} transmitters per receiver{hint}")


@dataclass
class Outcome:
    """A finished solve: decisions, Ipopt's verdict, and the work it took."""

    decisions: Decisions
    result: NlpResult
    iterations: int
    rounds: int
    faces: int
    build_time_s: float
    lower_bound_J: float | None = None
    """With every speed fixed (convex), a lower bound on the optimum from the multipliers [J]."""


def solve(problem: Problem, warm_start: Solution | None = None) -> Solution:
    """Minimum total energy of the network (global at fixed speeds, local otherwise).

    ``warm_start``: a solution of the same shape; it replaces the fixed-speed stage as the
    first initial guess.
    """
    started = time.perf_counter()
    warm = decisions_of(problem, warm_start) if warm_start is not None else None
    if all(node.fixed_speed for node in problem.nodes):
        outcome = optimize(problem, free_speed=False, guess=warm or cruise_guess(problem))
        _require_converged(outcome)
        outcomes, iterations, spread_J = [outcome], outcome.iterations, 0.0
    else:
        fixed = None if warm is not None else fixed_trajectory_start(problem)  # (convex, exact) the first guess
        iterations = fixed[1] if fixed is not None else 0
        first = warm or (fixed[0] if fixed is not None else cruise_guess(problem))
        starts = [first] + [perturbed_guess(problem, first, seed) for seed in range(1, problem.multistart)]
        alone = single_node_start(problem, first) if warm is None else None
        starts += [alone] if alone is not None else []
        outcomes = [optimize(problem, free_speed=True, guess=start) for start in starts]
        if problem.relaying and warm is None:
            # Every trajectory without relaying is feasible with it, but a local optimum with
            # relaying can be worse than one without: that one competes as one more start.
            outcomes += _without_relaying(problem)
        iterations += sum(o.iterations for o in outcomes)
        converged = [o for o in outcomes if o.result.converged]
        if not converged:
            _require_converged(outcomes[0])
        outcome = min(converged, key=lambda o: o.result.objective)
        spread_J = (max(o.result.objective for o in converged) - outcome.result.objective) * ENERGY_SCALE_J
    stats = SolverStats(
        "ipopt", outcome.result.return_status, iterations, outcome.build_time_s,
        time.perf_counter() - started - outcome.build_time_s, problem.intervals,
        starts=len(outcomes), starts_converged=sum(o.result.converged for o in outcomes),
        objective_spread_J=spread_J, rounds=outcome.rounds,
        face_constraints=outcome.faces,
    )
    solution = to_solution(problem, outcome.decisions, certified_global=False, stats=stats)
    if outcome.lower_bound_J is not None:
        # convex: certified where the energy reported is within the tolerance of the proven bound
        # (|.|: idle rates a hair below 0 clipped may leave the energy a hair under the bound)
        gap_J = abs(solution.total_J - outcome.lower_bound_J)
        certified = outcome.result.status == "optimal" and gap_J <= CERTIFICATE_GAP_REL * max(abs(solution.total_J), 1.0)
        solution = replace(solution, certified_global=certified, stats=replace(stats, duality_gap_J=gap_J))
    # a node without data: its buffer's multiplier is degenerate; priced by a re-solve with a small load, from
    # this solution alone (with free speeds: the local optimum near it)
    return prices.completed(problem, solution, lambda again: solve(replace(again, multistart=1), warm_start=solution),
                            step_share=prices.IPOPT_LOAD_STEP_SHARE)


def _without_relaying(problem: Problem) -> list[Outcome]:
    """The local optimum of ``problem`` with relaying switched off, in ``problem``'s links (idle relay
    links), as a one-element list; empty if that problem is infeasible or Ipopt fails on it."""
    direct = problem.without_relaying()
    if direct is None:
        return []
    fixed = fixed_trajectory_start(direct)
    if fixed is None:
        return []
    free = optimize(direct, free_speed=True, guess=fixed[0])
    if not free.result.converged:
        return []
    idle = np.zeros(problem.intervals)
    decisions = replace(free.decisions,
                        power_W={link: free.decisions.power_W.get(link, idle) for link in problem.links},
                        rate_bps={link: free.decisions.rate_bps.get(link, idle) for link in problem.links})
    return [replace(free, decisions=decisions, iterations=fixed[1] + free.iterations)]


def fixed_trajectory_start(problem: Problem) -> tuple[Decisions, int] | None:
    """The optimum with every node at cruise speed (convex), as the first guess with free speeds, and
    the iterations it took; None where it is not worth a solve (:func:`_cruise_can_deliver`) or fails.

    Solved by the exact method ``auto`` picks for the fixed trajectories (``waterfill``, ``mac``,
    ``ferry``, ``network``): 8 relaying nodes at 200 intervals take about a second by ``network``, 12 s here.
    """
    from aerocomm_cli.methods import ferry, mac, network, waterfill

    if not _cruise_can_deliver(problem):
        return None
    cruise = replace(problem, method="auto", refine=False, nodes=tuple(
        replace(node, speed_min_mps=node.cruise_speed_mps(problem.horizon_s),
                speed_max_mps=node.cruise_speed_mps(problem.horizon_s)) for node in problem.nodes))
    try:
        solution = _start_solved(cruise, (waterfill, mac, ferry, network))
    except AerocommError:  # infeasible at cruise speed, or a solver failure: start from cruise_guess
        return None
    return decisions_of(problem, solution), solution.stats.iterations


def single_node_start(problem: Problem, base: Decisions) -> Decisions | None:
    """``base`` with each free node's speeds from its own optimum alone (its data, its links to access
    points, solved exactly by ``dual``): one more start for a network of two or more free nodes, None
    for fewer (or where no node's own optimum could be found)."""
    from aerocomm_cli.methods import dual, ferry

    free = [node for node in problem.nodes if not node.fixed_speed]
    if len(free) < 2:
        return None
    edges_s = np.linspace(0.0, problem.horizon_s, problem.intervals + 1)
    speeds, found = dict(base.speeds_mps), False
    for node in free:
        direct = tuple(link for link in problem.outgoing(node.id) if problem.is_access_point(link[1]))
        if not direct or node.data_bits <= 0:
            continue
        alone = replace(problem, method="auto", refine=False, nodes=(node,), links=direct)
        try:
            solution = _start_solved(alone, (dual, ferry))
        except AerocommError:  # it cannot deliver its data alone: keep the base speeds
            continue
        flown = np.interp(edges_s, solution.time_s, solution.node(node.id).distance_m)
        speeds[node.id] = np.clip(np.diff(flown) / np.diff(edges_s), node.speed_min_mps, node.speed_max_mps)
        found = True
    return replace(base, speeds_mps=speeds) if found else None


def _start_solved(problem: Problem, preferred: tuple) -> Solution:
    """``problem`` solved as a start (its prices are not used) by the first of the ``preferred`` method
    modules that can solve it, else by this one: the method ``auto`` would choose, where ``preferred``
    are those of its methods before ``transcription`` that can apply to such a problem.

    Raises
    ------
    ScenarioError
        If no method can solve it.
    """
    solver = next((method.solve for method in preferred if method.unsuitable(problem) is None), None)
    if solver is None:
        reason = unsuitable(problem)
        if reason is not None:
            raise ScenarioError("solver.method", f"no method can solve this start ({NAME}: {reason})")
        solver = solve
    with prices.multipliers_only():
        return solver(problem)


def _cruise_can_deliver(problem: Problem) -> bool:
    """False when some node cannot deliver its own data at cruise speed even alone: then the
    fixed-speed problem is infeasible (without relaying) and not worth a solve as a start."""
    if problem.relaying:
        return True
    for node in problem.nodes:
        cruise = node.cruise_speed_mps(problem.horizon_s)
        if node.data_bits > max_data_bits(problem, node, cruise, cruise)[0]:
            return False
    return True


def optimize(
    problem: Problem,
    *,
    free_speed: bool,
    guess: Decisions,
    maximize_load_scale: bool = False,
) -> Outcome:
    """Solve the transcription, adding violated capacity-region faces until none is.

    Parameters
    ----------
    free_speed
        Let nodes with a speed range vary their speed; if False every node flies
        its cruise speed (the problem is then convex).
    guess
        Initial point.
    maximize_load_scale
        Maximize the factor by which every data load is scaled instead of
        minimizing energy (the network's feasibility limit).

    Raises
    ------
    ScenarioError
        At ``nodes``, if a receiver has more than :data:`MAX_TRANSMITTERS` transmitters.
    """
    reason = unsuitable(problem)
    if reason is not None:  # reached without choose(): auto's fallback, the network capacity
        raise ScenarioError("nodes", f"{NAME} cannot solve this scenario: {reason}")
    faces = initial_faces(problem)
    iterations = 0
    build_time_s = 0.0
    for rounds in range(1, _MAX_ROUNDS + 1):
        started = time.perf_counter()
        nlp, objective, extract = build(problem, faces, free_speed, guess, maximize_load_scale)
        build_time_s += time.perf_counter() - started
        # The data loads enter only the constraint bounds, so problems that differ in their
        # loads alone (a data sweep) share the built solver.
        key = None if maximize_load_scale else structure_key(problem, faces, free_speed)
        result = nlp.solve(objective, max_iterations=problem.max_iterations, tolerance=problem.ipopt_tolerance,
                           cache_key=key, ipopt_options=METIS)
        iterations += max(result.iterations, 0)
        decisions = extract(result)
        outcome = Outcome(
            decisions, result, iterations, rounds, face_constraints(faces), build_time_s,
        )
        if not result.converged:
            return outcome
        violated = violated_faces(problem, decisions, faces)
        if not violated:
            if not free_speed and not maximize_load_scale:  # convex, and a relaxation of the full region
                outcome = replace(outcome, lower_bound_J=nlp.lower_bound(objective, result) * ENERGY_SCALE_J)
            return outcome
        for receiver, new in violated.items():
            for face, mask in new.items():
                faces[receiver][face] = faces[receiver].get(face, np.zeros_like(mask)) | mask
        guess = decisions
    return outcome


def fixed_speed_load_scale(problem: Problem) -> tuple[float, Decisions]:
    """The largest common scale of the data loads with every node at cruise speed (convex: global).

    Returns the scale [-] and the maximizing decisions (a start for :func:`free_speed_load_scale`).

    Raises
    ------
    SolverError
        If Ipopt fails.
    """
    outcome = optimize(problem, free_speed=False, guess=cruise_guess(problem), maximize_load_scale=True)
    _require_converged(outcome, "fixed-speed load scale")
    return outcome.decisions.load_scale, outcome.decisions


def free_speed_load_scale(problem: Problem, guess: Decisions | None = None) -> float:
    """The largest common scale of the data loads with the scenario's speed ranges (a local optimum).

    Raises
    ------
    SolverError
        If Ipopt fails.
    """
    outcome = optimize(problem, free_speed=True, guess=guess or cruise_guess(problem), maximize_load_scale=True)
    _require_converged(outcome, "variable-speed load scale")
    return outcome.decisions.load_scale


def _require_converged(outcome: Outcome, what: str = "") -> None:
    """Raise :class:`LocalInfeasibilityError` or :class:`SolverError` unless Ipopt converged."""
    outcome.result.require_converged(f"{NAME}: {what}" if what else NAME)
