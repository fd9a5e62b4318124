"""The state of a 2D disk system: arrays of positions, velocities, spins, diameters, flags.

Reduced units throughout (docs/model.md): the reference diameter d, mass m and gravity g are
1. A disk of diameter ``a`` has mass ``a^2`` (uniform areal density, so d = 1 weighs m = 1) and
moment of inertia ``m a^2 / 8``. Fixed disks (walls, floor, hopper) never move; they take part in
contacts like any other disk, and the force on them is recorded.
"""

from dataclasses import dataclass, field

import numpy as np

from . import checks
from .checks import InputError, InputTypeError


@dataclass
class State:
    """Particle arrays, float64 and shaped (n, 2) for vectors; ``ids`` survive re-sorting."""

    positions: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray
    diameters: np.ndarray
    fixed: np.ndarray
    ids: np.ndarray = field(default=None)
    forces: np.ndarray = field(default=None)
    torques: np.ndarray = field(default=None)
    time: float = 0.0

    def __post_init__(self):
        where = "State"
        self.positions = checks.real_array(where, "positions", self.positions, (-1, 2))
        n = len(self.positions)
        self.velocities = checks.real_array(where, "velocities", self.velocities, (n, 2))
        self.spins = checks.real_array(where, "spins", self.spins, (n,))
        self.diameters = checks.real_array(where, "diameters", self.diameters, (n,))
        self.fixed = checks.bool_array(where, "fixed", self.fixed, (n,))
        if self.ids is None:
            self.ids = np.arange(n, dtype=np.int64)
        else:
            ids = checks.real_array(where, "ids", self.ids, (n,))
            if np.any(ids != np.round(ids)) or len(np.unique(ids)) != n:
                raise InputError(f"{where}: ids must be {n} distinct integers")
            self.ids = ids.astype(np.int64)
        if self.forces is None:
            self.forces = np.zeros((n, 2))
        self.forces = checks.real_array(where, "forces", self.forces, (n, 2))
        if self.torques is None:
            self.torques = np.zeros(n)
        self.torques = checks.real_array(where, "torques", self.torques, (n,))
        self.time = checks.finite(where, "time", self.time)
        if np.any(self.diameters <= 0):
            raise InputError(f"{where}: every diameter must be finite and > 0")
        if np.any(self.velocities[self.fixed] != 0) or np.any(self.spins[self.fixed] != 0):
            raise InputError(f"{where}: fixed disks must have zero velocity and spin")

    @property
    def n(self) -> int:
        return len(self.positions)

    @property
    def masses(self) -> np.ndarray:
        return self.diameters**2

    @property
    def inertias(self) -> np.ndarray:
        return self.masses * self.diameters**2 / 8.0

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the mobile disks."""
        moving = ~self.fixed
        m, inertia = self.masses[moving], self.inertias[moving]
        v2 = np.sum(self.velocities[moving] ** 2, axis=1)
        return float(0.5 * np.dot(m, v2) + 0.5 * np.dot(inertia, self.spins[moving] ** 2))

    def copy(self) -> "State":
        return State(
            self.positions.copy(),
            self.velocities.copy(),
            self.spins.copy(),
            self.diameters.copy(),
            self.fixed.copy(),
            self.ids.copy(),
            self.forces.copy(),
            self.torques.copy(),
            self.time,
        )

    @staticmethod
    def concatenate(*states: "State") -> "State":
        """Join states (e.g. mobile grains and a wall); ids are renumbered in order."""
        for k, state in enumerate(states):
            if not isinstance(state, State):
                raise InputTypeError(f"State.concatenate: states must be States, #{k} is {state!r}")
        if not states:
            raise InputError("State.concatenate: states must hold at least one State")
        return State(
            np.concatenate([s.positions for s in states]),
            np.concatenate([s.velocities for s in states]),
            np.concatenate([s.spins for s in states]),
            np.concatenate([s.diameters for s in states]),
            np.concatenate([s.fixed for s in states]),
        )


def disks(positions, *, diameter=1.0, velocities=None, spins=None, fixed=False) -> State:
    """Disks of one diameter at ``positions`` (shape (n, 2)), at rest unless velocities
    (n, 2) and spins (n,) are given."""
    positions = checks.real_array("disks", "positions", positions, (-1, 2))
    n = len(positions)
    diameter = checks.positive("disks", "diameter", diameter)
    fixed = checks.flag("disks", "fixed", fixed)
    if velocities is not None:
        velocities = checks.real_array("disks", "velocities", velocities, (n, 2))
    if spins is not None:
        spins = checks.real_array("disks", "spins", spins, (n,))
    return State(
        positions,
        np.zeros((n, 2)) if velocities is None else velocities,
        np.zeros(n) if spins is None else spins,
        np.full(n, diameter),
        np.full(n, fixed),
    )


# a wall of more disks than this is a mistake (a spacing far too small), not a wall
_MOST_WALL_DISKS = 10**7


def wall_of_disks(start, end, *, diameter=1.0, spacing=None) -> State:
    """A straight row of fixed disks from ``start`` to ``end`` (centres), ``spacing`` apart.

    The default spacing is one diameter: touching disks, a rough wall as in the paper.
    """
    where = "wall_of_disks"
    start = checks.real_array(where, "start", start, (2,))
    end = checks.real_array(where, "end", end, (2,))
    diameter = checks.positive(where, "diameter", diameter)
    spacing = diameter if spacing is None else checks.positive(where, "spacing", spacing)
    length = float(np.linalg.norm(end - start))
    if not length / spacing < _MOST_WALL_DISKS:
        raise InputError(
            f"{where}: spacing {spacing:g} over a length {length:g} makes more than "
            f"{_MOST_WALL_DISKS:g} disks; spacing must be > length / {_MOST_WALL_DISKS:g}"
        )
    count = max(round(length / spacing) + 1, 2)
    t = np.linspace(0.0, 1.0, count)[:, None]
    return disks(start + t * (end - start), diameter=diameter, fixed=True)
