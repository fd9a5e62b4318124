"""Grain tracks as plain arrays: many tracks of unequal length, concatenated (CSR layout).

A track is the sequence of (x, z) positions of one grain in the frames where it was seen (x
horizontal, z vertical, lengths in grain diameters d in the silo runs). ``Tracks`` stores all
of them in one (N, 2) array: track k is ``positions[offsets[k]:offsets[k + 1]]``. Each sample
carries its frame label and its time; labels increase along a track, by 1 from frame to frame
and by more where the grain was missed (a gap is a gap: the track goes on, and the MSD pairs
samples by their frame difference). Labels are unique across runs. Each track carries the
index of the run it comes from (the independent unit of the interval on the MSD exponent).
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dem.checks import InputError


@dataclass(frozen=True)
class Tracks:
    """Concatenated tracks; see the module docstring for the layout."""

    positions: np.ndarray  # (N, 2) float64, (x, z)
    offsets: np.ndarray  # (T + 1,) int64, offsets[0] = 0, offsets[-1] = N
    frame: np.ndarray  # (N,) int64 frame label of each sample, increasing along a track
    time: np.ndarray  # (N,) float64 time of each sample
    run: np.ndarray  # (T,) int64 run index of each track

    @property
    def count(self) -> int:
        return self.offsets.size - 1

    @property
    def lengths(self) -> np.ndarray:
        """Samples per track."""
        return np.diff(self.offsets)

    @property
    def spans(self) -> np.ndarray:
        """Frames per track from its first to its last sample (the length plus its gaps)."""
        return self.frame[self.offsets[1:] - 1] - self.frame[self.offsets[:-1]] + 1

    def track(self, k: int) -> np.ndarray:
        return self.positions[self.offsets[k] : self.offsets[k + 1]]

    @classmethod
    def from_arrays(
        cls,
        positions: Sequence,
        *,
        frames: Sequence | None = None,
        first_frames=None,
        frame_times=None,
        runs=None,
    ) -> "Tracks":
        """Tracks from a sequence of (n_i, 2) position arrays.

        ``frames`` (a sequence of (n_i,) integer arrays, >= 0, increasing along each track)
        gives the frame of every sample, gaps allowed; without it each track is sampled in
        consecutive frames from ``first_frames`` (T,) (default 0: all tracks start
        together). ``frame_times`` (F,) gives the time of each frame (finite, strictly
        increasing; default: the frame index); ``runs`` (T,) the run of each track (default:
        all in run 0). With several runs, frames are labelled per run and ``frame_times`` is
        shared.
        """
        arrays = [np.asarray(t, dtype=np.float64) for t in positions]
        if len(arrays) == 0:
            raise InputError("Tracks.from_arrays: positions must hold at least one track")
        for k, array in enumerate(arrays):
            if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 2:
                raise InputError(
                    f"Tracks.from_arrays: track {k} must be (n, 2) with n >= 2, got {array.shape}"
                )
        count = len(arrays)
        lengths = np.array([a.shape[0] for a in arrays], dtype=np.int64)
        run = _integers(runs, count, "runs", default=0)
        if np.any(run < 0):
            raise InputError("Tracks.from_arrays: runs must be >= 0")
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        if frames is None:
            first = _integers(first_frames, count, "first_frames", default=0)
            if np.any(first < 0):
                raise InputError("Tracks.from_arrays: first_frames must be >= 0")
            track_of_sample = np.repeat(np.arange(count), lengths)
            local_frame = first[track_of_sample] + np.arange(offsets[-1]) - offsets[track_of_sample]
        else:
            if first_frames is not None:
                raise InputError("Tracks.from_arrays: give frames or first_frames, not both")
            local_frame = _sample_frames(frames, lengths)
        if frame_times is None:
            time = local_frame.astype(np.float64)
        else:
            frame_times = np.asarray(frame_times, dtype=np.float64)
            if frame_times.ndim != 1 or frame_times.size <= local_frame.max():
                raise InputError(
                    "Tracks.from_arrays: frame_times must be 1-D and cover every frame "
                    f"(need {local_frame.max() + 1}, got shape {frame_times.shape})"
                )
            rising = np.append(True, np.diff(frame_times) > 0)  # NaN compares False
            bad = np.flatnonzero(~np.isfinite(frame_times) | ~rising)
            if bad.size:
                k = int(bad[0])
                raise InputError(
                    "Tracks.from_arrays: frame_times must be finite and strictly increasing, "
                    f"got {frame_times[k]:g} at frame {k}"
                    + (f" after {frame_times[k - 1]:g}" if k else "")
                )
            time = frame_times[local_frame]
        frames_per_run = int(local_frame.max()) + 1
        frame = local_frame + frames_per_run * np.repeat(run, lengths)
        return build_tracks(np.concatenate(arrays), offsets, frame, time, run)

    @classmethod
    def from_dataframe(cls, df, *, x: str = "x", y: str = "y", frame: str = "frame",
                       particle: str = "particle", run: str | None = None,
                       time: str | None = None, length_unit: float = 1.0,
                       up: int = +1) -> "Tracks":  # fmt: skip
        """Tracks from a pandas DataFrame of detections in trackpy's layout (one row per
        particle per frame; pandas is the ``tracks`` extra).

        ``x``, ``y``, ``frame``, ``particle``: the columns of the position, the frame number
        (integers >= 0) and the track label (any sortable labels; unique within a frame).
        ``run``: a column whose distinct values are independent runs (the unit of the MSD
        exponent's interval; default: one run); frame labels are made unique across runs as
        in :meth:`from_arrays`. ``time``: a column of each detection's time, increasing
        along every track (default: the frame number). Positions become ``x / length_unit``
        and ``z = up * y / length_unit``: ``length_unit`` is the grain diameter in the
        table's unit (pixels per diameter for an image), ``up`` is +1 if ``y`` points up
        and -1 if it points down (image rows). Frame numbers count every frame (a table
        that kept every other frame of a video must be renumbered, or every step is a gap:
        refused). A missed frame is a gap in the track; a
        particle seen in one frame only has no displacement and is left out. Tracks are
        ordered by run, then particle label; samples by frame.
        """
        from .dataframes import tracks_from_dataframe

        return tracks_from_dataframe(df, x=x, y=y, frame=frame, particle=particle, run=run,
                                     time=time, length_unit=length_unit, up=up)  # fmt: skip

    def to_dataframe(self):
        """The tracks as a pandas DataFrame in trackpy's layout, one row per sample: ``x``,
        ``y`` (= z, pointing up, in the tracks' length unit), ``frame`` (the frame label,
        unique across runs), ``particle`` (the track's index), ``time`` and ``run``.
        ``Tracks.from_dataframe(df, run="run", time="time")`` reads it back."""
        from .dataframes import tracks_to_dataframe

        return tracks_to_dataframe(self)


def _integers(values, count: int, name: str, default: int) -> np.ndarray:
    if values is None:
        return np.full(count, default, dtype=np.int64)
    array = np.asarray(values)
    if array.shape != (count,) or not np.issubdtype(array.dtype, np.integer):
        raise InputError(f"Tracks.from_arrays: {name} must be ({count},) integers")
    return array.astype(np.int64)


def _sample_frames(frames: Sequence, lengths: np.ndarray) -> np.ndarray:
    if len(frames) != lengths.size:
        raise InputError(
            f"Tracks.from_arrays: frames must hold one array per track ({lengths.size}), "
            f"got {len(frames)}"
        )
    arrays = [np.asarray(f) for f in frames]
    for k, (array, n) in enumerate(zip(arrays, lengths, strict=True)):
        if array.shape != (n,) or not np.issubdtype(array.dtype, np.integer):
            raise InputError(
                f"Tracks.from_arrays: frames[{k}] must be ({n},) integers, got "
                f"{array.shape} {array.dtype}"
            )
        if array[0] < 0 or np.any(np.diff(array) < 1):
            raise InputError(
                f"Tracks.from_arrays: frames[{k}] must be >= 0 and strictly increasing"
            )
    return np.concatenate(arrays).astype(np.int64)


def build_tracks(positions, offsets, frame, time, run) -> Tracks:
    """Validated ``Tracks`` from the concatenated arrays (the readers' common exit)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise InputError(f"tracks: positions must be (N, 2), got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise InputError("tracks: positions must be finite")
    if offsets.ndim != 1 or offsets.size < 2 or offsets[0] != 0 or offsets[-1] != len(positions):
        raise InputError("tracks: offsets must run from 0 to the number of samples")
    if np.any(np.diff(offsets) < 2):
        raise InputError("tracks: every track needs at least 2 samples")
    frame = np.asarray(frame, dtype=np.int64)
    time = np.asarray(time, dtype=np.float64)
    run = np.asarray(run, dtype=np.int64)
    if frame.shape != (len(positions),) or time.shape != (len(positions),):
        raise InputError("tracks: frame and time must hold one value per sample")
    if run.shape != (offsets.size - 1,):
        raise InputError("tracks: run must hold one value per track")
    starts = np.zeros(len(positions), dtype=bool)
    starts[offsets[:-1]] = True
    if np.any(np.diff(frame)[~starts[1:]] < 1):
        raise InputError("tracks: frames must increase along each track")
    return Tracks(positions, offsets, frame, time, run)


def as_tracks(tracks) -> Tracks:
    """A ``Tracks`` as is, or one built from a sequence of (n_i, 2) arrays."""
    return tracks if isinstance(tracks, Tracks) else Tracks.from_arrays(tracks)


@dataclass(frozen=True)
class Increments:
    """Displacements between consecutive frames (the sampling resolution) of every track.

    Only pairs of samples one frame apart: a pair that spans a gap is not an increment (it is
    still a pair of the MSD).
    """

    displacement: np.ndarray  # (M, 2)
    midpoint: np.ndarray  # (M, 2) mean of the two positions
    mid_time: np.ndarray  # (M,)
    duration: np.ndarray  # (M,) time between the two frames
    frame: np.ndarray  # (M,) frame label of the first of the two samples
    track: np.ndarray  # (M,) track index


def _increment_starts(tracks: Tracks) -> np.ndarray:
    """First sample of each one-frame increment, in sample order."""
    last = np.zeros(len(tracks.positions), dtype=bool)
    last[tracks.offsets[1:] - 1] = True
    start = np.flatnonzero(~last)
    return start[tracks.frame[start + 1] - tracks.frame[start] == 1]


def increments(tracks) -> Increments:
    """One-frame displacements of every track, with where and when each happened."""
    tracks = as_tracks(tracks)
    start = _increment_starts(tracks)
    p = tracks.positions
    return Increments(
        displacement=p[start + 1] - p[start],
        midpoint=0.5 * (p[start + 1] + p[start]),
        mid_time=0.5 * (tracks.time[start + 1] + tracks.time[start]),
        duration=tracks.time[start + 1] - tracks.time[start],
        frame=tracks.frame[start],
        track=np.searchsorted(tracks.offsets, start, side="right") - 1,
    )


def tracks_from_increments(tracks: Tracks, displacement: np.ndarray, keep=None) -> Tracks:
    """Rebuild tracks from (corrected) one-frame displacements, from each piece's start.

    ``displacement`` (M, 2) replaces ``increments(tracks).displacement``; ``keep`` (M,) marks
    usable increments. A piece is a maximal chain of kept increments, each starting at the
    sample where the previous one ended: a track is cut where an increment is dropped and
    where it has a gap (the displacement across a gap is not a corrected increment).
    """
    start = _increment_starts(tracks)
    keep = np.ones(start.size, dtype=bool) if keep is None else keep
    start, step = start[keep], displacement[keep]
    if start.size == 0:
        raise InputError("tracks_from_increments: no increment is kept")
    new_piece = np.ones(start.size, dtype=bool)
    new_piece[1:] = start[1:] != start[:-1] + 1
    piece = np.cumsum(new_piece) - 1
    first = np.flatnonzero(new_piece)  # first increment of each piece
    offsets = np.concatenate([[0], np.cumsum(np.diff(np.append(first, start.size)) + 1)])
    follower = np.ones(offsets[-1], dtype=bool)
    follower[offsets[:-1]] = False
    sample = np.empty(offsets[-1], dtype=np.int64)  # the original sample of each new one
    sample[offsets[:-1]] = start[first]
    sample[follower] = start + 1
    # Cumulative sums restarted at each piece: position = start + sum of its steps so far.
    cumulative = np.cumsum(step, axis=0)
    before = np.vstack([np.zeros((1, 2)), cumulative])[first]
    positions = np.empty((offsets[-1], 2))
    positions[offsets[:-1]] = tracks.positions[start[first]]
    positions[follower] = tracks.positions[start[first]][piece] + cumulative - before[piece]
    track = np.searchsorted(tracks.offsets, start[first], side="right") - 1
    return build_tracks(
        positions, offsets, tracks.frame[sample], tracks.time[sample], tracks.run[track]
    )
