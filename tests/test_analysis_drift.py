"""Each drift reading removes the drift of Brownian tracks with a known drift."""

import numpy as np
import pytest
from scipy import stats

from dem.analysis import (
    GriddedVelocity,
    Tracks,
    frame_drift,
    frame_standardised,
    global_drift,
    local_drift,
    mean_squared_displacement,
)
from dem.analysis.synthetic import brownian_tracks_with_drift
from dem.analysis.tracks import increments
from dem.checks import InputError


def test_global_drift_removes_a_constant_drift():
    rng = np.random.default_rng(20)
    sigma, drift = 0.1, np.array([0.02, -0.5])
    tracks = brownian_tracks_with_drift(rng.integers(20, 80, 200), drift, sigma, rng)
    reading = global_drift(tracks)
    m = reading.displacement.shape[0]
    np.testing.assert_allclose(reading.drift[0], drift, atol=5 * sigma / np.sqrt(m))
    # the documented convention, ddof 1 (ddof 0 would give sqrt(m / (m - 1)) here)
    np.testing.assert_allclose(reading.standardised.std(axis=0, ddof=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(reading.spread[0], sigma, rtol=5 / np.sqrt(m))
    # The rebuilt tracks diffuse: MSD = sigma^2 k (a drift would add (drift k)^2).
    msd = mean_squared_displacement(reading.corrected_tracks(), max_lag=10)
    # Relative standard error of a Brownian MSD at lag k from N pairs: sqrt(4 k / (3 N)).
    error = np.sqrt(4 * 10 / (3 * msd.pairs[-1]))
    np.testing.assert_allclose(msd.msd[-1], 10 * sigma**2, rtol=4 * error)


def _frame_varying(rng, count=300, length=40):
    """All tracks start in frame 0; the drift and the spread change from frame to frame."""
    steps = length - 1
    drift = np.column_stack([np.zeros(steps), -0.1 - 0.02 * np.arange(steps)])
    sigma = np.where(np.arange(steps) % 2 == 0, 0.05, 0.2)
    tracks = brownian_tracks_with_drift(np.full(count, length), drift, 1.0, rng)
    # Rescale the unit noise frame by frame: step t = drift[t] + sigma[t] * noise.
    scaled = []
    for track in tracks:
        step = np.diff(track, axis=0)
        step = drift + sigma[:, None] * (step - drift)
        scaled.append(np.vstack([np.zeros((1, 2)), np.cumsum(step, axis=0)]))
    return scaled, drift, sigma


def test_frame_drift_removes_a_drift_that_changes_per_frame():
    rng = np.random.default_rng(21)
    tracks, drift, sigma = _frame_varying(rng)
    reading = frame_drift(tracks)
    frame = np.tile(np.arange(drift.shape[0]), 300)
    # The removed drift of each frame is the true drift within the frame mean's noise.
    error = reading.drift - drift[frame]
    assert np.all(np.abs(error) < 5 * sigma[frame, None] / np.sqrt(300))
    # One global spread: the root mean square of the frames' variances.
    np.testing.assert_allclose(reading.spread[0], np.sqrt(np.mean(sigma**2)), rtol=0.05)
    # Mixing frames of different spread is a superstatistics in time: excess kurtosis
    # 3 <s^4>/<s^2>^2 - 3 for the two spreads.
    expected = 3 * np.mean(sigma**4) / np.mean(sigma**2) ** 2 - 3
    measured = stats.kurtosis(reading.standardised[:, 1])
    assert abs(measured - expected) < 0.25 * expected
    # Reading (a) keeps the drift's change in the spread: its z spread is much larger.
    assert global_drift(tracks).spread[0, 1] > 1.5 * reading.spread[0, 1]


def test_frame_standardised_makes_every_frame_unit_gaussian():
    rng = np.random.default_rng(22)
    tracks, drift, sigma = _frame_varying(rng)
    reading = frame_standardised(tracks)
    frame = np.tile(np.arange(drift.shape[0]), 300)
    np.testing.assert_allclose(reading.spread[:, 1], sigma[frame], rtol=5 / np.sqrt(300))
    # Pooled standardised values: Gaussian (excess kurtosis 0 within its sampling error).
    values = reading.standardised[:, 1]
    assert abs(stats.kurtosis(values)) < 5 * np.sqrt(24 / values.size)


def test_a_frame_of_grains_at_rest_is_dropped_from_reading_c_not_the_whole_reading():
    # one frame whose 3 increments are equal in z (grains at rest) has no spread: it refused
    # every frame ("a standard deviation is zero"); now it is dropped as a frame of too few
    # increments is, and the other frames keep their reading
    rng = np.random.default_rng(23)
    tracks = [np.column_stack([np.cumsum(rng.normal(0, 1, 6)), np.cumsum(rng.normal(0, 1, 6))])
              for _ in range(3)]  # fmt: skip
    for track in tracks:  # frames 2-4: z at rest, then moving as one block (to rounding)
        track[3:, 1] = track[2, 1] + [0.0, 0.0, 0.1]
    reading = frame_standardised(Tracks.from_arrays(tracks))
    steps = increments(Tracks.from_arrays(tracks))
    assert np.array_equal(np.unique(steps.frame[reading.keep]), [0, 1])  # frames 2-4 gone
    for frame in (0, 1):  # each kept frame as it would be alone: mean removed, ddof 1
        values = steps.displacement[steps.frame == frame]
        expected = (values - values.mean(axis=0)) / values.std(axis=0, ddof=1)
        np.testing.assert_allclose(reading.standardised[steps.frame[reading.keep] == frame],
                                   expected, rtol=1e-12)  # fmt: skip
    # the rounding floor is the frame's own: a spread of 1e-10 near 0.5 is a spread, even
    # beside tracks at 1e5 in later frames (a floor from every position dropped it)
    small = [0.5 + np.cumsum(rng.normal(0, 1e-10, (6, 2)), axis=0) for _ in range(4)]
    far = [1e5 + np.cumsum(rng.normal(0, 1.0, (12, 2)), axis=0) for _ in range(4)]
    both = Tracks.from_arrays(small + far, first_frames=[0] * 4 + [6] * 4)
    kept = increments(both).frame[frame_standardised(both).keep]
    assert np.array_equal(np.unique(kept), np.r_[0:5, 6:17])  # no increment in frame 5
    with pytest.raises(InputError, match="every frame's increments are equal in a component"):
        frame_standardised(Tracks.from_arrays([np.column_stack([np.arange(4.0)] * 2)] * 3))


def _tracks_in_a_shear_flow(rng, count=200, length=30, sigma=0.01):
    """v = (0, -(0.5 + 0.05 x)): x Brownian; z steps follow the field at the midpoint."""
    tracks, noise = [], []
    for _ in range(count):
        x = rng.uniform(1, 9) + np.concatenate(
            [[0.0], np.cumsum(sigma * rng.standard_normal(length - 1))]
        )
        mid = 0.5 * (x[1:] + x[:-1])
        eps = sigma * rng.standard_normal(length - 1)
        z = 40.0 + np.concatenate([[0.0], np.cumsum(-(0.5 + 0.05 * mid) + eps)])
        tracks.append(np.column_stack([x, z]))
        noise.append(np.column_stack([np.diff(x), eps]))
    return tracks, np.concatenate(noise)


def test_local_drift_from_a_gridded_field_is_exact_for_a_linear_field():
    rng = np.random.default_rng(23)
    tracks, noise = _tracks_in_a_shear_flow(rng)
    x, z = np.linspace(-5, 15, 11), np.linspace(0, 45, 6)
    gx = np.broadcast_to(x, (6, 11))
    field = np.stack([np.zeros((6, 11)), -(0.5 + 0.05 * gx)], axis=-1)[None]
    # Unit frame interval (the default time = frame index), steady field: multilinear
    # interpolation of a linear field is exact, so what remains is the noise itself.
    reading = local_drift(tracks, velocity=GriddedVelocity(x, z, [0.0], field))
    np.testing.assert_allclose(reading.displacement, noise, atol=1e-12)


def test_local_drift_from_the_tracked_grains_of_each_frame():
    rng = np.random.default_rng(24)
    count, length, sigma = 400, 12, 0.01
    drift = np.column_stack([np.zeros(length - 1), -0.2 - 0.05 * np.arange(length - 1)])
    starts = rng.uniform(0, 10, (count, 2))
    tracks = [
        t + s
        for t, s in zip(
            brownian_tracks_with_drift(np.full(count, length), drift, sigma, rng),
            starts,
            strict=True,
        )
    ]
    reading = local_drift(tracks, width=1.0)
    assert reading.keep.all()
    # The leave-one-out mean averages n_eff ~ 4 pi w^2 n = 50 other grains (n = 4 per unit
    # area), so the residual std is sigma sqrt(1 + 1/n_eff) = 1.01 sigma.
    np.testing.assert_allclose(
        reading.displacement.mean(axis=0), 0.0, atol=5 * sigma / np.sqrt(count * (length - 1))
    )
    np.testing.assert_allclose(
        reading.spread[0], sigma * np.sqrt(1 + 1 / 50), rtol=4 / np.sqrt(2 * 4400)
    )


def test_gridded_velocity_interpolates_in_time_and_refuses_empty_cells():
    x, z = np.array([0.0, 1.0]), np.array([0.0, 1.0])
    field = np.zeros((2, 2, 2, 2))
    field[1, ..., 1] = -2.0  # v_z goes from 0 at t = 0 to -2 at t = 1
    velocity = GriddedVelocity(x, z, [0.0, 1.0], field)
    np.testing.assert_allclose(velocity([[0.5, 0.5]], [0.25]), [[0.0, -0.5]])
    with pytest.raises(ValueError, match="outside"):
        velocity([[0.5, 0.5]], [2.0])
    field[0, 0, 0, :] = np.nan
    with pytest.raises(ValueError, match="no material"):
        GriddedVelocity(x, z, [0.0, 1.0], field)([[0.0, 0.0]], [0.0])


def test_local_drift_needs_exactly_one_source():
    tracks = [np.zeros((4, 2)) + np.arange(4)[:, None]]
    with pytest.raises(ValueError, match="exactly one"):
        local_drift(tracks)
    with pytest.raises(ValueError, match="width must be"):
        local_drift(tracks, width=-1.0)


def test_frames_and_runs_label_the_increments():
    tracks = Tracks.from_arrays(
        [np.zeros((3, 2)), np.ones((2, 2))], first_frames=[0, 5], frame_times=np.arange(10.0) * 2
    )
    np.testing.assert_array_equal(tracks.frame, [0, 1, 2, 5, 6])
    np.testing.assert_array_equal(tracks.time, [0, 2, 4, 10, 12])


def test_local_drift_takes_a_numpy_width_as_its_float():
    # the reproducer: width=np.float32(50) was "must be finite and > 0, got 50.0"
    rng = np.random.default_rng(25)
    tracks = brownian_tracks_with_drift(np.full(60, 10), np.zeros((9, 2)), 0.01, rng)
    tracks = [t + s for t, s in zip(tracks, rng.uniform(0, 10, (60, 2)), strict=True)]
    ours, reference = local_drift(tracks, width=np.float32(2.5)), local_drift(tracks, width=2.5)
    np.testing.assert_array_equal(ours.displacement, reference.displacement)
    with pytest.raises(ValueError, match="local_drift: width must be finite and > 0, got nan"):
        local_drift(tracks, width=np.float64("nan"))


def test_a_single_track_and_motion_along_one_axis_are_named():
    rng = np.random.default_rng(0)
    one = np.cumsum(rng.standard_normal((50, 2)), axis=0)
    with pytest.raises(InputError, match="a single track has no frame drift to remove"):
        frame_drift([one])
    falling = np.column_stack([np.zeros(50), one[:, 1]])  # x never moves
    with pytest.raises(InputError, match=r"the x displacements have a standard deviation of "
                                         r"zero .*moving along one axis only"):  # fmt: skip
        global_drift([falling, falling + 1.0])
