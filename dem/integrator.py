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

Threads: with ``chunks > 1`` the half list is cut into that many particle ranges holding
about equal numbers of pairs; chunk 0 accumulates into the forces themselves, each other
chunk into its own buffer, and the buffers are added in chunk order inside the (parallel)
velocity update, whose kick and drift then use the sums held in registers (measured on one
thread: 1.07x the serial kernel's cost, against 1.16x re-reading them from the arrays and
1.20x with a separate buffer for chunk 0). The summation order
depends on ``chunks`` only, never on how many threads run them: the same configuration gives
bitwise the same trajectory on 1 or 16 threads. ``chunks = 1`` is the serial kernel. A chunk
touches only its window of the buffer (its own range and the partners its pairs reach, a
few cell rows beyond it in a cell-sorted list): only the window is cleared and summed, not
all ``chunks`` full-length buffers.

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
# fastmath without 'nnan'/'ninf': the NaN and overlap checks must survive optimisation.
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


def balanced_chunks(start: np.ndarray, chunks: int) -> np.ndarray:
    """Particle bounds of ``chunks`` ranges with about equal numbers of list entries."""
    targets = np.linspace(0, start[-1], chunks + 1)
    bounds = np.searchsorted(start, targets).astype(np.int64)
    bounds[0], bounds[-1] = 0, len(start) - 1
    return np.maximum.accumulate(bounds)


@njit(cache=True)
def chunk_windows(start, partners, bounds):
    """``windows[c] = (low, high)``: the particles chunk c's pairs write to (its own range
    ``bounds[c]:bounds[c + 1]`` and every partner of its rows)."""
    chunks = bounds.shape[0] - 1
    windows = np.empty((chunks, 2), dtype=np.int64)
    for c in range(chunks):
        low, high = bounds[c], bounds[c + 1]
        for m in range(start[bounds[c]], start[bounds[c + 1]]):
            low = min(low, partners[m])
            high = max(high, partners[m] + 1)
        windows[c, 0], windows[c, 1] = low, high
    return windows


@njit(cache=True)
def _first_not_finite(positions, mobile):
    for i in range(positions.shape[0]):
        if mobile[i] and not (np.isfinite(positions[i, 0]) and np.isfinite(positions[i, 1])):
            return i
    return 0


@njit(cache=True)
def _fastest(velocities, mobile):
    """The mobile disk of the largest speed (called only to name it in an error)."""
    fastest, largest2 = 0, -1.0
    for i in range(velocities.shape[0]):
        speed2 = velocities[i, 0] ** 2 + velocities[i, 1] ** 2
        if mobile[i] and speed2 > largest2:
            fastest, largest2 = i, speed2
    return fastest, math.sqrt(largest2)


# The functions below take the law's switches (and the chunk count) as their last arguments.
# The closures of :func:`kernels` pass them the constants they captured, which numba types as
# literals: each variant compiles its own specialisation, with the branches the switches guard
# folded away. The force loops stay functions of their own, called by the step loops: inlined
# into them, the serial step measured about 10 % slower. Last, the switches leave the stack
# layout and so the machine code of the serial force loop as they were when it was a closure
# (with them first, the same instructions shifted by 16 bytes ran about 10 % slower).
@njit(inline="always", fastmath=_FASTMATH)
def _pair_row(i, positions, velocities, spins, diameters, start, partners, law, forces,
              torques, limit, frictional, clip_attractive):  # fmt: skip
    """Forces of the listed pairs (i, j): added to i and (with opposite sign) to j."""
    k_n, gamma_n, gamma_s, mu = law[0], law[1], law[2], law[3]
    xi, yi = positions[i, 0], positions[i, 1]
    vxi, vyi = velocities[i, 0], velocities[i, 1]
    ai = diameters[i]
    fxi = 0.0
    fyi = 0.0
    ti = 0.0
    for m in range(start[i], start[i + 1]):
        j = partners[m]
        dx = xi - positions[j, 0]
        dy = yi - positions[j, 1]
        contact = 0.5 * (ai + diameters[j])
        distance2 = dx * dx + dy * dy
        if distance2 >= contact * contact:
            continue
        distance = math.sqrt(distance2)
        overlap = contact - distance
        if overlap > limit * min(ai, diameters[j]):
            return j, overlap
        nx, ny = dx / distance, dy / distance
        dvx = vxi - velocities[j, 0]
        dvy = vyi - velocities[j, 1]
        normal = normal_force_eq_2_1(overlap, dvx * nx + dvy * ny, k_n, gamma_n, clip_attractive)
        fx = normal * nx
        fy = normal * ny
        if frictional:
            # s = (n_y, -n_x)
            slip = slip_velocity_eq_2_3(dvx * ny - dvy * nx, ai, spins[i], diameters[j], spins[j])
            tangential = tangential_force_eq_2_2(normal, slip, mu, gamma_s)
            fx += tangential * ny
            fy -= tangential * nx
            ti += 0.5 * ai * tangential
            torques[j] += 0.5 * diameters[j] * tangential
        fxi += fx
        fyi += fy
        forces[j, 0] -= fx
        forces[j, 1] -= fy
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
    for i in range(positions.shape[0]):
        j, overlap = _pair_row(i, positions, velocities, spins, diameters, start, partners,
                               law, forces, torques, limit, frictional,
                               clip_attractive)  # fmt: skip
        if j >= 0:
            return OVERLAP_TOO_LARGE, i, j, overlap
    return DONE, -1, -1, 0.0


