"""Measurements of a discharging silo on the live state: exits, window frames, contacts.

Each kernel is one pass over the disks in numba; the protocol (:mod:`dem.protocol`) calls
them from its writers. Grains are addressed by their ``ids`` (stable across the re-sorting at
neighbour-list rebuilds); per-grain memory is indexed by id.
"""

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _exits_now(i, ids, positions, fixed, exited, floor_level):
    """Whether disk i is a mobile grain below ``floor_level`` not yet counted as exited."""
    return not fixed[i] and positions[i, 1] < floor_level and not exited[ids[i]]


@njit(cache=True)
def new_exits(ids, positions, fixed, exited, floor_level):
    """Ids of mobile grains whose centre is below ``floor_level`` for the first time
    (``exited[id]`` is set for them)."""
    found = np.empty(positions.shape[0], dtype=np.int64)
    count = 0
    for i in range(positions.shape[0]):
        if _exits_now(i, ids, positions, fixed, exited, floor_level):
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


@njit(cache=True)
def scan_due(ids, positions, fixed, exited, floor_level, window, last_z, resolution, framed):
    """Whether the discharge's writer has work now: a grain :func:`new_exits` would report,
    or a window frame due (``framed``: one was written before; then a frame is due when the
    grains of the last frame still in the window fell ``resolution`` on average since)."""
    for i in range(positions.shape[0]):
        if _exits_now(i, ids, positions, fixed, exited, floor_level):
            return True
    if not framed:
        return True
    mean, count = window_mean_drop(ids, positions, fixed, window, last_z)
    return frame_due(mean, count, resolution)


@njit(cache=True)
def frame_due(mean, count, resolution):
    """The window-frame rule: ``count`` grains of the last frame in the window fell ``mean``
    on average; a frame is due from a fall of ``resolution``."""
    return count > 0 and not mean < resolution


def in_window(positions: np.ndarray, fixed: np.ndarray, window: np.ndarray) -> np.ndarray:
    x, z = positions[:, 0], positions[:, 1]
    return ~fixed & (x >= window[0]) & (x <= window[1]) & (z >= window[2]) & (z <= window[3])


def contact_counts(positions: np.ndarray, diameters: np.ndarray, gap: float):
    """Per disk: contacts (overlap > 0) and neighbours (surface gap below ``gap``), over
    every pair (its own cell search: the Verlet list guarantees only the overlapping pairs)."""
    if positions.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return _contact_counts(positions, diameters, float(gap), float(diameters.max()) + gap)


@njit(cache=True, inline="always")
def _count_pair(i, j, positions, diameters, gap, contacts, neighbours):
    dx = positions[i, 0] - positions[j, 0]
    dy = positions[i, 1] - positions[j, 1]
    distance = np.sqrt(dx * dx + dy * dy)
    contact = 0.5 * (diameters[i] + diameters[j])
    if distance < contact + gap:
        neighbours[i] += 1
        neighbours[j] += 1
        if distance < contact:
            contacts[i] += 1
            contacts[j] += 1


@njit(cache=True)
def _contact_counts(positions, diameters, gap, cell):
    # Disks sorted by the key of their cell (cells of side ``cell`` >= any pair's reach, so
    # every pair within reach is in one cell or two adjacent ones): each cell is a run of the
    # sorted keys, and the runs of its neighbour cells are found by pointers that only move
    # forward. No table of cells, so any span costs the same.
    n = positions.shape[0]
    x_low, z_low = positions[:, 0].min(), positions[:, 1].min()
    column = np.empty(n, dtype=np.int64)
    row = np.empty(n, dtype=np.int64)
    for i in range(n):
        column[i] = int((positions[i, 0] - x_low) / cell)
        row[i] = int((positions[i, 1] - z_low) / cell)
    columns = column.max() + 3  # a key's column +-1 never wraps into another row
    key = row * columns + column + 1
    order = np.argsort(key, kind="mergesort")
    keys = key[order]
    contacts = np.zeros(n, dtype=np.int64)
    neighbours = np.zeros(n, dtype=np.int64)
    # half stencil: the own cell (each pair once), the right one, the three above
    offsets = np.array([1, columns - 1, columns, columns + 1])
    low = np.zeros(4, dtype=np.int64)
    high = np.zeros(4, dtype=np.int64)
    first = 0
    while first < n:
        last = first
        while last < n and keys[last] == keys[first]:
            last += 1
        for s in range(4):
            target = keys[first] + offsets[s]
            while low[s] < n and keys[low[s]] < target:
                low[s] += 1
            high[s] = low[s]
            while high[s] < n and keys[high[s]] == target:
                high[s] += 1
        for a in range(first, last):
            i = order[a]
            for b in range(a + 1, last):
                _count_pair(i, order[b], positions, diameters, gap, contacts, neighbours)
            for s in range(4):
                for b in range(low[s], high[s]):
                    _count_pair(i, order[b], positions, diameters, gap, contacts, neighbours)
        first = last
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
