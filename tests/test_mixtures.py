"""Superstatistics: quadrature of Eq. 4.2 against the closed form Eq. 4.4, the sampler,
and the limits of the three universality classes."""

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
