"""Velocity Verlet for disks with the contact law of :mod:`dem.contact`, jitted end to end.

How the velocity-dependent forces enter: a step from t to t + dt is

    v_half = v + (dt/2) a(t)
    x(t + dt) = x + dt v_half
    v_pred = v_half + (dt/2) a(t)            (= v + dt a(t), the predicted velocity)
    a(t + dt) = F(x(t + dt), v_pred, w_pred) / m + g
    v(t + dt) = v_half + (dt/2) a(t + dt)

(and the same for spins with torques). The damping terms of Eqs. 2.1-2.2 see the *predicted*
full-step velocity, not the half-step one: with the paper's gamma_n = 100 the half-step
velocity lags by dt/2 and biases the restitution coefficient at first order in dt.

The compiled step contains only what the scene uses: a frictionless law (mu = 0 or
gamma_s = 0) compiles without slip velocities, torques and spin updates, and the cut of
attractive normal forces is compiled in or out.

Threads: with ``chunks > 1`` the rows of the half list are cut into that many particle ranges
holding about equal numbers of pairs. In one parallel pass each chunk computes the whole force
and torque on the disks of its range and kicks them (the forces read only positions and
predicted velocities, which the kick leaves alone); in a second, it drifts them. A pair whose
disks lie in two chunks is computed by both, each adding only to its own disk, and each disk
receives its terms in the serial loop's order (:func:`incoming_pairs`): the pairs of earlier
chunks' rows, its chunk's rows, then later chunks' rows. The kicks and drifts are the serial
kernel's expressions, compiled apart as they are there (fused into one loop, the compiler
shares the kick's and the drift's acceleration and rounds differently). So a chunked run is
the serial run bit for bit, on any number of chunks and threads: no buffers, no reduction,
and one thread runs the serial kernel itself. The pairs that cross a chunk boundary, about
1 % of them at 2 chunks of a 5000-grain pile, are the only work done twice.

A writer's scan: the silo discharge's writer (exits and window frames) has work on a few of
its every-4th steps only; the steps between its calls stay in the kernel, which tests
:func:`dem.measure.discharge.scan_due` on those steps and returns (``SCAN_DUE``) at the first
where it holds. A return to Python every 4 steps cost the quick-scale discharge 10-15 %, more
than the Python it ran: the kernel measured 14-23 % slower in 4-step calls than in long ones.
``scan = (first_step, every, *arguments of scan_due)``; ``every = 0``: no scan.

Shared cores: OpenMP's wait policy is chosen from the machine's load when superstat is
imported (see :mod:`superstat`), and a chunked :class:`~dem.simulation.Simulation` picks one
thread or numba's count from its own measured step times; neither changes a result.
"""

import math
from functools import cache

import numpy as np
from numba import njit, prange

from .contact import normal_force_eq_2_1, slip_velocity_eq_2_3, tangential_force_eq_2_2
from .measure.discharge import scan_due

DONE, NEEDS_REBUILD, OVERLAP_TOO_LARGE, NOT_FINITE, STEP_TOO_LONG, SCAN_DUE = 0, 1, 2, 3, 4, 5
APART, TOUCHING, TOO_DEEP = 0, 1, 2  # a pair's contact (:func:`_pair`)
# fastmath without 'nnan'/'ninf': the NaN and overlap checks must survive optimisation.
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


def balanced_chunks(start: np.ndarray, chunks: int) -> np.ndarray:
    """Particle bounds of ``chunks`` ranges with about equal numbers of list entries."""
    targets = np.linspace(0, start[-1], chunks + 1)
    bounds = np.searchsorted(start, targets).astype(np.int64)
    bounds[0], bounds[-1] = 0, len(start) - 1
    return np.maximum.accumulate(bounds)


