"""The state of a 2D disk system: arrays of positions, velocities, spins, diameters, flags.

Reduced units throughout: the reference diameter d, mass m and gravity g are 1. A disk of
diameter ``a`` has mass ``a^2`` (uniform areal density, so d = 1 weighs m = 1) and moment of
inertia ``m a^2 / 8``. Fixed disks (walls, floor, hopper) never move; they take part in
contacts like any other disk, and the force on them is recorded.
"""

from dataclasses import dataclass, field

import numpy as np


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
        n = len(self.positions)
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64).reshape(n, 2)
        self.velocities = np.ascontiguousarray(self.velocities, dtype=np.float64).reshape(n, 2)
        self.spins = np.ascontiguousarray(self.spins, dtype=np.float64).reshape(n)
        self.diameters = np.ascontiguousarray(self.diameters, dtype=np.float64).reshape(n)
        self.fixed = np.ascontiguousarray(self.fixed, dtype=np.bool_).reshape(n)
        if self.ids is None:
            self.ids = np.arange(n, dtype=np.int64)
        if self.forces is None:
            self.forces = np.zeros((n, 2))
        if self.torques is None:
            self.torques = np.zeros(n)
        if np.any(self.diameters <= 0) or not np.all(np.isfinite(self.diameters)):
            raise ValueError("State: every diameter must be finite and > 0")
        for name in ("positions", "velocities", "spins"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"State: {name} must be finite")
        if np.any(self.velocities[self.fixed] != 0) or np.any(self.spins[self.fixed] != 0):
            raise ValueError("State: fixed disks must have zero velocity and spin")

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
        return State(
            np.concatenate([s.positions for s in states]),
            np.concatenate([s.velocities for s in states]),
            np.concatenate([s.spins for s in states]),
            np.concatenate([s.diameters for s in states]),
            np.concatenate([s.fixed for s in states]),
        )


def disks(positions, *, diameter=1.0, velocities=None, spins=None, fixed=False) -> State:
    """Disks of one diameter at ``positions``, at rest unless velocities/spins are given."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    n = len(positions)
    return State(
        positions,
        np.zeros((n, 2)) if velocities is None else velocities,
        np.zeros(n) if spins is None else spins,
        np.full(n, float(diameter)),
        np.full(n, bool(fixed)),
    )


def wall_of_disks(start, end, *, diameter=1.0, spacing=None) -> State:
    """A straight row of fixed disks from ``start`` to ``end`` (centres), ``spacing`` apart.

    The default spacing is one diameter: touching disks, a rough wall as in the paper.
    """
    start, end = np.asarray(start, float), np.asarray(end, float)
    spacing = diameter if spacing is None else spacing
    length = float(np.linalg.norm(end - start))
    count = max(round(length / spacing) + 1, 2)
    t = np.linspace(0.0, 1.0, count)[:, None]
    return disks(start + t * (end - start), diameter=diameter, fixed=True)
