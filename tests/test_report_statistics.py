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
