"""Verification scenes: the engine against independent references.

* Two-disk collisions (head-on, and oblique with spins) against scipy's DOP853 on the full
  equations of motion of both disks, with the contact law written out here again, apart from
  the engine's kernels.
* Elastic disks in a box: energy conservation, and its error against dt (second order).
* A grain resting on a floor, a column of grains in a channel, a disk trapped in a hollow of
  a rough incline and one rolling down a steeper one: contact forces against the weight.
* The time-step stability map and a dense pile's damping rates against
  :func:`dem.simulation.stability_estimate`.

Each scene returns plain numbers; ``dem verify`` prints them and the tests assert them.
"""

import functools
import math
import time
from dataclasses import asdict, dataclass

import numpy as np
from scipy import integrate
from tqdm.auto import tqdm

from . import checks
from .checks import InputError, InputTypeError
from .contact import ContactLaw
from .simulation import PAPER_TIME_STEP, DEMError, Simulation, Writer, stability_estimate
from .state import State, disks, wall_of_disks

# Unclipped, the paper's damping glues two disks together: "never separate" means still in
# contact after this time (a clipped contact lasts 0.1-0.5 tau at impact speeds 0.1-3).
SEPARATION_WINDOW = 1.0
_INITIAL_OVERLAP = 1e-12  # the pair starts touching: the contact is active at t = 0
#: The slowest impact compared: at 1e-6 sqrt(g d) the paper's law reaches an overlap of
#: 5e-9 d, 5000 times the starting overlap; far slower, the largest overlap nears that 1e-12 d
#: (and the 1e-16 d resolution of positions near 1 d), and the comparison measures round-off.
MIN_SPEED = 1e-6


@dataclass(frozen=True)
class CollisionResult:
    """Restitution (normal separation speed after / approach speed before), contact
    duration (None: never separated within SEPARATION_WINDOW), largest overlap, tangential
    impulse on disk 0 along the initial tangent, spins after the contact."""

    restitution: float
    contact_duration: float | None
    max_overlap: float
    tangential_impulse: float
    final_spins: tuple[float, float]

    def as_dict(self) -> dict:
        return asdict(self)


def _collision_arguments(where, speed, law, tangential_speed, spins):
    """The checked (speed, law, tangential_speed, spins) of a collision scene."""
    speed = checks.in_range(
        where, "speed", speed, MIN_SPEED, math.inf, inclusive=(True, False),
        note="slower impacts compare round-off, see verify.MIN_SPEED",
    )  # fmt: skip
    if law is None:
        law = ContactLaw()
    elif not isinstance(law, ContactLaw):
        raise InputTypeError(f"{where}: law must be a ContactLaw or None, got {law!r}")
    tangential_speed = checks.finite(where, "tangential_speed", tangential_speed)
    spins = checks.real_array(where, "spins", spins, (2,))
    return speed, law, tangential_speed, (float(spins[0]), float(spins[1]))


