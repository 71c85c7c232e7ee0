"""Flying a policy through one run's world: the closed loop, the plan flown blindly, the clairvoyant.

The world is discrete, as the plans are, so that the three policies are compared on one
model of the truth:

* with one moving node free to vary its speed (``dual``, ``ferry``, ``position``), the
  world is the plan's K equal cells of path: cell k is flown at one speed and one power
  per link, taking ``cell length / flown speed``;
* otherwise it is K equal intervals of time ``T / K``: every node flies one speed and
  one power per link on each.

On each step a node flies the commanded speed plus the run's speed error, clipped to its
envelope ``[v_min, v_max]`` narrowed to the speeds from which the end of its path can still be
reached at T (:mod:`.envelope`): every flight ends at the end of its path at T, its last step
flown at the one speed that gets there. A fixed-speed node's envelope is its one speed, so it
flies its trajectory exactly. A rotary node that may hover flies a step's mean speed (hover, then
its hull's knot), paid at the plans' hull; it holds its position while it hovers, so the speed
error errs only its flight at the knot (:func:`_hovering_with_error`). Every link carries what the true channel gives the commanded
powers: at a receiver the planned rates are scaled by the largest factor that keeps them
inside the true capacity region (one link alone: exactly the Shannon rate of its power on the
true gain). A node never sends more than its buffer holds: when it empties, it stops sending
for the rest of the step (its energy and rates scale down).

Policies:

* ``open-loop``: the nominal plan, flown as scheduled;
* ``closed-loop``: at every replan instant (the first step boundary at or after each
  multiple of ``replan_every``) the rest of the mission is re-solved from the measured
  state (distances, speeds, buffers) on the estimator's model, warm-started from the
  previous plan; a rest that cannot be delivered switches to the plan that delivers the
  most it can (full power), recorded as an infeasible replan. Once the estimator has seen
  the model err, every plan keeps the last replan period free (it must deliver the rest
  before it), and in that period the controller sends what is left at full power: the
  last step is flown open loop, so only a plan that leaves room can make up a shortfall.
  A network whose capacity takes an NLP is not replanned on its last step (the NLPs need two
  intervals): its last replan period starts at least two steps before the end;
* ``clairvoyant``: the optimum on the true channel, known in advance, flown exactly (knowing
  the speed error, it commands the plan's speed minus it). Every policy's flight lies in the
  envelope and ends at the end of its path at T, so it is a trajectory the clairvoyant could
  have flown: its energy is a lower bound for every policy that delivers everything.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from aerocomm_cli.core import geometry, polymatroid
from aerocomm_cli.errors import AerocommError
from aerocomm_cli.core.gain_map import GainMap, ratio_to_db
from aerocomm_cli.model.problem import NodeSpec, Problem
from aerocomm_cli.scenario.schema import Simulation
from aerocomm_cli.analysis.simulation import envelope
from aerocomm_cli.analysis.simulation.estimator import GainEstimator
from aerocomm_cli.analysis.simulation.plans import capacity_scale, exact_capacity, make_up_plan, plan_or_capacity
from aerocomm_cli.analysis.simulation.truth import Realization
from aerocomm_cli.model.solution import Solution, propulsion_J
from aerocomm_cli.verification.verify import ENUMERATED_TRANSMITTERS

POLICIES = ("open-loop", "closed-loop", "clairvoyant")

_SENDING_BPS = 1e-9
"""A planned rate below this [bit/s] is no rate (the capacity-region scaling ignores it)."""
_REGION_TOLERANCE_REL = 1e-6
"""Rates may exceed a capacity-region face by this fraction of the band (interior-point plans leave a few
bit/s where the exact optimum has none) before the world scales the receiver's rates down."""


