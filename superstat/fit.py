"""Fits of displacement samples: q-Gaussian MLE with profile-likelihood intervals, the
parameter-free test against Eq. 3.1, model comparison with a Gaussian, log-binned PDFs.
"""

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit
from scipy import optimize, stats

from . import _cache, _checks
from ._checks import InputError
from .qgaussian import qgaussian

# The MLE searches q in [Q_MIN, Q_MAX]; beyond 2.95 the likelihood is flat to rounding.
Q_MIN, Q_MAX = -10.0, 2.95


def _sample(values, where: str, minimum: int = 10) -> np.ndarray:
    """The finite real values of ``values`` (any shape), flattened; at least ``minimum``."""
    sample = _checks.real_array(where, "values", values).ravel()
    if sample.size < minimum:
        raise InputError(f"{where}: values must hold at least {minimum} values, got {sample.size}")
    return sample


# compare_to_equation_3_1 still calls these two by their old names.
def _positive_int(value, name: str, where: str) -> int:
    return _checks.integer(where, name, value, 1)


def _non_negative_int(value, name: str, where: str) -> int:
    return _checks.integer(where, name, value, 0)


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
    loc = None if loc is None else _checks.finite("fit_qgaussian", "loc", loc)
    confidence = _checks.in_range("fit_qgaussian", "confidence", confidence, 0.0, 1.0)
    if np.ptp(sample) == 0.0:
        # every value equal: the likelihood grows without bound as scale -> 0
        raise InputError("fit_qgaussian: values has zero spread (all values equal)")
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
    """KS comparison of a sample, rescaled to zero mean and unit variance, with Eq. 3.1.

    ``statistic`` is the raw KS distance; ``pvalue`` is its Monte Carlo p-value under the
    null of exact Eq. 3.1 samples of the same size put through the same rescaling, from
    ``draws`` null samples of the Generator seeded with ``seed``. ``pvalue_error`` is the
    Monte Carlo standard error of ``pvalue`` (``sqrt(p (1 - p)/draws)``): the null is one
    finite draw shared by every sample of size n. ``pvalue_floor`` = 1/(draws + 1) is the
    smallest value ``pvalue`` can take; at the floor, quote "p < 1/(draws + 1)" rather than
    the number.
    """

    statistic: float
    pvalue: float
    mean: float
    std: float
    n: int
    draws: int
    seed: int
    pvalue_error: float
    pvalue_floor: float


# Default null draws: the Monte Carlo error of the p-value at p = 0.05 is
# sqrt(0.05 * 0.95 / 2000) = 0.0049 (docs/analysis.md measures the calibration).
EQUATION_3_1_DRAWS = 2000
# Null samples are drawn and sorted in blocks of at most this many values (bounded memory).
_NULL_BLOCK_VALUES = 1 << 22
# The cache file name carries the null's recipe (standard t3 draws, ddof = 1 rescaling): a
# change of recipe must change the name.
_NULL_FILE = "eq31-ks-null-t3-v1-n{n}-draws{draws}-seed{seed}.npy"


@njit(cache=True, nogil=True)
def _ks_of_sorted_rows(rows: np.ndarray) -> np.ndarray:
    """KS distance to Eq. 3.1 of each sorted row after rescaling it by its mean and std.

    Rescaling by a positive factor keeps the order, so rows are sorted before it. The CDF of
    Eq. 3.1 is ``1/2 + (arctan u + u/(1 + u^2))/pi``.
    """
    count, n = rows.shape
    out = np.empty(count)
    for r in range(count):
        x = rows[r]
        mean = 0.0
        for i in range(n):
            mean += x[i]
        mean /= n
        square = 0.0
        for i in range(n):
            square += (x[i] - mean) ** 2
        inverse_std = 1.0 / math.sqrt(square / (n - 1))
        distance = 0.0
        for i in range(n):
            u = (x[i] - mean) * inverse_std
            rational = 1.0 / u if abs(u) > 1e150 else u / (1.0 + u * u)  # no overflow of u^2
            model = 0.5 + (math.atan(u) + rational) / math.pi
            distance = max(distance, (i + 1) / n - model, model - i / n)
        out[r] = distance
    return out


def _rescaled_ks_statistics(samples: np.ndarray) -> np.ndarray:
    """KS distance to Eq. 3.1 of each row, after rescaling the row by its own mean and std."""
    return _ks_of_sorted_rows(np.sort(samples, axis=1))


def _valid_null(null, draws: int) -> bool:
    return (
        isinstance(null, np.ndarray)
        and null.shape == (draws,)
        and bool(np.all((null > 0.0) & (null <= 1.0)))
        and bool(np.all(np.diff(null) >= 0.0))
    )


def _null_block(n: int, count: int, seed: np.random.SeedSequence) -> np.ndarray:
    block = np.random.default_rng(seed).standard_t(3.0, size=(count, n))
    block.sort(axis=1)
    return _ks_of_sorted_rows(block)


