"""Measurements of a discharging silo on the live state: exits, window frames, contacts.

Each kernel is one pass over the disks in numba; the protocol (:mod:`dem.protocol`) calls
them from its writers. Grains are addressed by their ``ids`` (stable across the re-sorting at
neighbour-list rebuilds); per-grain memory is indexed by id.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def new_exits(ids, positions, fixed, exited, floor_level):
    """Ids of mobile grains whose centre is below ``floor_level`` for the first time
    (``exited[id]`` is set for them)."""
    found = np.empty(positions.shape[0], dtype=np.int64)
    count = 0
    for i in range(positions.shape[0]):
        if not fixed[i] and positions[i, 1] < floor_level and not exited[ids[i]]:
            exited[ids[i]] = True
            found[count] = ids[i]
            count += 1
    return found[:count]


@njit(cache=True)
def window_mean_drop(ids, positions, fixed, window, last_z):
    """Mean fall ``last_z[id] - z`` since the last frame of the grains in the window now that
    were in it then (``last_z`` is NaN for the others); returns (mean, how many)."""
    total = 0.0
    count = 0
    for i in range(positions.shape[0]):
        x, z = positions[i, 0], positions[i, 1]
        if fixed[i] or x < window[0] or x > window[1] or z < window[2] or z > window[3]:
            continue
        before = last_z[ids[i]]
        if before == before:  # not NaN: it was in the last frame
            total += before - z
            count += 1
    return (total / count if count else 0.0), count


def in_window(positions: np.ndarray, fixed: np.ndarray, window: np.ndarray) -> np.ndarray:
    x, z = positions[:, 0], positions[:, 1]
    return ~fixed & (x >= window[0]) & (x <= window[1]) & (z >= window[2]) & (z <= window[3])


def contact_counts(positions: np.ndarray, diameters: np.ndarray, gap: float):
    """Per disk: contacts (overlap > 0) and neighbours (surface gap below ``gap``), over
    every pair (a KD-tree: the Verlet list guarantees only the overlapping pairs)."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(positions).query_pairs(float(diameters.max()) + gap, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    distance = np.linalg.norm(positions[i] - positions[j], axis=1)
    contact = 0.5 * (diameters[i] + diameters[j])
    n = positions.shape[0]
    touching, near = distance < contact, distance < contact + gap
    contacts = np.bincount(i[touching], minlength=n) + np.bincount(j[touching], minlength=n)
    neighbours = np.bincount(i[near], minlength=n) + np.bincount(j[near], minlength=n)
    return contacts, neighbours


def top_height(positions: np.ndarray, fixed: np.ndarray, axis: float, band: float, grains: int):
    """The top of the pile near the axis: mean height of the ``grains`` highest mobile grain
    centres within ``band / 2`` of the axis (robust to one grain bouncing on the surface)."""
    near = ~fixed & (np.abs(positions[:, 0] - axis) < 0.5 * band)
    heights = positions[near, 1]
    if heights.size == 0:
        return float("nan")
    k = min(grains, heights.size)
    return float(np.mean(np.partition(heights, heights.size - k)[-k:]))
