"""Fits of displacement samples: q-Gaussian MLE with profile-likelihood intervals, the
parameter-free test against Eq. 3.1, model comparison with a Gaussian, log-binned PDFs.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

from .qgaussian import qgaussian

# The MLE searches q in [Q_MIN, Q_MAX]; beyond 2.95 the likelihood is flat to rounding.
Q_MIN, Q_MAX = -10.0, 2.95


def _sample(values, where: str, minimum: int = 10) -> np.ndarray:
    sample = np.asarray(values, dtype=float).ravel()
    if sample.size < minimum:
        raise ValueError(f"{where}: need at least {minimum} values, got {sample.size}")
    if not np.all(np.isfinite(sample)):
        bad = int(np.sum(~np.isfinite(sample)))
        raise ValueError(f"{where}: the sample holds {bad} non-finite values")
    return sample


@dataclass(frozen=True)
class QGaussianFit:
    """Maximum-likelihood q-Gaussian and its profile-likelihood confidence intervals."""

    q: float
    scale: float
    loc: float
    q_interval: tuple[float, float]
    scale_interval: tuple[float, float]
    confidence: float
    log_likelihood: float
    aic: float
    n: int

    @property
    def distribution(self):
        return qgaussian(self.q, loc=self.loc, scale=self.scale)


# Half-width of the search for a single nuisance parameter (log scale or q).
_BRACKET = 3.0
# Stands in for ln L = -inf (outside a q < 1 support, or q out of range): Nelder-Mead needs
# finite differences between its vertices.
_WALL = -1e300


def _log_likelihood(sample, q, log_scale, loc):
    if not (Q_MIN <= q <= Q_MAX and abs(log_scale) < 700):
        return _WALL
    total = float(np.sum(qgaussian.logpdf(sample, q, loc, math.exp(log_scale))))
    return total if math.isfinite(total) else _WALL


def _maximise(objective, start):
    """Maximise over one (bounded Brent) or more (Nelder-Mead) parameters."""
    if len(start) == 1:
        result = optimize.minimize_scalar(
            lambda x: -objective([x]),
            bounds=(start[0] - _BRACKET, start[0] + _BRACKET),
            method="bounded",
            options={"xatol": 1e-9},
        )
        return np.array([result.x]), -result.fun
    result = optimize.minimize(
        lambda theta: -objective(theta),
        start,
        method="Nelder-Mead",
        options={"xatol": 1e-9, "fatol": 1e-10, "maxiter": 20_000, "maxfev": 40_000},
    )
    return result.x, -result.fun


def fit_qgaussian(values, *, loc: float | None = 0.0, confidence: float = 0.95) -> QGaussianFit:
    """Maximum-likelihood q, scale (and loc, when ``loc=None``) of a q-Gaussian.

    Intervals are profile-likelihood intervals: the parameter values where twice the drop of
    the profiled log-likelihood reaches the chi-squared(1) quantile of ``confidence``
    (Wilks). They are asymptotic; tests check their coverage at n = 2000.
    """
    sample = _sample(values, "fit_qgaussian")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"fit_qgaussian: confidence must lie in (0, 1), got {confidence}")
    free_loc = loc is None
    centre = float(np.median(sample)) if free_loc else float(loc)
    spread = float(stats.iqr(sample)) / 1.349 or float(np.std(sample)) or 1.0

    def full(theta):
        return _log_likelihood(sample, theta[0], theta[1], theta[2] if free_loc else centre)

    starts = [[q0, math.log(spread * (0.6 if q0 > 1 else 1.0))] for q0 in (1.0, 1.5)]
    best = None
    for start in starts:
        theta, value = _maximise(full, start + ([centre] if free_loc else []))
        if best is None or value > best[1]:
            best = (theta, value)
    theta, log_l = best
    q_hat, log_scale_hat = float(theta[0]), float(theta[1])
    loc_hat = float(theta[2]) if free_loc else centre
    threshold = 0.5 * stats.chi2.ppf(confidence, 1)

    def profile_q(q_value):
        def nuisance(rest):
            return _log_likelihood(sample, q_value, rest[0], rest[1] if free_loc else centre)

        start = [log_scale_hat] + ([loc_hat] if free_loc else [])
        return _maximise(nuisance, start)[1]

    def profile_scale(log_scale):
        def nuisance(rest):
            return _log_likelihood(sample, rest[0], log_scale, rest[1] if free_loc else centre)

        start = [q_hat] + ([loc_hat] if free_loc else [])
        return _maximise(nuisance, start)[1]

    def crossing(profile, at, step, limit):
        """First point from ``at`` towards ``limit`` where the profile drops by threshold."""
        drop = lambda x: log_l - profile(x) - threshold  # noqa: E731
        inner, outer = at, at + step
        while drop(outer) < 0:
            inner, outer = outer, outer + step
            step *= 2
            if (limit - outer) * np.sign(step) <= 0:
                return limit if drop(limit) < 0 else optimize.brentq(drop, inner, limit)
        return optimize.brentq(drop, inner, outer, xtol=1e-6)

    width = 2.0 / math.sqrt(sample.size)
    q_interval = (
        crossing(profile_q, q_hat, -width, Q_MIN),
        crossing(profile_q, q_hat, width, Q_MAX),
    )
    log_scale_interval = (
        crossing(profile_scale, log_scale_hat, -width, log_scale_hat - 20),
        crossing(profile_scale, log_scale_hat, width, log_scale_hat + 20),
    )
    parameters = 3 if free_loc else 2
    return QGaussianFit(
        q=q_hat,
        scale=math.exp(log_scale_hat),
        loc=loc_hat,
        q_interval=q_interval,
        scale_interval=(math.exp(log_scale_interval[0]), math.exp(log_scale_interval[1])),
        confidence=confidence,
        log_likelihood=log_l,
        aic=2 * parameters - 2 * log_l,
        n=sample.size,
    )


@dataclass(frozen=True)
class ParameterFreeTest:
    """KS comparison of a sample, rescaled to zero mean and unit variance, with Eq. 3.1."""

    statistic: float
    pvalue: float
    mean: float
    std: float
    n: int


def compare_to_equation_3_1(values) -> ParameterFreeTest:
    """Rescale by the sample's own mean and standard deviation, then KS against Eq. 3.1.

    This is the paper's comparison: ``P(u) = (2/pi)/(1 + u^2)^2``, i.e.
    ``qgaussian(1.5, scale=0.5)``, with no free parameter. Because mean and std come from
    the same sample the KS p-value is conservative (the Lilliefors effect), not exact.
    """
    sample = _sample(values, "compare_to_equation_3_1")
    mean, std = float(np.mean(sample)), float(np.std(sample, ddof=1))
    if std == 0.0:
        raise ValueError("compare_to_equation_3_1: the sample has zero spread")
    rescaled = (sample - mean) / std
    result = stats.kstest(rescaled, lambda x: qgaussian.cdf(np.asarray(x, float), 1.5, 0.0, 0.5))
    return ParameterFreeTest(float(result.statistic), float(result.pvalue), mean, std, sample.size)


@dataclass(frozen=True)
class ModelComparison:
    """Log-likelihoods and AICs of the q-Gaussian fit and a Gaussian fit of one sample."""

    qgaussian_fit: QGaussianFit
    gaussian_log_likelihood: float
    gaussian_aic: float
    delta_aic: float  # Gaussian AIC - q-Gaussian AIC: > 0 favours the q-Gaussian
    likelihood_ratio_pvalue: float  # q = 1 nested in the q-Gaussian: chi-squared(1) test


def compare_with_gaussian(values, *, loc: float | None = 0.0) -> ModelComparison:
    """q-Gaussian against Gaussian by likelihood ratio and AIC (the Gaussian is q = 1)."""
    sample = _sample(values, "compare_with_gaussian")
    fit = fit_qgaussian(sample, loc=loc)
    centre = float(np.mean(sample)) if loc is None else float(loc)
    sigma = math.sqrt(float(np.mean((sample - centre) ** 2)))
    gaussian_log_l = float(np.sum(stats.norm.logpdf(sample, centre, sigma)))
    parameters = 2 if loc is None else 1
    gaussian_aic = 2 * parameters - 2 * gaussian_log_l
    statistic = max(0.0, 2.0 * (fit.log_likelihood - gaussian_log_l))
    return ModelComparison(
        fit,
        gaussian_log_l,
        gaussian_aic,
        gaussian_aic - fit.aic,
        float(stats.chi2.sf(statistic, 1)),
    )


@dataclass(frozen=True)
class BinnedPDF:
    """A density estimate on log-spaced bins of |u|, mirrored to both signs for plotting."""

    centres: np.ndarray
    density: np.ndarray
    error: np.ndarray  # one-sigma Poisson error of each bin
    counts: np.ndarray


def log_binned_pdf(values, *, bins: int = 30, smallest: float | None = None) -> BinnedPDF:
    """PDF of a symmetric sample on log-spaced bins in |u| (both tails pooled).

    Bins run from ``smallest`` (default: the 1st percentile of |u|, at least 1e-3 of the
    largest |u|) to max |u|, plus one bin [0, smallest). The density is
    ``count / (2 n width)``, the mean of the two mirrored sides, with Poisson errors.
    Empty bins are dropped.
    """
    sample = _sample(values, "log_binned_pdf")
    if bins < 2:
        raise ValueError(f"log_binned_pdf: bins must be >= 2, got {bins}")
    magnitude = np.abs(sample)
    largest = float(magnitude.max())
    if largest == 0.0:
        raise ValueError("log_binned_pdf: every value is zero")
    if smallest is None:
        smallest = max(float(np.percentile(magnitude, 1)), 1e-3 * largest)
    edges = np.concatenate([[0.0], np.geomspace(smallest, largest * (1 + 1e-12), bins)])
    counts, _ = np.histogram(magnitude, edges)
    widths = np.diff(edges)
    centres = np.concatenate([[0.5 * smallest], np.sqrt(edges[1:-1] * edges[2:])])
    density = counts / (2.0 * sample.size * widths)
    error = np.sqrt(counts) / (2.0 * sample.size * widths)
    keep = counts > 0
    return BinnedPDF(centres[keep], density[keep], error[keep], counts[keep])