@lru_cache(maxsize=64)
def _null_statistics(n: int, draws: int, seed: int) -> np.ndarray:
    """Sorted KS distances of ``draws`` exact Eq. 3.1 samples of size n, rescaled as the data.

    Eq. 3.1 is a Student t with 3 degrees of freedom divided by sqrt(3) (the q-Gaussian of
    q = 3/2); the statistic does not change under x -> a x + b (a > 0), so the null draws are
    standard t3 values. Blocks of rows have their own streams, spawned from ``seed``, and run
    on all cores (numpy's draws and sort and the kernel release the GIL): the result depends
    on (n, draws, seed) only, not on the number of threads. Cached in memory and on disk
    (``superstat._cache``).
    """
    name = _NULL_FILE.format(n=n, draws=draws, seed=seed)
    statistics = _cache.load(name)
    if not _valid_null(statistics, draws):
        rows = max(1, _NULL_BLOCK_VALUES // n)
        counts = [min(rows, draws - start) for start in range(0, draws, rows)]
        streams = np.random.SeedSequence(seed).spawn(len(counts))
        workers = min(len(counts), os.cpu_count() or 1)
        with ThreadPoolExecutor(max_workers=workers) as pool:
            blocks = pool.map(lambda job: _null_block(n, *job), zip(counts, streams, strict=True))
            statistics = np.sort(np.concatenate(list(blocks)))
        _cache.store(name, statistics)
    statistics.flags.writeable = False
    return statistics


def compare_to_equation_3_1(
    values, *, draws: int = EQUATION_3_1_DRAWS, seed: int = 0
) -> ParameterFreeTest:
    """Rescale by the sample's own mean and standard deviation, then KS against Eq. 3.1.

    This is the paper's comparison: ``P(u) = (2/pi)/(1 + u^2)^2`` (Eq. 3.1), i.e.
    ``qgaussian(1.5, scale=0.5)``, with no free parameter. The rescaling is part of the
    statistic's law, and at q = 3/2 (infinite fourth moment) the sample std fluctuates so
    much that scipy's Kolmogorov p-value is far too small for exact Eq. 3.1 data (anti-
    conservative: 2e5 exact draws gave p <= 0.11 for six seeds out of six). So the p-value
    is a parametric bootstrap of the whole procedure: ``draws`` exact Eq. 3.1 samples of the
    same size, each rescaled by its own mean and std, and ``pvalue = (1 + #{D_null >= D})
    / (draws + 1)``, with Monte Carlo error ``pvalue_error`` and floor ``pvalue_floor``.

    The null law depends on n alone, so one null per (n, draws, seed) serves every sample of
    that size: it is computed once (``draws * n`` t3 draws; about 10-20 s at n = 1e5 with
    the default 2000 draws) and cached in memory and in the user cache directory
    (``$SUPERSTAT_CACHE_DIR`` overrides it); later calls cost the sort of the sample. With
    the default ``draws`` the error is <= 0.005 at p = 0.05, and exact Eq. 3.1 samples get
    p <= 0.05 in 5 % of cases at every n measured (docs/analysis.md). Fewer draws make a
    coarser, noisier p-value (it stays valid on average over seeds, not for one seed).
    """
    sample = _sample(values, "compare_to_equation_3_1")
    draws = _positive_int(draws, "draws", "compare_to_equation_3_1")
    seed = _non_negative_int(seed, "seed", "compare_to_equation_3_1")
    mean, std = float(np.mean(sample)), float(np.std(sample, ddof=1))
    if std == 0.0:
        raise ValueError("compare_to_equation_3_1: values has zero spread (all values equal)")
    statistic = float(_rescaled_ks_statistics(sample[np.newaxis, :])[0])
    null = _null_statistics(sample.size, draws, seed)
    exceed = null.size - np.searchsorted(null, statistic, side="left")
    pvalue = (1.0 + exceed) / (draws + 1.0)
    return ParameterFreeTest(
        statistic,
        float(pvalue),
        mean,
        std,
        sample.size,
        draws,
        seed,
        pvalue_error=math.sqrt(pvalue * (1.0 - pvalue) / draws),
        pvalue_floor=1.0 / (draws + 1.0),
    )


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
    loc = None if loc is None else _checks.finite("compare_with_gaussian", "loc", loc)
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
    bins = _checks.integer("log_binned_pdf", "bins", bins, 2)
    magnitude = np.abs(sample)
    largest = float(magnitude.max())
    if largest == 0.0:
        raise InputError("log_binned_pdf: every value is zero")
    if smallest is None:
        smallest = max(float(np.percentile(magnitude, 1)), 1e-3 * largest)
    smallest = _checks.finite("log_binned_pdf", "smallest", smallest)
    if not 0.0 < smallest < largest:
        raise InputError(
            f"log_binned_pdf: smallest must lie in (0, max |values| = {largest:g}), "
            f"got smallest={smallest}"
        )
    edges = np.concatenate([[0.0], np.geomspace(smallest, largest * (1 + 1e-12), bins)])
    counts, _ = np.histogram(magnitude, edges)
    widths = np.diff(edges)
    centres = np.concatenate([[0.5 * smallest], np.sqrt(edges[1:-1] * edges[2:])])
    density = counts / (2.0 * sample.size * widths)
    error = np.sqrt(counts) / (2.0 * sample.size * widths)
    keep = counts > 0
    return BinnedPDF(centres[keep], density[keep], error[keep], counts[keep])
