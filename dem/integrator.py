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
"""

import math
from functools import cache

from numba import njit

from .contact import normal_force_eq_2_1, slip_velocity_eq_2_3, tangential_force_eq_2_2

DONE, NEEDS_REBUILD, OVERLAP_TOO_LARGE, NOT_FINITE = 0, 1, 2, 3


@cache
def kernels(frictional: bool, clip_attractive: bool):
    """(compute_forces, advance) compiled for one contact-law variant."""

    @njit(cache=False)
    def compute_forces(
        positions, velocities, spins, diameters, start, partners, law, forces, torques, limit
    ):
        """Contact forces and torques of all listed pairs; returns (status, i, j, overlap)."""
        k_n, gamma_n, gamma_s, mu = law[0], law[1], law[2], law[3]
        n = positions.shape[0]
        forces[:] = 0.0
        if frictional:
            torques[:] = 0.0
        for i in range(n):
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
                    return OVERLAP_TOO_LARGE, i, j, overlap
                nx, ny = dx / distance, dy / distance
                dvx = vxi - velocities[j, 0]
                dvy = vyi - velocities[j, 1]
                normal = normal_force_eq_2_1(
                    overlap, dvx * nx + dvy * ny, k_n, gamma_n, clip_attractive
                )
                fx = normal * nx
                fy = normal * ny
                if frictional:
                    # s = (n_y, -n_x)
                    slip = slip_velocity_eq_2_3(
                        dvx * ny - dvy * nx, ai, spins[i], diameters[j], spins[j]
                    )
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
        return DONE, -1, -1, 0.0

    @njit(cache=False)
    def advance(
        positions,
        velocities,
        spins,
        forces,
        torques,
        predicted,
        predicted_spins,
        reference,
        diameters,
        inverse_mass,
        inverse_inertia,
        mobile,
        start,
        partners,
        law,
        gravity,
        dt,
        skin,
        limit,
        max_steps,
        pending,
    ):
        """Up to max_steps steps; stops early when the list needs a rebuild or on an error.

        Returns (steps completed, status, i, j, overlap). With ``pending`` the first call
        completes a step whose drift was done before a rebuild.
        """
        n = positions.shape[0]
        half = 0.5 * dt
        allowed2 = (0.5 * skin) ** 2
        gx, gy = gravity[0], gravity[1]
        steps = 0
        while steps < max_steps or pending:
            if not pending:
                largest2 = 0.0
                for i in range(n):
                    if not mobile[i]:
                        continue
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
                    moved2 = ddx * ddx + ddy * ddy
                    if not moved2 < 1e300:
                        return steps, NOT_FINITE, i, -1, 0.0
                    largest2 = max(largest2, moved2)
                if largest2 > allowed2:
                    return steps, NEEDS_REBUILD, -1, -1, 0.0
            pending = False
            status, bad_i, bad_j, overlap = compute_forces(
                positions,
                predicted,
                predicted_spins,
                diameters,
                start,
                partners,
                law,
                forces,
                torques,
                limit,
            )
            if status != DONE:
                return steps, status, bad_i, bad_j, overlap
            for i in range(n):
                if mobile[i]:
                    velocities[i, 0] += half * (forces[i, 0] * inverse_mass[i] + gx)
                    velocities[i, 1] += half * (forces[i, 1] * inverse_mass[i] + gy)
                    if frictional:
                        spins[i] += half * torques[i] * inverse_inertia[i]
            steps += 1
        return steps, DONE, -1, -1, 0.0

    return compute_forces, advance