@dataclass
class Flight:
    """What one policy did in one run, on the world's steps (see the module docstring).

    Attributes
    ----------
    policy : str
    time_s : ndarray
        n+1 step boundaries [s].
    distance_m, speed_mps, buffer_bits : dict[str, ndarray]
        Per node, n+1 values: the distance flown along its whole path [m], the initial speed
        then the flown speed of each step [m/s], the data held [bit].
    power_W, rate_bps : dict[str, ndarray]
        Per link (``U1->AP``), n values: the power sent [W] and the rate carried [bit/s].
    data_bits, delivered_bits : float
        The data to offload and what reached an access point [bit].
    transmit_J, propulsion_J : float
    replan_latency_s : list[float]
        Wall time of each replan (closed loop) [s].
    infeasible_replans : int
        Replans whose rest could not be delivered (switched to the capacity plan).
    failed_replans : int
        Replans no method could make (the flight went on with the previous plan).
    demand_over_capacity : float
        The data over the most the true world could deliver at full power (clairvoyant only; NaN otherwise).
    measured_offset_dB : dict[str, ndarray]
        Per link, n values: the ``measured-gain`` estimator's measurement on each step, the true gain
        over the model's plus the measurement noise [dB]; NaN where the link sent nothing (closed
        loop with ``measured-gain`` only; empty otherwise).
    """

    policy: str
    time_s: np.ndarray
    distance_m: dict[str, np.ndarray]
    speed_mps: dict[str, np.ndarray]
    buffer_bits: dict[str, np.ndarray]
    power_W: dict[str, np.ndarray]
    rate_bps: dict[str, np.ndarray]
    data_bits: float
    delivered_bits: float
    transmit_J: float
    propulsion_J: float
    replan_latency_s: list[float] = field(default_factory=list)
    infeasible_replans: int = 0
    failed_replans: int = 0
    demand_over_capacity: float = math.nan
    measured_offset_dB: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def total_J(self) -> float:
        return self.transmit_J + self.propulsion_J

    @property
    def delivered_fraction(self) -> float:
        return self.delivered_bits / self.data_bits if self.data_bits > 0 else 1.0

    @property
    def shortfall_bits(self) -> float:
        return max(self.data_bits - self.delivered_bits, 0.0)

    @property
    def replans(self) -> int:
        return len(self.replan_latency_s)

    def __repr__(self) -> str:
        return (f"<Flight {self.policy}: {len(self.time_s) - 1} steps, {self.total_J / 1e3:.2f} kJ, delivered "
                f"{self.delivered_fraction:.1%}, {self.replans} replans>")


def position_world(problem: Problem) -> bool:
    """True when the world is the cells of one moving node's path (one mover, free to vary its speed)."""
    movers = problem.moving_nodes
    return len(movers) == 1 and not movers[0].fixed_speed


def fly(problem: Problem, nominal: Solution, realization: Realization, simulation: Simulation, policy: str) -> Flight:
    """Fly ``policy`` through ``realization``'s world (see the module docstring)."""
    world = _World(problem, realization, simulation, nominal)
    if policy == "open-loop":
        return world.fly(policy, nominal, replan_every_s=None)
    if policy == "closed-loop":
        return world.fly(policy, nominal, replan_every_s=simulation.replan_every)
    plan, _ = plan_or_capacity(world.truth, None)
    flight = world.fly(policy, plan, replan_every_s=None, knows_speed_error=True)
    flight.demand_over_capacity = 1.0 / capacity_scale(world.truth)
    return flight


