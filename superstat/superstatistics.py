"""Superstatistics read from data: Beck's method (Beck, Cohen & Swinney, PRE 72, 056133, 2005),
with the two checks that decide whether its c and q mean superstatistics at all.

A series u(t) is superstatistical when it is locally Gaussian (Eq. 4.1) with an inverse
variance beta that changes slowly compared with the time u takes to decorrelate. The method:

1. The window T: the mean over all windows of T consecutive samples of the local kurtosis
   m4/m2^2 (local mean removed) rises from below 3 (short windows: locally Gaussian, the
   sample kurtosis of T Gaussian values averages 3(T-1)/(T+1)) to the marginal's kurtosis
   (long windows mix different beta). T is where it crosses 3 (log-linear interpolation
   between candidate windows); when it never does, the longest candidate is used and the
   result says so.
2. beta: 1/(sample variance, ddof = 1) of each non-overlapping window of T samples.
3. The chi-squared class (Eq. 4.3): a Gamma law of shape c and scale b by maximum likelihood;
   q = 1 + 1/(c + 1/2) (Eq. 4.4/4.7). The inverse-chi-squared and log-normal classes
   (``superstat.mixtures``) are fitted by maximum likelihood too; log-likelihoods, AICs and
   KS distances compare the three.
4. Is a fluctuation of beta resolved? The statistic is the variance of ln beta over the
   windows. Its null is a series with the same autocorrelation and a constant beta: Gaussian
   surrogates whose covariance is the series' own pooled sample autocovariance (up to lag
   4 max(T, u's correlation cut-off)), drawn by circulant embedding (Davies & Harte,
   Biometrika 74, 95, 1987) and cut into the same windows. p-value
   ``(1 + #{surrogate >= data})/(surrogates + 1)``; resolved when p <= 1 - confidence.
5. Is the time-scale separation there? Two correlation times, neither from the window:
   tau_u, the integrated autocorrelation time of u, and tau_beta, that of ln beta read from
   y = ln|u|. For u = xi/sqrt(beta) with xi Gaussian, Cov(y_t, y_t+k) = Cov(ln beta)/4 +
   arcsin(rho_u(k))^2/2 (the second term: bivariate normal with correlation rho_u) and
   Var y = Var(ln beta)/4 + pi^2/8, so rho_lnbeta(k) = [Cov_y(k) - arcsin(rho_u(k))^2/2] /
   [Var y - pi^2/8]. Each integrated time is 1 + 2 sum of its autocorrelation up to (not
   including) the first value <= 0, so 1 sample at least (the statement names a time at
   that floor: where every replicate of both times sits there, the ratio's interval is
   [1, 1], a floor, not a precise ratio). The separation holds when the lower end of the
   interval of tau_beta/tau_u is >= ``SEPARATION_RATIO``.
6. Intervals, from block bootstraps (``resamples`` each): the ratio tau_beta/tau_u
   resamples segments of the series (at least 5 times the longest correlation cut-off);
   c, b resample blocks of consecutive windows (at least twice tau_beta long). The window
   variances carry their own sampling noise, which lowers c, while a beta that changes
   within a window raises it; the c interval runs from the lower bootstrap quantile of the
   maximum-likelihood c to the upper one of ``c_noise_free``, c with the noise removed
   (psi'(c) = Var ln beta - its surrogate mean, the Gamma law's log-variance), or, where
   ``c_noise_free`` is the smaller (a law of beta that is not a Gamma law), from its lower
   quantile to the ML c's upper one. Coverage is measured in docs/analysis.md.

Several independent series (tracks) are pooled: windows, segments and surrogates never
straddle two series, and the surrogates share one autocovariance (one constant beta for all).
Series that are not independent of each other (the tracks of one silo run share its flow)
make every block bootstrap's interval too narrow: given ``groups`` (a label per series, e.g.
its run) with at least 3 groups, the intervals are delete-one-group jackknife t intervals
instead (groups - 1 degrees of freedom) on the logarithms: c and b refitted at the same
window T and noise level (the lower end of c's from the ML c, the upper from
``c_noise_free``, as above), tau_beta/tau_u from the series outside each group (centred on
their own mean, as the method run on them alone). The fluctuation test's surrogates stay
independent from series to series: a beta that differs between groups is a fluctuation of
beta.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Real

import numpy as np
from numba import njit
from scipy import fft, special, stats

from ._checks import InputError, InputTypeError
from ._jackknife import jackknife_half_width
from .fit import _non_negative_int, _positive_int
from .maps import LARGEST_C, q_from_c
from .mixtures import chi_squared_beta, inverse_chi_squared_beta, log_normal_beta

# The theory needs beta to vary much more slowly than u decorrelates: the separation holds
# when the lower confidence bound of tau_beta / tau_u reaches this ratio.
SEPARATION_RATIO = 10.0
# Shortest window considered by the kurtosis criterion.
SHORTEST_WINDOW = 4
# Var ln|xi| of a Gaussian xi, whatever its variance.
_LOG_ABS_GAUSSIAN_VARIANCE = math.pi**2 / 8
# The surrogates' autocovariance is kept up to lag L = this many times max(T, u's correlation
# cut-off), zero beyond: exact within a window and between neighbouring windows. Each series
# costs L gap samples more.
_SUPPORT = 4
# the largest share of the surrogates' circulant spectrum that may be negative (and cut to 0)
_CLIPPED_SPECTRUM = 1e-3
# Bootstrap segments of the time scales are at least this many correlation cut-offs long.
_SEGMENT_CUTOFFS = 5
# |u| below this (in units of the pooled std) is floored before ln|u| (exact zeros).
_SMALLEST_ABS = 1e-12


@dataclass(frozen=True)
class BetaClassFit:
    """Maximum-likelihood fit of one class of g(beta) to the window betas."""

    name: str
    parameters: dict
    log_likelihood: float
    aic: float
    ks_statistic: float
    ks_pvalue: float  # parameters fitted on the same data: indicative only


@dataclass(frozen=True)
class SuperstatisticsEstimate:
    """Result of ``superstatistics_from_series``; see the module docstring.

    Quote ``c``, ``q`` as superstatistics only when ``superstatistical`` is True; otherwise
    ``caveat`` says why they do not mean it (it is "" when both checks pass).
    """

    window: int
    window_from_kurtosis: bool  # False when given, or when the kurtosis never reached 3
    windows: np.ndarray  # candidate windows of the kurtosis criterion
    mean_kurtosis: np.ndarray  # mean local kurtosis at each candidate
    beta: np.ndarray  # local inverse variances, one per disjoint window
    c: float  # maximum likelihood
    c_interval: tuple[float, float]  # bracketing the window noise (module docstring)
    c_noise_free: float  # c with the window variances' own noise removed (inf: none left)
    b: float
    b_interval: tuple[float, float]  # of the ML b
    # how the c and b intervals were made: "block bootstrap" or "jackknife over N groups"
    interval_method: str
    q: float
    q_interval: tuple[float, float]
    confidence: float
    classes: dict  # name -> BetaClassFit, for "chi-squared", "inverse chi-squared", "log-normal"
    preferred_class: str  # the class of least AIC
    fluctuation_resolved: bool
    fluctuation_pvalue: float
    log_beta_variance: float  # variance of ln beta over the windows (the test statistic)
    null_log_beta_variance: float  # its mean over the surrogates: sampling noise alone
    null_c: float  # median ML c of the surrogates: what a constant beta gives at this T
    surrogates: int
    increment_correlation_time: float  # tau_u, samples
    beta_correlation_time: float  # tau_beta, samples, from ln|u| (window independent)
    separation_ratio: float  # tau_beta / tau_u
    separation_interval: tuple[float, float]
    separation_method: str  # "block bootstrap" or "jackknife over N groups"
    separation_holds: bool
    resamples: int
    superstatistical: bool  # fluctuation_resolved and separation_holds
    caveat: str
    statement: str


def _as_series(series) -> list[np.ndarray]:
    if isinstance(series, np.ndarray) and series.ndim == 1:
        pieces = [series]
    elif isinstance(series, Sequence) and series and all(np.ndim(v) == 0 for v in series):
        pieces = [series]  # a plain list of numbers is one series, as its array would be
    elif isinstance(series, np.ndarray) or not isinstance(series, Sequence):
        raise InputError(
            "superstatistics_from_series: series must be a 1-D array or a sequence of them"
        )
    else:
        pieces = list(series)
    out = []
    for k, piece in enumerate(pieces):
        try:
            values = np.asarray(piece)
        except ValueError as error:  # ragged nested sequences
            raise InputError(f"superstatistics_from_series: series {k}: {error}") from None
        if values.dtype.kind not in "iuf":  # bool, complex, strings, objects
            raise InputTypeError(
                f"superstatistics_from_series: series {k} must hold real numbers, got dtype "
                f"{values.dtype}"
            )
        values = values.astype(np.float64)
        if values.ndim != 1 or values.size < 2 * SHORTEST_WINDOW:
            raise InputError(
                f"superstatistics_from_series: series {k} must be 1-D with >= "
                f"{2 * SHORTEST_WINDOW} samples, got shape {values.shape}"
            )
        if not np.all(np.isfinite(values)):
            raise InputError(f"superstatistics_from_series: series {k} has non-finite values")
        out.append(values)
    if not out:
        raise InputError("superstatistics_from_series: no series given")
    return out


@njit(cache=True)
def _mean_kurtosis(joined, sizes, changes, window):
    """Mean of m4/m2^2 (local mean removed) over all windows of ``window`` samples that lie
    inside one series and are not constant; ``joined``: the series concatenated, ``sizes``
    their lengths; ``changes[j]``: how many of x[1..j] differ from their predecessor.

    Each window's moments come from its own samples only, about its own mean: the series is
    cut into blocks of ``window`` samples, a window is the tail of one block and the head of
    the next, each accumulated by Welford's updates and the two merged (Pebay 2008).
    Differences of running power sums over the whole series lost every digit of a window
    after one large value, or wherever the window's mean dwarfs its spread (at q = 2.4 the
    mean kurtosis of 4-sample windows came out -1e16 instead of 1.80). A constant window
    has no kurtosis and is recognised exactly by ``changes``.
    """
    head = np.empty((4, joined.size))  # mean, M2, M3, M4 from a block's start to j
    tail = np.empty((4, joined.size))  # from j to the block's end
    total, count, offset = 0.0, 0, 0
    moments = np.empty(4)
    for size in sizes:
        end = offset + size
        for first in range(offset, end, window):
            last = min(first + window, end)
            moments[:] = 0.0
            for j in range(first, last):
                _welford_add(moments, j - first, joined[j])
                head[:, j] = moments
            moments[:] = 0.0
            for j in range(last - 1, first - 1, -1):
                _welford_add(moments, last - 1 - j, joined[j])
                tail[:, j] = moments
        for start in range(offset, end - window + 1):
            stop = start + window - 1
            if changes[stop] <= changes[start]:
                continue
            in_tail = window - (start - offset) % window  # samples of the first block
            if in_tail == window:  # the window is one block
                m2, m4 = tail[1, start], tail[3, start]
            else:
                m2, m4 = _merged_m2_m4(tail[:, start], in_tail, head[:, stop], window - in_tail)
            if m2 > 0.0:
                total += window * m4 / (m2 * m2)
                count += 1
        offset = end
    return total / count if count else math.nan


@njit(cache=True, inline="always")
def _welford_add(moments, n_before, x):
    """Add x to (mean, M2, M3, M4) of n_before samples (the M are sums of powers of
    deviations from the mean)."""
    mean, m2, m3 = moments[0], moments[1], moments[2]
    n = n_before + 1
    delta = x - mean
    delta_n = delta / n
    term = delta * delta_n * n_before
    moments[0] = mean + delta_n
    moments[3] += term * delta_n**2 * (n * n - 3 * n + 3) + 6 * delta_n**2 * m2 - 4 * delta_n * m3
    moments[2] = m3 + term * delta_n * (n - 2) - 3 * delta_n * m2
    moments[1] = m2 + term


@njit(cache=True, inline="always")
def _merged_m2_m4(a, na, b, nb):
    """M2 and M4 of two samples' union from their (mean, M2, M3, M4)."""
    n = na + nb
    delta = b[0] - a[0]
    m2 = a[1] + b[1] + delta**2 * na * nb / n
    m4 = (
        a[3]
        + b[3]
        + delta**4 * na * nb * (na * na - na * nb + nb * nb) / n**3
        + 6 * delta**2 * (na * na * b[1] + nb * nb * a[1]) / n**2
        + 4 * delta * (na * b[2] - nb * a[2]) / n
    )
    return m2, m4


