"""The report's q interval over runs: as wide as the profile interval when runs are alike,
wider when they are not (the runs, not the increments, are the independent units)."""

import numpy as np
import pytest

from dem.analysis.report.statistics import _jackknife_q
from superstat import fit_qgaussian, qgaussian


def _runs(qs, size, rng):
    values = np.concatenate([qgaussian.rvs(q, size=size, random_state=rng) for q in qs])
    return values, np.repeat(np.arange(len(qs)), size)


def _widths(values, run):
    fit = fit_qgaussian(values, loc=0.0)
    low, high = _jackknife_q(values, run, np.unique(run), fit.q)
    assert low < fit.q < high
    return high - low, fit.q_interval[1] - fit.q_interval[0], (low, high)


def test_alike_runs_give_the_profile_width_and_cover_q():
    covered, ratios = 0, []
    for seed in range(8):
        values, run = _runs([1.5] * 6, 3000, np.random.default_rng(seed))
        jackknife, profile, (low, high) = _widths(values, run)
        ratios.append(jackknife / profile)
        covered += low < 1.5 < high
    # the jackknife's t_5 interval is a noisy width estimate around the profile's
    assert 0.6 < np.median(ratios) < 1.8
    assert covered >= 6  # 95 % nominal: 8 of 8 expected, 6 allows for the t interval's noise


def test_unlike_runs_widen_the_interval_beyond_the_profile():
    values, run = _runs([1.2, 1.35, 1.5, 1.65, 1.3, 1.55], 3000, np.random.default_rng(1))
    jackknife, profile, _ = _widths(values, run)
    assert jackknife > 3 * profile


def test_a_run_that_fits_no_q_gaussian_gives_no_interval():
    values = np.array([0.0] * 50 + [1.0] * 5 + list(np.linspace(-1, 1, 20)))
    run = np.array([0] * 55 + [1] * 20)
    # leaving out run 1 leaves values on two points: no q-Gaussian fits them
    assert np.all(np.isnan(_jackknife_q(values, run, np.array([0, 1]), 1.5)))


@pytest.mark.parametrize("seed", [3])
def test_the_jackknife_matches_its_definition(seed):
    values, run = _runs([1.4, 1.5, 1.6], 2000, np.random.default_rng(seed))
    q = fit_qgaussian(values, loc=0.0).q
    left = np.array([fit_qgaussian(values[run != r], loc=0.0).q for r in range(3)])
    error = np.sqrt(2 / 3 * np.sum((left - left.mean()) ** 2))
    low, high = _jackknife_q(values, run, np.arange(3), q)
    assert high - q == pytest.approx(4.3026527297 * error, rel=1e-9)  # t_{0.975, 2}
    assert q - low == pytest.approx(high - q, rel=1e-12)


def test_becks_series_end_at_a_gap_and_at_a_dropped_increment():
    from dem.analysis import Tracks
    from dem.analysis.drift import frame_drift
    from dem.analysis.report import beck_series

    # track 0 is seen in frames 0-49, leaves the window and is seen again in 500-549; track 1
    # in 0-29 and 31-49 (a missed frame), track 2 in 500-549. Reading (b) drops the increments
    # of frames 29 and 30, where track 0's is the only one (no spread)
    rng = np.random.default_rng(3)
    frames = [np.r_[np.arange(50), np.arange(500, 550)], np.r_[np.arange(30), np.arange(31, 50)],
              np.arange(500, 550)]  # fmt: skip
    positions = [np.cumsum(rng.normal(size=(f.size, 2)), axis=0) for f in frames]
    tracks = Tracks.from_arrays(positions, frames=frames)
    reading = frame_drift(tracks)
    series = beck_series(tracks, reading)
    # tracks 0 and 1: increments from frames 0-28 and 31-48; track 0 and 2: 500-548
    assert sorted(len(p) for p in series) == [18, 18, 29, 29, 49, 49]
    assert sum(len(p) for p in series) == reading.displacement.shape[0]  # all >= 8 long
    # before, a series ended only where the track changed: track 0 was one of 96
    assert [len(p) for p in beck_series(tracks, reading, shortest=50)] == []
