import numpy as np
from scipy import stats

from dem.analysis.intervals import jackknife_half_width, mean_over_runs


def test_jackknife_of_the_mean_is_the_t_interval():
    # For the sample mean the jackknife standard error is s / sqrt(n) exactly (Efron 1982).
    x = np.random.default_rng(3).normal(size=(9, 2)) * [1.0, 40.0]
    n = x.shape[0]
    left_out = (x.sum(axis=0) - x) / (n - 1)
    expected = stats.t.ppf(0.975, n - 1) * x.std(axis=0, ddof=1) / np.sqrt(n)
    np.testing.assert_allclose(jackknife_half_width(left_out), expected, rtol=1e-12)
    np.testing.assert_allclose(
        jackknife_half_width(left_out[:, 0], 0.9),
        stats.t.ppf(0.95, n - 1) * x[:, 0].std(ddof=1) / np.sqrt(n),
        rtol=1e-12,
    )


def test_mean_over_runs_matches_scipy_and_leaves_out_nan():
    values = [0.3, 1.9, np.nan, 1.1, 0.8]
    finite = np.array([0.3, 1.9, 1.1, 0.8])
    m = mean_over_runs(values)
    low, high = stats.t.interval(0.95, 3, loc=finite.mean(), scale=stats.sem(finite))
    assert m.runs == 4
    np.testing.assert_allclose(m.interval, (low, high), rtol=1e-12)
    assert mean_over_runs([np.nan]).runs == 0
