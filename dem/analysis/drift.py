"""Four readings of "we subtract the mean downward velocity of the flow" (paper, Fig. 2).

The measured interval is the start-up of the discharge: the window's mean velocity grows by
an order of magnitude from the opening to the 2 d drop, so how the drift is removed changes
the PDF. Each reading is one call on the tracks' one-frame displacements and returns the
drift-removed displacements (length units) and the same rescaled by a standard deviation:

(a) ``global_drift``: one mean drift and one standard deviation for the whole interval;
(b) ``frame_drift``: each frame's own mean removed, one global standard deviation;
(c) ``frame_standardised``: each frame's mean removed and divided by that frame's std;
(d) ``local_drift``: the coarse-grained local mean velocity at the grain's position and time
    removed (from a gridded field, e.g. the run file's velocity stages, or from the tracked
    grains of the same frame), one global standard deviation.

Mixing frames whose spread differs (reading b) is itself a superstatistics in time; (c) and (d)
take that mixing out. All readings treat x and z alike. x has no mean drift by symmetry, yet
the readings still differ for x: (b)-(d) subtract per-frame or local x means, which removes
the frames' collective sideways motion (at 11 d the q of x is 1.04 under (a), 1.38 under (b)).

Which reading is the paper's: read literally ("we subtract the mean downward velocity of the
flow", then rescale "by their standard deviation"), it is (a). The report takes (b) as its
primary reading, an interpretation: the frame clock is defined by the window's mean drop (a
frame each time its grains have fallen the sampling resolution on average), so the mean
velocity a frame's displacements are measured against is that frame's own, and during the
accelerating start-up one drift (a) folds the acceleration into the spread.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.interpolate import RegularGridInterpolator

from dem.checks import InputError, positive
from dem.measure.velocity_field import CUT_IN_WIDTHS

from .tracks import Increments, Tracks, as_tracks, increments, tracks_from_increments


@dataclass(frozen=True)
class DriftReading:
    """Drift-removed one-frame displacements under one reading."""

    reading: str
    displacement: np.ndarray  # (M, 2) drift removed, length units (kept increments only)
    standardised: np.ndarray  # (M, 2) displacement / spread
    drift: np.ndarray  # (M, 2) what was removed from each
    spread: np.ndarray  # (M, 2) the standard deviation each was divided by
    keep: np.ndarray  # (all increments,) which increments the reading could use
    tracks: Tracks

    def corrected_tracks(self) -> Tracks:
        """Tracks rebuilt from the drift-removed displacements (for the MSD of reading a, b, d).

        A track is cut where an increment was dropped.
        """
        full = np.zeros((self.keep.size, 2))
        full[self.keep] = self.displacement
        return tracks_from_increments(self.tracks, full, self.keep)


def _reading(name, steps: Increments, keep, drift, spread, tracks) -> DriftReading:
    displacement = steps.displacement[keep] - drift
    if np.any(spread <= 0):
        axes = [axis for axis, flat in zip("xz", np.any(spread <= 0, axis=0), strict=True)
                if flat]  # fmt: skip
        raise InputError(
            f"{name}: the {' and '.join(axes)} displacements have a standard deviation of zero "
            "(constant displacements: grains at rest, or moving along one axis only); the "
            "analysis needs both components to move"
        )
    return DriftReading(name, displacement, displacement / spread, drift, spread, keep, tracks)


def _frame_groups(steps: Increments, minimum: int):
    """Group increments by frame; frames with fewer than ``minimum`` increments are dropped."""
    _, group = np.unique(steps.frame, return_inverse=True)
    counts = np.bincount(group)
    keep = counts[group] >= minimum
    _, group = np.unique(steps.frame[keep], return_inverse=True)
    return keep, group, np.bincount(group)


def _group_means(values, group, counts):
    return np.column_stack([np.bincount(group, values[:, c]) / counts for c in range(2)])


def global_drift(tracks) -> DriftReading:
    """Reading (a): one mean drift and one standard deviation over all increments."""
    tracks = as_tracks(tracks)
    steps = increments(tracks)
    if steps.displacement.shape[0] < 2:
        raise InputError("global_drift: need at least 2 increments")
    keep = np.ones(steps.displacement.shape[0], dtype=bool)
    mean = steps.displacement.mean(axis=0)
    spread = steps.displacement.std(axis=0, ddof=1)
    shape = steps.displacement.shape
    return _reading(
        "a: global drift",
        steps,
        keep,
        np.broadcast_to(mean, shape),
        np.broadcast_to(spread, shape),
        tracks,
    )


def frame_drift(tracks) -> DriftReading:
    """Reading (b): each frame's mean displacement removed, one global standard deviation.

    Frames with a single increment carry no fluctuation and are dropped (``keep``). The
    variance divides by M - F (F frame means fitted).
    """
    tracks = as_tracks(tracks)
    steps = increments(tracks)
    keep, group, counts = _frame_groups(steps, 2)
    values = steps.displacement[keep]
    means = _group_means(values, group, counts)
    residual = values - means[group]
    dof = values.shape[0] - counts.size
    if dof < 1:
        raise InputError(
            f"frame_drift: need frames with at least 2 increments (two grains tracked over "
            f"the same frame step), got {steps.frame.size} increments, none sharing a frame "
            "with another: a single track has no frame drift to remove"
        )
    spread = np.sqrt((residual**2).sum(axis=0) / dof)
    return _reading(
        "b: frame drift", steps, keep, means[group], np.broadcast_to(spread, values.shape), tracks
    )


def frame_standardised(tracks) -> DriftReading:
    """Reading (c): each frame's increments less their mean, over their std (ddof = 1).

    Frames with fewer than 3 increments are dropped (their std is not a spread), and so are
    frames whose increments are equal in a component to rounding (grains at rest or moving
    as one block: no spread to divide by).
    """
    tracks = as_tracks(tracks)
    steps = increments(tracks)
    keep, group, counts = _frame_groups(steps, 3)
    if counts.size == 0:
        raise InputError("frame_standardised: need frames with at least 3 increments")
    values = steps.displacement[keep]
    means = _group_means(values, group, counts)
    residual = values - means[group]
    variance = _group_means(residual**2, group, counts) * (counts / (counts - 1))[:, None]
    # increments are differences of positions, each off by about eps |position|: a spread
    # below that, for the frame's own largest |position|, is rounding (grains at rest, or
    # moving as one block), not a fluctuation
    reach = np.zeros((counts.size, 2))
    np.maximum.at(reach, group, np.abs(steps.midpoint[keep]) + 0.5 * np.abs(values))
    spread = np.all(np.sqrt(variance) > 16 * np.finfo(float).eps * reach, axis=1)[group]
    if not spread.any():
        raise InputError(
            "frame_standardised: every frame's increments are equal in a component (no spread)"
        )
    keep[np.flatnonzero(keep)[~spread]] = False
    return _reading("c: frame standardised", steps, keep, means[group][spread],
                    np.sqrt(variance)[group][spread], tracks)  # fmt: skip


class GriddedVelocity:
    """A coarse-grained velocity field v(x, z, t) on a grid, interpolated (multi)linearly.

    ``velocity`` is (K, nz, nx, 2) at ``times`` (K,), e.g. ``velocity_from`` of each stage of
    a run file's /velocity_field (``runfile.read_local_velocity``) or any user arrays. K = 1 is
    a steady field. NaN cells (no material) are allowed; calling the field there, or outside
    its grid or time span, is an error (:meth:`values` gives NaN instead).
    """

    def __init__(self, x_centres, z_centres, times, velocity):
        x = np.asarray(x_centres, dtype=np.float64)
        z = np.asarray(z_centres, dtype=np.float64)
        t = np.asarray(times, dtype=np.float64)
        v = np.asarray(velocity, dtype=np.float64)
        for name, axis in (("x_centres", x), ("z_centres", z), ("times", t)):
            if axis.ndim != 1 or not np.all(np.isfinite(axis)) or np.any(np.diff(axis) <= 0):
                raise InputError(f"GriddedVelocity: {name} must be 1-D, finite, increasing")
        if v.shape != (t.size, z.size, x.size, 2):
            raise InputError(
                f"GriddedVelocity: velocity must be {(t.size, z.size, x.size, 2)}, got {v.shape}"
            )
        if x.size < 2 or z.size < 2:
            raise InputError("GriddedVelocity: need at least 2 grid points along x and z")
        axes = (z, x) if t.size == 1 else (t, z, x)
        field = v[0] if t.size == 1 else v
        self.steady = t.size == 1
        self.interpolators = [
            RegularGridInterpolator(axes, field[..., c], bounds_error=False, fill_value=np.nan)
            for c in range(2)
        ]
        self._low = np.array([a[0] for a in axes])
        self._high = np.array([a[-1] for a in axes])

    def _points(self, positions, times) -> np.ndarray:
        points = np.asarray(positions, dtype=np.float64)[:, ::-1]
        if not self.steady:
            points = np.column_stack([np.asarray(times, dtype=np.float64), points])
        return points

    def values(self, positions, times) -> np.ndarray:
        """Velocity (n, 2) at positions (n, 2) = (x, z) and times (n,); NaN outside the grid
        or time span and in cells without material."""
        points = self._points(positions, times)
        return np.column_stack([f(points) for f in self.interpolators])

    def __call__(self, positions, times) -> np.ndarray:
        """Velocity (n, 2) at positions (n, 2) = (x, z) and times (n,)."""
        points = self._points(positions, times)
        if np.any((points < self._low) | (points > self._high)):
            raise InputError("GriddedVelocity: a grain lies outside the field's grid or time range")
        velocity = self.values(positions, times)
        missing = int(np.sum(~np.isfinite(velocity).all(axis=1)))
        if missing:
            raise InputError(
                f"GriddedVelocity: {missing} grain positions fall where the field has no "
                "material (NaN); lower min_density or widen the kernel"
            )
        return velocity


@njit(cache=True)
def _leave_one_out_means(order, frame, midpoint, displacement, width):
    """Kernel-weighted mean displacement of the other grains of the same frame."""
    m = order.size
    means = np.zeros((m, 2))
    weights = np.zeros(m)
    reach_squared = (CUT_IN_WIDTHS * width) ** 2
    inverse = 1.0 / (2.0 * width * width)
    start = 0
    while start < m:
        stop = start
        while stop < m and frame[order[stop]] == frame[order[start]]:
            stop += 1
        for a in range(start, stop):
            i = order[a]
            for b in range(start, stop):
                j = order[b]
                if i == j:
                    continue
                dx = midpoint[i, 0] - midpoint[j, 0]
                dz = midpoint[i, 1] - midpoint[j, 1]
                r_squared = dx * dx + dz * dz
                if r_squared <= reach_squared:
                    w = math.exp(-r_squared * inverse)
                    weights[i] += w
                    means[i, 0] += w * displacement[j, 0]
                    means[i, 1] += w * displacement[j, 1]
        start = stop
    return means, weights


def local_drift(
    tracks,
    *,
    velocity: "GriddedVelocity | Sequence[GriddedVelocity] | None" = None,
    width: float | None = None,
) -> DriftReading:
    """Reading (d): the local mean velocity at the grain's position and time removed.

    Give exactly one source of the local mean:
    ``velocity``, a ``GriddedVelocity`` (or one per run, indexed by the tracks' run): the
    drift of an increment is v(midpoint, mid-time) times its duration; increments where the
    field has no value are dropped (``keep``): outside its grid or time span (a run file's
    stages begin at the first stage drop, after the opening) or in a cell without material;
    ``width``, a kernel width: the drift is the Gaussian-weighted (cut at 3 width) mean
    displacement of the *other* grains tracked in the same frame, at the grain's midpoint
    (leaving the grain out keeps its own fluctuation from being subtracted). Increments with
    no other grain within reach are dropped (``keep``). One global standard deviation.
    """
    tracks = as_tracks(tracks)
    if (velocity is None) == (width is None):
        raise InputError("local_drift: give exactly one of velocity= or width=")
    steps = increments(tracks)
    if velocity is not None:
        fields = [velocity] if isinstance(velocity, GriddedVelocity) else list(velocity)
        run = tracks.run[steps.track]
        if len(fields) == 1:
            run = np.zeros_like(run)
        if run.max() >= len(fields):
            raise InputError(
                f"local_drift: the tracks come from {run.max() + 1} runs, got {len(fields)} fields"
            )
        drift = np.empty_like(steps.displacement)
        for index, field in enumerate(fields):  # one field per run
            rows = run == index
            drift[rows] = (
                field.values(steps.midpoint[rows], steps.mid_time[rows])
                * steps.duration[rows, None]
            )
        keep = np.isfinite(drift).all(axis=1)
        drift = drift[keep]
    else:
        width = positive("local_drift", "width", width)  # numpy scalars too
        order = np.argsort(steps.frame, kind="stable")
        sums, weights = _leave_one_out_means(
            order, steps.frame, steps.midpoint, steps.displacement, width
        )
        keep = weights > 0
        drift = sums[keep] / weights[keep, None]
    residual = steps.displacement[keep] - drift
    if residual.shape[0] < 2:
        raise InputError("local_drift: fewer than 2 increments have a local mean")
    spread = np.sqrt((residual**2).mean(axis=0))
    return _reading(
        "d: local drift", steps, keep, drift, np.broadcast_to(spread, residual.shape), tracks
    )
