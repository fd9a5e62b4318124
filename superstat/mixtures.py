"""Superstatistics: Gaussians whose inverse temperature beta fluctuates (Eqs. 4.1-4.4).

The marginal ``p(u) = int g(beta) f_B(u | beta) d beta`` (Eq. 4.2) with the conditional
Gaussian ``f_B(u | beta) = sqrt(beta/(2 pi)) exp(-beta u^2/2)`` (Eq. 4.1) and one of the three
universality classes of Beck & Cohen (Physica A 322, 267, 2003) for g:

* chi-squared (Eq. 4.3): beta ~ Gamma(shape c, scale b), the sum of 2c squared Gaussians; its
  marginal is exactly ``qgaussian(1 + 1/(c + 1/2), scale=1/sqrt(b (c + 1/2)))`` (Eq. 4.4);
* inverse chi-squared: 1/beta ~ Gamma(n/2, mean 1/beta0), with n degrees of freedom;
* log-normal: ln beta ~ Normal(ln beta_median, s^2).

Each class is a frozen scipy distribution of beta; the marginal of any of them comes from
adaptive quadrature with an error estimate, and the sampler draws beta, then u given beta.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate, stats

from . import _checks
from ._checks import InputError, InputTypeError
from .maps import q_from_c, qgaussian_scale_from_chi_squared
from .qgaussian import qgaussian


def chi_squared_beta(c: float, b: float):
    """g(beta) of Eq. 4.3: a Gamma law of shape c and scale b (mean c b, variance c b^2)."""
    c = _checks.positive("chi_squared_beta", "c", c)
    b = _checks.positive("chi_squared_beta", "b", b)
    return stats.gamma(c, scale=b)


def inverse_chi_squared_beta(n: float, beta_mean_inverse: float):
    """Inverse chi-squared class: 1/beta ~ Gamma(n/2, scale 2/(n beta0)), <1/beta> = 1/beta0.

    ``beta_mean_inverse`` is beta0 = 1/<1/beta>. The spread of beta vanishes as n -> inf.
    """
    n = _checks.positive("inverse_chi_squared_beta", "n", n)
    beta_mean_inverse = _checks.positive(
        "inverse_chi_squared_beta", "beta_mean_inverse", beta_mean_inverse
    )
    return stats.invgamma(0.5 * n, scale=0.5 * n * beta_mean_inverse)


def log_normal_beta(beta_median: float, log_width: float):
    """Log-normal class: ln beta ~ Normal(ln beta_median, log_width^2)."""
    beta_median = _checks.positive("log_normal_beta", "beta_median", beta_median)
    log_width = _checks.positive("log_normal_beta", "log_width", log_width)
    return stats.lognorm(log_width, scale=beta_median)


def conditional_gaussian(beta: float):
    """f_B(u | beta) of Eq. 4.1: a Gaussian of variance 1/beta (the mass absorbed in beta)."""
    beta = _checks.positive("conditional_gaussian", "beta", beta)
    return stats.norm(scale=1.0 / math.sqrt(beta))


def chi_squared_marginal(c: float, b: float):
    """The closed form of Eq. 4.4 as a frozen qgaussian: q = 1 + 1/(c + 1/2)."""
    return qgaussian(q_from_c(c), scale=qgaussian_scale_from_chi_squared(c, b))


_LOG_SMALLEST = math.log(np.finfo(float).tiny)
_LOG_LARGEST = math.log(np.finfo(float).max)
_SQRT_2PI = math.sqrt(2.0 * math.pi)
_TAIL_PROBABILITIES = np.array([1e-15, 1e-10, 1e-6, 1e-3, 0.05, 0.25, 0.5])


@dataclass(frozen=True)
class MarginalEstimate:
    """Quadrature of Eq. 4.2: the density at each u and the integrator's error bound."""

    density: np.ndarray
    error: float


