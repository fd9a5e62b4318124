"""Fits: recovery of known q with calibrated intervals, Eq. 3.1 test, model comparison."""

import math

import numpy as np
import pytest
from scipy import optimize, stats

from superstat import InputError, qgaussian
from superstat.fit import (
    _crossing,
    _Likelihood,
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


@pytest.mark.parametrize("q", [-2.0, 0.5, 1.0, 1.0 + 1e-9, 1.02, 1.5, 2.5])
def test_score_and_hessian_against_differences_of_the_logpdf(q):
    # The analytic derivatives against central differences of sum(qgaussian.logpdf), the
    # distribution's own (numpy) density: an independent implementation of ln L.
    rng = np.random.default_rng(3)
    x = qgaussian.rvs(q, loc=0.1, scale=0.8, size=400, random_state=rng)
    x[0] = 1e160 if q >= 1.5 else x[0]  # a point beyond the range of y^2
    likelihood = _Likelihood(x, free_loc=True)
    theta = np.array([q, math.log(0.8) + (0.05 if q < 1 else 0.0), 0.1])

    def log_l(t):
        return float(np.sum(qgaussian.logpdf(x, t[0], t[2], math.exp(t[1]))))

    value, gradient, hessian = likelihood(theta)
    assert value == pytest.approx(log_l(theta), rel=1e-12)
    steps = np.array([1e-5, 1e-5, 1e-6])
    numeric_gradient, numeric_hessian = np.empty(3), np.empty((3, 3))
    for i in range(3):
        e_i = np.eye(3)[i] * steps[i]
        numeric_gradient[i] = (log_l(theta + e_i) - log_l(theta - e_i)) / (2 * steps[i])
        for j in range(3):
            e_j = np.eye(3)[j] * steps[j]
            numeric_hessian[i, j] = (
                log_l(theta + e_i + e_j)
                - log_l(theta + e_i - e_j)
                - log_l(theta - e_i + e_j)
                + log_l(theta - e_i - e_j)
            ) / (4 * steps[i] * steps[j])
    scale = np.abs(hessian).max()
    np.testing.assert_allclose(gradient, numeric_gradient, rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(hessian, numeric_hessian, rtol=1e-4, atol=1e-4 * scale)


def test_estimate_and_bounds_match_a_generic_optimiser():
    # scipy's Nelder-Mead on sum(logpdf) finds the same maximum, and at each bound of the q
    # interval the profile (bounded Brent over ln scale) has dropped by chi2(1, 0.95)/2.
    sample = qgaussian.rvs(1.5, scale=0.5, size=600, random_state=np.random.default_rng(21))
    fit = fit_qgaussian(sample)

    def negative(theta):
        if not -10 < theta[0] < 2.95:
            return math.inf
        return -float(np.sum(qgaussian.logpdf(sample, theta[0], 0.0, math.exp(theta[1]))))

    generic = optimize.minimize(
        negative, [1.2, math.log(0.7)], method="Nelder-Mead", options={"xatol": 1e-10}
    )
    assert fit.log_likelihood >= -generic.fun - 1e-9
    assert fit.q == pytest.approx(generic.x[0], abs=1e-4)
    assert fit.scale == pytest.approx(math.exp(generic.x[1]), rel=1e-4)
    for bound in fit.q_interval:
        profile = optimize.minimize_scalar(
            lambda s, q=bound: negative([q, s]), bounds=(-3.0, 2.0), method="bounded",
            options={"xatol": 1e-10},
        )  # fmt: skip
        drop = 2 * (fit.log_likelihood + profile.fun)
        assert drop == pytest.approx(stats.chi2.ppf(0.95, 1), abs=1e-5)


def test_an_interval_the_profile_never_closes_is_open():
    # ten Gaussian values: the profile of q stays within chi2(1, 0.95)/2 of its maximum
    # down to the search box's q = -10, so no lower bound was found; it was returned as -10,
    # which read like a measured bound (issue 16 review)
    sample = qgaussian.rvs(1.0, size=10, random_state=np.random.default_rng(0))
    fit = fit_qgaussian(sample)
    assert fit.q_interval[0] == -math.inf
    assert fit.q < fit.q_interval[1] < 2.95

    def profile(q):  # an independent profile: bounded Brent over ln scale of sum(logpdf)
        best = optimize.minimize_scalar(
            lambda s: -float(np.sum(qgaussian.logpdf(sample, q, 0.0, math.exp(s)))),
            bounds=(-5.0, 5.0), method="bounded", options={"xatol": 1e-10},
        )  # fmt: skip
        return -best.fun

    threshold = stats.chi2.ppf(0.95, 1)
    assert 2 * (fit.log_likelihood - profile(-10.0)) < threshold  # still inside at the edge
    assert 2 * (fit.log_likelihood - profile(fit.q_interval[1])) == pytest.approx(
        threshold, abs=1e-5
    )


@pytest.mark.parametrize("loc", [0.0, None])
def test_the_fit_is_scale_free(loc):
    # issue 18: Eq. 3.1 samples x 1e305 gave q = 2.22, x 1e-305 gave q = -0.51 (true 1.5)
    sample = qgaussian.rvs(1.5, scale=0.5, size=2000, random_state=np.random.default_rng(1))
    plain = fit_qgaussian(sample, loc=loc)
    assert plain.q_interval[0] < 1.5 < plain.q_interval[1]
    for factor in (1e305, 1e-305):
        scaled = fit_qgaussian(sample * factor, loc=loc)
        assert scaled.q == pytest.approx(plain.q, rel=1e-9)
        assert scaled.q_interval == pytest.approx(plain.q_interval, rel=1e-9)
        assert scaled.scale / factor == pytest.approx(plain.scale, rel=1e-9)
        assert scaled.loc / factor == pytest.approx(plain.loc, rel=1e-9, abs=1e-12)
        assert [b / factor for b in scaled.scale_interval] == pytest.approx(
            plain.scale_interval, rel=1e-9
        )
        # ln L of x c is ln L of x minus n ln c
        expected = plain.log_likelihood - sample.size * math.log(factor)
        assert scaled.log_likelihood == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("loc", [0.0, None])
def test_estimates_alone_are_the_full_fits_estimates(loc):
    sample = qgaussian.rvs(1.5, scale=0.5, size=3000, random_state=np.random.default_rng(4))
    full = fit_qgaussian(sample, loc=loc)
    alone = fit_qgaussian(sample, loc=loc, intervals=False)
    for name in ("q", "scale", "loc", "log_likelihood", "aic", "n", "confidence"):
        assert getattr(alone, name) == getattr(full, name)  # the same maximum, bit for bit
    assert all(map(math.isnan, alone.q_interval + alone.scale_interval))
    with pytest.raises(InputError, match="intervals"):
        fit_qgaussian(sample, intervals="no")


def test_the_fit_does_not_depend_on_the_thread_count(numba_threads):
    sample = qgaussian.rvs(1.5, size=50_000, random_state=np.random.default_rng(8))
    fits = []
    for count in (1, 2):
        numba_threads(count)
        fits.append(fit_qgaussian(sample, loc=None))
    assert fits[0] == fits[1]  # every field, bit for bit: the blocks are fixed


def _assert_at_the_maximum(sample, start_q):
    """fit_qgaussian's maximum against Nelder-Mead on qgaussian.logpdf (loc 0) from start_q."""
    fit = fit_qgaussian(sample)

    def minus_log_l(theta):
        return -np.sum(qgaussian.logpdf(sample, theta[0], scale=math.exp(theta[1])))

    generic = optimize.minimize(minus_log_l, [start_q, 0.0], method="Nelder-Mead",
                                options={"xatol": 1e-8, "fatol": 1e-8})  # fmt: skip
    assert fit.q == pytest.approx(generic.x[0], abs=1e-4)
    assert fit.log_likelihood == pytest.approx(-minus_log_l([fit.q, math.log(fit.scale)]),
                                               rel=1e-10)  # fmt: skip
    assert fit.log_likelihood >= -generic.fun - 1e-6
    assert fit.q_interval[0] < fit.q < fit.q_interval[1]


def test_a_sample_no_q_gaussian_shapes_is_fitted_at_its_maximum():
    # a bimodal body (two Gaussian humps at +-0.9) with 3 % Student-t tails: its quantile
    # ratio is below every q-Gaussian's, the quantile start sits at q = -10, and the search
    # from there once stopped at q = -6.7 (ln L lower by 4.5e4) and the profile crashed
    rng = np.random.default_rng(2)
    body = rng.choice([-0.9, 0.9], 20000) + rng.normal(0.0, 0.2, 20000)
    _assert_at_the_maximum(
        np.where(rng.random(20000) < 0.03, 1.5 * rng.standard_t(3, 20000), body), 1.0
    )


@pytest.mark.parametrize("far", [1e20, 1e80, 1e200])
def test_one_far_value_beside_a_bimodal_body_is_fitted_at_its_maximum(far):
    # the Gaussian start's search ended on the scale bound (1e20), its q-derivative overflowed
    # to NaN steps (1e80), or q = 1 exactly divided by zero in the kernel (beyond 1.3e154)
    rng = np.random.default_rng(2)
    sample = rng.choice([-0.9, 0.9], 5000) + rng.normal(0.0, 0.2, 5000)
    sample[0] = far
    _assert_at_the_maximum(sample, 1.5)


def test_the_gaussian_gives_a_point_beyond_float_range_no_likelihood():
    # y^2/2 overflows beyond 1.3e154: the density is 0 in float64, ln L = -inf (not an error
    # raised inside the kernel, or the data terms silently dropped)
    likelihood = _Likelihood(np.array([0.1, -0.3, 1e155]), free_loc=False)
    assert likelihood(np.array([1.0, 0.0, 0.0]))[0] == -math.inf
    with np.errstate(over="ignore"):
        assert stats.norm.logpdf(1e155) == -math.inf
    value = likelihood(np.array([1.5, 0.0, 0.0]))[0]
    assert value == pytest.approx(np.sum(qgaussian.logpdf([0.1, -0.3, 1e155], 1.5)), rel=1e-12)


def test_a_profile_that_never_drops_is_a_clear_error():
    with pytest.raises(InputError, match="profile likelihood of q"):
        _crossing(lambda value: 1.0, 0.0, 0.1, 1.0, "q")
    with pytest.raises(InputError, match="profile likelihood of scale"):
        _crossing(lambda value: math.nan, 0.0, 0.1, 1.0, "scale")


def test_estimates_on_the_search_box_are_refused():
    # issue 18: nine zeros and a one gave q = 2.95 (the box edge), scale 9.9e-305
    with pytest.raises(InputError, match=r"bound of the search.*few points"):
        fit_qgaussian([0.0] * 9 + [1.0])
    # flatter than any q-Gaussian of q >= -10: the likelihood grows towards q = -inf
    uniform = np.random.default_rng(2).uniform(-1.0, 1.0, 3000)
    with pytest.raises(InputError, match=r"q lies on the bound.*more uniform"):
        fit_qgaussian(uniform)


@pytest.mark.slow
def test_95_percent_profile_intervals_cover_at_least_93_percent(one_numba_thread):
    # 400 exact Eq. 3.1 samples of n = 2000 (about 30 s; benchmarks/fit_speed.py measures
    # n = 1e3-1e4). A coverage of 93 % gives fewer than 358 covers with probability < 0.005,
    # one of 95 % more than 390 with probability 0.005: outside [358, 390] the intervals
    # under-cover (below 93 %) or over-cover (too wide). [358, 390] from scipy.stats.binom.
    samples = 400
    low, high = stats.binom.ppf(0.005, samples, 0.93), stats.binom.isf(0.005, samples, 0.95)
    rng = np.random.default_rng(2027)
    covered_q = covered_scale = 0
    for _ in range(samples):
        sample = qgaussian.rvs(1.5, scale=0.5, size=2000, random_state=rng)
        fit = fit_qgaussian(sample)
        covered_q += fit.q_interval[0] < 1.5 < fit.q_interval[1]
        covered_scale += fit.scale_interval[0] < 0.5 < fit.scale_interval[1]
    assert low <= covered_q <= high
    assert low <= covered_scale <= high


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
