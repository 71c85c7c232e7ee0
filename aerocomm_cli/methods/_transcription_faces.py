"""``transcription``'s capacity-region faces: those the NLP starts with, and those a solution violates.

A receiver with n transmitters has ``2^n - 1`` faces; the NLP imposes a set of them per interval
(:data:`Faces`), starting from :func:`initial_faces` and adding, round by round, those a solution
violates where they are not imposed yet (:func:`violated_faces`). The method is described in
:mod:`aerocomm_cli.methods.transcription`.
"""

from __future__ import annotations

import numpy as np

from aerocomm_cli.core import physics
from aerocomm_cli.methods.guesses import Decisions, to_solution
from aerocomm_cli.methods.memory import lazy_faces
from aerocomm_cli.model.link_gains import midpoint_gains
from aerocomm_cli.model.problem import Problem
from aerocomm_cli.core.polymatroid import FACE_TOLERANCE_REL, subset_masks
from aerocomm_cli.model.solution import SolverStats, received_snr

_FACES_PER_CHUNK = 2048
"""Faces scanned at once by the lazy search (its arrays are faces x intervals)."""


Faces = dict[str, dict[tuple[int, ...], np.ndarray]]
"""Per receiver: capacity-region face (indices into its incoming links) -> intervals where it is imposed."""


def initial_faces(problem: Problem) -> Faces:
    """Faces of each receiver's capacity region to start with.

    Lazy: at every interval the singletons and the full set; without relaying also the
    chain of the weakest j transmitters at cruise positions (j = 2 .. n-1): without
    binding power limits the least-energy point decodes the weakest last (the cost of
    interference falls on the strongest), so those are the faces that bind and the
    rest are rarely violated. Otherwise all 2^n - 1 faces at every interval.
    """
    everywhere = np.ones(problem.intervals, dtype=bool)
    faces: Faces = {}
    for receiver in problem.receivers:
        incoming = list(problem.incoming(receiver))
        count = len(incoming)
        if lazy_faces(problem, count):
            chosen = {(i,) for i in range(count)} | ({tuple(range(count))} if count else set())
            faces[receiver] = {face: everywhere.copy() for face in sorted(chosen)}
            if not problem.relaying:  # measured: with relaying the chains add more faces than they save
                for face, where in _weakest_first_chains(problem, receiver, incoming).items():
                    faces[receiver][face] = faces[receiver].get(face, np.zeros_like(everywhere)) | where
        else:
            chosen = {tuple(int(i) for i in np.flatnonzero(mask)) for mask in subset_masks(count)}
            faces[receiver] = {face: everywhere.copy() for face in sorted(chosen)}
    return faces


def _weakest_first_chains(problem: Problem, receiver: str, incoming: list[tuple[str, str]]) -> dict:
    """Per interval, the sets of the j weakest transmitters (by channel gain at cruise positions)."""
    K = problem.intervals
    gains = midpoint_gains(problem, incoming)  # n x K
    weakest_first = np.argsort(gains, axis=0, kind="stable")  # n x K
    chains: dict[tuple[int, ...], np.ndarray] = {}
    for k in range(K):
        for j in range(2, len(incoming)):
            face = tuple(sorted(int(i) for i in weakest_first[:j, k]))
            chains.setdefault(face, np.zeros(K, dtype=bool))[k] = True
    return chains


def face_constraints(faces: Faces) -> int:
    return int(sum(mask.sum() for receiver in faces.values() for mask in receiver.values()))


def violated_faces(problem: Problem, decisions: Decisions, faces: Faces) -> Faces:
    """Faces the solution violates at intervals where the NLP does not impose them yet."""
    stats = SolverStats("ipopt", "", 0, 0.0, 0.0, problem.intervals)
    solution = to_solution(problem, decisions, certified_global=False, stats=stats)
    violated: Faces = {}
    for receiver in problem.receivers:
        incoming, snr = received_snr(problem, solution, receiver)
        if len(incoming) < 2:
            continue
        masks = subset_masks(len(incoming))
        rates = np.array([link.rate_bps for link in incoming])
        limit_bps = FACE_TOLERANCE_REL * problem.bandwidth_Hz
        new = {}
        # In chunks of faces, as verify scans them: 2^16 faces x 400 intervals would be dense arrays of GB.
        for begin in range(0, len(masks), _FACES_PER_CHUNK):
            weights = masks[begin:begin + _FACES_PER_CHUNK].astype(float)
            excess = weights @ rates - physics.capacity_bps(weights @ snr, problem.bandwidth_Hz)
            for row in np.flatnonzero(np.max(excess, axis=1) > limit_bps):
                face = tuple(int(i) for i in np.flatnonzero(weights[row]))
                where = excess[row] > limit_bps
                imposed = faces[receiver].get(face)
                if imposed is not None:
                    where &= ~imposed
                if where.any():
                    new[face] = where
        if new:
            violated[receiver] = new
    return violated