def marginal_pdf(u, beta_distribution, rtol: float = 1e-10) -> MarginalEstimate:
    """p(u) = int g(beta) f_B(u | beta) d beta (Eq. 4.2) by adaptive quadrature.

    The integral runs over ln beta on the whole real line (scipy's ``quad_vec``, all u at
    once), where the integrand is smooth and decays on both sides for the three classes, with
    breakpoints at quantiles of g. ``error`` is quad_vec's estimate of the absolute error
    (max-norm over u) plus ``|int g - 1|`` times the largest density: the density is only as
    exact as g's own logpdf (scipy's gamma at shape c loses ~1e-16 c of it: 3e-3 at c = 1e12),
    and that shows in the integral of g.
    """
    rtol = _checks.in_range("marginal_pdf", "rtol", rtol, 0.0, 1.0)
    _check_beta_distribution(beta_distribution, "marginal_pdf")
    u = _checks.real_array("marginal_pdf", "u", u)
    half_u2 = 0.5 * u.ravel() ** 2
    median = float(beta_distribution.median())
    if not 0.0 < median < math.inf:
        raise InputError(
            f"marginal_pdf: beta_distribution's median must be a positive float64 (the "
            f"integral is centred there), got {median!r} for {beta_distribution.dist.name}"
        )
    centre = math.log(median)
    # ln(beta/median) at quantiles of g far into both tails and at the support's ends: the
    # breakpoints by which quad_vec finds a narrow g (chi-squared c = 1e8) and its edges
    quantiles = np.concatenate(
        [
            beta_distribution.ppf(_TAIL_PROBABILITIES),
            beta_distribution.isf(_TAIL_PROBABILITIES),
            beta_distribution.support(),
        ]
    )
    quantiles = quantiles[(quantiles > 0) & np.isfinite(quantiles)]
    with np.errstate(divide="ignore"):  # a quantile below 1e-16 median: -inf, dropped
        points = np.unique(np.log1p((quantiles - median) / median))

    def integrand(log_ratio):
        log_beta = centre + log_ratio
        # beta must be a normal float64; g's mass beyond shows in |int g - 1| (``error``)
        if not _LOG_SMALLEST <= log_beta <= _LOG_LARGEST:
            return np.zeros(half_u2.size + 1)
        beta = math.exp(log_beta)
        # g(beta) beta, the density of ln beta; nan where scipy's (beta - loc)/scale
        # overflowed, far in the tail, where it is 0 in float64
        with np.errstate(over="ignore", invalid="ignore"):
            log_weight = float(beta_distribution.logpdf(beta)) + log_beta
        if not log_weight > _LOG_SMALLEST:
            return np.zeros(half_u2.size + 1)
        # sqrt(beta/(2 pi)) = sqrt(median) sqrt(ratio/(2 pi)): sqrt(median) is applied after,
        # so the integrand stays in float64 for a median of 1e300 (or 1e-300); the last
        # component integrates g itself, to 1 where its logpdf is exact
        gaussian = math.exp(log_weight + 0.5 * log_ratio) / _SQRT_2PI * np.exp(-beta * half_u2)
        return np.append(gaussian, math.exp(log_weight))

    density, error = integrate.quad_vec(
        integrand,
        -np.inf,
        np.inf,
        epsrel=rtol,
        epsabs=0.0,
        norm="max",
        # a smooth integrand converges in ~20 intervals; a law with a noisy logpdf (a narrow
        # g) never meets rtol, and more intervals only cost time
        limit=200,
        points=points[(points >= _LOG_SMALLEST - centre) & (points <= _LOG_LARGEST - centre)],
    )
    density, mass = density[:-1] * math.sqrt(median), density[-1]
    # beyond the float64 range of beta the integrand is cut, not integrated; where it still
    # weighs there (sqrt(beta) g(beta) beta ~ beta^-a with a small: the inverse chi-squared
    # class near n = 1, whose p(0) is infinite for n <= 1) that tail is part of the error
    cut = sum(_edge_tail(integrand, edge - centre, inward)[:-1]
              for edge, inward in ((_LOG_LARGEST, -1.0), (_LOG_SMALLEST, 1.0)))  # fmt: skip
    error = (error + float(np.max(cut, initial=0.0))) * math.sqrt(median)
    error += abs(mass - 1.0) * float(np.max(density, initial=0.0))
    return MarginalEstimate(density.reshape(u.shape), float(error))


def _edge_tail(integrand, edge: float, inward: float) -> np.ndarray:
    """A bound on the integral of ``integrand`` beyond ``edge`` (a log ratio), from its decay
    over the outermost e-fold inside where it is not 0 (a law's logpdf may fail a few e-folds
    short of the float64 edge): v/a for v ~ exp(-a |x|), counting what lies between that
    point and the edge twice; inf where it does not decay."""
    for step in range(1, 30):
        outer = integrand(edge + step * inward)
        if np.any(outer[:-1] > 0):
            break
    else:
        return np.zeros(outer.size)
    inner = integrand(edge + (step + 1) * inward)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.log(inner / outer)
        return np.where(outer > 0, np.where(rate > 0, outer / rate, np.inf), 0.0)


def _check_beta_distribution(beta_distribution, where: str) -> None:
    """A frozen continuous scipy law of beta (e.g. one of the three classes above) whose
    support lies in beta >= 0: beta is an inverse variance (Eq. 4.1)."""
    wanted = "a frozen continuous scipy distribution of beta (e.g. chi_squared_beta(c, b))"
    if not isinstance(beta_distribution, stats.distributions.rv_frozen):
        raise InputTypeError(
            f"{where}: beta_distribution must be {wanted}, got {type(beta_distribution).__name__}"
        )
    if not isinstance(beta_distribution.dist, stats.rv_continuous):
        raise InputTypeError(
            f"{where}: beta_distribution must be {wanted}, got the discrete "
            f"{beta_distribution.dist.name}"
        )
    low, high = (float(v) for v in beta_distribution.support())
    if not (low >= 0.0 and high > low):
        raise InputError(
            f"{where}: beta_distribution must have its support in beta >= 0 (beta is an "
            f"inverse variance, Eq. 4.1), got {beta_distribution.dist.name} with support "
            f"({low:g}, {high:g})"
        )


def sample_superstatistics(
    beta_distribution, size: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Draw beta from g, then u | beta from Eq. 4.1; returns (u, beta)."""
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(
            f"sample_superstatistics: rng must be a numpy.random.Generator, got {rng!r:.40}"
        )
    _check_beta_distribution(beta_distribution, "sample_superstatistics")
    size = _checks.integer("sample_superstatistics", "size", size, 1)
    beta = beta_distribution.rvs(size=size, random_state=rng)
    return rng.standard_normal(size) / np.sqrt(beta), beta