@njit(cache=True)
def incoming_pairs(start, partners, bounds):
    """The pairs each chunk computes for its disks in other chunks' rows, in row order.

    Chunk c's entries are ``offsets[c]:offsets[c + 1]``, each a row ``rows[e]`` outside c's
    range ``bounds[c]:bounds[c + 1]`` and the index ``index[e]`` in ``partners`` of a
    partner inside it; ``split[c]`` is the first entry whose row lies after the range.
    ``cut[c]``: the first of c's own rows with a partner outside its range (the rows before
    need no test of where their partners lie; in a cell-sorted list only the last few cell
    rows of a chunk reach into the next)."""
    chunks = bounds.shape[0] - 1
    n = start.shape[0] - 1
    owner = np.empty(n, dtype=np.int64)
    for c in range(chunks):
        owner[bounds[c] : bounds[c + 1]] = c
    offsets = np.zeros(chunks + 1, dtype=np.int64)
    cut = bounds[1:].copy()
    for i in range(n):
        for m in range(start[i], start[i + 1]):
            if owner[partners[m]] != owner[i]:
                offsets[owner[partners[m]] + 1] += 1
                cut[owner[i]] = min(cut[owner[i]], i)
    for c in range(chunks):
        offsets[c + 1] += offsets[c]
    rows = np.empty(offsets[chunks], dtype=np.int64)
    index = np.empty(offsets[chunks], dtype=np.int64)
    split = np.empty(chunks, dtype=np.int64)
    filled = offsets[:chunks].copy()
    for c in range(chunks):  # no entry after the range yet: the split is at the end
        split[c] = offsets[c + 1]
    for i in range(n):  # ascending rows: each chunk's entries come out in row order
        for m in range(start[i], start[i + 1]):
            c = owner[partners[m]]
            if c != owner[i]:
                if i >= bounds[c + 1] and split[c] == offsets[c + 1]:
                    split[c] = filled[c]
                rows[filled[c]], index[filled[c]] = i, m
                filled[c] += 1
    return offsets, split, rows, index, cut


# The functions below take the law's switches as their last arguments.
# The closures of :func:`kernels` pass them the constants they captured, which numba types as
# literals: each variant compiles its own specialisation, with the branches the switches guard
# folded away. The force loops stay functions of their own, called by the step loops: inlined
# into them, the serial step measured about 10 % slower. Last, the switches leave the stack
# layout and so the machine code of the serial force loop as they were when it was a closure
# (with them first, the same instructions shifted by 16 bytes ran about 10 % slower).


@njit(inline="always", fastmath=_FASTMATH)
def _pair(i, j, xi, yi, vxi, vyi, ai, positions, velocities, spins, diameters, k_n, gamma_n,
          gamma_s, mu, limit, frictional, clip_attractive):  # fmt: skip
    """Pair (i, j), given i's position, velocity and diameter: (contact, fx, fy, tangential),
    the force on i (on j, minus it) and Eq. 2.2's force. ``contact``: APART, TOUCHING, or
    TOO_DEEP (an overlap beyond ``limit``, returned in fx)."""
    dx = xi - positions[j, 0]
    dy = yi - positions[j, 1]
    contact = 0.5 * (ai + diameters[j])
    distance2 = dx * dx + dy * dy
    if distance2 >= contact * contact:
        return APART, 0.0, 0.0, 0.0
    distance = math.sqrt(distance2)
    overlap = contact - distance
    if overlap > limit * min(ai, diameters[j]):
        return TOO_DEEP, overlap, 0.0, 0.0
    nx, ny = dx / distance, dy / distance
    dvx = vxi - velocities[j, 0]
    dvy = vyi - velocities[j, 1]
    normal = normal_force_eq_2_1(overlap, dvx * nx + dvy * ny, k_n, gamma_n, clip_attractive)
    fx = normal * nx
    fy = normal * ny
    tangential = 0.0
    if frictional:
        # s = (n_y, -n_x)
        slip = slip_velocity_eq_2_3(dvx * ny - dvy * nx, ai, spins[i], diameters[j], spins[j])
        tangential = tangential_force_eq_2_2(normal, slip, mu, gamma_s)
        fx += tangential * ny
        fy -= tangential * nx
    return TOUCHING, fx, fy, tangential


