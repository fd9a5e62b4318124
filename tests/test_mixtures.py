"""Superstatistics: quadrature of Eq. 4.2 against the closed form Eq. 4.4, the sampler,
and the limits of the three universality classes."""

import mpmath as mp
import numpy as np
import pytest
from scipy import stats

from superstat import mixtures


@pytest.mark.parametrize("c", [0.3, 0.75, 1.5, 4.0, 25.0])
@pytest.mark.parametrize("b", [0.1, 2.0, 7.0])
def test_quadrature_marginal_is_the_closed_form_qgaussian(c, b):
    closed = mixtures.chi_squared_marginal(c, b)
    sigma = 1.0 / np.sqrt(b * c)  # the width of the Gaussian at the mean beta
    u = np.linspace(-6, 6, 61) * sigma
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(c, b), rtol=1e-11)
    exact = closed.pdf(u)
    # The reported error bounds the true error, and the bulk is accurate relatively too.
    assert np.max(np.abs(estimate.density - exact)) <= max(estimate.error, 1e-15 * exact.max())
    np.testing.assert_allclose(estimate.density, exact, rtol=1e-8)


@pytest.mark.parametrize(
    ("law", "u", "exact"),
    [
        # the closed form, its far tail 1e-87 of p(0)
        (mixtures.chi_squared_beta(50.0, 0.01), np.array([0.0, 1.0, 10.0, 100.0]),
         lambda u: mixtures.chi_squared_marginal(50.0, 0.01).pdf(u)),
        # a quadrature over ln beta in mpmath, its far tail 1e-33 of p(0)
        (mixtures.log_normal_beta(1.0, 1.0), np.array([0.0, 1.0, 30.0, 1e3]),
         lambda u: [float(mp.quad(lambda t, x=x: mp.exp(t / 2 - mp.exp(t) * x * x / 2 - t * t / 2)
                                  / (2 * mp.pi), [-60, -20, -10, -5, 0, 5, 60])) for x in u]),
    ],
)  # fmt: skip
def test_every_density_of_a_call_converges_relative_to_itself(law, u, exact):
    # quad_vec's max-norm controls the largest density of a call only; the second pass,
    # each u weighted by its first estimate, gives the far tail its digits too (before:
    # 2.58e-87 for 1.65e-87, and 0.53 relative at the log-normal's u = 1e3)
    with mp.workdps(50):
        reference = np.array(exact(u))
    estimate = mixtures.marginal_pdf(u, law)
    np.testing.assert_allclose(estimate.density, reference, rtol=1e-12)
    assert np.max(np.abs(estimate.density - reference)) <= estimate.error


@pytest.mark.parametrize(
    ("c", "u"),
    [(0.2, [1e100]), (0.2, [0.0, 1e100]), (1.5, [1e40]), (1.5, [1e50]), (0.5, [1e80, 1e120]),
     (1.5, [0.0, 1e20, 1e60, 1e150])],
)  # fmt: skip
def test_each_u_s_own_peak_is_a_breakpoint(c, u):
    # g's quantiles pointed quad_vec at g's bulk only: a far u peaks hundreds of e-folds away,
    # where Z ~ 1/u^2. A read-only probe: u = 1e40 at c = 1.5 read 0 with a bound of 2e-171
    # (6.4e-161 exact), u = 1e100 at c = 0.2 read -1.9e-160 (1.6e-141)
    u = np.asarray(u)
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(c, 2.0))
    exact = _eq_4_4(u, c, 2.0)
    np.testing.assert_allclose(estimate.density, exact, rtol=1e-10)
    assert np.max(np.abs(estimate.density - exact)) <= estimate.error


