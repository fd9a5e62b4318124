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
from ._special import _LARGEST, _SMALLEST_NORMAL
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
_LOG_SQRT_2PI = math.log(_SQRT_2PI)
_TAIL_PROBABILITIES = np.array([1e-15, 1e-10, 1e-6, 1e-3, 0.05, 0.25, 0.5])


@dataclass(frozen=True)
class MarginalEstimate:
    """Quadrature of Eq. 4.2: the density at each u and the integrator's error bound."""

    density: np.ndarray
    error: float


@dataclass(frozen=True)
class _Standardised:
    """A law of beta as ``beta = low + scale Z``, where Z >= 0 is the law's standard variable
    (loc 0, scale 1, shifted to start at 0), and ``ln Z = centre + width t`` is the variable
    of integration: t has the log-density ``log_density(t, ln Z, Z)``."""

    low: float
    scale: float
    median: float  # of Z
    centre: float
    width: float
    log_density: object
    points: np.ndarray  # breakpoints in t
    name: str
    outside: float  # the law's mass where Z is not a normal float64, from its cdf
    # the law's mass beyond t, (t, upper) -> sf of Z at t (upper) or its cdf (lower)
    mass_beyond: object = None


def _standardised(beta_distribution, where: str) -> _Standardised:
    """The variable marginal_pdf integrates over, free of the law's loc and scale.

    Integrating over ln Z rather than ln beta keeps a scale of 1e200 (or 1e-13) out of the
    law's logpdf, whose (beta - loc)/scale would under- or overflow, and turns a pdf singular
    at the support's lower end (Gamma shape < 1, or any such law shifted by loc) into the
    finite density Z g(Z) of ln Z. The log-normal law has the exact density of ln Z = s N,
    a normal one, whatever its width s (a width of 1e-300 leaves Z = 1 in float64).
    """
    law = beta_distribution.dist
    name = law.name
    shapes, loc, scale = law._parse_args(*beta_distribution.args, **beta_distribution.kwds)
    scale = float(scale)
    start = float(beta_distribution.a)  # the standard law's support starts here
    low = float(loc) + scale * start
    if isinstance(law, type(stats.lognorm)):  # Z = exp(s N), N standard normal
        width = float(shapes[0])
        points = stats.norm.ppf(_TAIL_PROBABILITIES)
        points = np.unique(np.concatenate([points, -points]))
        with np.errstate(divide="ignore", over="ignore"):  # a width of 1e-310: +-inf
            outside = stats.norm.cdf(_LOG_SMALLEST / width) + stats.norm.sf(_LOG_LARGEST / width)
        return _Standardised(
            low, scale, 1.0, 0.0, width, _normal_log_density, points, name, float(outside),
            lambda t, upper: float(stats.norm.sf(t) if upper else stats.norm.cdf(t)),
        )  # fmt: skip
    standard = law(*shapes)
    median = float(standard.median()) - start
    if not 0.0 < median < math.inf:
        raise InputError(
            f"{where}: beta_distribution's median must be a positive float64 (the integral is "
            f"centred there; in units of its scale, above its support's lower end), got "
            f"{median!r} for {name}"
        )
    # ln(Z/median) at quantiles of g far into both tails and at the support's ends: the
    # breakpoints by which quad_vec finds a narrow g (chi-squared c = 1e8) and its edges
    with np.errstate(over="ignore", invalid="ignore"):
        quantiles = np.concatenate(
            [
                standard.ppf(_TAIL_PROBABILITIES),
                standard.isf(_TAIL_PROBABILITIES),
                np.asarray(standard.support(), dtype=float),
            ]
        )
    quantiles = quantiles - start
    quantiles = quantiles[(quantiles > 0) & np.isfinite(quantiles)]
    with np.errstate(divide="ignore"):  # a quantile below 1e-16 median: -inf, dropped
        points = np.unique(np.log1p((quantiles - median) / median))

    def log_density(t, log_z, z):  # of ln Z: Z g(Z); numbers or arrays
        return standard.logpdf(start + z) + log_z

    def mass_beyond(t, upper):
        with np.errstate(over="ignore"):
            z = start + math.exp(min(math.log(median) + t, _LOG_LARGEST))
        return float(standard.sf(z) if upper else standard.cdf(z))

    with np.errstate(over="ignore", invalid="ignore"):
        outside = float(standard.cdf(start + _SMALLEST_NORMAL) + standard.sf(start + _LARGEST))
    return _Standardised(
        low,
        scale,
        median,
        math.log(median),
        1.0,
        log_density,
        points[np.isfinite(points)],
        name,
        outside,
        mass_beyond,
    )


