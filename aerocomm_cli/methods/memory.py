"""Memory budgets: a problem whose estimated peak memory exceeds the budget is refused before it is built.

The budget is ``solver.memory_limit`` (:attr:`Problem.memory_limit_bytes`) where it is set, else
the memory the machine has available (:func:`available_bytes`). A method's spec may name an
estimate of the peak resident memory its solve will need (``MethodSpec.memory``: here, those of
``network`` and ``transcription``); :func:`check` asks it and raises
:class:`~aerocomm_cli.errors.ScenarioError` at ``solver.memory_limit`` with the estimate, the budget
and what the estimate depends on. A method with no estimate is never refused.

The transcription (:func:`transcription_bytes`)
-----------------------------------------------

Its NLP has, per interval, two unknowns per link (power, rate), and per receiver one constraint per
capacity-region face it imposes (:func:`aerocomm_cli.methods._transcription_faces.initial_faces`): all
``2^n - 1`` for ``n`` transmitters, or with lazy faces (``subset_constraints: lazy``, or ``auto`` above
4 transmitters) the ``n`` singletons and the full set (and without relaying the ``n - 2`` weakest-first
chains), after which every round of the lazy search adds the faces the solution violates. A face of
``j`` links has ``2 j`` Jacobian entries (its powers and rates) and ``j (j + 1) / 2`` Hessian entries
(``log(1 + sum snr)`` couples its powers); each node adds its power budget and its buffer balance.
CasADi's expression graph and its derivatives, Ipopt and the MUMPS factors all grow with those
entries, and every round's solver stays cached (:mod:`aerocomm_cli.methods._ipopt`, up to 8).

The formula::

    peak = 100 MB + 330 B * K * (E_first + 2 * E_last)      (E_last only where lazy faces are added)

``E_first`` counts, per interval, the entries of the first NLP: ``2 j + j (j + 1)`` per face of ``j``
links (its Jacobian, and its Hessian counted twice: the Hessian's expression graph is the larger),
``2 out + in + 2`` per node (power budget and buffer balance). ``E_last`` adds the faces the lazy
search is expected to add (:func:`lazy_faces_added`, of ``0.75 n`` links each): per receiver of ``n``
transmitters and interval ``0.3 * 3.4^(n - 9)`` with relaying and ``2 * 2.2^(n - 8)`` without (where
the weakest-first chains start imposed). With free speeds the NLP part is 4 times as large (speeds
and distances are unknowns that every face depends on, and the solve builds the fixed-speed start,
the free-speed NLP and, with relaying, the one without). The constants are fitted to measured peaks
(docs/methods.md, Memory budgets), which the estimate exceeds; it does not count what a process
already holds from earlier solves (a sweep's cached solvers).
"""

from __future__ import annotations

import math
import os
from aerocomm_cli.errors import ScenarioError
from aerocomm_cli.methods.spec import MethodSpec
from aerocomm_cli.model.problem import Problem

PROCESS_BYTES = 100e6
"""What the process holds besides the NLPs (Python, NumPy, CasADi, the solution and its verification)
[byte]: 65 MB measured before a solve, 87 MB after the smallest."""

BYTES_PER_ENTRY = 330.0
"""Memory per weighted derivative entry of a built NLP (:func:`_face_entries`): CasADi's expression
graph and derivatives, Ipopt's and MUMPS's arrays [byte]."""

FREE_SPEED_FACTOR = 4.0
"""Free speeds: denser faces (positions are unknowns) and more NLPs (fixed-speed start, starts, no relaying)."""

LAZY_ROUNDS_KEPT = 2
"""The NLPs after the first one that the lazy search builds and the solver cache keeps, counted at the
size of the last one (measured: 1 or 2 where any face is added)."""

LAZY_ABOVE_TRANSMITTERS = 4
"""``subset_constraints: auto`` imposes every face up to this many transmitters (:func:`lazy_faces`)."""

ADDED_FACE_SIZE = 0.75
"""The mean size of a face the lazy search adds, as a fraction of the receiver's transmitters."""


def available_bytes() -> float | None:
    """The memory the machine has available for a new process [byte]: ``MemAvailable`` of
    ``/proc/meminfo`` (Linux), else the free physical pages (``os.sysconf``); None when unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024  # kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        pages, page_size = os.sysconf("SC_AVPHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return float(pages * page_size) if pages > 0 and page_size > 0 else None


def format_bytes(size_bytes: float, digits: int = 3) -> str:
    """``4.2e9`` -> ``"4.2 GB"`` (decimal units, as scenarios write them; ``digits`` significant)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if size_bytes >= scale:
            return f"{size_bytes / scale:.{digits}g} {unit}"
    return f"{size_bytes:.0f} B"


# --------------------------------------------------------------------------- the transcription


def lazy_faces(problem: Problem, transmitters: int) -> bool:
    """Whether the transcription searches a receiver's faces lazily rather than imposing them all
    (``subset_constraints``: ``lazy``, or ``auto`` above :data:`LAZY_ABOVE_TRANSMITTERS`)."""
    return problem.subset_constraints == "lazy" or (
        problem.subset_constraints == "auto" and transmitters > LAZY_ABOVE_TRANSMITTERS)


def _face_entries(size: float) -> float:
    """The Jacobian entries (powers and rates: ``2 size``) of one face of ``size`` links and its
    Hessian entries (``log(1 + sum snr)`` couples its powers: ``size (size + 1) / 2``) counted twice:
    the Hessian's expression graph is the larger (the fit of the module docstring)."""
    return 2 * size + size * (size + 1)


