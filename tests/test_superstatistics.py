"""Beck's superstatistics from series with a known precision process."""

import numpy as np
import pytest
from scipy import stats

from dem.analysis.synthetic import gamma_precision_series
from superstat import superstatistics_from_series


def test_gamma_blocks_with_the_window_given():
    rng = np.random.default_rng(30)
    u, _ = gamma_precision_series(100_000, 100, 1.5, 2.0, rng)
    result = superstatistics_from_series(u, window=100)
    assert result.window == 100 and result.beta.size == 1000
    assert result.c_interval[0] < 1.5 < result.c_interval[1]
    assert result.b_interval[0] < 2.0 < result.b_interval[1]
    assert result.q_interval[0] < 1.5 < result.q_interval[1]  # q = 1 + 1/(c + 1/2)
    assert result.q == pytest.approx(1 + 1 / (result.c + 0.5), rel=1e-14)
    assert result.preferred_class == "chi-squared"
    # u is white (1 sample); beta is constant over blocks of 100 samples.
    assert result.increment_correlation_time == pytest.approx(1.0, abs=0.05)
    assert 50 < result.beta_correlation_time < 200
    assert result.separation_holds and "holds" in result.statement


def test_gamma_blocks_with_the_window_from_the_kurtosis():
    rng = np.random.default_rng(31)
    u, _ = gamma_precision_series(100_000, 200, 1.5, 2.0, rng)
    result = superstatistics_from_series(u)
    assert result.window_from_kurtosis
    k = np.flatnonzero(result.mean_kurtosis >= 3.0)[0]  # first candidate at or above 3
    assert result.windows[k - 1] <= result.window <= result.windows[k]
    # Windows shorter than the blocks: bias of c measured in docs/analysis.md (< 5 % here).
    assert abs(result.c - 1.5) < 0.1
    assert abs(result.q - 1.5) < 0.03


def test_gaussian_series_shows_no_superstatistics():
    rng = np.random.default_rng(32)
    result = superstatistics_from_series(rng.standard_normal(50_000))
    assert result.q < 1.01
    assert "no fluctuation of beta is resolved" in result.statement


def test_correlated_increments_break_the_separation():
    rng = np.random.default_rng(33)
    phi = 0.98  # AR(1): integrated correlation time (1 + phi)/(1 - phi) = 99 samples
    noise = rng.standard_normal(50_000)
    u = np.empty_like(noise)
    u[0] = noise[0]
    for t in range(1, u.size):  # the test's own reference process, not library code
        u[t] = phi * u[t - 1] + noise[t]
    result = superstatistics_from_series(u, window=200)
    assert result.increment_correlation_time == pytest.approx(99, rel=0.3)
    assert not result.separation_holds
    assert "does NOT hold" in result.statement


def test_windows_never_straddle_two_series():
    rng = np.random.default_rng(34)
    series = [rng.standard_normal(5000), 4.0 * rng.standard_normal(5000)]
    result = superstatistics_from_series(series, window=50)
    assert result.beta.size == 200
    # beta of one window is 49 / chi-squared(49) times the series' own beta (1 or 1/16).
    low, high = 49 / stats.chi2.ppf([1 - 1e-6, 1e-6], 49)
    near_one = (result.beta > low) & (result.beta < high)
    near_sixteenth = (result.beta > low / 16) & (result.beta < high / 16)
    assert np.all(near_one | near_sixteenth) and near_one.sum() == 100


def test_log_normal_precision_prefers_the_log_normal_class():
    rng = np.random.default_rng(35)
    beta = np.repeat(np.exp(rng.normal(0.0, 1.0, 1000)), 100)
    u = rng.standard_normal(beta.size) / np.sqrt(beta)
    assert superstatistics_from_series(u, window=100).preferred_class == "log-normal"


def test_bad_series_are_rejected():
    with pytest.raises(ValueError, match="series 0"):
        superstatistics_from_series(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        superstatistics_from_series(np.full(100, np.nan))
    with pytest.raises(ValueError, match="window must be"):
        superstatistics_from_series(np.ones(100) + np.arange(100), window=1)
    with pytest.raises(ValueError, match="1-D array or a sequence"):
        superstatistics_from_series(np.zeros((10, 10)))