def _q_of_c(c: float) -> float:
    """q = 1 + 1/(c + 1/2), and 1.0 where c is beyond maps.LARGEST_C (q - 1 below float64's
    resolution there; an interval's open end is c = inf)."""
    return 1.0 if c > LARGEST_C else q_from_c(c)


def _window_variances(packed: np.ndarray, starts: np.ndarray, window: int) -> np.ndarray:
    """Sample variances (ddof = 1) of ``packed[..., s : s + window]`` for each start s."""
    return np.var(packed[..., starts[:, None] + np.arange(window)], axis=-1, ddof=1)


def _gamma_shape(log_ratio):
    """The Gamma shape c with ln c - psi(c) = ``log_ratio`` (> 0): the ML c given
    ln(mean beta) - mean(ln beta). Minka's start, then Newton in 1/c (Minka 2002)."""
    g = np.asarray(log_ratio, dtype=np.float64)
    c = (3.0 - g + np.sqrt((g - 3.0) ** 2 + 24.0 * g)) / (12.0 * g)
    for _ in range(20):
        f = np.log(c) - special.digamma(c) - g
        step = f / (c**2 * (1.0 / c - special.polygamma(1, c)))
        c = 1.0 / (1.0 / c + step)
        if np.all(np.abs(step * c) < 1e-13):
            break
    return c