def lazy_faces_added(transmitters: int, relaying: bool) -> float:
    """Faces the lazy search adds per receiver and interval (fitted to swarms, module docstring):
    ``0.3 * 3.4^(n - 9)`` with relaying, ``2 * 2.2^(n - 8)`` without (where the weakest-first chains
    are imposed from the start), at most every face not imposed from the start."""
    if transmitters < 3:
        return 0.0
    added = 0.3 * 3.4 ** (transmitters - 9) if relaying else 2.0 * 2.2 ** (transmitters - 8)
    start = transmitters + 1 + (0 if relaying else transmitters - 2)
    return min(added, 2.0 ** transmitters - 1 - start)


def transcription_entries(problem: Problem) -> tuple[float, float, float, float]:
    """Per interval: Jacobian and Hessian entries of the first NLP and of the last one the lazy
    search is expected to build, and the faces of each (:func:`lazy_faces_added`)."""
    first = last = faces_first = faces_last = 0.0
    for receiver in problem.receivers:
        count = len(problem.incoming(receiver))
        if lazy_faces(problem, count):
            chains = range(2, count) if not problem.relaying else range(0)
            faces = count + (1 if count else 0) + len(chains)
            entries = count * _face_entries(1) + (_face_entries(count) if count else 0.0)
            entries += sum(_face_entries(size) for size in chains)
            added = lazy_faces_added(count, problem.relaying)
        else:
            faces = 2 ** count - 1
            entries = sum(math.comb(count, size) * _face_entries(size) for size in range(1, count + 1))
            added = 0.0
        first += entries
        faces_first += faces
        last += entries + added * _face_entries(max(ADDED_FACE_SIZE * count, 1))
        faces_last += faces + added
    for node in problem.nodes:  # the power budget and the buffer balance (rates in and out, two buffers)
        outgoing, incoming = len(problem.outgoing(node.id)), len(problem.incoming(node.id))
        nodes_entries = 2 * outgoing + incoming + 2
        first += nodes_entries
        last += nodes_entries
    return first, last, faces_first, faces_last


def transcription_bytes(problem: Problem) -> float:
    """The peak resident memory of a transcription solve [byte] (the module docstring's formula)."""
    first, last, faces_first, faces_last = transcription_entries(problem)
    rounds = LAZY_ROUNDS_KEPT if faces_last > faces_first else 0
    nlp = BYTES_PER_ENTRY * problem.intervals * (first + rounds * last)
    if any(not node.fixed_speed for node in problem.nodes):
        nlp *= FREE_SPEED_FACTOR
    return PROCESS_BYTES + nlp


def transcription_size(problem: Problem) -> str:
    """What :func:`transcription_bytes` depends on, in words."""
    _, _, faces_first, faces_last = transcription_entries(problem)
    K = problem.intervals
    text = (f"{len(problem.links)} links x {K} intervals, {faces_first * K:,.0f} capacity-region faces"
            + (f" growing to about {faces_last * K:,.0f} in the lazy rounds" if faces_last > faces_first else ""))
    if any(not node.fixed_speed for node in problem.nodes):
        text += ", free speeds"
    return text


def transcription_estimate(problem: Problem) -> tuple[float, str]:
    """``transcription``'s peak resident memory [byte] (:func:`transcription_bytes`) and what it
    depends on (:func:`transcription_size`)."""
    return transcription_bytes(problem), transcription_size(problem)


# --------------------------------------------------------------------------- network


def network_estimate(problem: Problem) -> tuple[float, str]:
    """``network``'s peak resident memory of a solve [byte], ``200 MB + 2 kB * links * intervals`` with
    every link counted (the prices may call all of them in), and what it depends on."""
    return (200e6 + 2e3 * len(problem.links) * problem.intervals,
            f"{len(problem.links)} links x {problem.intervals} intervals")


# --------------------------------------------------------------------------- the check


def budget(problem: Problem) -> tuple[float | None, bool]:
    """``solver.memory_limit`` where it is set (the user may know of swap, or of other work on the
    machine), else the available memory [byte] (None: unknown); and whether it is the limit."""
    if problem.memory_limit_bytes is not None:
        return problem.memory_limit_bytes, True
    return available_bytes(), False


def check(problem: Problem, spec: MethodSpec) -> None:
    """Refuse ``problem`` before the method of ``spec`` builds anything if its estimated memory exceeds the budget.

    Raises
    ------
    ScenarioError
        At ``solver.memory_limit``, in one line: the estimate, the budget, what the estimate
        depends on, and what to change.
    """
    if spec.memory is None:
        return
    need, size_text = spec.memory(problem)
    allowed, is_limit = budget(problem)
    if allowed is None or need <= allowed:
        return
    digits = next(d for d in range(3, 17) if format_bytes(need, d) != format_bytes(allowed, d) or d == 16)
    if is_limit:
        allowed_text = f"the budget of {format_bytes(allowed, digits)} (solver.memory_limit)"
        hint = "use fewer intervals (solver.intervals) or fewer links, or raise solver.memory_limit"
    else:
        allowed_text = f"the {format_bytes(allowed, digits)} the machine has available"
        hint = ("use fewer intervals (solver.intervals) or fewer links, a machine with more memory, or set "
                "solver.memory_limit")
    raise ScenarioError("solver.memory_limit", f"{spec.name} would need an estimated {format_bytes(need, digits)} of "
                        f"memory ({size_text}), more than {allowed_text}: {hint}")
