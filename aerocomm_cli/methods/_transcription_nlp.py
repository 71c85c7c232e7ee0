"""``transcription``'s NLP: the unknowns, constraints and objective of one round, in casadi.

:func:`build` assembles the direct transcription (speeds, distances and thrusts of the free
nodes, powers and rates per link, buffers per node; the imposed faces) scaled for Ipopt, and
returns a function that reads :class:`~aerocomm_cli.methods.guesses.Decisions`
from a result; :func:`structure_key` names what the built solver depends on, for reuse. The
method is described in :mod:`aerocomm_cli.methods.transcription`.
"""

from __future__ import annotations

from dataclasses import replace

import casadi
import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.methods._ipopt import NlpResult, ScaledNlp
from aerocomm_cli.methods.guesses import Decisions
from aerocomm_cli.methods._transcription_faces import Faces
from aerocomm_cli.model.problem import Problem

ENERGY_SCALE_J = 1e3
"""The unit of the NLP's objective [J]."""


def structure_key(problem: Problem, faces: Faces, free_speed: bool) -> tuple:
    """Everything the NLP's expressions depend on: the problem without its data loads, the faces."""
    without_data = replace(problem, name="", nodes=tuple(replace(node, data_bits=0.0) for node in problem.nodes))
    face_key = tuple((receiver, face, mask.tobytes()) for receiver in sorted(faces)
                     for face, mask in sorted(faces[receiver].items()))
    return ("transcription", without_data, face_key, free_speed)