def _normal_log_density(t, log_z, z):
    return -0.5 * t * t - _LOG_SQRT_2PI


_REWEIGHTED_PASSES = 3  # after the first: a weight off by more than 2x is redrawn, at most 3 times


def marginal_pdf(u, beta_distribution, rtol: float = 1e-10) -> MarginalEstimate:
    """p(u) = int g(beta) f_B(u | beta) d beta (Eq. 4.2) by adaptive quadrature.

    The law is written ``beta = low + scale Z`` with Z its standard variable (loc 0, scale 1,
    starting at 0), and the integral runs over ln Z on the whole real line (scipy's
    ``quad_vec``, all u at once), where the integrand is smooth and decays on both sides for
    the three classes, with breakpoints at quantiles of g. For a pure scale family (low = 0:
    the three classes) this is ``p(u) = sqrt(scale) p_Z(u sqrt(scale))``, so that any scale
    in float64 gives the same accuracy. Passes that weigh each u's integrand by its last
    estimate follow the first (until the estimates hold to 2x, at most 3), so that ``rtol``
    holds for each density relative to itself, not only for the largest (quad_vec's
    max-norm; a far tail 1e-33 of p(0) kept no digit in one pass); not below 1e-280 of the
    largest. A far u's integrand peaks where Z ~ 1/u^2, far from g's bulk: its peak, found on
    a grid, gets breakpoints round it. ``error`` is quad_vec's estimate of the
    absolute error (for each u the smaller of two valid bounds, its max over u), plus a bound
    on what lies beyond the float64 range of Z, plus
    ``|int g - 1|`` times the largest density: the density is only as exact as g's own logpdf
    (scipy's gamma at shape c loses ~1e-16 c of it: 3e-3 at c = 1e12), and that shows in the
    integral of g. It is ``inf`` where no bound holds (an integrand that does not decay at the
    edge of float64). Refused rather than returned: a law whose pdf integrates to more than
    1/2 away from its own cdf over the float64 range of Z (a logpdf too inexact to integrate:
    scipy's gamma at shape 1e20), or whose density of ln Z exceeds float64, and a density
    that is not finite.
    """
    rtol = _checks.in_range("marginal_pdf", "rtol", rtol, 0.0, 1.0)
    _check_beta_distribution(beta_distribution, "marginal_pdf")
    u = _checks.real_array("marginal_pdf", "u", u)
    law = _standardised(beta_distribution, "marginal_pdf")
    flat_u = u.ravel()
    # f_B(u | beta) with beta = low + scale Z: exp(-low u^2/2) sqrt(beta/(2 pi)) exp(-Z v^2/2),
    # v = u sqrt(scale); sqrt(beta) = sqrt(M) sqrt(beta/M) with M = low + scale median, so
    # that the integrand stays in float64 for a median beta of 1e300 (or 1e-300)
    with np.errstate(over="ignore"):  # u^2 beyond float64: inf, and exp(-inf) = 0
        half_v2 = 0.5 * (flat_u * math.sqrt(law.scale)) ** 2
        half_low_u2 = 0.5 * law.low * flat_u**2 if law.low > 0 else np.zeros(flat_u.size)
        offset = law.low / law.scale  # low/scale: inf for a law far narrower than its loc
    if offset < math.inf:
        sqrt_m = math.sqrt(law.scale) * math.sqrt(offset + law.median)
    else:
        sqrt_m = math.sqrt(law.low)
    log_z_range = (_LOG_SMALLEST, _LOG_LARGEST)

    def integrand(t):
        log_z = law.centre + law.width * t
        # Z must be a normal float64; g's mass beyond shows in |int g - 1| and the edge terms
        if not log_z_range[0] <= log_z <= log_z_range[1]:
            return np.zeros(flat_u.size + 1)
        z = math.exp(log_z)
        # the density of t; nan or -inf far in a tail, where it is 0 in float64, and +inf
        # only where start + Z rounds onto a singular lower end of the support: 0 too
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            log_weight = law.log_density(t, log_z, z)
        if not _LOG_SMALLEST < log_weight < math.inf:
            return np.zeros(flat_u.size + 1)
        if log_weight > _LOG_LARGEST:
            raise InputError(
                f"marginal_pdf: beta_distribution's logpdf must give a density of ln beta "
                f"below float64's largest, got e^{log_weight:.4g} at beta = "
                f"{law.low + law.scale * z:.6g} for {law.name} (its logpdf is not accurate "
                "there: scipy's gamma and invgamma lose ~1e-16 a of it at shape a)"
            )
        if offset == 0.0:
            half_log_ratio = 0.5 * (log_z - law.centre)  # ln sqrt(Z/median)
        elif offset < math.inf:
            half_log_ratio = 0.5 * math.log((offset + z) / (offset + law.median))
        else:
            half_log_ratio = 0.0
        with np.errstate(over="ignore"):  # Z u^2/2 beyond float64: inf, and exp(-inf) = 0
            exponent = half_low_u2 + z * half_v2
        gaussian = math.exp(log_weight + half_log_ratio) / _SQRT_2PI * np.exp(-exponent)
        # the last component integrates g itself, to 1 where its logpdf is exact
        return np.append(gaussian, math.exp(log_weight))

    # the range of t over which Z is a normal float64, and one e-fold of Z in t
    if law.width > 0:
        edges = tuple((edge - law.centre) / law.width for edge in log_z_range)
        e_fold = 1.0 / law.width
    else:
        edges, e_fold = (-math.inf, math.inf), 1.0
    points = law.points[(law.points >= edges[0]) & (law.points <= edges[1])]
    # each u's own peak too: the quantiles of g point quad_vec at g's bulk only, and a far u
    # peaks where Z ~ 1/u^2, hundreds of e-folds away (u = 1e40 at c = 1.5 read 0 with a
    # bound of 2e-171 for a density of 6.4e-161)
    peaks = _integrand_peaks(law, half_v2, offset, edges, e_fold, points)
    points = np.unique(np.concatenate([points, peaks]))
    # a smooth integrand converges in ~20 intervals; a law with a noisy logpdf (a narrow g)
    # never meets rtol, and more intervals only cost time
    # g's component weighted to the densities' size: beside densities ~1e13 (chi-squared
    # c = 0.01) the max-norm left its integral unconverged (1.065 for 0.99916), and the
    # bound 1e11 times too loose
    probes = np.array([integrand(t) for t in (*points, 0.0)])
    largest, largest_g = float(np.max(probes[:, :-1], initial=0.0)), float(probes[:, -1].max())
    weight = largest / largest_g if largest > 0 and largest_g > 0 else 1.0
    weights = np.append(np.ones(flat_u.size), weight)

    def quadrature(weights):
        return integrate.quad_vec(
            lambda t: integrand(t) * weights, -np.inf, np.inf, epsrel=rtol, epsabs=0.0,
            norm="max", limit=200 + 2 * points.size, points=points,
        )  # fmt: skip

    first, error = quadrature(weights)
    raw, mass = first[:-1], first[-1] / weight
    bound = np.full(flat_u.size, error)  # the first pass's, in the densities' own units
    # quad_vec's max-norm controls a call's largest density only: one 1e-33 of the largest
    # kept none of its digits (log-normal class, u = 1e3: 0.53 relative, 7e-16 in a call
    # alone), and a lone far u could be missed too (the g component beside it). So the
    # passes that follow weigh each u by its last estimate, until those match the densities
    # to 2x, and each density converges to itself; below 1e-280 of the largest (where
    # 1/estimate could overflow) a density is weighted like the largest: an absolute bound.
    for _ in range(_REWEIGHTED_PASSES):
        largest = float(np.max(raw, initial=0.0))
        resolved = np.isfinite(raw) & (raw >= max(1e-280 * largest, 1e-300))
        if not (resolved.any() and mass > 0):
            break
        weights = np.append(1.0 / np.where(resolved, raw, largest), 1.0 / mass)
        result, error = quadrature(weights)
        new = result[:-1] / weights[:-1]
        # each u's error: this pass's over its weight, or the last bound plus the change,
        # whichever is smaller (both hold; the first is loose where the weight was far off)
        bound = np.minimum(error / weights[:-1], bound + np.abs(new - raw))
        settled = bool(np.all(np.abs(new[resolved] / raw[resolved] - 1.0) < 0.5))
        raw, mass = new, result[-1] * mass
        if settled:
            break
    density, error = raw * sqrt_m, float(np.max(bound, initial=0.0))
    # the integral of g against its own cdf: a logpdf too inexact to integrate (scipy's gamma
    # at shape 1e20 is off by e^25; at 1e40 it is 0 everywhere, and so were density and bound)
    if not abs(mass - (1.0 - law.outside)) <= 0.5:
        raise InputError(
            f"marginal_pdf: beta_distribution's pdf must integrate to its cdf's "
            f"{1.0 - law.outside:.6g} over the float64 range, got {mass:.6g} for {law.name}: "
            "its logpdf is not accurate enough to integrate (scipy's gamma and invgamma lose "
            "~1e-16 a of it at shape a)"
        )
    # beyond the float64 range of Z the integrand is cut, not integrated; where it still
    # weighs there (sqrt(beta) g(beta) beta ~ beta^-a with a small: the inverse chi-squared
    # class near n = 1, whose p(0) is infinite for n <= 1) that tail is part of the error
    cut = sum(
        _edge_tail(integrand, edge, inward, e_fold, law)[:-1]
        for edge, inward in ((edges[1], -1.0), (edges[0], 1.0))
        if math.isfinite(edge)
    )
    error = (error + float(np.max(cut, initial=0.0))) * sqrt_m
    # g's own inexactness: its integral against its cdf over the float64 range of Z (what
    # lies beyond is in the cut tails above)
    error += abs(mass - (1.0 - law.outside)) * float(np.max(density, initial=0.0))
    if not (np.all(np.isfinite(density)) and error >= 0.0):
        raise InputError(
            f"marginal_pdf: the quadrature of Eq. 4.2 must be finite, got densities "
            f"{density[:3]!r} and error {error!r} for {law.name} (a law whose integrand "
            "leaves float64)"
        )
    return MarginalEstimate(density.reshape(u.shape), float(error))