@njit(inline="always", fastmath=_FASTMATH)
def _pair_row(i, positions, velocities, spins, diameters, start, partners, law, forces,
              torques, limit, low, high, frictional, clip_attractive,
              owned_only):  # fmt: skip
    """Forces of the listed pairs (i, j): added to i and (with opposite sign) to j, or with
    ``owned_only`` to the partners j in ``low:high`` only. Returns (m, overlap): the index in
    ``partners`` of the first pair that overlaps too deep, or -1."""
    k_n, gamma_n, gamma_s, mu = law[0], law[1], law[2], law[3]
    xi, yi = positions[i, 0], positions[i, 1]
    vxi, vyi = velocities[i, 0], velocities[i, 1]
    ai = diameters[i]
    fxi = 0.0
    fyi = 0.0
    ti = 0.0
    for m in range(start[i], start[i + 1]):
        j = partners[m]
        contact, fx, fy, tangential = _pair(i, j, xi, yi, vxi, vyi, ai, positions, velocities,
                                            spins, diameters, k_n, gamma_n, gamma_s, mu,
                                            limit, frictional, clip_attractive)  # fmt: skip
        if contact == APART:
            continue
        if contact == TOO_DEEP:
            return m, fx
        fxi += fx
        fyi += fy
        if frictional:
            ti += 0.5 * ai * tangential
        if not owned_only or low <= j < high:
            forces[j, 0] -= fx
            forces[j, 1] -= fy
            if frictional:
                torques[j] += 0.5 * diameters[j] * tangential
    forces[i, 0] += fxi
    forces[i, 1] += fyi
    if frictional:
        torques[i] += ti
    return -1, 0.0


@njit(cache=True, fastmath=_FASTMATH)
def _compute_forces(positions, velocities, spins, diameters, start, partners, law, forces,
                    torques, limit, frictional, clip_attractive):  # fmt: skip
    """Contact forces and torques of all listed pairs; returns (status, i, j, overlap)."""
    forces[:] = 0.0
    if frictional:
        torques[:] = 0.0
    n = positions.shape[0]
    for i in range(n):
        m, overlap = _pair_row(i, positions, velocities, spins, diameters, start, partners,
                               law, forces, torques, limit, 0, n, frictional,
                               clip_attractive, False)  # fmt: skip
        if m >= 0:
            return OVERLAP_TOO_LARGE, i, partners[m], overlap
    return DONE, -1, -1, 0.0


@njit(inline="always", fastmath=_FASTMATH)
def _incoming(first, last, rows, index, positions, velocities, spins, diameters, partners, law,
              forces, torques, limit, frictional, clip_attractive):  # fmt: skip
    """Entries ``first:last`` of :func:`incoming_pairs`: each pair's force added to its
    partner only. Returns the first entry that overlaps too deep and its overlap, or -1."""
    k_n, gamma_n, gamma_s, mu = law[0], law[1], law[2], law[3]
    for e in range(first, last):
        i, j = rows[e], partners[index[e]]
        contact, fx, fy, tangential = _pair(i, j, positions[i, 0], positions[i, 1],
                                            velocities[i, 0], velocities[i, 1], diameters[i],
                                            positions, velocities, spins, diameters, k_n,
                                            gamma_n, gamma_s, mu, limit, frictional,
                                            clip_attractive)  # fmt: skip
        if contact == APART:
            continue
        if contact == TOO_DEEP:
            return e, fx
        forces[j, 0] -= fx
        forces[j, 1] -= fy
        if frictional:
            torques[j] += 0.5 * diameters[j] * tangential
    return -1, 0.0


@njit(cache=True, fastmath=_FASTMATH)
def _chunk_forces(low, high, first, split, last, cut, rows, index, positions, velocities,
                  spins, diameters, start, partners, law, forces, torques, limit, frictional,
                  clip_attractive):  # fmt: skip
    """One chunk of the chunked force loop: the forces and torques of disks ``low:high``, each
    to the serial loop's bits, from the incoming entries ``first:split`` of
    :func:`incoming_pairs`, the chunk's own rows (those from ``cut`` with the test of where
    each partner lies) and the entries ``split:last``. Returns the first pair in row order
    that overlaps too deep, (row, index in ``partners``, overlap), or row -1."""
    forces[low:high] = 0.0
    if frictional:
        torques[low:high] = 0.0
    e, overlap = _incoming(first, split, rows, index, positions, velocities, spins, diameters,
                           partners, law, forces, torques, limit, frictional,
                           clip_attractive)  # fmt: skip
    if e >= 0:
        return rows[e], index[e], overlap
    for i in range(low, cut):  # every partner inside the range
        m, overlap = _pair_row(i, positions, velocities, spins, diameters, start, partners, law,
                               forces, torques, limit, low, high, frictional, clip_attractive,
                               False)  # fmt: skip
        if m >= 0:
            return i, m, overlap
    for i in range(cut, high):
        m, overlap = _pair_row(i, positions, velocities, spins, diameters, start, partners, law,
                               forces, torques, limit, low, high, frictional, clip_attractive,
                               True)  # fmt: skip
        if m >= 0:
            return i, m, overlap
    e, overlap = _incoming(split, last, rows, index, positions, velocities, spins, diameters,
                           partners, law, forces, torques, limit, frictional,
                           clip_attractive)  # fmt: skip
    if e >= 0:
        return rows[e], index[e], overlap
    return -1, -1, 0.0