class _World:
    """One run's world and the state of a flight through it."""

    def __init__(self, problem: Problem, realization: Realization, simulation: Simulation, nominal: Solution) -> None:
        self.problem = problem
        self.realization = realization
        self.estimator = simulation.estimator
        self.margin_std = simulation.margin
        self.nominal = nominal
        self.truth = realization.true_problem(problem)
        self.steps = problem.intervals
        self.in_cells = position_world(problem)
        self.mover = problem.moving_nodes[0] if self.in_cells else None
        self.link_names = [f"{s}->{r}" for s, r in problem.links]
        self.last_replan_step = self.steps - 1 if exact_capacity(problem) else self.steps - 2
        self.reserve_step = self._make_up_step(simulation.replan_every)

    # -- flying ------------------------------------------------------------------------------

    def fly(self, policy: str, plan: Solution, replan_every_s: float | None,
            knows_speed_error: bool = False) -> Flight:
        """Fly ``plan`` through the world step by step (see the module docstring).

        Parameters
        ----------
        policy
            The name the flight is recorded under.
        plan
            The plan flown from the start (the nominal, or the clairvoyant's).
        replan_every_s
            The closed loop's replan period [s]; None flies ``plan`` without replanning or measuring.
        knows_speed_error
            The clairvoyant: it cancels the speed error, so it flies its commands.
        """
        problem, steps = self.problem, self.steps
        nodes = problem.nodes
        distance = {node.id: [0.0] for node in nodes}
        speed = {node.id: [node.initial_speed_mps] for node in nodes}
        buffer = {node.id: [node.data_bits] for node in nodes}
        power = {name: np.zeros(steps) for name in self.link_names}
        rate = {name: np.zeros(steps) for name in self.link_names}
        times = [0.0]
        measuring = replan_every_s is not None and self.estimator == "measured-gain"
        estimator = GainEstimator(self.margin_std)
        measured = {name: np.full(steps, np.nan) for name in self.link_names} if measuring else {}
        plan_start = 0
        next_replan_s = replan_every_s
        latencies: list[float] = []
        infeasible = failed = 0
        delivered = 0.0
        for k in range(steps):
            now_s = times[-1]
            make_up = estimator.errors_seen and k >= self.reserve_step
            if next_replan_s is not None and 0 < k <= self.last_replan_step and (
                    now_s >= next_replan_s * (1 - 1e-12) or (make_up and k == self.reserve_step)):
                started = time.perf_counter()
                rest = self._rest(k, now_s, {n: d[-1] for n, d in distance.items()},
                                  {n: v[-1] for n, v in speed.items()}, {n: b[-1] for n, b in buffer.items()},
                                  estimator, reserve=estimator.errors_seen and k < self.reserve_step)
                try:
                    plan, feasible = make_up_plan(rest) if make_up else plan_or_capacity(rest, plan)
                    plan_start = k
                except AerocommError:  # no method could plan the rest: fly on with the last plan
                    feasible = False
                    failed += 1
                latencies.append(time.perf_counter() - started)
                infeasible += not feasible
                while next_replan_s <= now_s * (1 + 1e-12) + 1e-12:
                    next_replan_s += replan_every_s
            index = k - plan_start
            flown = {node.id: self._flown_speed_mps(node, trajectory.speed_mps[index + 1], k, now_s,
                                                    distance[node.id][-1], knows_speed_error)
                     for node, trajectory in zip(nodes, plan.nodes, strict=True)}
            if self.in_cells:
                cell_m = self.mover.path_length_m / steps
                duration_s = cell_m / flown[self.mover.id]
                start_m = {node.id: 0.0 if node.static else k * cell_m for node in nodes}
                end_m = {node.id: 0.0 if node.static else (k + 1) * cell_m for node in nodes}
            else:
                duration_s = problem.horizon_s / steps
                start_m = {node.id: distance[node.id][-1] for node in nodes}
                end_m = {node.id: start_m[node.id] + flown[node.id] * duration_s for node in nodes}
            middle_m = {key: 0.5 * (start_m[key] + end_m[key]) for key in start_m}
            planned_power = {link.source + "->" + link.receiver: link.power_W[index] for link in plan.links}
            planned_rate = {link.source + "->" + link.receiver: link.rate_bps[index] for link in plan.links}
            carried, sent_power, true_gain = self._carry(planned_power, planned_rate, middle_m, duration_s,
                                                        {n: b[-1] for n, b in buffer.items()})
            for link, name in zip(problem.links, self.link_names, strict=True):
                power[name][k], rate[name][k] = sent_power[name], carried[name]
                if measuring and carried[name] > 0:  # a link that sent nothing is not measured
                    model = float(problem.link_gain(link[0], link[1], middle_m[link[0]], middle_m.get(link[1], 0.0)))
                    measured[name][k] = float(ratio_to_db(true_gain[name] / model)) + \
                        self.realization.measurement_noise(link, k)
                    estimator.measure(link, measured[name][k])
            held = {n: b[-1] for n, b in buffer.items()}
            for (source, receiver), name in zip(problem.links, self.link_names, strict=True):
                bits = carried[name] * duration_s
                held[source] -= bits
                if problem.is_access_point(receiver):
                    delivered += bits
                else:
                    held[receiver] += bits
            for node in nodes:
                buffer[node.id].append(max(held[node.id], 0.0))
                speed[node.id].append(0.0 if node.static else flown[node.id])
                distance[node.id].append(0.0 if node.static else end_m[node.id])
            times.append(now_s + duration_s)
        time_s = np.array(times)
        durations_s = np.diff(time_s)
        transmit_J = float(sum(np.sum(power[name] * durations_s) for name in self.link_names))
        propulsion = float(sum(propulsion_J(node, durations_s, np.array(speed[node.id])) for node in nodes))
        return Flight(
            policy=policy, time_s=time_s,
            distance_m={n: np.array(v) for n, v in distance.items()},
            speed_mps={n: np.array(v) for n, v in speed.items()},
            buffer_bits={n: np.array(v) for n, v in buffer.items()},
            power_W=power, rate_bps=rate,
            data_bits=float(sum(node.data_bits for node in nodes)), delivered_bits=delivered,
            transmit_J=transmit_J, propulsion_J=propulsion, replan_latency_s=latencies, infeasible_replans=infeasible,
            failed_replans=failed, measured_offset_dB=measured,
        )

    def _flown_speed_mps(self, node: NodeSpec, commanded_mps: float, step: int, now_s: float, along_m: float,
                         knows_speed_error: bool) -> float:
        """The speed ``node`` flies on ``step`` [m/s] (:mod:`.envelope`): the commanded speed plus the
        run's speed error (none for a node that knows it), clipped to the node's envelope narrowed to
        the speeds from which the end of its path is still reached at T. A fixed-speed node's envelope
        is its one speed; a static node flies none.

        ``now_s`` is the step's start [s] and ``along_m`` where the node then is along its path [m].
        """
        if node.static:
            return 0.0
        if node.fixed_speed:
            return node.speed_min_mps
        problem = self.problem
        time_left_s = problem.horizon_s - now_s
        if self.in_cells:
            low, high = envelope.cell_speed_range_mps(node.path_length_m / self.steps, self.steps - step,
                                                      time_left_s, node.speed_min_mps, node.speed_max_mps,
                                                      node.final_speed_mps)
        else:
            low, high = envelope.step_speed_range_mps(problem.horizon_s / self.steps, self.steps - step,
                                                      node.path_length_m - along_m, node.speed_min_mps,
                                                      node.speed_max_mps, node.final_speed_mps)
        error = 0.0 if knows_speed_error else self.realization.speed_error(node.id, now_s)
        commanded_mps, error = _hovering_with_error(node, commanded_mps, error, self.in_cells)
        return envelope.flown_speed_mps(commanded_mps, error, low, high)

    def _carry(self, planned_power: dict[str, float], planned_rate: dict[str, float], middle_m: dict[str, float],
               duration_s: float, held_bits: dict[str, float]) -> tuple[dict, dict, dict]:
        """Rates the true channel carries for the planned powers, capped by what each source holds.

        Returns rates [bit/s], powers actually sent [W] and the true gains [-], per link name.
        """
        problem, truth = self.problem, self.truth
        gains = {name: float(truth.link_gain(s, r, middle_m[s], middle_m.get(r, 0.0)))
                 for (s, r), name in zip(problem.links, self.link_names, strict=True)}
        carried = {name: 0.0 for name in self.link_names}
        for receiver in problem.receivers:
            names = [f"{s}->{r}" for s, r in problem.incoming(receiver)
                     if planned_power.get(f"{s}->{r}", 0.0) > 0 and planned_rate.get(f"{s}->{r}", 0.0) > _SENDING_BPS]
            if not names:
                continue
            snr = np.array([planned_power[name] * gains[name] / problem.noise_power_W for name in names])
            planned = np.array([planned_rate[name] for name in names])
            scale = _region_scale(planned, snr, problem.bandwidth_Hz)
            for name, value in zip(names, scale * planned, strict=True):
                carried[name] = float(value)
        sent = dict(planned_power)
        # A node that empties its buffer stops sending for the rest of the step; what a relay receives
        # in the step it may forward in it (as the plans' buffers allow), so capping a source caps its
        # relays in turn: one pass per hop.
        for _ in problem.nodes:
            capped = False
            for source in problem.nodes:
                outgoing = [f"{s}->{r}" for s, r in problem.outgoing(source.id)]
                wanted = sum(carried[name] for name in outgoing) * duration_s
                available = max(held_bits[source.id], 0.0) + duration_s * sum(
                    carried[f"{s}->{r}"] for s, r in problem.incoming(source.id))
                if wanted <= available * (1 + 1e-12) or wanted <= 0:
                    continue
                fraction = available / wanted
                for name in outgoing:
                    carried[name] *= fraction
                    sent[name] = sent.get(name, 0.0) * fraction
                capped = True
            if not capped:
                break
        return carried, {name: float(sent.get(name, 0.0)) for name in self.link_names}, gains

    # -- the rest of the mission -------------------------------------------------------------

    def _rest(self, step: int, now_s: float, distance_m: dict[str, float], speed_mps: dict[str, float],
              held_bits: dict[str, float], estimator: GainEstimator, reserve: bool) -> Problem:
        """The rest of the mission from the measured state, on the estimator's model.

        With ``reserve`` (the estimator has seen the model err, and the last replan period is ahead)
        the plan keeps that period free: it must deliver the rest before it, so that the make-up in
        it can send what the channel withheld (the links' gains are nil there in this model).
        """
        problem = self.problem
        cells = self.steps - step
        horizon_s = problem.horizon_s - now_s
        nodes = []
        for node in problem.nodes:
            data = max(held_bits[node.id], 0.0)
            if node.static:
                nodes.append(replace(node, data_bits=data))
                continue
            along = min(distance_m[node.id], node.path_length_m)
            if node.fixed_speed:
                length = node.speed_min_mps * (problem.horizon_s / self.steps) * cells
                nodes.append(replace(node, path=geometry.subpath(node.path, along, length), data_bits=data))
                continue
            length = node.path_length_m - along
            if self.in_cells:
                # a node that may hover (speed.min 0) has no longest time: it can always wait
                horizon_s = float(np.clip(horizon_s, length / node.speed_max_mps, node.longest_time_s(length)))
            else:
                length = float(np.clip(length, node.speed_min_mps * horizon_s, node.speed_max_mps * horizon_s))
            nodes.append(replace(node, path=geometry.subpath(node.path, along, length), data_bits=data,
                                 initial_speed_mps=speed_mps[node.id]))
        scenario_maps = dict(problem.gain_maps)
        if self.estimator != "measured-gain":
            maps = problem.gain_maps
        else:
            reserved_from = self._reserve_start_m(step, distance_m) if reserve else {}
            maps = tuple((link, _reserving(GainMap(offset_dB=estimator.correction_dB(link), under=scenario_maps.get(link)),
                                           reserved_from.get(_moving_end(problem, *link))))
                         for link in problem.links)
        return replace(problem, horizon_s=horizon_s, intervals=cells, nodes=tuple(nodes), gain_maps=maps,
                       refine=False)

    def _make_up_step(self, replan_every_s: float) -> int:
        """The first step of the last replan period: where the nominal plan is ``replan_every_s``
        before the end (in cells: the cell that holds that instant), at least the last step that
        can be replanned (:func:`~.plans.exact_capacity`: the last, or the one before it)."""
        start_s = self.problem.horizon_s - replan_every_s
        if self.in_cells:
            step = int(np.searchsorted(self.nominal.time_s[1:], start_s, side="right"))
        else:
            step = math.floor(start_s / (self.problem.horizon_s / self.steps) + 1e-9)
        return int(np.clip(step, 1, max(self.last_replan_step, 1)))

    def _reserve_start_m(self, step: int, distance_m: dict[str, float]) -> dict[str, float]:
        """Where each moving node will be when the last replan period starts, along its whole path [m]:
        in cells its boundary; in time, a fixed-speed node by its cruise speed, a node free to vary
        its speed where the nominal plan is then."""
        problem, reserve = self.problem, {}
        dt_s = problem.horizon_s / self.steps
        for node, planned in zip(problem.nodes, self.nominal.nodes, strict=True):
            if node.static:
                continue
            if self.in_cells:
                where = self.reserve_step * node.path_length_m / self.steps
            elif node.fixed_speed:
                where = distance_m[node.id] + node.speed_min_mps * (self.reserve_step - step) * dt_s
            else:
                where = float(np.interp(self.reserve_step * dt_s, self.nominal.time_s, planned.distance_m))
            if where > distance_m[node.id]:
                reserve[node.id] = where
        return reserve