def test_a_u_between_a_near_and_a_far_one_keeps_its_digits():
    # log-normal class, s = 10: u = 1e10 read 7.8121e-17 for 7.80788e-17 beside u = 0 and
    # 1e50 (a read-only probe), 2e-15 in a call of its own. References: p(0) = E[sqrt(beta)]
    # / sqrt(2 pi) = e^(s^2/8) / sqrt(2 pi); at u = 1e10 mpmath over v = beta u^2/2, where
    # the integrand is smooth (v^(-1/2) e^-v times a normal in ln v)
    s = mp.mpf(10)
    with mp.workdps(50):
        x = mp.mpf(1e10)

        def integrand(v):
            t = mp.log(2 * v / (x * x))  # ln beta
            return mp.exp(-t * t / (2 * s * s)) * mp.sqrt(2 * v) / x * mp.exp(-v) / v

        far = mp.quad(integrand, [0, mp.mpf("1e-10"), mp.mpf("1e-3"), 1, 10, 100, mp.inf])
        exact = [float(mp.exp(s * s / 8) / mp.sqrt(2 * mp.pi)), float(far / (2 * mp.pi * s))]
    estimate = mixtures.marginal_pdf(np.array([0.0, 1e10, 1e50]), mixtures.log_normal_beta(1, 10))
    np.testing.assert_allclose(estimate.density[:2], exact, rtol=1e-10)


def test_the_reweighted_passes_reach_a_lone_far_u_and_keep_densities_near_underflow():
    # a lone u = 1e4 on the log-normal class: one pass gave 3.58e-67 for 1.72e-60 (the g
    # component beside it hid its peak); a review's reference, mpmath over ln beta
    law = mixtures.log_normal_beta(1.0, 1.0)
    with mp.workdps(50):
        x = mp.mpf(1e4)
        peak = mp.mpf(1) / 2 - mp.lambertw(x * x / 2 * mp.exp(mp.mpf(1) / 2)).real
        cuts = [peak + w for w in (-60, -10, -3, 0, 3, 10, 60)]
        integrand = lambda t: mp.exp(t / 2 - mp.exp(t) * x * x / 2 - t * t / 2)  # noqa: E731
        reference = float(mp.quad(integrand, cuts) / (2 * mp.pi))
    assert mixtures.marginal_pdf(np.array([1e4]), law).density[0] == pytest.approx(
        reference, rel=1e-12
    )
    # densities down to 1e-290 and 0 beside p(0) = 0.64: a weight of 1/estimate overflowed
    # in a first version (a nan error, refused). The bound holds for all; down to 1e-200 each
    # density keeps 1e-12; below, the integrand itself nears float64's smallest and loses
    # digits (measured: 5e-11 at 1e-227, 1e-9 at 1e-258, 3e-8 at 1e-290)
    u = np.concatenate([[0.0], np.logspace(-3, 150, 60)])
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(1.5, 2.0))
    exact = mixtures.chi_squared_marginal(1.5, 2.0).pdf(u)
    assert np.max(np.abs(estimate.density - exact)) <= estimate.error
    normal = exact >= 1e-200
    np.testing.assert_allclose(estimate.density[normal], exact[normal], rtol=1e-12)


def test_paper_marginal_is_equation_3_1():
    u = np.linspace(-8, 8, 33)
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(1.5, 2.0), rtol=1e-12)
    np.testing.assert_allclose(estimate.density, (2 / np.pi) / (1 + u**2) ** 2, rtol=1e-10)


@pytest.mark.parametrize(("c", "b"), [(1.5, 2.0), (0.8, 1.0), (6.0, 0.3)])
def test_sampler_draws_the_marginal(c, b):
    rng = np.random.default_rng(7)
    u, beta = mixtures.sample_superstatistics(mixtures.chi_squared_beta(c, b), 40_000, rng)
    closed = mixtures.chi_squared_marginal(c, b)
    assert stats.kstest(u, lambda x: closed.cdf(np.asarray(x))).pvalue > 1e-3
    assert stats.kstest(beta, stats.gamma(c, scale=b).cdf).pvalue > 1e-3


def test_sampler_is_reproducible_and_refuses_legacy_random_state():
    g = mixtures.chi_squared_beta(1.5, 2.0)
    first = mixtures.sample_superstatistics(g, 100, np.random.default_rng(1))[0]
    second = mixtures.sample_superstatistics(g, 100, np.random.default_rng(1))[0]
    np.testing.assert_array_equal(first, second)
    with pytest.raises(TypeError, match="Generator"):
        mixtures.sample_superstatistics(g, 100, 1)


