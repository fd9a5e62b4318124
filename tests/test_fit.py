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


def test_profile_intervals_have_their_stated_coverage():
    # 60 independent samples of n = 2000 at the paper's q: the 90 % interval must cover q in
    # about 54 of them; a binomial(60, 0.9) lies in [47, 59] with probability > 0.995.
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


def test_equation_3_1_test_accepts_its_own_law_and_rejects_a_gaussian():
    rng = np.random.default_rng(8)
    own = qgaussian.rvs(1.5, scale=0.5, size=5000, random_state=rng) * 1e-3 + 0.2
    assert compare_to_equation_3_1(own).pvalue > 0.01
    gaussian = rng.normal(size=5000)
    assert compare_to_equation_3_1(gaussian).pvalue < 1e-6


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