def collision(
    speed: float,
    law: ContactLaw | None = None,
    *,
    tangential_speed: float = 0.0,
    spins: tuple[float, float] = (0.0, 0.0),
    dt: float = PAPER_TIME_STEP,
) -> CollisionResult:
    """Two unit disks collide along x with relative speed ``speed`` (no gravity).

    Disk 0 starts at the origin moving +x, disk 1 just touching it (overlap 1e-12, so the
    contact is active from t = 0 on a step boundary) moving -x; the relative tangential
    velocity ``tangential_speed`` is along +y for disk 0. The end of the contact is
    interpolated linearly between steps.

    Why touching at t = 0: Eq. 2.1 switches on with a jump (gamma_n v_n at xi = 0+), and a
    contact that begins inside a step meets velocity Verlet with that jump: a first-order
    error in dt (measured 1.8 % in the restitution at the paper's dt, halving with dt; see
    docs/dem.md). Started on a step the scheme is second order.
    """
    speed, law, tangential_speed, spins = _collision_arguments(
        "collision", speed, law, tangential_speed, spins
    )
    dt = checks.positive("collision", "dt", dt)
    half = 0.5 * np.array([speed, tangential_speed])
    state = disks(
        [[0.0, 0.0], [1.0 - _INITIAL_OVERLAP, 0.0]], velocities=[half, -half], spins=list(spins)
    )
    simulation = Simulation(state, law, dt=dt, gravity=(0.0, 0.0), skin=0.5)
    record = {"t": [], "overlap": [], "separation_speed": []}

    def sample(sim):
        s = sim.state
        order = np.argsort(s.ids)
        d = s.positions[order[0]] - s.positions[order[1]]
        distance = math.hypot(*d)
        record["t"].append(s.time)
        record["overlap"].append(1.0 - distance)
        relative = s.velocities[order[0]] - s.velocities[order[1]]
        record["separation_speed"].append(float(np.dot(relative, d)) / distance)

    writer = Writer(1, sample)
    window_steps = round(SEPARATION_WINDOW / dt)
    chunk = max(1, int(0.01 / dt))
    while simulation.steps < window_steps:
        simulation.run(chunk, writers=(writer,))
        if min(record["overlap"]) <= 0:
            break
    t, overlap = np.array(record["t"]), np.array(record["overlap"])
    separation_speed = np.array(record["separation_speed"])
    s = simulation.state
    order = np.argsort(s.ids)
    final_spins = s.spins[order]
    impulse = float(s.velocities[order[0], 1] - half[1])  # unit mass, along the initial +y
    after = np.flatnonzero(overlap <= 0)
    if after.size == 0:
        return CollisionResult(0.0, None, float(overlap.max()), impulse, tuple(final_spins))
    last = int(after[0])
    # Interpolate to the moment the overlap crosses 0 (between samples last-1 and last):
    # after it the normal keeps turning in an oblique collision, so v . n keeps changing.
    weight = (0.0 - overlap[last - 1]) / (overlap[last] - overlap[last - 1])
    ended = t[last - 1] + weight * (t[last] - t[last - 1])
    speed_at_end = separation_speed[last - 1] + weight * (
        separation_speed[last] - separation_speed[last - 1]
    )
    return CollisionResult(
        restitution=float(speed_at_end) / speed,
        contact_duration=float(ended),
        max_overlap=float(overlap.max()),
        tangential_impulse=impulse,
        final_spins=(float(final_spins[0]), float(final_spins[1])),
    )


