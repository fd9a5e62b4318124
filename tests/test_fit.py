"""Fits: recovery of known q with calibrated intervals, Eq. 3.1 test, model comparison."""

import numpy as np
import pytest
from scipy import stats

from superstat import qgaussian
from superstat.fit import (
    compare_to_equation_3_1,
    compare_with_gaussian,
    fit_qgaussian,
    log_binned_pdf,
)


@pytest.mark.parametrize(("q", "scale"), [(1.5, 0.5), (0.5, 2.0), (2.2, 1.0), (1.0, 3.0)])
def test_fit_recovers_q_and_scale(q, scale):
    sample = qgaussian.rvs(q, scale=scale, size=4000, random_state=np.random.default_rng(11))
    fit = fit_qgaussian(sample, confidence=0.99)  # coverage itself is tested below
    assert fit.q_interval[0] < q < fit.q_interval[1]
    assert fit.scale_interval[0] < scale < fit.scale_interval[1]
    assert fit.q_interval[0] < fit.q < fit.q_interval[1]


def test_profile_intervals_have_their_stated_coverage(one_numba_thread):
    # 60 independent samples of n = 2000 at the paper's q: the 90 % interval must cover q in
    # about 54 of them; a binomial(60, 0.9) lies in [47, 59] with probability > 0.995.
    # One thread: the 60 fits evaluate the parallel logpdf 4.5e4 times on 2000 points,
    # too few to share, and on a loaded machine each parallel call waits for a free core.
    # The log-likelihoods (elementwise logpdf, summed by numpy) do not depend on the threads.
    rng = np.random.default_rng(2026)
    covered = 0
    for _ in range(60):
        sample = qgaussian.rvs(1.5, scale=0.5, size=2000, random_state=rng)
        fit = fit_qgaussian(sample, confidence=0.9)
        covered += fit.q_interval[0] < 1.5 < fit.q_interval[1]
    assert 47 <= covered <= 59


def test_free_location():
    sample = qgaussian.rvs(1.3, loc=4.0, size=3000, random_state=np.random.default_rng(5))
    fit = fit_qgaussian(sample, loc=None)
    assert abs(fit.loc - 4.0) < 0.1
    assert fit.q_interval[0] < 1.3 < fit.q_interval[1]


def _naive_kolmogorov_pvalue(sample):
    """scipy's KS p-value of the rescaled sample: what compare_to_equation_3_1 used to quote."""
    rescaled = (sample - sample.mean()) / sample.std(ddof=1)
    return stats.kstest(rescaled, lambda x: qgaussian.cdf(np.asarray(x, float), 1.5, 0, 0.5)).pvalue


def _exact_equation_3_1_pvalues(n, samples, draws, *, rng_seed):
    """p-values of independent exact Eq. 3.1 samples, each with its own (independent) null."""
    rng = np.random.default_rng(rng_seed)
    ours, naive = [], []
    for i in range(samples):
        sample = qgaussian.rvs(1.5, scale=0.5, size=n, random_state=rng) * 3.0 - 1.0
        result = compare_to_equation_3_1(sample, draws=draws, seed=rng_seed + i)
        assert result.draws == draws and result.n == n
        ours.append(result.pvalue)
        naive.append(_naive_kolmogorov_pvalue(sample))
    return np.array(ours), np.array(naive)


def test_equation_3_1_pvalue_is_calibrated_under_the_null():
    # 50 exact samples, each with an independent null of 39 draws: a Monte Carlo p-value is
    # then uniform on {1/40, ..., 1} exactly. The old Kolmogorov p-value of the same samples
    # is not (measured: KS p = 0.011, 10 % rejected at 5 %), so the check can tell them apart.
    ours, naive = _exact_equation_3_1_pvalues(300, 50, 39, rng_seed=1000)
    assert stats.kstest(ours, "uniform").pvalue > 0.01
    assert 0 <= np.sum(ours <= 0.05) <= 7  # binomial(50, 0.05): P(> 7) < 0.005
    assert stats.kstest(naive, "uniform").pvalue < 0.05


@pytest.mark.slow
def test_equation_3_1_pvalue_is_calibrated_at_larger_n():
    # n = 1e4, 60 samples, 99 draws each (about 1 min on a 2-core x86_64 machine).
    ours, naive = _exact_equation_3_1_pvalues(10_000, 60, 99, rng_seed=3000)
    assert stats.kstest(ours, "uniform").pvalue > 0.01
    assert 0 <= np.sum(ours <= 0.05) <= 8  # binomial(60, 0.05): P(> 8) < 0.005
    assert np.mean(naive <= 0.05) > 0.15  # the Kolmogorov p-value rejects far too often


def test_equation_3_1_test_rejects_a_gaussian_and_keeps_the_raw_statistic():
    rng = np.random.default_rng(8)
    gaussian = rng.normal(size=5000)
    result = compare_to_equation_3_1(gaussian, draws=99)
    assert result.pvalue == pytest.approx(1 / 100)  # beyond every null distance
    # the raw statistic is the KS distance of the rescaled sample (scipy's, independently)
    rescaled = (gaussian - gaussian.mean()) / gaussian.std(ddof=1)
    reference = stats.kstest(rescaled, lambda x: qgaussian.cdf(np.asarray(x, float), 1.5, 0, 0.5))
    assert result.statistic == pytest.approx(reference.statistic, rel=1e-12)
    assert (result.mean, result.std) == pytest.approx((gaussian.mean(), gaussian.std(ddof=1)))


def test_model_comparison_prefers_the_true_model():
    rng = np.random.default_rng(9)
    fat = qgaussian.rvs(1.5, size=3000, random_state=rng)
    comparison = compare_with_gaussian(fat)
    assert comparison.delta_aic > 50 and comparison.likelihood_ratio_pvalue < 1e-10
    thin = rng.normal(size=3000)
    comparison = compare_with_gaussian(thin)
    assert comparison.delta_aic < 2  # one extra parameter costs 2 and buys almost nothing


def test_log_binned_pdf_matches_the_density():
    rng = np.random.default_rng(10)
    sample = qgaussian.rvs(1.5, scale=0.5, size=200_000, random_state=rng)
    binned = log_binned_pdf(sample, bins=25)
    exact = qgaussian.pdf(binned.centres, 1.5, scale=0.5)
    pulls = (binned.density - exact) / binned.error
    # Bin-averaged vs point density: compare where the counts are large and bins narrow.
    good = binned.counts > 400
    assert np.sum(good) > 10
    assert np.all(np.abs(pulls[good]) < 5 + 0.05 * binned.density[good] / binned.error[good])
    assert stats.chi2.sf(np.sum(pulls[good] ** 2), np.sum(good)) > 1e-4 or np.all(
        np.abs(binned.density[good] / exact[good] - 1) < 0.05
    )


def test_bad_samples_are_refused():
    with pytest.raises(ValueError, match="at least 10 values"):
        fit_qgaussian([1.0, 2.0])
    with pytest.raises(ValueError, match="non-finite"):
        fit_qgaussian([np.nan] + [1.0] * 20)
    with pytest.raises(ValueError, match="confidence must lie"):
        fit_qgaussian(np.arange(20.0), confidence=1.5)
