"""Cell lists feeding a half Verlet list with a skin.

At every rebuild the disks are re-sorted by cell (so that neighbours are neighbours in
memory too: flowing grains otherwise scatter), then each pair within
``(a_i + a_j)/2 + skin`` is stored once (CSR layout: ``start[i]:start[i+1]`` indexes
``partners``). Pairs of two fixed disks are never stored. The list stays valid until some
disk has moved by more than ``skin / 2`` since the build.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def _cell_grid(positions, cell_size):
    x_low, y_low = positions[0, 0], positions[0, 1]
    x_high, y_high = x_low, y_low
    for i in range(positions.shape[0]):
        x, y = positions[i, 0], positions[i, 1]
        x_low, x_high = min(x_low, x), max(x_high, x)
        y_low, y_high = min(y_low, y), max(y_high, y)
    columns = int((x_high - x_low) / cell_size) + 1
    rows = int((y_high - y_low) / cell_size) + 1
    return x_low, y_low, columns, rows


@njit(cache=True, inline="always")
def _cell_of(positions, i, x_low, y_low, cell_size, columns):
    column = int((positions[i, 0] - x_low) / cell_size)
    row = int((positions[i, 1] - y_low) / cell_size)
    return row * columns + column


@njit(cache=True)
def cell_sort_order(positions, keep, cell_size):
    """Indices of the kept disks, sorted by cell (a counting sort, row-major cells)."""
    x_low, y_low, columns, rows = _cell_grid(positions, cell_size)
    n = positions.shape[0]
    cell = np.empty(n, dtype=np.int64)
    counts = np.zeros(columns * rows + 1, dtype=np.int64)
    for i in range(n):
        if keep[i]:
            cell[i] = _cell_of(positions, i, x_low, y_low, cell_size, columns)
            counts[cell[i] + 1] += 1
    for c in range(columns * rows):
        counts[c + 1] += counts[c]
    order = np.empty(counts[-1], dtype=np.int64)
    for i in range(n):
        if keep[i]:
            order[counts[cell[i]]] = i
            counts[cell[i]] += 1
    return order


@njit(cache=True)
def build_half_list(positions, diameters, fixed, skin, cell_size):
    """(start, partners) of the half Verlet list; positions should be cell-sorted."""
    n = positions.shape[0]
    x_low, y_low, columns, rows = _cell_grid(positions, cell_size)
    cell_start = np.zeros(columns * rows + 1, dtype=np.int64)
    cell_of = np.empty(n, dtype=np.int64)
    for i in range(n):
        cell_of[i] = _cell_of(positions, i, x_low, y_low, cell_size, columns)
        cell_start[cell_of[i] + 1] += 1
    for c in range(columns * rows):
        cell_start[c + 1] += cell_start[c]
    members = np.empty(n, dtype=np.int64)
    fill = cell_start[:-1].copy()
    for i in range(n):
        members[fill[cell_of[i]]] = i
        fill[cell_of[i]] += 1

    # Half stencil: the own cell (j > i), right, and the three cells above.
    offsets_x = np.array([0, 1, -1, 0, 1])
    offsets_y = np.array([0, 0, 1, 1, 1])
    counts = np.zeros(n + 1, dtype=np.int64)
    for sweep in range(2):
        partners = np.empty(counts[n] if sweep == 1 else 0, dtype=np.int64)
        cursor = counts[:-1].copy()
        for i in range(n):
            column = cell_of[i] % columns
            row = cell_of[i] // columns
            xi, yi, ai, fixed_i = positions[i, 0], positions[i, 1], diameters[i], fixed[i]
            for k in range(5):
                c_col, c_row = column + offsets_x[k], row + offsets_y[k]
                if c_col < 0 or c_col >= columns or c_row >= rows:
                    continue
                c = c_row * columns + c_col
                for m in range(cell_start[c], cell_start[c + 1]):
                    j = members[m]
                    if (k == 0 and j <= i) or (fixed_i and fixed[j]):
                        continue
                    reach = 0.5 * (ai + diameters[j]) + skin
                    dx, dy = xi - positions[j, 0], yi - positions[j, 1]
                    if dx * dx + dy * dy < reach * reach:
                        if sweep == 0:
                            counts[i + 1] += 1
                        else:
                            partners[cursor[i]] = j
                            cursor[i] += 1
        if sweep == 0:
            for i in range(n):
                counts[i + 1] += counts[i]
    return counts, partners


def cell_size_for(diameters: np.ndarray, skin: float) -> float:
    return float(np.max(diameters)) + skin
