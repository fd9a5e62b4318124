"""Tracks with a frame index per sample: a missed frame is a gap, not a new track."""

import numpy as np
import pytest

from dem.analysis import Tracks, increments
from dem.analysis.tracks import tracks_from_increments


def _gapped():
    # Track 0 misses frames 2 and 6; track 1 has no gap; track 2 starts late and misses 11.
    positions = [np.arange(12.0).reshape(6, 2), -np.arange(8.0).reshape(4, 2), np.ones((3, 2))]
    frames = [np.array([0, 1, 3, 4, 5, 7]), np.arange(4), np.array([9, 10, 12])]
    return positions, frames


def test_frames_per_sample_keep_a_gap_inside_the_track():
    positions, frames = _gapped()
    times = np.linspace(0.0, 6.5, 13) ** 2
    tracks = Tracks.from_arrays(positions, frames=frames, frame_times=times)
    assert tracks.count == 3
    np.testing.assert_array_equal(tracks.lengths, [6, 4, 3])
    np.testing.assert_array_equal(tracks.spans, [8, 4, 4])
    np.testing.assert_array_equal(tracks.frame, np.concatenate(frames))
    np.testing.assert_array_equal(tracks.time, times[np.concatenate(frames)])
    np.testing.assert_array_equal(tracks.positions, np.concatenate(positions))


def test_frames_of_several_runs_are_labelled_apart():
    positions, frames = _gapped()
    tracks = Tracks.from_arrays(positions, frames=frames, runs=np.array([0, 1, 1]))
    # 13 frames per run (0..12): run 1's labels are shifted by 13, its times are not.
    np.testing.assert_array_equal(tracks.frame[6:], np.concatenate(frames[1:]) + 13)
    np.testing.assert_array_equal(tracks.time[6:], np.concatenate(frames[1:]))


def test_without_frames_the_tracks_are_consecutive_as_before():
    positions, _ = _gapped()
    tracks = Tracks.from_arrays(positions, first_frames=np.array([0, 2, 9]))
    np.testing.assert_array_equal(tracks.spans, tracks.lengths)
    np.testing.assert_array_equal(tracks.frame[6:10], [2, 3, 4, 5])


def test_bad_frames_are_rejected():
    positions, frames = _gapped()
    with pytest.raises(ValueError, match="frames or first_frames"):
        Tracks.from_arrays(positions, frames=frames, first_frames=np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match="one array per track"):
        Tracks.from_arrays(positions, frames=frames[:2])
    with pytest.raises(ValueError, match=r"frames\[1\] must be \(4,\) integers"):
        Tracks.from_arrays(positions, frames=[frames[0], np.arange(4.0), frames[2]])
    with pytest.raises(ValueError, match=r"frames\[2\] must be >= 0 and strictly increasing"):
        Tracks.from_arrays(positions, frames=[frames[0], frames[1], np.array([9, 9, 10])])
    with pytest.raises(ValueError, match=r"frames\[0\] must be >= 0"):
        Tracks.from_arrays(positions, frames=[frames[0] - 1, frames[1], frames[2]])


def test_increments_are_one_frame_steps_only():
    positions, frames = _gapped()
    tracks = Tracks.from_arrays(positions, frames=frames)
    steps = increments(tracks)
    # Track 0: 0-1, 3-4, 4-5 (1-3 and 5-7 span gaps); track 1: 3; track 2: 9-10.
    np.testing.assert_array_equal(steps.frame, [0, 3, 4, 0, 1, 2, 9])
    np.testing.assert_array_equal(steps.track, [0, 0, 0, 1, 1, 1, 2])
    np.testing.assert_array_equal(steps.displacement[:3], np.full((3, 2), 2.0))
    np.testing.assert_array_equal(steps.duration, np.ones(7))


def test_rebuilt_tracks_are_cut_at_gaps_and_dropped_increments():
    positions, frames = _gapped()
    tracks = Tracks.from_arrays(positions, frames=frames)
    steps = increments(tracks)
    same = tracks_from_increments(tracks, steps.displacement)
    # The pieces are the gap-free runs of samples: frames 0-1, 3-5, 0-3, 9-10.
    np.testing.assert_array_equal(same.lengths, [2, 3, 4, 2])
    np.testing.assert_array_equal(same.frame, [0, 1, 3, 4, 5, 0, 1, 2, 3, 9, 10])
    kept = np.r_[0:5, 6:12]
    np.testing.assert_array_equal(same.positions, tracks.positions[kept])
    # Dropping track 1's middle step cuts it in two; shifted steps move the rebuilt samples.
    keep = np.ones(7, dtype=bool)
    keep[4] = False
    cut = tracks_from_increments(tracks, steps.displacement + 1.0, keep)
    np.testing.assert_array_equal(cut.lengths, [2, 3, 2, 2, 2])
    np.testing.assert_array_equal(
        cut.positions[2:5], tracks.positions[2:5] + np.array([[0], [1], [2]])
    )
    np.testing.assert_array_equal(cut.run, np.zeros(5))