@pytest.mark.parametrize(
    "family",
    [
        lambda spread: mixtures.chi_squared_beta(1.0 / spread**2, 2.0 * spread**2),
        lambda spread: mixtures.inverse_chi_squared_beta(2.0 / spread**2, 2.0),
        lambda spread: mixtures.log_normal_beta(2.0, spread),
    ],
    ids=["chi-squared", "inverse-chi-squared", "log-normal"],
)
def test_each_class_reduces_to_a_gaussian_as_its_spread_vanishes(family):
    u = np.linspace(-3, 3, 25)
    gaussian = stats.norm(scale=1 / np.sqrt(2.0)).pdf(u)
    errors = []
    for spread in (0.3, 0.03, 0.003):
        density = mixtures.marginal_pdf(u, family(spread), rtol=1e-12).density
        errors.append(np.max(np.abs(density - gaussian) / gaussian))
    # The deviation falls like the variance of beta, a factor ~100 per decade of spread; to
    # leading order it is s^2 (beta0 u^2)^2 / 8 = 3.6e-4 at u = 3, s = 0.003, beta0 = 2.
    assert errors[2] < 5e-4
    assert errors[0] > 30 * errors[1] > 900 * errors[2]


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="c must be finite and > 0"):
        mixtures.chi_squared_beta(0.0, 1.0)
    with pytest.raises(ValueError, match="log_width must be finite and > 0"):
        mixtures.log_normal_beta(1.0, -1.0)
    with pytest.raises(ValueError, match="rtol must lie in"):
        mixtures.marginal_pdf([0.0], mixtures.chi_squared_beta(1.0, 1.0), rtol=0.0)


# Issue 18, held-out campaign item 15: laws of beta that are not laws of a precision.
@pytest.mark.parametrize(
    ("distribution", "expected", "fragment"),
    [
        (stats.norm(), ValueError, r"support in beta >= 0 .* norm with support \(-inf, inf\)"),
        (stats.uniform(-1, 2), ValueError, r"support in beta >= 0 .* support \(-1, 1\)"),
        (stats.poisson(3), TypeError, "continuous scipy distribution .* the discrete poisson"),
    ],
)
def test_laws_outside_positive_beta_are_refused(distribution, expected, fragment):
    rng = np.random.default_rng(0)
    with pytest.raises(expected, match="sample_superstatistics: beta_distribution must"):
        mixtures.sample_superstatistics(distribution, 100, rng)
    with pytest.raises(expected, match=f"marginal_pdf: beta_distribution must .*{fragment}"):
        mixtures.marginal_pdf([0.0, 1.0], distribution)


def test_a_law_whose_median_leaves_float64_is_refused():
    # Gamma shape 1e-300: the median underflows to 0 (and q_from_c refuses this c too)
    with pytest.raises(ValueError, match=r"median must be a positive float64 .*, got 0\.0"):
        mixtures.marginal_pdf([0.0, 1.0], mixtures.chi_squared_beta(1e-300, 1.0))


@pytest.mark.parametrize("b", [1e-300, 1e300])
def test_marginal_of_extreme_scales_is_the_closed_form(b):
    # Eq. 4.4 holds at every scale b; the quadrature overflowed (nan) at 1e-300 before
    u = np.array([0.0, 0.5, 3.0]) / np.sqrt(b)
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(1.5, b))
    expected = mixtures.chi_squared_marginal(1.5, b).pdf(u)
    np.testing.assert_allclose(estimate.density, expected, rtol=1e-9)


def test_marginal_of_a_bounded_law_is_its_closed_form():
    # beta ~ Uniform(0, 1): p(0) = E sqrt(beta/(2 pi)) = (2/3)/sqrt(2 pi); the edge at 1 is a
    # breakpoint, so the quadrature does not step over it
    estimate = mixtures.marginal_pdf([0.0], stats.uniform(0, 1))
    assert estimate.density[0] == pytest.approx(2 / 3 / np.sqrt(2 * np.pi), rel=1e-10)