def _trigamma_inverse(value):
    """x with psi'(x) = value (> 0), by Newton from 1/2 + 1/value (Smyth's limma algorithm)."""
    v = np.asarray(value, dtype=np.float64)
    x = 0.5 + 1.0 / v
    for _ in range(50):
        tri = special.polygamma(1, x)
        step = tri * (1.0 - tri / v) / special.polygamma(2, x)
        x = x + step
        if np.all(np.abs(step) < 1e-12 * x):
            break
    return x


def _gamma_mle(values: np.ndarray) -> tuple[float, float]:
    """Shape and scale of a Gamma law: ln c - digamma(c) = ln mean - mean ln."""
    target = math.log(values.mean()) - float(np.log(values).mean())
    if target <= 0:
        raise InputError("superstatistics_from_series: the window betas are all equal")
    shape = float(_gamma_shape(target))
    return shape, float(values.mean()) / shape


def _check_units(values, spread: float, log_beta: float) -> None:
    """Refuse a series whose beta (or b) in its own units is not a normal float64."""
    values = np.asarray(values)
    if not np.all((values >= np.finfo(float).tiny) & (values < np.inf)):
        raise InputError(
            f"superstatistics_from_series: the series' scale (std {spread:.3g}) puts beta = "
            f"1/variance outside float64 (beta ~ 10^{log_beta / math.log(10):.0f}): rescale "
            "the series (c and q do not depend on its scale)"
        )


def _class_fit(name, distribution, parameters, beta, log_unit: float) -> BetaClassFit:
    """``distribution`` and ``beta`` in the standardised units, ``parameters`` in the data's:
    beta_data = beta e^log_unit, whose density is the standardised one times e^-log_unit."""
    log_l = float(np.sum(distribution.logpdf(beta))) - beta.size * log_unit
    ks = stats.kstest(beta, distribution.cdf)
    return BetaClassFit(
        name, parameters, log_l, 4.0 - 2.0 * log_l, float(ks.statistic), float(ks.pvalue)
    )