_PEAK_GRID = 0.5  # e-folds of Z between the points at which each u's peak is sought
_PEAK_POINTS = 40  # at most this many peaks give breakpoints (evenly among them)


def _integrand_peaks(law, half_v2: np.ndarray, offset: float, edges, e_fold: float, near):
    """Breakpoints round the t (of ln Z) at which each u's integrand peaks, found on a grid
    of half an e-fold of Z over the float64 range: for the peaks farther than 3 e-folds from
    every point of ``near`` (g's own breakpoints, among which quad_vec finds the rest), at
    most :data:`_PEAK_POINTS` of them (evenly spaced among the sorted peaks: a run of nearby
    peaks is found from one of them)."""
    if not all(math.isfinite(e) for e in edges):
        return np.empty(0)
    grid = np.arange(edges[0], edges[1], _PEAK_GRID * e_fold)
    log_z = law.centre + law.width * grid
    z = np.exp(log_z)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        log_weight = np.asarray(law.log_density(grid, log_z, z), dtype=float)
        if offset == 0.0:
            log_weight = log_weight + 0.5 * (log_z - law.centre)
        elif offset < math.inf:
            log_weight = log_weight + 0.5 * np.log((offset + z) / (offset + law.median))
    log_weight = np.where(np.isfinite(log_weight), log_weight, -np.inf)
    peaks = []
    for chunk in np.array_split(np.unique(half_v2), max(1, half_v2.size // 256)):
        with np.errstate(over="ignore", invalid="ignore"):  # Z u^2/2 beyond float64: inf
            logs = log_weight[None, :] - z[None, :] * chunk[:, None]
        peaks.append(grid[np.argmax(np.where(np.isnan(logs), -np.inf, logs), axis=1)])
    peaks = np.unique(np.concatenate(peaks))
    if near.size:
        index = np.clip(np.searchsorted(near, peaks), 1, near.size) - 1
        gap = np.minimum(np.abs(peaks - near[index]),
                         np.abs(peaks - near[np.minimum(index + 1, near.size - 1)]))  # fmt: skip
        peaks = peaks[gap > 3.0 * e_fold]
    if peaks.size > _PEAK_POINTS:
        peaks = peaks[np.linspace(0, peaks.size - 1, _PEAK_POINTS).round().astype(int)]
    # and points around each, out to 27 e-folds: a peak at the end of an interval hundreds
    # of e-folds long was integrated 35 % short, with a bound of 1e-11 of it
    around = peaks[:, None] + e_fold * np.array([-27.0, -9.0, -3.0, -1.0, 0.0, 1.0, 3.0, 9.0, 27.0])
    around = around.ravel()
    return around[(around > edges[0]) & (around < edges[1])]


def _edge_tail(integrand, edge: float, inward: float, e_fold: float, law) -> np.ndarray:
    """A bound on the integral of ``integrand`` beyond ``edge``, from its decay over one
    e-fold of Z (``e_fold`` in the variable of integration) at the outermost point inside
    where the law's pdf is a normal float64: v/a for v ~ exp(-a |x|), counting what lies
    between that point and the edge twice; inf where it does not decay.

    Short of the edge a law's logpdf may be inexact or -inf (0 here) where its density is
    not: a few e-folds for most, but scipy's pareto is the log of its pdf, denormal from
    beta ~ 1e205 and 0 from ~1e216. So where the outermost 30 e-folds hold nothing usable and
    the law (``law.mass_beyond``) still has mass beyond them, the point is found by bisection
    towards the centre (t = 0), past every point whose pdf is below float64's smallest
    normal number; with no mass beyond (a bounded support, a narrow Gamma law) the bound is
    0."""
    upper = inward < 0

    def measured(x):  # the integrand at x, and whether it is there to measure the decay
        values = integrand(x)
        log_z = law.centre + law.width * x
        log_pdf = math.log(values[-1]) - log_z if values[-1] > 0 else -math.inf
        return values, bool(np.any(values[:-1] > 0) and log_pdf > _LOG_SMALLEST)

    usable, x = False, edge
    for step in range(1, 30):
        if inward * (edge + step * e_fold * inward) > 0:  # past the centre
            break
        x = edge + step * e_fold * inward
        outer, usable = measured(x)
        if usable:
            break
    if not usable:
        if not law.mass_beyond(x, upper) > 0:
            return np.zeros(integrand(0.0).size)
        unusable, x = x, 0.0  # the centre, the median of g
        outer, usable = measured(x)
        if not usable:
            return np.zeros(outer.size)
        while abs(x - unusable) > min(e_fold, 1.0):  # t is in units of the law's width
            middle = 0.5 * (x + unusable)
            values, fine = measured(middle)
            if fine:
                x, outer = middle, values
            else:
                unusable = middle
    # one e-fold inward, or half the way to the centre where that is nearer (a log-normal
    # law narrower than 1e-100 has an e-fold of 1e100 in t, far beyond its whole density)
    step = min(e_fold, max(0.5 * abs(x), np.finfo(float).tiny))
    inner = integrand(x + step * inward)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.log(inner / outer) / step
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
    support = [np.asarray(v) for v in beta_distribution.support()]
    if any(v.size != 1 for v in support):  # stats.gamma([1.0, 2.0]): several laws at once
        raise InputError(
            f"{where}: beta_distribution must be one law, with scalar parameters, got "
            f"{beta_distribution.dist.name} with args {beta_distribution.args} and kwds "
            f"{beta_distribution.kwds}"
        )
    low, high = (float(v.item()) for v in support)
    if not (low >= 0.0 and high > low):
        raise InputError(
            f"{where}: beta_distribution must have its support in beta >= 0 (beta is an "
            f"inverse variance, Eq. 4.1), got {beta_distribution.dist.name} with support "
            f"({low:g}, {high:g})"
        )


def sample_superstatistics(
    beta_distribution, size: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Draw beta from g, then u | beta from Eq. 4.1; returns (u, beta).

    u = xi/sqrt(beta), xi standard normal. A Gamma law (the chi-squared class) of small shape
    c draws beta below the normal float64 range (below 2.2e-308: 8e-4 of the draws at
    c = 0.01, b = 1, and half of them at c = 0.001), where beta rounds to 0 or a subnormal and
    xi/sqrt(beta) would be inf or inexact. Those draws are drawn again, in logarithms, from g
    conditioned on beta < 2.2e-308 (after all the others, which stay the draws of
    ``beta_distribution.rvs`` and ``rng.standard_normal``, unchanged), and get
    ``u = xi exp(-ln(beta)/2)``: exact, and +-inf only where ``|u|`` itself exceeds float64's
    largest (c below ~0.01: 24% of the draws at c = 0.001, b = 1). Their beta is returned as
    its float64 rounding, 0 or a subnormal. Any other law that draws beta below the normal
    float64 range is refused, and so is any law that draws a beta beyond float64's largest
    (a Gamma law of scale 1e308: 32 % of the draws; ``inverse_chi_squared_beta(0.002, 1)``,
    whose Gamma draws underflow: 49 %), where u would read 0.
    """
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(
            f"sample_superstatistics: rng must be a numpy.random.Generator, got {rng!r:.40}"
        )
    _check_beta_distribution(beta_distribution, "sample_superstatistics")
    size = _checks.integer("sample_superstatistics", "size", size, 1)
    with np.errstate(over="ignore", divide="ignore"):  # beyond float64: refused below
        beta = beta_distribution.rvs(size=size, random_state=rng)
    if not np.all(beta < math.inf):
        # u = xi/sqrt(beta) would read 0 where |u| (~1e-154 and below) is a float64
        raise InputError(
            f"sample_superstatistics: beta_distribution must draw beta below float64's "
            f"largest, got {int(np.sum(~(beta < math.inf)))} of {size} draws beyond it from "
            f"{beta_distribution.dist.name}: take a smaller scale of beta (u scales as "
            "1/sqrt(scale))"
        )
    xi = rng.standard_normal(size)
    law = beta_distribution.dist
    shapes, loc, scale = law._parse_args(*beta_distribution.args, **beta_distribution.kwds)
    scale = float(scale)
    redrawn = isinstance(law, type(stats.gamma)) and loc == 0 and scale >= _SMALLEST_NORMAL
    # scipy draws the standard Gamma X, then beta = scale X: X itself must be a normal float64
    # (a subnormal X carries up to 1e-6 relative error into a normal beta when scale > 1, and
    # X = 0 is not "below tiny/scale" when that is below the subnormals)
    floor = _SMALLEST_NORMAL * max(scale, 1.0) if redrawn else _SMALLEST_NORMAL
    below = ~(beta >= floor)  # 0, a subnormal, or from a subnormal X
    if not below.any():
        return xi / np.sqrt(beta), beta
    count = int(below.sum())
    if not redrawn:
        raise InputError(
            f"sample_superstatistics: beta_distribution must draw beta in the normal float64 "
            f"range (>= 2.2e-308; only a Gamma law of loc 0 and a normal scale is redrawn in "
            f"logarithms there), got {count} of {size} draws below it from {law.name}"
        )
    shape = float(shapes[0])
    # X = beta/scale ~ Gamma(shape) conditioned on X < max(tiny, tiny/scale) <= 1
    log_limit = _LOG_SMALLEST + max(0.0, -math.log(scale))
    log_x = _gamma_log_below(shape, log_limit, count, rng)
    log_beta = log_x + math.log(scale)
    u = xi / np.sqrt(beta, where=~below, out=np.ones(size))
    with np.errstate(divide="ignore", over="ignore"):  # xi = 0: ln 0; |u| beyond float64: inf
        u[below] = np.copysign(np.exp(np.log(np.abs(xi[below])) - 0.5 * log_beta), xi[below])
    beta = beta.copy()
    beta[below] = np.exp(log_beta)
    return u, beta


def _gamma_log_below(shape: float, log_limit: float, count: int, rng) -> np.ndarray:
    """``count`` draws of ln X, X ~ Gamma(shape) conditioned on X < e^log_limit <= 1.

    By rejection: X = limit V^(1/shape), V uniform on (0, 1], has the density x^(shape - 1)
    on (0, limit); accepting it with probability e^-X (>= 1/e) leaves x^(shape - 1) e^-x.
    """
    out = np.empty(count)
    filled = 0
    while filled < count:
        need = count - filled
        log_x = log_limit + np.log1p(-rng.random(need)) / shape
        taken = log_x[np.exp(log_x) <= rng.standard_exponential(need)]
        out[filled : filled + taken.size] = taken
        filled += taken.size
    return out