@pytest.mark.parametrize("c", [1e4, 1e12])
def test_marginal_error_covers_an_inexact_law(c):
    # scipy's Gamma logpdf loses ~1e-16 c at shape c: the error estimate must cover it
    u = np.array([0.0, 0.5, 1.0, 3.0])
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(c, 1.0 / c))
    expected = mixtures.chi_squared_marginal(c, 1.0 / c).pdf(u)
    assert np.max(np.abs(estimate.density - expected)) <= estimate.error


@pytest.mark.parametrize("n", [0.5, 1.0, 1.001, 1.01, 1.05, 2.0])
def test_the_error_covers_a_density_beyond_the_float64_range_of_beta(n):
    # p(0) = E[sqrt(beta / (2 pi))], beta ~ InvGamma(n/2, scale n/2): (n/2)^(1/2)
    # Gamma(n/2 - 1/2)/Gamma(n/2)/sqrt(2 pi), infinite for n <= 1. The integral over ln beta
    # stops at beta ~ 1e308, where this integrand decays as beta^-((n - 1)/2): p(0) at
    # n = 1.001 came out 95.1 for 318.7, with an error of 1e-9 (issue 16 review)
    import mpmath as mp

    estimate = mixtures.marginal_pdf(
        np.array([0.0, 1.0]), mixtures.inverse_chi_squared_beta(n, 1.0)
    )
    if n <= 1:
        assert estimate.error == np.inf
        return
    half = mp.mpf(n) / 2
    exact = float(mp.sqrt(half) * mp.gamma(half - mp.mpf(1) / 2) / mp.gamma(half)
                  / mp.sqrt(2 * mp.pi))  # fmt: skip
    assert abs(estimate.density[0] - exact) <= estimate.error
    if n >= 2:
        assert estimate.error < 1e-9  # the bound stays tight where nothing is cut


_LOG_LARGEST = np.log(np.finfo(float).max)


def _log_abs_u_cdf(c, b, log_abs_u):
    """P(ln|u| <= l) of Eq. 4.4: |u| is |T_2c|/sqrt(b c), so P(|u| > x) = I_w(c, 1/2) with
    w = 1/(1 + b x^2/2); below w = e^-600 the leading term w^c/(c B(c, 1/2)) of the series."""
    from scipy import special

    log_w = -np.logaddexp(0.0, 2.0 * np.asarray(log_abs_u, dtype=float) + np.log(b / 2))
    with np.errstate(under="ignore"):
        tail = np.where(
            log_w > -600,
            special.betainc(c, 0.5, np.exp(np.maximum(log_w, -600))),
            np.exp(c * log_w - np.log(c) - special.betaln(c, 0.5)),
        )
    return 1.0 - tail


# Review: Gamma draws of shape c underflowed to beta = 0, and u = xi/sqrt(0) was inf: 71 of
# 1e5 at c = 0.01, 47284 at c = 0.001. |u| beyond float64's largest is inf, as it should be:
# P(|u| > 1.8e308) is 7e-7 at c = 0.01, 1.4% at 0.003, 24% at 0.001.
# A second review: with b > 1, scipy's standard Gamma draw X underflows before beta = b X
# does; flagging beta < tiny redrew X = 0 from X < tiny/b (b = 1e100: P(ln|u sqrt b| > 600)
# 47 % too high), and a subnormal X left up to 1e-6 of error in a normal beta.
@pytest.mark.parametrize(
    ("c", "b"), [(0.01, 1.0), (0.003, 1.0), (0.001, 1.0), (0.002, 1e30), (0.002, 1e100)]
)
def test_sampler_at_small_shape_draws_the_closed_form_marginal(c, b):
    u, _ = mixtures.sample_superstatistics(
        mixtures.chi_squared_beta(c, b), 40_000, np.random.default_rng(0)
    )
    inside = float(_log_abs_u_cdf(c, b, _LOG_LARGEST))
    beyond = int(np.sum(~np.isfinite(u)))
    expected, spread = u.size * (1 - inside), np.sqrt(u.size * inside * (1 - inside))
    assert abs(beyond - expected) <= 5 * spread + 1  # c = 0.01: none (the old sampler: ~30)
    finite = np.log(np.abs(u[np.isfinite(u)]))
    assert stats.kstest(finite, lambda x: _log_abs_u_cdf(c, b, x) / inside).pvalue > 1e-3