def _hovering_with_error(node: NodeSpec, commanded_mps: float, error_mps: float, in_cells: bool) -> tuple[float, float]:
    """The step's mean speed with the speed error in it and the error still to add [m/s]: ``commanded_mps``
    and ``error_mps`` as they are, but for a rotary node that may hover (``speed.min`` 0) commanded below
    its hull's knot, the mean speed it flies (and 0).

    Such a node flies a mean ``v`` by hovering for :meth:`~aerocomm_cli.model.node.NodeSpec.hover_share`
    ``h`` of the step and flying the knot ``v*`` for the rest. It holds its position while it hovers, so
    the error ``e`` errs its flight at the knot only: a step of time covers ``(1 - h) (v* + e)`` per
    second (the mean ``v + (1 - h) e``); a cell of path ``c`` hovers its planned ``h c / v`` and flies
    ``c / (v* + e)`` (the mean ``1 / (1 / v - 1 / v* + 1 / (v* + e))``). A node that hovers a whole step
    stays put; one whose error stops its flight (``v* + e <= 0``) flies 0, which the envelope lifts.
    """
    knot_mps = node.hover_knot_mps
    if error_mps == 0.0 or knot_mps is None or node.speed_min_mps > 0 or commanded_mps >= knot_mps:
        return commanded_mps, error_mps
    flying_mps = knot_mps + error_mps
    if not in_cells:
        return max(commanded_mps + float(1.0 - node.hover_share(commanded_mps)) * error_mps, 0.0), 0.0
    if flying_mps <= 0 or commanded_mps <= 0:
        return 0.0, 0.0
    return 1.0 / (1.0 / commanded_mps - 1.0 / knot_mps + 1.0 / flying_mps), 0.0


