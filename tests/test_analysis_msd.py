"""MSD and its exponent against direct sums and exact fractional Brownian tracks."""

import numpy as np
import pytest

from dem.analysis import Tracks, fit_msd_exponent, mean_squared_displacement
from dem.analysis.synthetic import fractional_brownian_tracks


def _direct(tracks, max_lag):
    sums, pairs = np.zeros((max_lag, 2)), np.zeros(max_lag)
    for track in tracks:
        for lag in range(1, min(max_lag, len(track) - 1) + 1):
            step = track[lag:] - track[:-lag]
            sums[lag - 1] += (step**2).sum(axis=0)
            pairs[lag - 1] += len(step)
    return sums / pairs[:, None], pairs


def test_matches_the_direct_sum_over_all_pairs():
    rng = np.random.default_rng(10)
    # Offset tracks (far from the origin) check the centring against cancellation.
    tracks = [
        rng.normal(size=(n, 2)).cumsum(0) + np.array([30.0, 80.0]) for n in rng.integers(2, 90, 40)
    ]
    result = mean_squared_displacement(tracks, max_lag=60)
    msd, pairs = _direct(tracks, 60)
    np.testing.assert_array_equal(result.lags, np.arange(1, 61))
    np.testing.assert_array_equal(result.pairs, pairs)
    np.testing.assert_allclose(result.msd, msd, rtol=1e-10)


def test_default_max_lag_is_the_longest_track():
    tracks = [np.zeros((5, 2)), np.arange(14.0).reshape(7, 2)]
    result = mean_squared_displacement(tracks)
    assert result.lags[-1] == 6
    # Only the second track has a pair at lag 6: (x, z) moves by (12, 12).
    np.testing.assert_allclose(result.msd[-1], [144.0, 144.0])


@pytest.mark.parametrize("alpha", [1.0, 1.33, 1.5, 1.6])
def test_fbm_msd_and_exponent(alpha):
    rng = np.random.default_rng(int(alpha * 100))
    lengths = rng.integers(100, 600, 300)
    tracks = fractional_brownian_tracks(lengths, alpha, rng, scale=0.01)
    result = mean_squared_displacement(tracks, max_lag=50)
    # E[(B(t+k) - B(t))^2] = scale^2 k^alpha exactly: the estimator is unbiased at every lag.
    # Its standard error from the scatter between (independent) tracks, lag by lag:
    per_track = np.array([[((t[k:] - t[:-k]) ** 2).sum(0) for k in range(1, 51)] for t in tracks])
    pairs = np.clip(lengths[:, None] - np.arange(1, 51)[None, :], 0, None)
    residual = per_track - result.msd[None] * pairs[..., None]
    error = np.sqrt((residual**2).sum(0)) / pairs.sum(0)[:, None]
    exact = 1e-4 * result.lags[:, None] ** alpha
    assert np.all(np.abs(result.msd - exact) < 4 * error)
    fit = fit_msd_exponent(tracks, rng=rng, resamples=300)
    assert fit.unit == "tracks" and fit.units == 300
    for component in range(2):
        low, high = fit.interval[component]
        # Within two half-widths of the 95 % interval (about 4 sigma): 8 such checks here.
        assert abs(fit.exponent[component] - alpha) < (high - low)
        assert low < fit.exponent[component] < high and high - low < 0.15
    np.testing.assert_allclose(fit.prefactor, 1e-4, rtol=0.2)


def test_bootstrap_resamples_runs_when_there_are_several():
    rng = np.random.default_rng(11)
    tracks = fractional_brownian_tracks(np.full(60, 200), 1.33, rng)
    runs = np.repeat(np.arange(6), 10)
    fit = fit_msd_exponent(Tracks.from_arrays(tracks, runs=runs), rng=rng, resamples=200)
    assert fit.unit == "runs" and fit.units == 6
    assert fit.interval[0, 0] < 1.33 < fit.interval[0, 1]


def test_fit_range_is_an_argument_and_checked():
    rng = np.random.default_rng(12)
    tracks = fractional_brownian_tracks(np.full(20, 100), 1.0, rng)
    fit = fit_msd_exponent(tracks, lag_range=(2, 30), points=5, rng=rng, resamples=100)
    assert fit.lag_range == (2, 30) and fit.lags[0] == 2 and fit.lags[-1] == 30
    with pytest.raises(ValueError, match="lag_range"):
        fit_msd_exponent(tracks, lag_range=(10, 100), rng=rng)
    with pytest.raises(TypeError, match="rng"):
        fit_msd_exponent(tracks, rng=1)


def test_bad_tracks_are_rejected():
    with pytest.raises(ValueError, match="track 1 must be"):
        mean_squared_displacement([np.zeros((3, 2)), np.zeros((1, 2))])
    with pytest.raises(ValueError, match="max_lag"):
        mean_squared_displacement([np.zeros((3, 2))], max_lag=3)
    with pytest.raises(ValueError, match="finite"):
        mean_squared_displacement([np.full((3, 2), np.nan)])