def test_sampler_keeps_the_draws_of_the_law_and_the_normal():
    # u = xi/sqrt(beta) from beta_distribution.rvs, then rng.standard_normal, bit for bit;
    # only the draws below the normal float64 range (here 0.08%) are drawn again, after them
    g = mixtures.chi_squared_beta(0.01, 1.0)
    u, beta = mixtures.sample_superstatistics(g, 100_000, np.random.default_rng(3))
    rng = np.random.default_rng(3)
    plain_beta = g.rvs(size=100_000, random_state=rng)
    xi = rng.standard_normal(100_000)
    normal = plain_beta >= np.finfo(float).tiny
    assert 0 < np.sum(~normal) < 200
    np.testing.assert_array_equal(beta[normal], plain_beta[normal])
    np.testing.assert_array_equal(u[normal], xi[normal] / np.sqrt(plain_beta[normal]))
    assert np.all(np.isfinite(u)) and np.all(beta[~normal] < np.finfo(float).tiny)


def test_sampler_refuses_another_law_that_draws_beta_below_float64():
    # beta ~ Beta(0.001, 1) = U^1000: half of the draws below 2.2e-308, which only the Gamma
    # law can draw again in logarithms; u was inf (or inexact) there
    with pytest.raises(ValueError, match="beta_distribution must draw beta in the normal"):
        mixtures.sample_superstatistics(stats.beta(0.001, 1.0), 1000, np.random.default_rng(0))


@pytest.mark.parametrize(
    "law", [mixtures.chi_squared_beta(1.5, 1e308), mixtures.inverse_chi_squared_beta(0.002, 1)]
)
def test_sampler_refuses_a_law_that_draws_beta_beyond_float64(law):
    # beta = inf gave u = 0 where |u| ~ 1e-154 is a float64 (a read-only probe: 32 % and 49 %
    # of the draws)
    with pytest.raises(ValueError, match=r"beta_distribution must draw beta below float64's "
                                         r"largest, got \d+ of 1000 draws beyond it"):  # fmt: skip
        mixtures.sample_superstatistics(law, 1000, np.random.default_rng(0))


def _eq_4_4(u, c, b):
    import mpmath as mp

    with mp.workdps(30):
        c, b = mp.mpf(c), mp.mpf(b)
        norm = mp.sqrt(b / (2 * mp.pi)) * mp.exp(mp.loggamma(c + 0.5) - mp.loggamma(c))
        return np.array([float(norm * (1 + b * mp.mpf(x) ** 2 / 2) ** -(c + 0.5)) for x in u])


# Review: for c < 1 and b from 1e17 on, beta/b underflowed in the law's logpdf (+inf at 0):
# the bound was inf and the densities inf or nan. The integral now runs over beta/b.
@pytest.mark.parametrize("c", [0.5, 0.9])
@pytest.mark.parametrize("b", [1e17, 1e50, 1e200, 1e300])
def test_marginal_of_a_huge_scale_at_small_shape_is_eq_4_4(c, b):
    u = np.array([0.0, 0.5, 1.0, 3.0]) / np.sqrt(b)
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(c, b))
    exact = _eq_4_4(u, c, b)
    assert np.max(np.abs(estimate.density - exact)) <= estimate.error < 1e-9 * exact.max()
    np.testing.assert_allclose(estimate.density, exact, rtol=1e-12)