def _lag_sums(segments: list[np.ndarray], max_lag: int) -> dict:
    """Per segment: sums of x_t x_t+k, of the heads x_0..x_n-1-k and tails x_k..x_n-1, pair
    counts (lags 0..max_lag), and the segment's sum and size: what a pooled, mean-removed
    autocovariance of any weighted set of segments needs."""
    lags = np.arange(max_lag + 1)
    count = len(segments)
    products, head, tail = (np.zeros((count, max_lag + 1)) for _ in range(3))
    sizes = np.array([s.size for s in segments])
    for size in np.unique(sizes):
        rows = np.flatnonzero(sizes == size)
        block = np.stack([segments[i] for i in rows])
        length = fft.next_fast_len(size + max_lag + 1, real=True)
        spectrum = fft.rfft(block, length, axis=1)
        correlation = fft.irfft(spectrum * spectrum.conj(), length, axis=1)[:, : max_lag + 1]
        correlation[:, lags >= size] = 0.0
        products[rows] = correlation
        cumulative = np.pad(np.cumsum(block, axis=1), [(0, 0), (1, 0)])
        head[rows] = cumulative[:, np.clip(size - lags, 0, size)]
        tail[rows] = cumulative[:, [size]] - cumulative[:, np.minimum(lags, size)]
    pairs = np.clip(sizes[:, None] - lags[None, :], 0, None).astype(np.float64)
    total = np.array([s.sum() for s in segments])
    return {"products": products, "head": head, "tail": tail, "pairs": pairs, "total": total}