_RESERVED_DB = -300.0
"""A link's gain correction where the plan keeps the last replan period free [dB]: nothing is sent there."""


def _reserving(gain_map: GainMap, from_m: float | None) -> GainMap:
    """``gain_map`` with no gain from ``from_m`` on along its moving end's path [m] (None: unchanged)."""
    if from_m is None:
        return gain_map
    return replace(gain_map, distance_m=np.array([0.0, from_m, from_m + 1.0, from_m + 2.0 + 1e9]),
                   table_dB=np.array([0.0, 0.0, _RESERVED_DB, _RESERVED_DB]))


def _moving_end(problem: Problem, source: str, receiver: str) -> str | None:
    """The node whose path a link's map runs along (as in ``Problem.link_gain``), or None if neither end moves."""
    if not problem.node(source).static:
        return source
    if not problem.is_access_point(receiver) and not problem.node(receiver).static:
        return receiver
    return None


def _region_scale(rates_bps: np.ndarray, snr: np.ndarray, bandwidth_Hz: float) -> float:
    """The largest factor that keeps ``rates_bps`` inside the capacity region of ``snr`` [-]:
    ``min_S f(S) / r(S)``, by every face up to :data:`~aerocomm_cli.verification.verify.ENUMERATED_TRANSMITTERS`
    transmitters and by the exact membership check beyond (:mod:`aerocomm_cli.core.polymatroid`).

    A plan's rates lie in its region to the solver's tolerance: a face exceeded by less than
    :data:`_REGION_TOLERANCE_REL` of the band does not scale the others down.
    """
    slack = _REGION_TOLERANCE_REL * bandwidth_Hz
    if len(rates_bps) > ENUMERATED_TRANSMITTERS:
        check = polymatroid.membership(rates_bps, snr, bandwidth_Hz)
        scale = float(np.min(check.tightest))
        return 1.0 if scale < 1.0 and check.excess_bps <= slack else scale
    masks = polymatroid.subset_masks(len(rates_bps))
    capacity = bandwidth_Hz * np.log2(1.0 + masks @ snr)
    wanted = masks @ rates_bps
    return float(np.min(np.where(capacity >= wanted, capacity / wanted, np.minimum(1.0, (capacity + slack) / wanted))))