def collision_ode(
    speed: float,
    law: ContactLaw | None = None,
    *,
    tangential_speed: float = 0.0,
    spins: tuple[float, float] = (0.0, 0.0),
    rtol: float = 1e-12,
) -> CollisionResult:
    """The collision of :func:`collision` by scipy's DOP853 on the full equations of motion
    (both disks: x, y, v_x, v_y, omega), the contact law written out independently.
    ``rtol`` in (0, 1e-3]: a reference needs at least that accuracy."""
    speed, law, tangential_speed, spins = _collision_arguments(
        "collision_ode", speed, law, tangential_speed, spins
    )
    rtol = checks.in_range("collision_ode", "rtol", rtol, 0.0, 1e-3, inclusive=(False, True))
    mass, inertia = 1.0, 1.0 / 8.0

    def rhs(_t, y):
        x0, y0, x1, y1, vx0, vy0, vx1, vy1, w0, w1 = y
        dx, dy = x0 - x1, y0 - y1
        distance = math.hypot(dx, dy)
        overlap = 1.0 - distance
        if overlap <= 0:
            return [vx0, vy0, vx1, vy1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        nx, ny = dx / distance, dy / distance
        normal = law.k_n * overlap**1.5 - law.gamma_n * ((vx0 - vx1) * nx + (vy0 - vy1) * ny)
        if law.clip_attractive:
            normal = max(normal, 0.0)
        slip = (vx0 - vx1) * ny - (vy0 - vy1) * nx + 0.5 * (w0 + w1)
        tangential = -math.copysign(min(law.mu * abs(normal), law.gamma_s * abs(slip)), slip)
        if slip == 0.0:
            tangential = 0.0
        fx, fy = normal * nx + tangential * ny, normal * ny - tangential * nx
        torque = 0.5 * tangential
        return [vx0, vy0, vx1, vy1, fx / mass, fy / mass, -fx / mass, -fy / mass,
                torque / inertia, torque / inertia]  # fmt: skip

    def separated(_t, y):
        return math.hypot(y[0] - y[2], y[1] - y[3]) - 1.0

    separated.terminal, separated.direction = True, 1.0

    def deepest(_t, y):  # d(distance)/dt = 0 inside the contact
        return (y[0] - y[2]) * (y[4] - y[6]) + (y[1] - y[3]) * (y[5] - y[7])

    half = 0.5 * speed, 0.5 * tangential_speed
    start = [0.0, 0.0, 1.0, 0.0, half[0], half[1], -half[0], -half[1], spins[0], spins[1]]
    solution = integrate.solve_ivp(
        rhs, (0.0, SEPARATION_WINDOW), start, method="DOP853", rtol=rtol, atol=1e-15,
        events=[separated, deepest], max_step=2e-3,
    )  # fmt: skip
    # the deepest point is an event; the samples and 0 (the start) bound it from below should
    # the event be missed (a contact that never turns round within the window)
    overlaps = [1.0 - math.hypot(y[0] - y[2], y[1] - y[3])
                for y in (*solution.y_events[1], *solution.y.T)]  # fmt: skip
    max_overlap = max(0.0, *overlaps)
    if len(solution.t_events[0]) == 0:
        y = solution.y[:, -1]
        return CollisionResult(0.0, None, max_overlap, y[5] - half[1], (y[8], y[9]))
    y = solution.y_events[0][0]
    normal = np.array([y[0] - y[2], y[1] - y[3]])
    normal /= np.linalg.norm(normal)
    separation = float(np.dot([y[4] - y[6], y[5] - y[7]], normal))
    return CollisionResult(
        restitution=separation / speed,
        contact_duration=float(solution.t_events[0][0]),
        max_overlap=float(max_overlap),
        tangential_impulse=float(y[5] - half[1]),
        final_spins=(float(y[8]), float(y[9])),
    )


# -- elastic energy conservation ------------------------------------------------------------
def _box(width: float, height: float, diameter: float = 1.0) -> State:
    """Four rows of touching fixed disks around [0, width] x [0, height]."""
    return State.concatenate(
        wall_of_disks((0, 0), (width, 0), diameter=diameter),
        wall_of_disks((0, height), (width, height), diameter=diameter),
        wall_of_disks((0, diameter), (0, height - diameter), diameter=diameter),
        wall_of_disks((width, diameter), (width, height - diameter), diameter=diameter),
    )


_GAS_CAPACITY = 36  # disks on the 1.6 d lattice of _gas in the 12 x 12 box of elastic_energy


def _gas(count: int, width: float, height: float, speed: float, seed: int) -> State:
    """Disks on a square lattice inside the box with Gaussian velocities (zero mean)."""
    rng = np.random.default_rng(seed)
    per_row = int((width - 2) // 1.6)
    rows = -(-count // per_row)
    if rows * 1.6 > height - 2:
        raise ValueError("_gas: too many disks for the box")
    positions = [(1.8 + 1.6 * (k % per_row), 1.8 + 1.6 * (k // per_row)) for k in range(count)]
    velocities = rng.normal(scale=speed, size=(count, 2))
    velocities -= velocities.mean(axis=0)
    return disks(positions, velocities=velocities)


@dataclass(frozen=True)
class EnergyRow:
    dt: float
    max_relative_energy_error: float
    wall_time: float


def elastic_energy(
    dts=(PAPER_TIME_STEP, 2 * PAPER_TIME_STEP, 4 * PAPER_TIME_STEP, 8 * PAPER_TIME_STEP),
    *,
    duration: float = 5.0,
    count: int = 24,
    seed: int = 1,
) -> list[EnergyRow]:
    """Elastic frictionless disks (gamma_n = gamma_s = mu = 0) in a box of fixed disks.

    Returns the largest relative deviation of the energy (kinetic plus elastic) from its
    start, sampled every 0.01 tau, for each dt (it should fall as dt^2), and the wall time
    of the same run without the probe.
    """
    where = "elastic_energy"
    dts = checks.real_array(where, "dts", dts, (-1,))
    if dts.size == 0 or np.any(dts <= 0):
        raise InputError(f"{where}: dts must be a non-empty sequence of steps > 0, got {dts}")
    duration = checks.positive(where, "duration", duration)
    count = checks.integer(where, "count", count, 1)
    if count > _GAS_CAPACITY:
        raise InputError(f"{where}: count must be <= {_GAS_CAPACITY} (the box), got {count}")
    seed = checks.integer(where, "seed", seed, 0)
    law = ContactLaw(gamma_n=0.0, gamma_s=0.0, mu=0.0)
    rows = []
    for dt in dts.tolist():
        simulation, energies = _elastic_box(count, seed, law, dt), []
        sample_every = max(1, round(0.01 / dt))
        simulation.run(
            round(duration / dt),
            writers=(
                Writer(sample_every, lambda sim, out=energies: out.append(_energy(sim, law))),
            ),
        )
        # timed: the same run again without the probe, a Python pass over the pairs as
        # often whatever dt (and a return from the kernel each time): 0.16 of the 0.19 s at
        # dt = 2.5e-4 was the measuring's
        bare = _elastic_box(count, seed, law, dt)
        started = time.perf_counter()
        bare.run(round(duration / dt))
        wall = time.perf_counter() - started
        energies = np.array(energies)
        rows.append(EnergyRow(dt, float(np.max(np.abs(energies / energies[0] - 1))), wall))
    return rows


def _elastic_box(count: int, seed: int, law: ContactLaw, dt: float) -> Simulation:
    state = State.concatenate(_gas(count, 12.0, 12.0, 1.0, seed), _box(12.0, 12.0))
    return Simulation(state, law, dt=dt, gravity=(0.0, 0.0))


def _energy(simulation: Simulation, law: ContactLaw) -> float:
    """Kinetic plus elastic energy (2/5) k_n xi^(5/2) of every touching pair."""
    s = simulation.state
    energy = s.kinetic_energy()
    start, partners = simulation._start, simulation._partners
    for i in range(s.n):
        for j in partners[start[i] : start[i + 1]]:
            overlap = 0.5 * (s.diameters[i] + s.diameters[j]) - np.linalg.norm(
                s.positions[i] - s.positions[j]
            )
            if overlap > 0:
                energy += 0.4 * law.k_n * overlap**2.5
    return energy


# -- static loads -------------------------------------------------------------------------------
def _fixed_force(simulation: Simulation) -> np.ndarray:
    """Total contact force on the fixed disks."""
    s = simulation.state
    return s.forces[s.fixed].sum(axis=0)


def resting_grain(settle_time: float = 8.0) -> dict:
    """One grain in the hollow between two floor disks: the floor carries m g."""
    settle_time = checks.positive("resting_grain", "settle_time", settle_time)
    floor = wall_of_disks((-2.0, 0.0), (3.0, 0.0))
    grain = disks([[0.5, math.sqrt(0.75) + 0.02]])
    simulation = Simulation(State.concatenate(grain, floor))
    simulation.run(int(settle_time / simulation.dt))
    force = _fixed_force(simulation)
    return {"floor_force": force.tolist(), "weight": 1.0,
            "kinetic_energy": simulation.state.kinetic_energy()}  # fmt: skip


def column(count: int = 10, settle_time: float = 20.0) -> dict:
    """A vertical column of ``count`` grains on a floor hollow, between channel walls.

    The column stands exactly on the symmetry axis (its pair normals are exactly vertical),
    so the walls carry nothing and the floor must carry ``count`` m g.
    """
    count = checks.integer("column", "count", count, 1)
    settle_time = checks.positive("column", "settle_time", settle_time)
    floor = wall_of_disks((-1.5, 0.0), (1.5, 0.0))
    walls = State.concatenate(
        wall_of_disks((-1.6, 1.0), (-1.6, count + 2.0)),
        wall_of_disks((1.6, 1.0), (1.6, count + 2.0)),
    )
    base = math.sqrt(0.75)
    grains = disks([[0.0, base + 1.01 * k + 0.005] for k in range(count)])
    simulation = Simulation(State.concatenate(grains, floor, walls))
    simulation.run(int(settle_time / simulation.dt))
    s = simulation.state
    floor_ids = set(range(count, count + floor.n))
    on_floor = np.array([i in floor_ids for i in s.ids])
    return {
        "floor_force": s.forces[on_floor].sum(axis=0).tolist(),
        "wall_force": s.forces[s.fixed & ~on_floor].sum(axis=0).tolist(),
        "weight": float(count),
        "kinetic_energy": s.kinetic_energy(),
    }


def _incline(where: str, angle_degrees: float, length: int = 40):
    """A row of touching fixed disks; gravity tilted by the angle instead of the row."""
    angle_degrees = checks.in_range(
        where, "angle_degrees", angle_degrees, 0.0, 90.0, inclusive=(True, False)
    )
    theta = math.radians(angle_degrees)
    gravity = (math.sin(theta), -math.cos(theta))  # downhill is +x
    return wall_of_disks((0.0, 0.0), (float(length), 0.0)), gravity


def trapped_on_incline(angle_degrees: float = 15.0, settle_time: float = 10.0) -> dict:
    """Below 30 degrees a disk rests in a hollow of the rough incline: forces = weight."""
    row, gravity = _incline("trapped_on_incline", angle_degrees)
    settle_time = checks.positive("trapped_on_incline", "settle_time", settle_time)
    grain = disks([[5.5, math.sqrt(0.75) + 0.02]])
    # one disk: the serial kernel (a parallel step's two thread rendezvous cost more than
    # the whole step, and under load each waits for a free core)
    simulation = Simulation(State.concatenate(grain, row), gravity=gravity, chunks=1)
    simulation.run(int(settle_time / simulation.dt))
    force = _fixed_force(simulation)
    return {
        "incline_force": force.tolist(),
        "expected": [gravity[0], gravity[1]],  # the grain pushes the row with m g
        "kinetic_energy": simulation.state.kinetic_energy(),
    }


def rolling_on_incline(angle_degrees: float = 33.0, duration: float = 20.0) -> dict:
    """Above 30 degrees the disk rolls and hops down the bumps, speeding up. Over the second
    half of the run the row carries, on average, the normal weight m g cos(theta) plus the
    change of the disk's normal momentum over the window (exact momentum balance); the
    plain mean differs from m g cos(theta) by the hops, a few per cent."""
    row, gravity = _incline("rolling_on_incline", angle_degrees, length=400)
    duration = checks.positive("rolling_on_incline", "duration", duration)
    grain = disks([[1.5, math.sqrt(0.75) + 0.01]])
    simulation = Simulation(State.concatenate(grain, row), gravity=gravity, chunks=1)
    samples = {"t": [], "normal": [], "v": [], "v_normal": [], "spin": []}

    def sample(sim):
        s = sim.state
        mobile = int(np.flatnonzero(~s.fixed)[0])
        samples["t"].append(s.time)
        samples["normal"].append(-float(s.forces[s.fixed, 1].sum()))
        samples["v"].append(float(s.velocities[mobile, 0]))
        samples["v_normal"].append(float(s.velocities[mobile, 1]))
        samples["spin"].append(float(s.spins[mobile]))

    simulation.run(int(duration / simulation.dt), writers=(Writer(1, sample),))
    t = np.array(samples["t"])
    later = t >= 0.5 * duration
    normal = np.array(samples["normal"])[later]
    v_normal = np.array(samples["v_normal"])[later]
    window = t[later][-1] - t[later][0]
    # trapezoidal time average: what velocity Verlet's kicks integrate
    mean_normal = float(np.sum(0.5 * (normal[1:] + normal[:-1])) * simulation.dt / window)
    return {
        "mean_normal_force": mean_normal,
        "weight_normal": -gravity[1],
        "momentum_balance": -gravity[1] + float(v_normal[-1] - v_normal[0]) / window,
        "mean_speed": float(np.mean(np.array(samples["v"])[later])),
        "mean_rolling_speed": float(-0.5 * np.mean(np.array(samples["spin"])[later])),
    }


# -- the time-step stability map ---------------------------------------------------------------
def dense_pile(law: ContactLaw, polydispersity: float = 0.0, seed: int = 3) -> State:
    """95 grains on a triangular lattice (rows of 10 and 9) in a box of touching wall disks
    that fits the rows exactly, settled under gravity for 6 tau: the densest pile, the
    packing :func:`~dem.simulation.stability_estimate` assumes (an inner disk has six
    neighbours; settled, 4.1 contacts a disk on average).
    ``polydispersity``: diameters uniform in [1 - p, 1 + p] (seeded), on a lattice of
    spacing 1 + p, which settles into a disordered pile."""
    polydispersity = checks.in_range(
        "dense_pile", "polydispersity", polydispersity, 0.0, 0.5, inclusive=(True, False)
    )
    seed = checks.integer("dense_pile", "seed", seed, 0)
    return _settled_pile(law, polydispersity, seed).copy()  # the cached one stays as settled


@functools.lru_cache(maxsize=4)  # dem verify table and the stability map settle one pile each
def _settled_pile(law: ContactLaw, polydispersity: float, seed: int) -> State:
    rows, per_row, spacing = 10, 10, 1.0 + polydispersity
    positions = [(1.0 + spacing * (c + 0.5 * (r % 2)), 0.5 + r * spacing * 0.999 * math.sqrt(0.75))
                 for r in range(rows) for c in range(per_row - r % 2)]  # fmt: skip
    width = per_row * spacing + 1.0
    box = State.concatenate(
        wall_of_disks((0.0, -0.5), (width, -0.5)),
        wall_of_disks((0.0, 0.5), (0.0, rows * spacing + 3.0)),
        wall_of_disks((width, 0.5), (width, rows * spacing + 3.0)),
    )
    diameters = np.random.default_rng(seed).uniform(
        1.0 - polydispersity, 1.0 + polydispersity, len(positions)
    )
    grains = State.concatenate(*(disks([p], diameter=float(d))
                                 for p, d in zip(positions, diameters, strict=True)))  # fmt: skip
    # settled at a tenth of the stiffest tested law's tangential limit, serially: 95 grains
    # are too few for threads (see trapped_on_incline)
    simulation = Simulation(State.concatenate(grains, box), law, dt=2.5e-5, chunks=1)
    simulation.run(int(6.0 / simulation.dt))
    return simulation.state


def damping_rates(state: State, law: ContactLaw) -> tuple[float, float]:
    """The largest eigenvalues of M^-1 C, C the Jacobian of the engine's contact forces in
    the mobile disks' velocities and spins at ``state``: (normal damping alone, tangential
    damping alone), each in the viscous regime (no Coulomb cap, no clip), where the forces
    are linear in the velocities and the scheme's damping is stable for dt < 2/lambda."""
    from . import integrator

    if not isinstance(state, State):
        raise InputTypeError(f"damping_rates: state must be a State, got {state!r}")
    simulation = Simulation(state.copy(), law, dt=PAPER_TIME_STEP, chunks=1,
                            allow_unstable_dt=True)  # fmt: skip
    state = simulation.state  # in the neighbour list's order
    mobile = np.flatnonzero(~state.fixed)
    compute_forces = integrator.kernels(True, False)[0]
    inverse = np.concatenate([1.0 / state.masses[mobile]] * 2 + [1.0 / state.inertias[mobile]])
    rates = []
    for gamma_n, gamma_s in ((law.gamma_n, 0.0), (0.0, law.gamma_s)):
        # a friction coefficient this large never caps: the viscous regime
        coefficients = np.array([law.k_n, gamma_n, gamma_s, 1e12])

        def forces(velocities, spins, coefficients=coefficients):
            f, t = np.zeros((state.n, 2)), np.zeros(state.n)
            compute_forces(state.positions, velocities, spins, state.diameters,
                           simulation._start, simulation._partners, coefficients, f, t,
                           simulation.overlap_limit)  # fmt: skip
            return np.concatenate([f[mobile, 0], f[mobile, 1], t[mobile]])

        rest = forces(np.zeros((state.n, 2)), np.zeros(state.n))
        jacobian = np.empty((3 * mobile.size, 3 * mobile.size))
        for column in range(3 * mobile.size):  # linear: a unit velocity gives the column
            velocities, spins = np.zeros((state.n, 2)), np.zeros(state.n)
            disk = mobile[column % mobile.size]
            if column < 2 * mobile.size:
                velocities[disk, column // mobile.size] = 1.0
            else:
                spins[disk] = 1.0
            jacobian[:, column] = forces(velocities, spins) - rest
        # M^-1 C is similar to the symmetric M^-1/2 C M^-1/2: real eigenvalues
        root = np.sqrt(inverse)
        rates.append(float(np.linalg.eigvalsh(-(root[:, None] * jacobian * root[None, :])).max()))
    return rates[0], rates[1]


def is_stable(state: State, law: ContactLaw, dt: float, duration: float = 0.5) -> bool:
    """Does a settled pile stay settled (kinetic energy within 10x, + 1e-4) at step dt?

    Probing beyond the stability estimate is the point here: ``allow_unstable_dt``."""
    if not isinstance(state, State):
        raise InputTypeError(f"is_stable: state must be a State, got {state!r}")
    dt = checks.positive("is_stable", "dt", dt)
    duration = checks.positive("is_stable", "duration", duration)
    simulation = Simulation(state.copy(), law, dt=dt, allow_unstable_dt=True, chunks=1)
    before = simulation.state.kinetic_energy()
    try:
        simulation.run(max(1, int(duration / dt)))
    except DEMError:
        return False
    after = simulation.state.kinetic_energy()
    # A settled pile creeps (viscous friction has no static regime), so "stable" means
    # "does not heat up": too large a dt pumps energy in through the damping terms.
    return math.isfinite(after) and after <= 10.0 * before + 1e-4


def largest_stable_dt(law: ContactLaw, low: float = 1e-5, high: float = 2e-2) -> float:
    """Bisection in log dt (to 5 %) of the largest dt at which a settled pile stays stable.

    ``low`` must be stable (NaN otherwise) and costs the most: every probe runs 0.5 tau, so
    0.5/low steps. The default bracket holds the estimates of :func:`stability_map`'s laws
    (all 2.8e-4) with a factor 28 below and 72 above; 1e-5 is also a tenth of the paper's dt.
    """
    low = checks.positive("largest_stable_dt", "low", low)
    high = checks.positive("largest_stable_dt", "high", high)
    if not low < high:
        raise InputError(f"largest_stable_dt: low must be < high, got {low} and {high}")
    pile = dense_pile(law)
    if not is_stable(pile, law, low):
        return math.nan
    while high / low > 1.05:
        middle = math.sqrt(low * high)
        if is_stable(pile, law, middle):
            low = middle
        else:
            high = middle
    return low


@dataclass(frozen=True)
class StabilityRow:
    k_n: float
    measured: float
    estimate: float
    spring: float
    normal_damping: float
    tangential_damping: float


def stability_map(stiffness_factors=(1.0, 10.0, 100.0)) -> list[StabilityRow]:
    """The measured largest stable dt against the estimate, for k_n = 1e4 x each factor."""
    factors = checks.real_array("stability_map", "stiffness_factors", stiffness_factors, (-1,))
    if factors.size == 0 or np.any(factors <= 0):
        raise InputError(
            f"stability_map: stiffness_factors must be a non-empty sequence of numbers > 0, "
            f"got {factors}"
        )
    rows = []
    for factor in factors.tolist():
        law = ContactLaw(k_n=1e4 * factor)
        estimate = stability_estimate(law)
        rows.append(
            StabilityRow(
                law.k_n,
                largest_stable_dt(law),
                estimate.limit,
                estimate.spring,
                estimate.normal_damping,
                estimate.tangential_damping,
            )
        )
    return rows


def verification_table(*, progress: bool = False) -> list[dict]:
    """Every verification quantity with its independent reference (``dem verify table``),
    each with the criterion it must meet (docs/dem.md lists them) and whether it does;
    ``progress``: a bar over the scenes on stderr (about a minute on one core in all)."""
    rows = []
    scenes = ("collisions", "elastic box", "resting grain", "column", "inclines",
              "stability map")  # fmt: skip
    bar = tqdm(total=len(scenes), unit="scene", desc="verification", disable=not progress)

    def next_scene(name):
        bar.update(0 if name == scenes[0] else 1)
        bar.set_postfix_str(name)

    def add(scene, engine, reference, note="", within=1e-3, ratio=None, up_to=False):
        """A row passes where its relative difference is <= ``within`` or, given ``ratio``
        (low, high), where low <= engine / reference < high (<= high with ``up_to``)."""
        difference = abs(engine - reference) / abs(reference) if reference else abs(engine)
        if ratio is None:
            criterion, passed = f"rel. diff <= {within:.0e}", difference <= within
        else:
            share, below = engine / reference, "<=" if up_to else "<"
            criterion = f"{ratio[0]:g} <= engine/reference {below} {ratio[1]:g}"
            passed = ratio[0] <= share and (share <= ratio[1] if up_to else share < ratio[1])
        rows.append({"scene": scene, "engine": float(engine), "reference": float(reference),
                     "relative_difference": float(difference), "criterion": criterion,
                     "passed": bool(passed), "note": note})  # fmt: skip

    try:  # closed before a Ctrl-C's message, not redrawn after it at exit
        next_scene("collisions")
        for clip in (True, False):
            law = ContactLaw(clip_attractive=clip)
            for speed in (0.1, 1.0, 3.0):
                ours, ode = collision(speed, law), collision_ode(speed, law)
                tag = f"head-on V={speed:g} {'clipped' if clip else 'unclipped'}"
                add(f"{tag}: restitution", ours.restitution, ode.restitution)
                add(f"{tag}: max overlap", ours.max_overlap, ode.max_overlap)
                if ours.contact_duration is not None and ode.contact_duration is not None:
                    add(f"{tag}: contact duration", ours.contact_duration, ode.contact_duration)
        spin = {"tangential_speed": 0.5, "spins": (2.0, -1.0)}
        ours, ode = collision(1.0, **spin), collision_ode(1.0, **spin)
        add("oblique V=1, vt=0.5, spins (2,-1): restitution", ours.restitution, ode.restitution)
        add("oblique: tangential impulse", ours.tangential_impulse, ode.tangential_impulse)
        add("oblique: final spin 0", ours.final_spins[0], ode.final_spins[0])
        add("oblique: final spin 1", ours.final_spins[1], ode.final_spins[1])
        next_scene("elastic box")
        energy = elastic_energy()
        for row in energy:
            add(f"elastic box dt={row.dt:.3g}: max |dE|/E", row.max_relative_energy_error, 0.0,
                within=1e-3)  # fmt: skip
        order = math.log(energy[-1].max_relative_energy_error / energy[0].max_relative_energy_error)
        order /= math.log(energy[-1].dt / energy[0].dt)
        add("elastic box: order of the energy error in dt", order, 2.0, within=0.07)
        next_scene("resting grain")
        resting = resting_grain()
        add("resting grain: floor force / weight", -resting["floor_force"][1], resting["weight"],
            within=1e-9)  # fmt: skip
        next_scene("column")
        stack = column()
        add("column of 10: floor force / N m g", -stack["floor_force"][1], stack["weight"],
            within=1e-9)  # fmt: skip
        next_scene("inclines")
        trapped = trapped_on_incline()
        add("incline 15 deg, trapped: force along slope", trapped["incline_force"][0],
            trapped["expected"][0], within=1e-8)  # fmt: skip
        add("incline 15 deg, trapped: force normal", trapped["incline_force"][1],
            trapped["expected"][1], within=1e-8)  # fmt: skip
        rolling = rolling_on_incline()
        add("incline 33 deg, rolling: mean normal force", rolling["mean_normal_force"],
            rolling["momentum_balance"],
            "vs m g cos + m dv_n / T: the step's momentum bookkeeping (third law, kicks), "
            "true for any contact law; the next row tests the contact", within=1e-6)  # fmt: skip
        add("incline 33 deg, rolling: mean normal force", rolling["mean_normal_force"],
            rolling["weight_normal"], "vs m g cos (hops)", within=0.1)  # fmt: skip
        next_scene("stability map")
        law = ContactLaw()
        estimate = stability_estimate(law)
        normal, tangential = damping_rates(dense_pile(law), law)
        # a finite pile's rates approach the infinite packing's from below
        add("triangular pile: largest normal damping rate", normal, 2.0 / estimate.normal_damping,
            "vs the infinite packing's 6 gamma_n/m", ratio=(0.9, 1.0), up_to=True)  # fmt: skip
        add("triangular pile: largest tangential damping rate", tangential,
            2.0 / estimate.tangential_damping,
            "vs the infinite packing's 24 gamma_s/m", ratio=(0.85, 1.0), up_to=True)  # fmt: skip
        for row in stability_map():  # stable up to the estimate, and not far beyond it
            add(f"largest stable dt, k_n = {row.k_n:.0e}", row.measured, row.estimate,
                "vs min(spring, damping) estimate", ratio=(1.0, 1.5))  # fmt: skip
        bar.update(1)
    finally:
        bar.close()
    return rows
