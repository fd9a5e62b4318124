"""The flat-bottomed silo of the paper: rough walls and floor of fixed disks, an outlet.

This module builds the geometry and a settled packing; the full discharge protocol (the
hopper fill, measurements, the run file) belongs to the silo scene proper.
"""

import numpy as np

from ..simulation import Simulation
from ..state import State, disks, wall_of_disks


def silo_walls(width: float = 50.0, height: float = 110.0) -> State:
    """Floor and two side walls of touching fixed unit disks around [0, width] x [0, height].

    Wall centres sit half a diameter outside the interior, so the free width is ``width``.
    """
    left, right = -0.5, width + 0.5
    return State.concatenate(
        wall_of_disks((left, -0.5), (right, -0.5)),
        wall_of_disks((left, 0.5), (left, height)),
        wall_of_disks((right, 0.5), (right, height)),
    )


def outlet_disks(walls: State, width: float, outlet_width: float) -> np.ndarray:
    """Mask of the floor disks that block an outlet of ``outlet_width`` at the centre."""
    centre = 0.5 * width
    x, y = walls.positions[:, 0], walls.positions[:, 1]
    return (y < 0) & (np.abs(x - centre) < 0.5 * outlet_width + 0.5)


def lattice_grains(
    count: int, width: float, rng: np.random.Generator, *, spacing: float = 0.998, speed=0.1
) -> State:
    """``count`` unit grains on a triangular lattice filling the width from y = 0.6 up,
    with Gaussian velocities of standard deviation ``speed``."""
    per_row = int((width - 1.0) // spacing)
    k = np.arange(count)
    row, column = k // per_row, k % per_row
    x = 0.5 + spacing * column + 0.5 * spacing * (row % 2)
    x = np.minimum(x, width - 0.5)
    y = 0.6 + row * spacing * np.sqrt(3.0) / 2.0
    velocities = rng.normal(scale=speed, size=(count, 2))
    return disks(np.column_stack([x, y]), velocities=velocities)


def settled_silo(
    count: int = 5000,
    width: float = 50.0,
    *,
    settle_time: float = 3.0,
    seed: int = 0,
    law=None,
    progress: bool = False,
) -> Simulation:
    """A closed silo with ``count`` grains, settled for ``settle_time`` (lattice start)."""
    rng = np.random.default_rng(seed)
    grains = lattice_grains(count, width, rng)
    walls = silo_walls(width, float(grains.positions[:, 1].max()) + 10.0)
    kwargs = {} if law is None else {"law": law}
    simulation = Simulation(State.concatenate(grains, walls), **kwargs)
    simulation.run(int(settle_time / simulation.dt), progress=progress)
    return simulation


def open_outlet(
    simulation: Simulation, width: float, outlet_width: float, *, chunks: int | None = None
) -> Simulation:
    """A new simulation of the same state with the outlet's floor disks removed; grains
    that fall 5 d below the floor are removed at neighbour-list rebuilds."""
    state = simulation.state
    blocking = outlet_disks(state, width, outlet_width) & state.fixed
    keep = ~blocking
    opened = State(
        state.positions[keep], state.velocities[keep], state.spins[keep],
        state.diameters[keep], state.fixed[keep], state.ids[keep],
        state.forces[keep], state.torques[keep], state.time,
    )  # fmt: skip
    return Simulation(
        opened, simulation.law, dt=simulation.dt, gravity=simulation.gravity,
        skin=simulation.skin, removal_height=-5.0, chunks=chunks,
    )  # fmt: skip