def build(problem: Problem, faces, free_speed: bool, guess: Decisions, maximize_load_scale: bool):
    """Assemble the NLP; returns it, its objective, and a function extracting :class:`Decisions`."""
    K = problem.intervals
    dt_s = problem.horizon_s / K
    nlp = ScaledNlp()
    midpoint: dict[str, object] = {}
    propulsion_J = []
    speed_vars: dict[str, bool] = {}
    for node in problem.nodes:
        free = free_speed and not node.fixed_speed
        speed_vars[node.id] = free
        if not free:
            cruise = node.cruise_speed_mps(problem.horizon_s)
            midpoint[node.id] = node.cell_midpoints_m(K)
            kinetic = physics.kinetic_energy_J(node.mass_kg, cruise) - physics.kinetic_energy_J(
                node.mass_kg, node.initial_speed_mps
            )
            propulsion_J.append(node.cruise_propulsion_J(problem.horizon_s) + kinetic)
            continue
        v0 = node.initial_speed_mps
        speed_scale = v0 if v0 > 0 else node.cruise_speed_mps(problem.horizon_s)  # a rotary node may start in hover
        guess_speed = guess.speeds_mps[node.id]
        speed_lower = np.full(K, node.speed_min_mps)
        speed_upper = np.full(K, node.speed_max_mps)
        if node.final_speed_mps is not None:  # v(T) is the last interval's speed
            speed_lower[-1] = speed_upper[-1] = node.final_speed_mps
        speed = nlp.variable(f"speed:{node.id}", K, scale=speed_scale, lower=speed_lower, upper=speed_upper,
                             guess=np.clip(guess_speed, speed_lower, speed_upper))
        # The distance flown by the end of each interval: 0 at t = 0, the path's length at T.
        distance_lower = np.full(K, 0.0)
        distance_upper = np.full(K, node.path_length_m)
        distance_lower[-1] = node.path_length_m
        distance_end = nlp.variable(f"distance:{node.id}", K, scale=max(node.path_length_m, 1.0),
                                    lower=distance_lower, upper=distance_upper,
                                    guess=np.clip(dt_s * np.cumsum(guess_speed), 0.0, node.path_length_m))
        distance_start = casadi.vertcat(0.0, distance_end[: K - 1])
        nlp.constrain(distance_end - distance_start - dt_s * speed, 0.0, 0.0, scale=speed_scale * dt_s)
        midpoint[node.id] = distance_start + dt_s * speed / 2
        kinetic = physics.kinetic_energy_J(node.mass_kg, speed[K - 1]) - physics.kinetic_energy_J(node.mass_kg, v0)
        if node.thrust_bounded:
            previous = casadi.vertcat(v0, speed[: K - 1])
            balance_N = node.thrust_N(speed, previous, dt_s)
            guess_thrust = node.thrust_N(guess_speed, np.concatenate(([v0], guess_speed[:-1])), dt_s)
            thrust_scale = max(float(physics.drag_force_N(v0, node.parasitic_drag, node.induced_drag)), 1.0)
            thrust = nlp.variable(f"thrust:{node.id}", K, scale=thrust_scale, lower=node.thrust_min_N,
                                  upper=node.thrust_max_N, guess=np.clip(guess_thrust, node.thrust_min_N,
                                                                         node.thrust_max_N))
            nlp.constrain(thrust - balance_N, 0.0, 0.0, scale=thrust_scale)
            propulsion_J.append(dt_s * casadi.sum1(thrust * speed))
        else:
            propulsion_J.append(dt_s * casadi.sum1(node.interval_power_W(speed)) + kinetic)

    largest_scale = min((node.buffer_bits / node.data_bits for node in problem.nodes if node.data_bits > 0),
                        default=np.inf)  # a load cannot exceed its buffer
    load_scale = (
        nlp.variable("load_scale", 1, scale=1.0, lower=0.0, upper=largest_scale,
                     guess=min(guess.load_scale, largest_scale))
        if maximize_load_scale else 1.0
    )
    power, rate, snr = {}, {}, {}
    for link in problem.links:
        source = problem.node(link[0])
        power[link] = nlp.variable(f"power:{link}", K, scale=source.max_power_W, lower=0.0,
                                   upper=source.max_power_W, guess=guess.power_W[link])
        gain = problem.link_gain(link[0], link[1], midpoint[link[0]], midpoint.get(link[1], 0.0))
        # at fixed positions the singleton face bounds the rate by that of full power (for the certificate)
        largest_bps = (physics.capacity_bps(gain * source.max_power_W / problem.noise_power_W, problem.bandwidth_Hz)
                       if isinstance(gain, (float, np.ndarray)) else None)
        rate[link] = nlp.variable(f"rate:{link}", K, scale=problem.bandwidth_Hz, lower=0.0, upper=np.inf,
                                  guess=guess.rate_bps[link], implied_upper=largest_bps)
        snr[link] = gain * power[link] / problem.noise_power_W
    for node in problem.nodes:
        outgoing = [link for link in problem.links if link[0] == node.id]
        if len(outgoing) > 1:
            nlp.constrain(sum(power[link] for link in outgoing), -np.inf, node.max_power_W, scale=node.max_power_W)
    for receiver in problem.receivers:
        incoming = problem.incoming(receiver)
        for face, where in faces[receiver].items():
            members = [incoming[i] for i in face]
            bound = physics.capacity_bps(sum(snr[link] for link in members), problem.bandwidth_Hz)
            slack = bound - sum(rate[link] for link in members)
            if not where.all():
                slack = slack[np.flatnonzero(where).tolist()]
            nlp.constrain(slack, 0.0, np.inf, scale=problem.bandwidth_Hz)
    data_scale = problem.bandwidth_Hz * problem.horizon_s  # what one band carries in the horizon [bit]
    for node in problem.nodes:
        if not problem.outgoing(node.id) and not problem.incoming(node.id):
            continue  # no links at all: the routes check gave it no data
        # a node that receives but cannot send holds what it receives: its buffer keeps it at 0
        sent = sum((rate[link] for link in problem.outgoing(node.id)), casadi.MX.zeros(K))
        if not problem.incoming(node.id):
            # A buffer that receives nothing only drains: 0 <= s <= M holds once it empties at T.
            if maximize_load_scale:
                nlp.constrain(dt_s * casadi.sum1(sent) - node.data_bits * load_scale, 0.0, 0.0, scale=data_scale)
            else:  # the load as a bound, not in the expression: see structure_key
                nlp.constrain(dt_s * casadi.sum1(sent), node.data_bits, node.data_bits, scale=data_scale,
                              name=f"data:{node.id}")
            continue
        received = sum(rate[link] for link in problem.incoming(node.id))
        upper = np.full(K, node.buffer_bits)
        upper[-1] = 0.0
        guess_sent = sum((guess.rate_bps[link] for link in problem.outgoing(node.id)), np.zeros(K))
        guess_buffer = np.clip(node.data_bits - dt_s * np.cumsum(guess_sent), 0.0, node.buffer_bits)
        buffer = nlp.variable(f"buffer:{node.id}", K, scale=data_scale, lower=0.0, upper=upper, guess=guess_buffer)
        initial = np.zeros(K)
        if maximize_load_scale:
            previous = casadi.vertcat(node.data_bits * load_scale, buffer[: K - 1])
        else:  # s_1 - dt (received - sent) = D: the load as a bound
            previous = casadi.vertcat(0.0, buffer[: K - 1])
            initial[0] = node.data_bits
        nlp.constrain(buffer - previous - dt_s * (received - sent), initial, initial, scale=data_scale,
                      name=f"buffer:{node.id}")  # the first row's bound is the load

    if maximize_load_scale:
        objective = -load_scale
    else:
        transmit_J = dt_s * sum(casadi.sum1(power[link]) for link in problem.links)
        objective = (transmit_J + sum(propulsion_J)) / ENERGY_SCALE_J

    def extract(result: NlpResult) -> Decisions:
        speeds = {}
        for node in problem.nodes:
            if speed_vars[node.id]:
                speeds[node.id] = np.clip(nlp.value(result, f"speed:{node.id}"), node.speed_min_mps, node.speed_max_mps)
            else:
                speeds[node.id] = np.full(K, node.cruise_speed_mps(problem.horizon_s))
        powers = {link: np.clip(nlp.value(result, f"power:{link}"), 0.0, problem.node(link[0]).max_power_W)
                  for link in problem.links}
        rates = {link: np.maximum(nlp.value(result, f"rate:{link}"), 0.0) for link in problem.links}
        scale = float(nlp.value(result, "load_scale")[0]) if maximize_load_scale else 1.0
        multipliers_J_per_bit = None
        if not maximize_load_scale and len(result.lam_g):  # the objective is in kJ; it grows by -lam per unit bound
            multipliers_J_per_bit = {node.id: -ENERGY_SCALE_J * float(nlp.multiplier(
                result, f"data:{node.id}" if not problem.incoming(node.id) else f"buffer:{node.id}")[0])
                for node in problem.nodes if problem.outgoing(node.id)}
        return Decisions(speeds, powers, rates, scale, multipliers_J_per_bit)

    return nlp, objective, extract
