"""Cell lists feeding a half Verlet list with a skin.

At every rebuild the disks are re-sorted by cell (so that neighbours are neighbours in
memory too: flowing grains otherwise scatter), then each pair within
``(a_i + a_j)/2 + skin`` is stored once (CSR layout: ``start[i]:start[i+1]`` indexes
``partners``). Pairs of two fixed disks are never stored. The list stays valid until some
disk has moved by more than ``skin / 2`` since the build.

Cells are hashed into a table of at most ``4 n + 16`` buckets, so that memory and time scale
with the number of disks, not with the bounding box (two disks 1e6 apart need no 1e12
cells). The hash tiles the plane: cell (column, row) goes to bucket
``(row mod tile_rows) * tile_columns + (column mod tile_columns)``. When the bounding box
has no more cells than the table, the tile is the whole box and the bucket is the plain
row-major cell index (the order of a compact packing is unchanged); otherwise far cells
share buckets, and each disk's own (column, row) is kept so that a bucket's members from
other cells are skipped: every pair is still found exactly once.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit

# Cell coordinates are int64 computed from float64 positions: beyond 2^52 cells along an
# axis, neighbouring positions no longer map to neighbouring cells.
_MOST_CELLS_PER_AXIS = 2.0**52


class CellGrid(NamedTuple):
    x_low: float
    y_low: float
    columns: int
    rows: int
    tile_columns: int
    tile_rows: int
    cell_size: float


@njit(cache=True)
def _kept_bounds(positions, keep):
    """(count, low, high) of the kept positions: one pass (numpy's ``min(axis=0)`` of an
    (n, 2) array measured 80 us for 1800 disks, most of a rebuild's cost)."""
    count = 0
    low = np.full(2, np.inf)
    high = np.full(2, -np.inf)
    for i in range(positions.shape[0]):
        if keep[i]:
            count += 1
            for axis in range(2):
                x = positions[i, axis]
                if math.isnan(x):  # as numpy's min would: a NaN span, which is refused
                    return count, np.full(2, np.nan), np.full(2, np.nan)
                low[axis] = min(low[axis], x)
                high[axis] = max(high[axis], x)
    return count, low, high


def cell_grid(positions: np.ndarray, cell_size: float, keep: np.ndarray | None = None) -> CellGrid:
    """The cell grid of ``positions`` (those where ``keep``, if given) and its hash tile (a
    table of <= 4 n + 16 buckets)."""
    if keep is None:
        keep = np.ones(positions.shape[0], dtype=np.bool_)
    n, low, high = _kept_bounds(positions, keep)
    if n == 0:
        return CellGrid(0.0, 0.0, 1, 1, 1, 1, cell_size)
    spans = (high - low) / cell_size
    if not np.all(spans < _MOST_CELLS_PER_AXIS):
        raise ValueError(
            f"positions span {float(np.max(high - low)):.3g} diameters, more than "
            f"{_MOST_CELLS_PER_AXIS:.3g} cells of {cell_size:g}: no neighbour search resolves "
            "contacts there"
        )
    columns, rows = int(spans[0]) + 1, int(spans[1]) + 1
    table = 4 * n + 16
    if columns * rows <= table:
        tile_columns, tile_rows = columns, rows
    elif rows * rows <= table:  # short and wide: keep every row
        tile_columns, tile_rows = table // rows, rows
    elif columns * columns <= table:  # tall and narrow: keep every column
        tile_columns, tile_rows = columns, table // columns
    else:
        tile_columns = tile_rows = math.isqrt(table)
    return CellGrid(float(low[0]), float(low[1]), columns, rows, tile_columns, tile_rows,
                    cell_size)  # fmt: skip


@njit(cache=True, inline="always")
def _column_row(positions, i, x_low, y_low, cell_size):
    return int((positions[i, 0] - x_low) / cell_size), int((positions[i, 1] - y_low) / cell_size)


@njit(cache=True, inline="always")
def _bucket(column, row, tile_columns, tile_rows):
    return (row % tile_rows) * tile_columns + column % tile_columns


@njit(cache=True)
def _cell_sort_order(positions, keep, x_low, y_low, cell_size, tile_columns, tile_rows):
    n = positions.shape[0]
    buckets = tile_columns * tile_rows
    bucket = np.empty(n, dtype=np.int64)
    counts = np.zeros(buckets + 1, dtype=np.int64)
    for i in range(n):
        if keep[i]:
            column, row = _column_row(positions, i, x_low, y_low, cell_size)
            bucket[i] = _bucket(column, row, tile_columns, tile_rows)
            counts[bucket[i] + 1] += 1
    for c in range(buckets):
        counts[c + 1] += counts[c]
    order = np.empty(counts[-1], dtype=np.int64)
    for i in range(n):
        if keep[i]:
            order[counts[bucket[i]]] = i
            counts[bucket[i]] += 1
    return order


def cell_sort_order(
    positions: np.ndarray, keep: np.ndarray, cell_size: float
) -> tuple[np.ndarray, CellGrid]:
    """Indices of the kept disks, sorted by bucket (a counting sort; row-major cells), and
    the cell grid of the kept disks (the grid of the sorted state too: the same disks)."""
    grid = cell_grid(positions, cell_size, keep)
    order = _cell_sort_order(positions, keep, grid.x_low, grid.y_low, cell_size,
                             grid.tile_columns, grid.tile_rows)  # fmt: skip
    return order, grid


@njit(cache=True)
def _build_half_list(positions, diameters, fixed, skin, x_low, y_low, cell_size, columns,
                     rows, tile_columns, tile_rows, capacity):  # fmt: skip
    n = positions.shape[0]
    buckets = tile_columns * tile_rows
    cell_column = np.empty(n, dtype=np.int64)
    cell_row = np.empty(n, dtype=np.int64)
    bucket_start = np.zeros(buckets + 1, dtype=np.int64)
    bucket_of = np.empty(n, dtype=np.int64)
    for i in range(n):
        cell_column[i], cell_row[i] = _column_row(positions, i, x_low, y_low, cell_size)
        bucket_of[i] = _bucket(cell_column[i], cell_row[i], tile_columns, tile_rows)
        bucket_start[bucket_of[i] + 1] += 1
    for c in range(buckets):
        bucket_start[c + 1] += bucket_start[c]
    members = np.empty(n, dtype=np.int64)
    fill = bucket_start[:-1].copy()
    for i in range(n):
        members[fill[bucket_of[i]]] = i
        fill[bucket_of[i]] += 1

    # Half stencil: the own cell (j > i), right, and the three cells above. One sweep into
    # a buffer that doubles when full: a counting sweep first would find every pair twice.
    offsets_x = np.array([0, 1, -1, 0, 1])
    offsets_y = np.array([0, 0, 1, 1, 1])
    start = np.zeros(n + 1, dtype=np.int64)
    partners = np.empty(max(capacity, 16), dtype=np.int64)
    size = 0
    for i in range(n):
        xi, yi, ai, fixed_i = positions[i, 0], positions[i, 1], diameters[i], fixed[i]
        # the stencil's buckets from i's by a wrap of +-1, not a modulo per cell (the two
        # integer divisions of each were most of the build's time)
        tile_col = bucket_of[i] % tile_columns
        tile_row = bucket_of[i] // tile_columns
        for k in range(5):
            c_col, c_row = cell_column[i] + offsets_x[k], cell_row[i] + offsets_y[k]
            if c_col < 0 or c_col >= columns or c_row >= rows:
                continue
            b_col, b_row = tile_col + offsets_x[k], tile_row + offsets_y[k]
            if b_col == tile_columns:
                b_col = 0
            elif b_col < 0:
                b_col = tile_columns - 1
            if b_row == tile_rows:
                b_row = 0
            b = b_row * tile_columns + b_col
            for m in range(bucket_start[b], bucket_start[b + 1]):
                j = members[m]
                if cell_column[j] != c_col or cell_row[j] != c_row:
                    continue  # another cell hashed to the same bucket
                if (k == 0 and j <= i) or (fixed_i and fixed[j]):
                    continue
                reach = 0.5 * (ai + diameters[j]) + skin
                dx, dy = xi - positions[j, 0], yi - positions[j, 1]
                if dx * dx + dy * dy < reach * reach:
                    if size == partners.shape[0]:
                        grown = np.empty(2 * size, dtype=np.int64)
                        grown[:size] = partners
                        partners = grown
                    partners[size] = j
                    size += 1
        start[i + 1] = size
    return start, partners[:size]


def build_half_list(
    positions: np.ndarray, diameters: np.ndarray, fixed: np.ndarray, skin: float,
    cell_size: float, grid: CellGrid | None = None, capacity: int = 0,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(start, partners) of the half Verlet list; positions should be cell-sorted. ``grid``:
    their cell grid if known (the sort's, :func:`cell_sort_order`); ``capacity``: the
    expected number of pairs (the last list's), which saves the buffer's regrowth."""
    grid = cell_grid(positions, cell_size) if grid is None else grid
    return _build_half_list(positions, diameters, fixed, skin, grid.x_low, grid.y_low,
                            cell_size, grid.columns, grid.rows, grid.tile_columns,
                            grid.tile_rows, capacity)  # fmt: skip


def cell_size_for(diameters: np.ndarray, skin: float) -> float:
    return float(np.max(diameters)) + skin