@njit(cache=True)
def _first_problem(problems, partners):
    """The serial loop's report among the chunks' ``problems``: the first in (row, index)
    order; (status, i, j, overlap)."""
    first = -1
    for c in range(problems.shape[0]):
        if problems[c, 0] >= 0 and (first < 0 or (problems[c, 0], problems[c, 1])
                                    < (problems[first, 0], problems[first, 1])):  # fmt: skip
            first = c
    if first < 0:
        return DONE, -1, -1, 0.0
    return (OVERLAP_TOO_LARGE, int(problems[first, 0]), partners[int(problems[first, 1])],
            problems[first, 2])  # fmt: skip


@njit(inline="always")
def _drift(i, positions, velocities, spins, forces, torques, predicted, predicted_spins,
           reference, inverse_mass, inverse_inertia, gx, gy, dt, half,
           frictional):  # fmt: skip
    """First half kick and drift of disk i; returns its squared displacement since the
    list build and its squared drift speed (this step moves it by dt times that speed)."""
    ax = forces[i, 0] * inverse_mass[i] + gx
    ay = forces[i, 1] * inverse_mass[i] + gy
    vx = velocities[i, 0] + half * ax
    vy = velocities[i, 1] + half * ay
    velocities[i, 0], velocities[i, 1] = vx, vy
    positions[i, 0] += dt * vx
    positions[i, 1] += dt * vy
    predicted[i, 0] = vx + half * ax
    predicted[i, 1] = vy + half * ay
    if frictional:
        alpha = torques[i] * inverse_inertia[i]
        spins[i] += half * alpha
        predicted_spins[i] = spins[i] + half * alpha
    ddx = positions[i, 0] - reference[i, 0]
    ddy = positions[i, 1] - reference[i, 1]
    return ddx * ddx + ddy * ddy, vx * vx + vy * vy


@njit(inline="always")
def _drift_check(i, positions, velocities, reference):
    """:func:`_drift`'s two returns for disk i, after its drift."""
    ddx = positions[i, 0] - reference[i, 0]
    ddy = positions[i, 1] - reference[i, 1]
    return ddx * ddx + ddy * ddy, velocities[i, 0] ** 2 + velocities[i, 1] ** 2


@njit(cache=True, fastmath=_FASTMATH)  # the drift's flags: the same speeds to the bit
def _first_failed(positions, velocities, reference, mobile, fastest_allowed2):
    """The first mobile disk whose drift was not finite or too long (called only on an
    error, to name the disk the serial kernel names)."""
    for i in range(positions.shape[0]):
        moved2, speed2 = _drift_check(i, positions, velocities, reference)
        if mobile[i] and not (moved2 < 1e300 and speed2 <= fastest_allowed2):
            return i
    return 0


@njit(inline="always")
def _scan_due_now(scan, steps, positions):
    """Whether the writer's scan (see the module docstring) has work after ``steps`` steps of
    this call."""
    every = scan[1]
    return (every > 0 and (scan[0] + steps) % every == 0
            and scan_due(scan[2], positions, scan[3], scan[4], scan[5], scan[6], scan[7],
                         scan[8], scan[9]))  # fmt: skip


@njit(inline="always")
def _kick(i, velocities, spins, forces, torques, inverse_mass, inverse_inertia, gx, gy, half,
          frictional):  # fmt: skip
    velocities[i, 0] += half * (forces[i, 0] * inverse_mass[i] + gx)
    velocities[i, 1] += half * (forces[i, 1] * inverse_mass[i] + gy)
    if frictional:
        spins[i] += half * torques[i] * inverse_inertia[i]


# The parallel loops below call these range functions, compiled as plain functions: the same
# loops written inside a parallel loop's body ran 1.4-1.5x slower on one thread (measured on
# the kick and drift: 33.6 against 23.1 us for 5000 disks).
@njit(cache=True, fastmath=_FASTMATH)
def _kick_range(low, high, velocities, spins, forces, torques, inverse_mass, inverse_inertia,
                mobile, gx, gy, half, frictional):  # fmt: skip
    """The closing kick of the mobile disks ``low:high``."""
    for i in range(low, high):
        if mobile[i]:
            _kick(i, velocities, spins, forces, torques, inverse_mass, inverse_inertia, gx, gy,
                  half, frictional)  # fmt: skip