# Review: at beta0 = 1e-13 the law's logpdf failed (beta/scale overflowed) over the last 30
# e-folds below 1e308, and the bound of the cut tail was 2.7e-17 for an error of 4.3e-9.
@pytest.mark.parametrize("beta0", [1e-13, 1e-100, 1e100])
def test_the_cut_tail_is_bounded_at_every_scale_of_the_inverse_chi_squared_class(beta0):
    import mpmath as mp

    n = 1.02
    estimate = mixtures.marginal_pdf(np.array([0.0]), mixtures.inverse_chi_squared_beta(n, beta0))
    with mp.workdps(30):
        half, scale = mp.mpf(n) / 2, mp.mpf(n) * mp.mpf(beta0) / 2  # p(0) = E sqrt(beta/2pi)
        exact = float(mp.sqrt(scale) * mp.gamma(half - 0.5) / mp.gamma(half) / mp.sqrt(2 * mp.pi))
    assert abs(estimate.density[0] - exact) <= estimate.error <= 0.01 * exact


# Review: log_width 1e-17 gave densities 0 (bound inf), 1e-100 inf (bound nan), 1e-300 0 with
# a bound of 0. ln(beta/median) = s N is integrated over N: the law below float64's resolution
# of beta is the Gaussian at its median, to O(s^2).
@pytest.mark.parametrize("log_width", [1e-8, 1e-17, 1e-100, 1e-300])
@pytest.mark.parametrize("median", [1.0, 1e-200])
def test_marginal_of_a_log_normal_narrower_than_float64_is_the_gaussian(log_width, median):
    u = np.array([0.0, 0.5, 1.0, 3.0]) / np.sqrt(median)
    estimate = mixtures.marginal_pdf(u, mixtures.log_normal_beta(median, log_width))
    exact = np.sqrt(median / (2 * np.pi)) * np.exp(-median * u**2 / 2)
    assert np.max(np.abs(estimate.density - exact)) <= estimate.error < 1e-9 * exact.max()
    np.testing.assert_allclose(estimate.density, exact, rtol=1e-14)


def _shifted_gamma_marginal(u, shape, loc, scale):
    """Eq. 4.2 for beta = loc + scale X, X ~ Gamma(shape), in mpmath over y = ln X."""
    import mpmath as mp

    with mp.workdps(30):
        a, loc, scale = mp.mpf(shape), mp.mpf(loc), mp.mpf(scale)
        exact = []
        for x in (mp.mpf(v) for v in u):

            def integrand(y, x=x):
                beta = loc + scale * mp.exp(y)
                weight = mp.exp(a * y - mp.exp(y) - mp.loggamma(a))
                return weight * mp.sqrt(beta / (2 * mp.pi)) * mp.exp(-beta * x * x / 2)

            exact.append(float(mp.quad(integrand, [-300, -50, -10, -3, 0, 2, 4, 7])))
    return np.array(exact)


# Review: a law whose pdf is singular at a positive lower end of its support gave inf/nan:
# beta - loc rounded to 0 there. The integral runs over ln((beta - loc)/scale).
@pytest.mark.parametrize("shape", [0.5, 0.9])
def test_marginal_of_a_law_singular_at_a_positive_edge(shape):
    u = np.array([0.0, 0.5, 1.0, 3.0])
    estimate = mixtures.marginal_pdf(u, stats.gamma(shape, loc=1.0, scale=2.0))
    exact = _shifted_gamma_marginal(u, shape, 1.0, 2.0)
    assert np.max(np.abs(estimate.density - exact)) <= estimate.error < 1e-9
    np.testing.assert_allclose(estimate.density, exact, rtol=1e-12)