def _autocovariance(sums: dict, weights: np.ndarray) -> np.ndarray:
    """Pooled autocovariance (mean of the weighted segments removed, divided by the pairs) of
    each row of ``weights`` (resamples x segments); lags without pairs give 0."""
    mean = (weights @ sums["total"]) / (weights @ sums["pairs"][:, 0])
    pairs = weights @ sums["pairs"]
    centred = (
        weights @ sums["products"]
        - mean[:, None] * (weights @ sums["head"] + weights @ sums["tail"])
        + mean[:, None] ** 2 * pairs
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(pairs > 0, centred / pairs, 0.0)


def _integrated_times(rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1 + 2 sum of rho[:, k] for k = 1 up to (not including) its first value <= 0, per row;
    and that cut-off lag."""
    running = np.cumprod(rho[:, 1:] > 0, axis=1).astype(bool)
    return 1.0 + 2.0 * np.sum(np.where(running, rho[:, 1:], 0.0), axis=1), running.sum(axis=1)


def _time_scales(x_sums: dict, y_sums: dict, weights: np.ndarray):
    """tau_u, tau_beta and their lag cut-offs (module docstring, step 5) for each row."""
    cov_x = _autocovariance(x_sums, weights)
    cov_y = _autocovariance(y_sums, weights)
    rho_u = cov_x / cov_x[:, :1]
    tau_u, cut_u = _integrated_times(rho_u)
    excess = cov_y[:, :1] - _LOG_ABS_GAUSSIAN_VARIANCE
    with np.errstate(invalid="ignore", divide="ignore"):
        rho_beta = (cov_y - 0.5 * np.arcsin(np.clip(rho_u, -1.0, 1.0)) ** 2) / excess
    tau_beta, cut_beta = _integrated_times(np.nan_to_num(rho_beta, nan=0.0))
    # ln|u| varies no more than a Gaussian's: no beta to time (uncorrelated by definition)
    no_variation = excess[:, 0] <= 0
    tau_beta[no_variation], cut_beta[no_variation] = 1.0, 0
    return tau_u, tau_beta, cut_u, cut_beta


def _bootstrap_counts(rng: np.random.Generator, units: int, resamples: int) -> np.ndarray:
    """How often each of ``units`` is drawn in each resample (with replacement): (resamples,
    units) floats, for sums over resampled units as one matrix product."""
    return rng.multinomial(units, np.full(units, 1.0 / units), size=resamples).astype(float)


def _segments(pieces: list[np.ndarray], length: int) -> list[np.ndarray]:
    out = []
    for values in pieces:
        out.extend(np.array_split(values, max(1, values.size // length)))
    return out


def _surrogate_variances(pieces, window, starts, cut_u, surrogates, rng):
    """Variances of ln(window variance) and ML c of ``surrogates`` Gaussian series with the
    pieces' pooled autocovariance (kept to lag L) and the same windows (docstring, step 4)."""
    longest = max(p.size for p in pieces)
    support = min(longest - 1, _SUPPORT * max(window, int(cut_u), 1))
    gamma = _pooled_autocovariance(pieces, support)
    while True:
        amplitude, offsets, clipped = _circulant_amplitude(pieces, gamma[: support + 1])
        # Cutting the autocovariance at the support can make the circulant's spectrum dip
        # below 0; its negative part is set to 0, which roughens the surrogates (2-3 % of the
        # mass for an AR(1) of phi = 0.99 in windows of 100 at the first support, L = 2388,
        # and constant-beta data read as "resolved" 6 times in 10). So the support grows
        # until that part is negligible; with every lag kept it is the pooled periodogram,
        # which is never negative.
        if clipped <= _CLIPPED_SPECTRUM or support == longest - 1:
            break
        if gamma.size < longest:  # every lag, once: each longer support is a prefix
            gamma = _pooled_autocovariance(pieces, longest - 1)
        support = min(longest - 1, 2 * support)
    size = amplitude.size
    packed_starts = np.concatenate([o + s for o, s in zip(offsets, starts, strict=True)])
    variances, shapes = np.empty(surrogates), np.empty(surrogates)
    for k in range(0, surrogates, 2):
        draw = rng.standard_normal(2 * size).view(np.complex128)  # real, imaginary parts
        draw *= amplitude
        field = fft.fft(draw, overwrite_x=True)[packed_starts[:, None] + np.arange(window)]
        # the real and imaginary parts are two independent surrogates
        m2 = np.var(np.stack([field.real, field.imag])[: surrogates - k], axis=-1, ddof=1)
        log_m2 = np.log(m2)
        variances[k : k + 2] = np.var(log_m2, axis=1, ddof=1)
        shapes[k : k + 2] = _gamma_shape(np.log(np.mean(1.0 / m2, axis=1)) + log_m2.mean(axis=1))
    return variances, shapes


def _pooled_autocovariance(pieces, lags: int) -> np.ndarray:
    """The pieces' pooled sample autocovariance at lags 0..``lags``, divided by all samples
    (not by the pairs: positive definite)."""
    gamma = np.zeros(lags + 1)
    for values in pieces:
        size = fft.next_fast_len(values.size + lags + 1, real=True)
        spectrum = fft.rfft(values, size)
        kept = min(lags + 1, values.size)
        gamma[:kept] += fft.irfft(spectrum * spectrum.conj(), size)[:kept]
    return gamma / sum(p.size for p in pieces)


def _circulant_amplitude(pieces, gamma):
    """sqrt(eigenvalue / size) of the circulant holding the autocovariance ``gamma`` (to lag
    L = its length - 1; the pieces on one circle, L zeros apart: independent), the pieces'
    offsets on it, and the share of the spectrum's mass that was negative (set to 0)."""
    support = gamma.size - 1
    offsets = np.cumsum([0] + [p.size + support for p in pieces[:-1]])
    size = fft.next_fast_len(max(int(offsets[-1]) + pieces[-1].size + support, 2 * support + 1))
    row = np.zeros(size)
    row[: support + 1] = gamma
    row[size - support :] = gamma[:0:-1]
    eigenvalues = fft.fft(row).real
    clipped = float(-eigenvalues[eigenvalues < 0].sum() / eigenvalues[eigenvalues > 0].sum())
    return np.sqrt(np.clip(eigenvalues, 0.0, None) / size), offsets, clipped


def _check_settings(confidence, surrogates, resamples, seed):
    where = "superstatistics_from_series"
    if isinstance(confidence, bool) or not isinstance(confidence, Real):
        raise InputTypeError(f"{where}: confidence must be a real number, got {confidence!r}")
    if not 0.0 < confidence < 1.0:
        raise InputError(f"{where}: confidence must lie in (0, 1), got {confidence}")
    surrogates = _positive_int(surrogates, "surrogates", where)
    least = math.ceil(1.0 / (1.0 - confidence) - 1.0 - 1e-9)
    if surrogates < least:
        raise InputError(
            f"{where}: surrogates must be >= {least} for p-values down to 1 - confidence = "
            f"{1 - confidence:g}, got surrogates={surrogates}"
        )
    resamples = _positive_int(resamples, "resamples", where)
    if resamples < 2 * least:
        raise InputError(
            f"{where}: resamples must be >= {2 * least} for {confidence:g} intervals, "
            f"got resamples={resamples}"
        )
    return float(confidence), surrogates, resamples, _non_negative_int(seed, "seed", where)


def _group_labels(groups, count: int) -> np.ndarray | None:
    if groups is None:
        return None
    labels = np.asarray(groups)
    if labels.shape != (count,) or labels.dtype.kind not in "iuUS":
        raise InputError(
            f"superstatistics_from_series: groups must be one integer or string label per "
            f"series ({count}), got {labels.dtype} of shape {labels.shape}"
        )
    return labels


def _group_jackknife(beta, group_of_window, noise: float, whole, confidence: float):
    """c's and b's intervals from the delete-one-group jackknife of their logarithms (both
    are positive; t on groups - 1 degrees of freedom): ((c_low, c_high), (b_low, b_high)),
    c_low from the ML c, c_high from the noise-free c; the noise level is the full fit's.
    None where leaving a group out leaves fewer than 10 windows."""
    replicates = []
    for label in np.unique(group_of_window):
        kept = beta[group_of_window != label]
        if kept.size < 10:
            return None
        c_left, b_left = _gamma_mle(kept)
        excess = float(np.var(np.log(kept), ddof=1)) - noise
        free = float(_trigamma_inverse(excess)) if excess > 0 else math.inf
        replicates.append((c_left, free, b_left))
    with np.errstate(invalid="ignore"):  # an infinite noise-free c: nan, an open upper end
        half = jackknife_half_width(np.log(np.array(replicates)), confidence)
    c, free, b = whole
    with np.errstate(invalid="ignore"):
        ml = (c * math.exp(-half[0]), c * math.exp(half[0]))
        noise_free = (free * math.exp(-half[1]), free * math.exp(half[1]))
    b_interval = (b * math.exp(-half[2]), b * math.exp(half[2]))
    return _bracket(c, ml, free, noise_free), b_interval


def _bracket(c: float, ml: tuple, free: float, noise_free: tuple) -> tuple[float, float]:
    """c's interval: from the lower end of the smaller of the ML c and the noise-free c to
    the upper end of the larger (the window noise lowers the first, a beta that changes
    within a window raises the second: c lies between them). Where the noise-free c is the
    smaller (a law of beta whose ln spreads more than a Gamma law's of the ML shape: 5 % of
    the series at 6 times the spread) the bracket turns round, rather than running from
    the ML c's lower end down to the noise-free c's upper one."""
    low, high = (ml[0], noise_free[1]) if c <= free else (noise_free[0], ml[1])
    # no finite end (a replicate's noise-free c infinite: no spread to take): open, c > 0
    low = float(low) if math.isfinite(low) else 0.0
    return low, float(high) if math.isfinite(high) else math.inf


def _floor_note(cut: float, unvarying: bool = False) -> str:
    """Where a correlation time is its floor of 1 sample it is no measurement of a time: say
    why, so that a zero-width interval of the ratio at that floor is not read as a precise
    one. ``unvarying``: ln|u| varies no more than a Gaussian's, so there is no beta to time."""
    if unvarying:
        return " (its floor: ln|u| varies no more than a Gaussian's, no beta to time)"
    return " (its floor: no positive correlation at lag 1)" if cut == 0 else ""


def _separation_jackknife(standard, x_sums, group_of_series, ratio: float, confidence: float):
    """tau_beta/tau_u's interval from the delete-one-group jackknife of its logarithm (t on
    groups - 1 degrees of freedom), each replicate step 5 on the series outside one group:
    u centred on their own pooled mean before ln|u| (ln|u - c| moves with c wherever u is
    near 0), lags to a quarter of their longest. ``x_sums``: the whole's lag sums of u,
    which serve (their rows outside the group) wherever that lag count is the whole's."""
    whole_lag = x_sums["products"].shape[1] - 1
    replicates = []
    for label in np.unique(group_of_series):
        outside = group_of_series != label
        kept = [p for p, k in zip(standard, outside, strict=True) if k]
        centre = float(np.concatenate(kept).mean())
        logs = [np.log(np.maximum(np.abs(p - centre), _SMALLEST_ABS)) for p in kept]
        max_lag = max(1, max(p.size for p in kept) // 4)
        rows = (
            {name: values[outside] for name, values in x_sums.items()}
            if max_lag == whole_lag
            else _lag_sums(kept, max_lag)
        )
        tau_u, tau_beta, _, _ = _time_scales(
            rows, _lag_sums(logs, max_lag), np.ones((1, len(kept)))
        )
        replicates.append(float(tau_beta[0] / tau_u[0]))
    half = float(jackknife_half_width(np.log(replicates), confidence))
    return ratio * math.exp(-half), ratio * math.exp(half)


def superstatistics_from_series(
    series,
    *,
    window: int | None = None,
    confidence: float = 0.95,
    surrogates: int = 199,
    resamples: int = 1000,
    seed: int = 0,
    groups: Sequence | None = None,
) -> SuperstatisticsEstimate:
    """Beck's superstatistics of one series or several independent ones (module docstring).

    ``series``: a 1-D array (or a list of numbers), or a sequence of 1-D arrays (e.g. the
    increments of each track). ``groups``: one label per series (e.g. the run of each
    track) where series within a group are not independent; with >= 3 groups the c, b and
    time-scale ratio intervals are jackknifed over them (module docstring), with fewer the
    bootstrap's.
    ``window``: T in samples; by default where the mean local kurtosis crosses 3.
    ``surrogates``: constant-beta Gaussian series of the fluctuation test (p-value floor
    1/(surrogates + 1)); ``resamples``: resamples of each block-bootstrap interval;
    ``seed`` seeds the one Generator behind both.
    """
    pieces = _as_series(series)
    confidence, surrogates, resamples, seed = _check_settings(
        confidence, surrogates, resamples, seed
    )
    group_of_series = _group_labels(groups, len(pieces))
    rng = np.random.default_rng(seed)
    level = 1.0 - confidence
    longest = max(p.size for p in pieces)
    # The method is scale free: standardise once (after an exact power-of-2 scaling, so that
    # neither the mean nor the variance of a series x 1e200 or x 1e-200 leaves float64) and
    # keep every step in those units; beta and b return to the data's units at the end.
    pooled = np.concatenate(pieces)
    largest = float(np.max(np.abs(pooled)))
    exponent = math.frexp(largest)[1]
    pooled = np.ldexp(pooled, -exponent)
    centre, spread = float(pooled.mean()), float(pooled.std())
    if spread == 0.0:
        raise InputError("superstatistics_from_series: the series is constant")
    standard = [(np.ldexp(p, -exponent) - centre) / spread for p in pieces]
    # beta_data = beta / (spread 2^exponent)^2
    with np.errstate(over="ignore"):  # refused by _check_units below
        unit = float(np.ldexp(1.0 / spread**2, -2 * exponent))
    spread_data = float(np.ldexp(spread, exponent))
    log_unit = -2.0 * (math.log(spread) + exponent * math.log(2.0))
    largest = max(SHORTEST_WINDOW + 1, longest // 20)  # >= 20 windows in the longest series
    windows = np.unique(np.round(np.geomspace(SHORTEST_WINDOW, largest, 40)).astype(np.int64))
    joined = np.concatenate(standard)
    changes = np.concatenate([[0], np.cumsum(joined[1:] != joined[:-1])])
    sizes = np.array([p.size for p in standard])
    kurtosis = np.array([_mean_kurtosis(joined, sizes, changes, int(t)) for t in windows])
    if window is None:
        above = np.flatnonzero(kurtosis >= 3.0)
        if above.size and above[0] > 0:
            k = above[0]
            log_t = np.interp(3.0, kurtosis[k - 1 : k + 1], np.log(windows[k - 1 : k + 1]))
            chosen, from_kurtosis = round(math.exp(log_t)), True
        elif above.size:
            chosen, from_kurtosis = int(windows[0]), True
        else:
            chosen, from_kurtosis = int(windows[-1]), False
    else:
        if not isinstance(window, int | np.integer) or not 2 <= window <= longest // 2:
            raise InputError(
                f"superstatistics_from_series: window must be an integer in [2, {longest // 2}]"
                f" (half the longest series), got {window!r}"
            )
        chosen, from_kurtosis = int(window), False

    # 2-3: window betas, the three classes
    starts = [np.arange(0, p.size - chosen + 1, chosen) for p in standard]
    offsets = np.cumsum([0] + [p.size for p in standard[:-1]])
    data_starts = np.concatenate([o + s for o, s in zip(offsets, starts, strict=True)])
    m2 = _window_variances(joined, data_starts, chosen)
    if m2.size < 10:
        raise InputError(
            f"superstatistics_from_series: only {m2.size} windows of {chosen} samples (need >= 10)"
        )
    if not np.all(m2 > 0):
        raise InputError(
            f"superstatistics_from_series: {int(np.sum(m2 <= 0))} of the {m2.size} windows of "
            f"{chosen} samples are constant (beta = 1/variance infinite): the series is not "
            "locally Gaussian (discrete values or constant stretches)"
        )
    beta = 1.0 / m2  # standardised units, as every step below
    c, b = _gamma_mle(beta)
    log_beta = np.log(beta)
    scale_of_beta = log_unit + float(log_beta.mean())
    _check_units((beta.min() * unit, beta.max() * unit, b * unit), spread_data, scale_of_beta)
    inverse_shape, inverse_scale = _gamma_mle(1.0 / beta)
    beta_mean_inverse = 1 / (inverse_shape * inverse_scale)
    median = math.exp(log_beta.mean())
    classes = {
        "chi-squared": _class_fit(
            "chi-squared", chi_squared_beta(c, b), {"c": c, "b": b * unit}, beta, log_unit
        ),
        "inverse chi-squared": _class_fit(
            "inverse chi-squared",
            inverse_chi_squared_beta(2 * inverse_shape, beta_mean_inverse),
            {"n": 2 * inverse_shape, "beta_mean_inverse": beta_mean_inverse * unit},
            beta,
            log_unit,
        ),
        "log-normal": _class_fit(
            "log-normal",
            log_normal_beta(median, float(log_beta.std())),
            {"beta_median": median * unit, "log_width": float(log_beta.std())},
            beta,
            log_unit,
        ),
    }
    preferred = min(classes, key=lambda name: classes[name].aic)

    # 5: time scales of u and of ln beta, window independent; the interval of their ratio
    # from a jackknife over groups where there are 3, else from a segment bootstrap
    logs = [np.log(np.maximum(np.abs(p), _SMALLEST_ABS)) for p in standard]
    max_lag = max(1, longest // 4)
    whole = np.ones((1, len(standard)))
    x_whole, y_whole = _lag_sums(standard, max_lag), _lag_sums(logs, max_lag)
    tau_u, tau_beta, cut_u, cut_beta = (float(v[0]) for v in _time_scales(x_whole, y_whole, whole))
    unvarying = bool(_autocovariance(y_whole, whole)[0, 0] <= _LOG_ABS_GAUSSIAN_VARIANCE)
    ratio = tau_beta / tau_u
    if group_of_series is not None and np.unique(group_of_series).size >= 3:
        ratio_interval = _separation_jackknife(
            standard, x_whole, group_of_series, ratio, confidence
        )
        separation_method = f"jackknife over {np.unique(group_of_series).size} groups"
    else:
        length = max(_SEGMENT_CUTOFFS * int(max(cut_u, cut_beta, 1)), math.isqrt(pooled.size))
        x_segments, y_segments = _segments(standard, length), _segments(logs, length)
        segment_lag = min(max(s.size for s in x_segments) - 1, max_lag)
        weights = _bootstrap_counts(rng, len(x_segments), resamples)
        tau_u_star, tau_beta_star, _, _ = _time_scales(
            _lag_sums(x_segments, segment_lag), _lag_sums(y_segments, segment_lag), weights
        )
        ratio_interval = tuple(
            float(v) for v in np.quantile(tau_beta_star / tau_u_star, [level / 2, 1 - level / 2])
        )
        separation_method = "block bootstrap"
    holds = ratio_interval[0] >= SEPARATION_RATIO

    # 4: is a fluctuation of beta resolved? Constant-beta Gaussian surrogates
    statistic = float(np.var(log_beta, ddof=1))
    null_variances, null_shapes = _surrogate_variances(
        standard, chosen, starts, cut_u, surrogates, rng
    )
    pvalue = (1.0 + np.sum(null_variances >= statistic)) / (surrogates + 1.0)
    resolved = bool(pvalue <= level)
    noise = float(null_variances.mean())

    # 6: c and b from a bootstrap over blocks of consecutive windows
    windows_total = m2.size
    block = max(math.ceil(windows_total ** (1 / 3)), math.ceil(2 * tau_beta / chosen))
    block = min(block, max(1, windows_total // 10))
    # blocks never straddle two series: the window index within its series decides the block
    within = np.concatenate([np.arange(s.size) for s in starts])
    first_of_block = np.flatnonzero(within % block == 0)
    block_sums = np.stack(
        [
            np.add.reduceat(values, first_of_block)
            for values in (np.ones(windows_total), beta, log_beta, log_beta**2)
        ],
        axis=1,
    )
    counts = _bootstrap_counts(rng, len(first_of_block), resamples)
    n_star, sum_beta, sum_log, sum_square = (counts @ block_sums).T
    mean_log = sum_log / n_star
    c_star = _gamma_shape(np.log(sum_beta / n_star) - mean_log)
    b_star = sum_beta / n_star / c_star
    excess_star = (sum_square - n_star * mean_log**2) / (n_star - 1) - noise
    free_star = np.full(resamples, np.inf)
    free_star[excess_star > 0] = _trigamma_inverse(excess_star[excess_star > 0])
    c_noise_free = float(_trigamma_inverse(statistic - noise)) if statistic > noise else math.inf
    c_interval = _bracket(
        c,
        tuple(np.quantile(c_star, [level / 2, 1 - level / 2])),
        c_noise_free,
        tuple(np.quantile(free_star, [level / 2, 1 - level / 2], method="inverted_cdf")),
    )  # the noise-free c's quantiles may be inf
    b_interval = tuple(float(v) * unit for v in np.quantile(b_star, [level / 2, 1 - level / 2]))
    interval_method = "block bootstrap"
    # the groups that hold windows (a group of series all shorter than T holds none)
    group_of_window = None
    if group_of_series is not None:
        group_of_window = np.repeat(group_of_series, [s.size for s in starts])
    if group_of_window is not None and np.unique(group_of_window).size >= 3:
        jackknifed = _group_jackknife(
            beta, group_of_window, noise, (c, c_noise_free, b), confidence
        )
        if jackknifed is None:
            interval_method += " (a group holds all but 10 windows: no jackknife over groups)"
        else:
            c_interval, (low, high) = jackknifed
            b_interval = (low * unit, high * unit)
            interval_method = f"jackknife over {np.unique(group_of_window).size} groups"
    _check_units(b_interval, spread_data, scale_of_beta)
    q_interval = (
        _q_of_c(c_interval[1]),
        _q_of_c(c_interval[0]),
    )

    # the verdicts, in words
    beta_note = _floor_note(cut_beta, unvarying)
    statement = f"window T = {chosen} samples"
    if not (from_kurtosis or window is not None):
        statement += " (the mean local kurtosis never reached 3: longest window tried)"
    statement += (
        f"; var ln(beta) over the windows {statistic:.3g} against {noise:.3g} for Gaussian "
        f"series of the same autocorrelation and constant beta (p = {pvalue:.3g}, "
        f"{surrogates} surrogates): beta fluctuation "
        + ("resolved" if resolved else "NOT resolved")
        + f"; ln beta decorrelates in {tau_beta:.3g} samples{beta_note}, u in "
        f"{tau_u:.3g}{_floor_note(cut_u)} (ratio {ratio:.3g}, {confidence:.0%} interval "
        f"[{ratio_interval[0]:.3g}, {ratio_interval[1]:.3g}], {separation_method}): "
    )
    if holds:
        statement += "the time-scale separation holds"
    else:
        statement += (
            "the time-scale separation superstatistics needs does NOT hold "
            f"(lower bound < {SEPARATION_RATIO:g})"
        )
    statement += (
        f"; c = {c:.3g} [{c_interval[0]:.3g}, {c_interval[1]:.3g}] ({interval_method}), "
        f"q = {_q_of_c(c):.3g} "
        f"(a constant beta gives c = {float(np.median(null_shapes)):.3g} at this T)."
    )
    if c_noise_free < c:
        statement += (
            f" The noise-free c {c_noise_free:.3g} lies below the ML c: ln beta spreads more "
            "than a Gamma law of the ML shape allows, so the interval runs from the first's "
            "lower end to the second's upper one, and the chi-squared class (Eq. 4.3) is in "
            "doubt."
        )
    reasons = []
    if not resolved:
        reasons.append(
            "the window variances spread no more than sampling noise makes them, so c "
            "reflects the window length, not a distribution of beta"
        )
    if not holds:
        reasons.append(
            "beta does not change slowly compared with the decorrelation of u, so no window "
            "holds beta fixed while u is locally Gaussian (Eq. 4.1); c and q then describe "
            "the marginal's shape, not a distribution of beta"
        )
    caveat = ""
    if reasons:
        caveat = "c and q do not measure superstatistics here: " + "; and ".join(reasons) + "."
        statement += " " + caveat
    return SuperstatisticsEstimate(
        window=chosen,
        window_from_kurtosis=from_kurtosis,
        windows=windows,
        mean_kurtosis=kurtosis,
        beta=beta * unit,
        c=c,
        c_interval=c_interval,
        c_noise_free=c_noise_free,
        b=b * unit,
        b_interval=b_interval,
        interval_method=interval_method,
        q=_q_of_c(c),
        q_interval=q_interval,
        confidence=confidence,
        classes=classes,
        preferred_class=preferred,
        fluctuation_resolved=resolved,
        fluctuation_pvalue=float(pvalue),
        log_beta_variance=statistic,
        null_log_beta_variance=noise,
        null_c=float(np.median(null_shapes)),
        surrogates=surrogates,
        increment_correlation_time=tau_u,
        beta_correlation_time=tau_beta,
        separation_ratio=ratio,
        separation_interval=ratio_interval,
        separation_method=separation_method,
        separation_holds=holds,
        resamples=resamples,
        superstatistical=resolved and holds,
        caveat=caveat,
        statement=statement,
    )