@njit(cache=True, fastmath=_FASTMATH)
def _drift_range(low, high, positions, velocities, spins, forces, torques, predicted,
                 predicted_spins, reference, inverse_mass, inverse_inertia, mobile, gx, gy, dt,
                 half, frictional):  # fmt: skip
    """:func:`_drift` of the mobile disks ``low:high``; returns their largest squared
    displacement since the list build (inf if one is not finite) and squared drift speed."""
    largest2 = 0.0
    fastest2 = 0.0
    for i in range(low, high):
        if mobile[i]:
            moved2, speed2 = _drift(i, positions, velocities, spins, forces, torques, predicted,
                                    predicted_spins, reference, inverse_mass, inverse_inertia,
                                    gx, gy, dt, half, frictional)  # fmt: skip
            largest2 = max(largest2, moved2) if moved2 < 1e300 else np.inf
            fastest2 = max(fastest2, speed2)
    return largest2, fastest2


@cache
def kernels(frictional: bool, clip_attractive: bool, chunked: bool = False):
    """(compute_forces, advance) compiled for one contact-law variant; ``chunked``: the
    advance of a chunked run (any chunk count: it is read from the bounds).

    Compiled once per machine, not per process: the closures capture nothing but the three
    arguments, and numba's on-disk cache keys a closure by its bytecode and the pickle of
    what it captured (and drops it when this file changes). So the functions they call are
    module-level ones, never closures (a captured dispatcher pickles differently in every
    process). The cache does not see edits to :mod:`dem.contact`, whose contact law is
    inlined here: after one, delete ``dem/__pycache__`` (or point ``NUMBA_CACHE_DIR``
    elsewhere).
    """
    frictional, clip_attractive, chunked = bool(frictional), bool(clip_attractive), bool(chunked)

    @njit(cache=True, fastmath=_FASTMATH)
    def compute_forces(positions, velocities, spins, diameters, start, partners, law, forces,
                       torques, limit):  # fmt: skip
        """Contact forces and torques of all listed pairs; returns (status, i, j, overlap)."""
        return _compute_forces(positions, velocities, spins, diameters, start, partners, law,
                               forces, torques, limit, frictional, clip_attractive)  # fmt: skip

    @njit(cache=True, fastmath=_FASTMATH)
    def advance(positions, velocities, spins, forces, torques, predicted, predicted_spins,
                reference, diameters, inverse_mass, inverse_inertia, mobile, start, partners,
                law, gravity, dt, skin, limit, step_limit, max_steps, pending, scan):  # fmt: skip
        """Up to max_steps steps; stops early when the list needs a rebuild, the writer's
        scan has work (SCAN_DUE, see the module docstring) or on an error.

        Returns (steps completed, status, i, j, overlap or step length). The closing kick of
        one step and the drift of the next share one pass over the disks. ``pending``: the
        drift of the next step was done before a rebuild; the call starts with its forces.
        ``step_limit``: the longest drift allowed in one step (STEP_TOO_LONG beyond).
        """
        n = positions.shape[0]
        half = 0.5 * dt
        allowed2 = (0.5 * skin) ** 2
        fastest_allowed2 = (step_limit / dt) ** 2
        gx, gy = gravity[0], gravity[1]
        steps = 0
        if max_steps <= 0 and not pending:
            return steps, DONE, -1, -1, 0.0
        drifting = not pending
        while True:
            if drifting:
                largest2 = 0.0
                for i in range(n):
                    if mobile[i]:
                        if steps > 0:  # close the previous step first
                            _kick(i, velocities, spins, forces, torques, inverse_mass,
                                  inverse_inertia, gx, gy, half, frictional)  # fmt: skip
                        moved2, speed2 = _drift(i, positions, velocities, spins, forces,
                                                torques, predicted, predicted_spins,
                                                reference, inverse_mass, inverse_inertia, gx,
                                                gy, dt, half, frictional)  # fmt: skip
                        if not moved2 < 1e300:
                            return steps, NOT_FINITE, i, -1, 0.0
                        if speed2 > fastest_allowed2:
                            return steps, STEP_TOO_LONG, i, -1, dt * math.sqrt(speed2)
                        largest2 = max(largest2, moved2)
                if largest2 > allowed2:
                    return steps, NEEDS_REBUILD, -1, -1, 0.0
            drifting = True
            status, bad_i, bad_j, overlap = _compute_forces(
                positions, predicted, predicted_spins, diameters, start, partners, law,
                forces, torques, limit, frictional, clip_attractive,
            )  # fmt: skip
            if status != DONE:
                return steps, status, bad_i, bad_j, overlap
            steps += 1
            due = _scan_due_now(scan, steps, positions)
            if due or steps >= max_steps:
                for i in range(n):
                    if mobile[i]:
                        _kick(i, velocities, spins, forces, torques, inverse_mass,
                              inverse_inertia, gx, gy, half, frictional)  # fmt: skip
                return steps, (SCAN_DUE if due else DONE), -1, -1, 0.0

    @njit(cache=True, parallel=True, fastmath=_FASTMATH)
    def advance_chunked(positions, velocities, spins, forces, torques, predicted,
                        predicted_spins, reference, diameters, inverse_mass, inverse_inertia,
                        mobile, start, partners, law, gravity, dt, skin, limit, step_limit,
                        max_steps, pending, scan, bounds, incoming):  # fmt: skip
        """:func:`advance` on ``chunks`` ranges in parallel: each chunk's forces
        (:func:`incoming_pairs`) and closing kick, then each chunk's drift. The same steps
        to the last bit and the same returns (of an error, the serial kernel's first disk;
        the state it leaves may differ)."""
        half = 0.5 * dt
        allowed2 = (0.5 * skin) ** 2
        fastest_allowed2 = (step_limit / dt) ** 2
        gx, gy = gravity[0], gravity[1]
        chunks = bounds.shape[0] - 1
        offsets, split, rows, index, cut = incoming
        largest = np.zeros(chunks)
        fastest = np.zeros(chunks)
        problems = np.zeros((chunks, 3))
        steps = 0
        if max_steps <= 0 and not pending:
            return steps, DONE, -1, -1, 0.0
        drifting = not pending
        while True:
            if drifting:
                for c in prange(chunks):
                    largest[c], fastest[c] = _drift_range(
                        bounds[c], bounds[c + 1], positions, velocities, spins, forces,
                        torques, predicted, predicted_spins, reference, inverse_mass,
                        inverse_inertia, mobile, gx, gy, dt, half, frictional,
                    )  # fmt: skip
                if not (largest.max() < 1e300 and fastest.max() <= fastest_allowed2):
                    # the serial kernel's first disk that failed, and why
                    i = _first_failed(positions, velocities, reference, mobile, fastest_allowed2)
                    moved2, speed2 = _drift_check(i, positions, velocities, reference)
                    if not moved2 < 1e300:
                        return steps, NOT_FINITE, i, -1, 0.0
                    return steps, STEP_TOO_LONG, i, -1, dt * math.sqrt(speed2)
                if largest.max() > allowed2:
                    return steps, NEEDS_REBUILD, -1, -1, 0.0
            drifting = True
            for c in prange(chunks):
                low, high = bounds[c], bounds[c + 1]
                # the forces read predicted velocities and spins: kicking a chunk's disks as
                # soon as their forces are complete races with no other chunk
                problems[c, 0], problems[c, 1], problems[c, 2] = _chunk_forces(
                    low, high, offsets[c], split[c], offsets[c + 1], cut[c], rows, index,
                    positions, predicted, predicted_spins, diameters, start, partners, law,
                    forces, torques, limit, frictional, clip_attractive,
                )  # fmt: skip
                if problems[c, 0] < 0:
                    _kick_range(low, high, velocities, spins, forces, torques, inverse_mass,
                                inverse_inertia, mobile, gx, gy, half, frictional)  # fmt: skip
            status, bad_i, bad_j, overlap = _first_problem(problems, partners)
            if status != DONE:
                return steps, status, bad_i, bad_j, overlap
            steps += 1
            due = _scan_due_now(scan, steps, positions)
            if due or steps >= max_steps:
                return steps, (SCAN_DUE if due else DONE), -1, -1, 0.0

    return compute_forces, (advance_chunked if chunked else advance)