def test_marginal_of_a_law_too_narrow_for_its_logpdf_is_bounded_or_refused():
    # scipy's gamma logpdf loses ~1e-16 c: at c = 1e14 (b = 1/c) the integral of g is off by
    # 0.6 and the bound says so; at 1e20 ln(density) went past 709 (a raw OverflowError); at
    # 1e40 the logpdf is -inf everywhere and the density came out 0 with a bound of 0; at
    # invgamma shape 5e17 the logpdf gives a density of ln beta of e^1687
    u = np.array([0.0, 1.0])
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(1e14, 1e-14))
    assert np.max(np.abs(estimate.density - _eq_4_4(u, 1e14, 1e-14))) <= estimate.error
    for c in (1e20, 1e40):
        with pytest.raises(ValueError, match="pdf must integrate to its cdf's 1 over the float"):
            mixtures.marginal_pdf(u, mixtures.chi_squared_beta(c, 1.0 / c))
    with pytest.raises(ValueError, match="logpdf must give a density of ln beta below"):
        mixtures.marginal_pdf(u, mixtures.inverse_chi_squared_beta(1e18, 1.0))


# Review: scipy's pareto logpdf is the log of its pdf, -inf from beta ~ 1e216: the integrand
# was cut there unbounded (p(0) 20.20 for 20.35 at a = 0.51, error 1e-4); and for c <~ 0.02
# the integral of g, beside densities 1e13 times its size, was left unconverged under the
# max-norm, so the bound was 0.56 of p(0) at c = 1e-3
@pytest.mark.parametrize("a", [0.502, 0.51, 0.55, 0.7])
def test_the_error_covers_a_law_whose_logpdf_fails_short_of_float64(a):
    # beta ~ Pareto(a) on [1, inf): p(0) = E[sqrt(beta / (2 pi))] = a / (a - 1/2) / sqrt(2 pi)
    estimate = mixtures.marginal_pdf(np.array([0.0]), stats.pareto(a))
    exact = a / (a - 0.5) / np.sqrt(2 * np.pi)
    assert (
        abs(estimate.density[0] - exact)
        <= estimate.error
        < 5 * abs(estimate.density[0] - exact) + 1e-9 * exact
    )


@pytest.mark.parametrize("c", [1e-3, 1e-2, 0.02])
def test_the_bound_is_tight_at_a_tiny_chi_squared_shape(c):
    u = np.array([0.0, 1.0, 30.0])
    estimate = mixtures.marginal_pdf(u, mixtures.chi_squared_beta(c, 1.0))
    exact = _eq_4_4(u, c, 1.0)
    assert np.max(np.abs(estimate.density - exact)) <= estimate.error < 1e-8 * exact.max()


# Review: the bisection first made the bound inf for a bounded support and a narrow Gamma
# law (nothing lies beyond their last nonzero point, and nothing is cut)
def _uniform(u):
    return [float(_mp_marginal(lambda b: 0.5, 1, 3, x)) for x in u]


def _beta(u):
    return [float(_mp_marginal(lambda b: 12 * (b - 1) * (2 - b) ** 2, 1, 2, x)) for x in u]


@pytest.mark.parametrize(
    ("law", "exact"),
    [
        (stats.uniform(1, 2), _uniform),
        (stats.beta(2, 3, loc=1), _beta),
        (mixtures.chi_squared_beta(1e4, 1.0), mixtures.chi_squared_marginal(1e4, 1.0).pdf),
    ],
)
def test_a_law_with_nothing_beyond_its_support_keeps_a_tight_bound(law, exact):
    u = np.array([0.0, 0.01, 1.0])
    estimate = mixtures.marginal_pdf(u, law)
    expected = np.asarray(exact(u))
    assert np.max(np.abs(estimate.density - expected)) <= estimate.error < 1e-9 * expected.max()


def _mp_marginal(weight, low, high, u):
    import mpmath as mp

    with mp.workdps(30):
        return mp.quad(lambda b: weight(b) * mp.sqrt(b / (2 * mp.pi)) * mp.exp(-b * u * u / 2),
                       [low, high])  # fmt: skip


def test_a_gaussian_factor_beyond_float64_is_zero_without_a_warning():
    # Z u^2/2 overflowed to inf with numpy's RuntimeWarning (exp(-inf) = 0 is the answer)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        estimate = mixtures.marginal_pdf(np.array([1.0]), mixtures.log_normal_beta(1e308, 1e3))
    assert np.all(np.isfinite(estimate.density))