@njit(cache=True, parallel=True, fastmath=_FASTMATH)
def _compute_forces_chunked(positions, velocities, spins, diameters, start, partners, law,
                            bounds, windows, shared_forces, shared_torques, force_buffers,
                            torque_buffers, limit, problems, frictional, clip_attractive,
                            chunks):  # fmt: skip
    """Chunk 0 into ``forces``, each other chunk c into its buffer c - 1;
    ``problems[c] = (i, j, overlap)``."""
    for c in prange(chunks):
        if c == 0:
            forces, torques = shared_forces, shared_torques
        else:
            forces, torques = force_buffers[c - 1], torque_buffers[c - 1]
        low, high = windows[c, 0], windows[c, 1]
        forces[low:high] = 0.0
        if frictional:
            torques[low:high] = 0.0
        problems[c, 0] = -1.0
        for i in range(bounds[c], bounds[c + 1]):
            j, overlap = _pair_row(i, positions, velocities, spins, diameters, start,
                                   partners, law, forces, torques, limit, frictional,
                                   clip_attractive)  # fmt: skip
            if j >= 0:
                problems[c, 0], problems[c, 1], problems[c, 2] = i, j, overlap
                break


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
def _tracked_drift(largest2, fastest2, i, positions, velocities, spins, forces, torques,
                   predicted, predicted_spins, reference, inverse_mass, inverse_inertia, gx,
                   gy, dt, half, frictional):  # fmt: skip
    """:func:`_drift` of disk i, folded into the running largest squared displacement
    (inf once any displacement is not finite) and largest squared drift speed."""
    moved2, speed2 = _drift(i, positions, velocities, spins, forces, torques, predicted,
                            predicted_spins, reference, inverse_mass, inverse_inertia, gx,
                            gy, dt, half, frictional)  # fmt: skip
    return (max(largest2, moved2) if moved2 < 1e300 else np.inf), max(fastest2, speed2)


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


