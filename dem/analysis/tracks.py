"""Grain tracks as plain arrays: many tracks of unequal length, concatenated (CSR layout).

A track is the sequence of (x, z) positions of one grain in consecutive frames (x horizontal,
z vertical, lengths in grain diameters d in the silo runs). ``Tracks`` stores all of them in
one (N, 2) array: track k is ``positions[offsets[k]:offsets[k + 1]]``. Each sample carries its
frame label (consecutive integers along a track, unique across runs) and its time; each track
carries the index of the run it comes from (the independent unit of the bootstrap).
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tracks:
    """Concatenated tracks; see the module docstring for the layout."""

    positions: np.ndarray  # (N, 2) float64, (x, z)
    offsets: np.ndarray  # (T + 1,) int64, offsets[0] = 0, offsets[-1] = N
    frame: np.ndarray  # (N,) int64 frame label of each sample (unique across runs)
    time: np.ndarray  # (N,) float64 time of each sample
    run: np.ndarray  # (T,) int64 run index of each track

    @property
    def count(self) -> int:
        return self.offsets.size - 1

    @property
    def lengths(self) -> np.ndarray:
        return np.diff(self.offsets)

    def track(self, k: int) -> np.ndarray:
        return self.positions[self.offsets[k] : self.offsets[k + 1]]

    @classmethod
    def from_arrays(
        cls,
        tracks: Sequence,
        *,
        first_frames=None,
        frame_times=None,
        runs=None,
    ) -> "Tracks":
        """Tracks from a sequence of (n_i, 2) arrays sampled at one interval.

        ``first_frames`` (T,) gives the frame of each track's first sample (default 0: all
        tracks start together); ``frame_times`` (F,) the time of each frame (default: the
        frame index); ``runs`` (T,) the run of each track (default: all in run 0). With
        several runs, frames are labelled per run and ``frame_times`` is shared.
        """
        arrays = [np.asarray(t, dtype=np.float64) for t in tracks]
        if len(arrays) == 0:
            raise ValueError("Tracks.from_arrays: tracks must hold at least one track")
        for k, array in enumerate(arrays):
            if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 2:
                raise ValueError(
                    f"Tracks.from_arrays: track {k} must be (n, 2) with n >= 2, got {array.shape}"
                )
        count = len(arrays)
        lengths = np.array([a.shape[0] for a in arrays], dtype=np.int64)
        first = _integers(first_frames, count, "first_frames", default=0)
        run = _integers(runs, count, "runs", default=0)
        if np.any(first < 0) or np.any(run < 0):
            raise ValueError("Tracks.from_arrays: first_frames and runs must be >= 0")
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        track_of_sample = np.repeat(np.arange(count), lengths)
        local_frame = first[track_of_sample] + np.arange(offsets[-1]) - offsets[track_of_sample]
        if frame_times is None:
            time = local_frame.astype(np.float64)
        else:
            frame_times = np.asarray(frame_times, dtype=np.float64)
            if frame_times.ndim != 1 or frame_times.size <= local_frame.max():
                raise ValueError(
                    "Tracks.from_arrays: frame_times must be 1-D and cover every frame "
                    f"(need {local_frame.max() + 1}, got shape {frame_times.shape})"
                )
            time = frame_times[local_frame]
        frames_per_run = int(local_frame.max()) + 1
        frame = local_frame + frames_per_run * run[track_of_sample]
        return build_tracks(np.concatenate(arrays), offsets, frame, time, run)


def _integers(values, count: int, name: str, default: int) -> np.ndarray:
    if values is None:
        return np.full(count, default, dtype=np.int64)
    array = np.asarray(values)
    if array.shape != (count,) or not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"Tracks.from_arrays: {name} must be ({count},) integers")
    return array.astype(np.int64)


def build_tracks(positions, offsets, frame, time, run) -> Tracks:
    """Validated ``Tracks`` from the concatenated arrays (the readers' common exit)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.int64)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise ValueError(f"tracks: positions must be (N, 2), got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise ValueError("tracks: positions must be finite")
    if offsets.ndim != 1 or offsets.size < 2 or offsets[0] != 0 or offsets[-1] != len(positions):
        raise ValueError("tracks: offsets must run from 0 to the number of samples")
    if np.any(np.diff(offsets) < 2):
        raise ValueError("tracks: every track needs at least 2 samples")
    frame = np.asarray(frame, dtype=np.int64)
    time = np.asarray(time, dtype=np.float64)
    run = np.asarray(run, dtype=np.int64)
    if frame.shape != (len(positions),) or time.shape != (len(positions),):
        raise ValueError("tracks: frame and time must hold one value per sample")
    if run.shape != (offsets.size - 1,):
        raise ValueError("tracks: run must hold one value per track")
    starts = np.zeros(len(positions), dtype=bool)
    starts[offsets[:-1]] = True
    if np.any(np.diff(frame)[~starts[1:]] != 1):
        raise ValueError("tracks: frames must be consecutive along each track")
    return Tracks(positions, offsets, frame, time, run)


def as_tracks(tracks) -> Tracks:
    """A ``Tracks`` as is, or one built from a sequence of (n_i, 2) arrays."""
    return tracks if isinstance(tracks, Tracks) else Tracks.from_arrays(tracks)


@dataclass(frozen=True)
class Increments:
    """Displacements between consecutive frames (the sampling resolution) of every track."""

    displacement: np.ndarray  # (M, 2)
    midpoint: np.ndarray  # (M, 2) mean of the two positions
    mid_time: np.ndarray  # (M,)
    duration: np.ndarray  # (M,) time between the two frames
    frame: np.ndarray  # (M,) frame label of the first of the two samples
    track: np.ndarray  # (M,) track index


def increments(tracks) -> Increments:
    """One-frame displacements of every track, with where and when each happened."""
    tracks = as_tracks(tracks)
    last = np.zeros(len(tracks.positions), dtype=bool)
    last[tracks.offsets[1:] - 1] = True
    start = np.flatnonzero(~last)
    track = np.repeat(np.arange(tracks.count), tracks.lengths - 1)
    p = tracks.positions
    return Increments(
        displacement=p[start + 1] - p[start],
        midpoint=0.5 * (p[start + 1] + p[start]),
        mid_time=0.5 * (tracks.time[start + 1] + tracks.time[start]),
        duration=tracks.time[start + 1] - tracks.time[start],
        frame=tracks.frame[start],
        track=track,
    )


def tracks_from_increments(tracks: Tracks, displacement: np.ndarray, keep=None) -> Tracks:
    """Rebuild tracks from (corrected) one-frame displacements, from each track's start.

    ``keep`` (M,) marks usable increments; a track is cut where an increment is dropped, and
    pieces shorter than 2 samples are discarded.
    """
    count = tracks.count
    steps = tracks.lengths - 1
    keep = np.ones(displacement.shape[0], dtype=bool) if keep is None else keep
    track_of_step = np.repeat(np.arange(count), steps)
    # Pieces: maximal runs of kept increments inside one track.
    new_piece = keep & ~np.concatenate([[False], keep[:-1] & (np.diff(track_of_step) == 0)])
    piece = np.cumsum(new_piece) - 1
    kept = np.flatnonzero(keep)
    piece_of_kept = piece[kept]
    piece_lengths = np.bincount(piece_of_kept) + 1
    first_sample_of_step = np.arange(displacement.shape[0]) + track_of_step
    first_step_of_piece = kept[np.concatenate([[0], np.cumsum(piece_lengths - 1)[:-1]])]
    start_sample = first_sample_of_step[first_step_of_piece]
    # Cumulative sums restarted at each piece: position = start + sum of its steps so far.
    cumulative = np.cumsum(displacement[kept], axis=0)
    before = np.concatenate([[0], np.cumsum(piece_lengths - 1)[:-1]])
    base = np.vstack([np.zeros((1, 2)), cumulative])[before]
    offsets = np.concatenate([[0], np.cumsum(piece_lengths)])
    positions = np.empty((offsets[-1], 2))
    positions[offsets[:-1]] = tracks.positions[start_sample]
    follower = np.ones(offsets[-1], dtype=bool)
    follower[offsets[:-1]] = False
    positions[follower] = (
        tracks.positions[start_sample][piece_of_kept] + cumulative - base[piece_of_kept]
    )
    sample_index = np.empty(offsets[-1], dtype=np.int64)
    sample_index[offsets[:-1]] = start_sample
    sample_index[follower] = first_sample_of_step[kept] + 1
    return build_tracks(
        positions,
        offsets,
        tracks.frame[sample_index],
        tracks.time[sample_index],
        tracks.run[track_of_step[first_step_of_piece]],
    )