@cache
def kernels(frictional: bool, clip_attractive: bool, chunks: int = 1):
    """(compute_forces, advance) compiled for one contact-law variant and chunk count.

    Compiled once per machine, not per process: the closures capture nothing but the three
    arguments, and numba's on-disk cache keys a closure by its bytecode and the pickle of
    what it captured (and drops it when this file changes). So the functions they call are
    module-level ones, never closures (a captured dispatcher pickles differently in every
    process). The cache does not see edits to :mod:`dem.contact`, whose contact law is
    inlined here: after one, delete ``dem/__pycache__`` (or point ``NUMBA_CACHE_DIR``
    elsewhere).
    """
    frictional, clip_attractive, chunks = bool(frictional), bool(clip_attractive), int(chunks)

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
                        max_steps, pending, scan, bounds, force_buffers, torque_buffers,
                        windows):  # fmt: skip
        """:func:`advance` with the pair loop in ``chunks`` parallel ranges (chunk 0 into
        ``forces``, chunk c into buffer c - 1); the buffer sum, the closing kick and the next
        drift share one parallel pass."""
        n = positions.shape[0]
        half = 0.5 * dt
        allowed2 = (0.5 * skin) ** 2
        fastest_allowed2 = (step_limit / dt) ** 2
        gx, gy = gravity[0], gravity[1]
        ranges = np.linspace(0, n, chunks + 1).astype(np.int64)
        largest = np.zeros(chunks)
        fastest = np.zeros(chunks)
        problems = np.zeros((chunks, 3))
        steps = 0
        if max_steps <= 0 and not pending:
            return steps, DONE, -1, -1, 0.0
        if not pending:
            for c in prange(chunks):
                local = 0.0
                local_speed2 = 0.0
                for i in range(ranges[c], ranges[c + 1]):
                    if mobile[i]:
                        local, local_speed2 = _tracked_drift(
                            local, local_speed2, i, positions, velocities, spins, forces,
                            torques, predicted, predicted_spins, reference, inverse_mass,
                            inverse_inertia, gx, gy, dt, half, frictional,
                        )  # fmt: skip
                largest[c] = local
                fastest[c] = local_speed2
            if not largest.max() < 1e300:
                return steps, NOT_FINITE, _first_not_finite(positions, mobile), -1, 0.0
            if fastest.max() > fastest_allowed2:
                i, speed = _fastest(velocities, mobile)
                return steps, STEP_TOO_LONG, i, -1, dt * speed
            if largest.max() > allowed2:
                return steps, NEEDS_REBUILD, -1, -1, 0.0
        while True:
            _compute_forces_chunked(positions, predicted, predicted_spins, diameters, start,
                                    partners, law, bounds, windows, forces, torques,
                                    force_buffers, torque_buffers, limit, problems,
                                    frictional, clip_attractive, chunks)  # fmt: skip
            for c in range(chunks):
                if problems[c, 0] >= 0:
                    return (steps, OVERLAP_TOO_LARGE, int(problems[c, 0]), int(problems[c, 1]),
                            problems[c, 2])  # fmt: skip
            steps += 1
            due = _scan_due_now(scan, steps, positions)
            more = steps < max_steps and not due
            for c in prange(chunks):
                local = 0.0
                local_speed2 = 0.0
                for i in range(ranges[c], ranges[c + 1]):
                    # 0 + chunk 0's sum is that sum (a sum from +0 is never -0): chunk 0
                    # wrote it into forces, stale outside its window
                    first = windows[0, 0] <= i < windows[0, 1]
                    fx = forces[i, 0] if first else 0.0
                    fy = forces[i, 1] if first else 0.0
                    tq = 0.0
                    if frictional:
                        tq = torques[i] if first else 0.0
                    for b in range(1, chunks):  # fixed order: independent of the thread count
                        if windows[b, 0] <= i < windows[b, 1]:  # outside, the sum adds 0
                            fx += force_buffers[b - 1, i, 0]
                            fy += force_buffers[b - 1, i, 1]
                            if frictional:
                                tq += torque_buffers[b - 1, i]
                    forces[i, 0], forces[i, 1] = fx, fy
                    if frictional:
                        torques[i] = tq
                    if not mobile[i]:
                        continue
                    # the kick and drift of _kick and _drift, from the sums in registers
                    ax = fx * inverse_mass[i] + gx
                    ay = fy * inverse_mass[i] + gy
                    vx = velocities[i, 0] + half * ax
                    vy = velocities[i, 1] + half * ay
                    alpha = tq * inverse_inertia[i] if frictional else 0.0
                    w = spins[i] + half * alpha if frictional else 0.0
                    if not more:
                        velocities[i, 0], velocities[i, 1] = vx, vy
                        if frictional:
                            spins[i] = w
                        continue
                    vx += half * ax
                    vy += half * ay
                    velocities[i, 0], velocities[i, 1] = vx, vy
                    x = positions[i, 0] + dt * vx
                    y = positions[i, 1] + dt * vy
                    positions[i, 0], positions[i, 1] = x, y
                    predicted[i, 0] = vx + half * ax
                    predicted[i, 1] = vy + half * ay
                    if frictional:
                        w += half * alpha
                        spins[i] = w
                        predicted_spins[i] = w + half * alpha
                    ddx = x - reference[i, 0]
                    ddy = y - reference[i, 1]
                    moved2 = ddx * ddx + ddy * ddy
                    local = max(local, moved2) if moved2 < 1e300 else np.inf
                    local_speed2 = max(local_speed2, vx * vx + vy * vy)
                largest[c] = local
                fastest[c] = local_speed2
            if not more:
                return steps, (SCAN_DUE if due else DONE), -1, -1, 0.0
            if not largest.max() < 1e300:
                return steps, NOT_FINITE, _first_not_finite(positions, mobile), -1, 0.0
            if fastest.max() > fastest_allowed2:
                i, speed = _fastest(velocities, mobile)
                return steps, STEP_TOO_LONG, i, -1, dt * speed
            if largest.max() > allowed2:
                return steps, NEEDS_REBUILD, -1, -1, 0.0

    if chunks == 1:
        return compute_forces, advance
    return compute_forces, advance_chunked
