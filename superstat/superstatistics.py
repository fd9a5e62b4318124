"""Superstatistics read from data: Beck's method (Beck, Cohen & Swinney, PRE 72, 056133, 2005).

A series u(t) is superstatistical when it is locally Gaussian (Eq. 4.1) with an inverse
variance beta that changes slowly compared with the time u takes to decorrelate. The method:

1. The window T: the mean over all windows of T consecutive samples of the local kurtosis
   m4/m2^2 (local mean removed) rises from below 3 (short windows: locally Gaussian, the
   sample kurtosis of T Gaussian values averages 3(T-1)/(T+1)) to the marginal's kurtosis
   (long windows mix different beta). T is where it crosses 3 (log-linear interpolation
   between candidate windows); when it never does, the longest candidate is used and the
   result says so.
2. beta: 1/(sample variance, ddof = 1) of each non-overlapping window of T samples (disjoint
   windows give independent values for the fit below; the kurtosis uses all windows).
3. The chi-squared class (Eq. 4.3): a Gamma law of shape c and scale b by maximum likelihood,
   Wald intervals from the Fisher information; q = 1 + 1/(c + 1/2) (Eq. 4.4/4.7). The
   inverse-chi-squared and log-normal classes (``superstat.mixtures``) are fitted by maximum
   likelihood too; log-likelihoods, AICs and KS distances compare the three.
4. Time-scale separation: integrated autocorrelation times (1 + 2 sum of the autocorrelation
   up to its first non-positive value) of u, in samples, and of the window betas, in samples
   (windows times T). Their ratio must be large; below ``SEPARATION_RATIO`` the result says
   plainly that the separation does not hold.

Known limits (measured in docs/analysis.md): beta from T samples carries its own sampling
noise (relative variance about 2/(T - 1)), which lowers c; and a constant beta gives c near
(T - 1)/2, the value reported as ``noise_c``: a fitted c near it means no fluctuation of beta
is resolved.

Several independent series (tracks) are pooled: windows never straddle two series.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import fft, optimize, special, stats

from .maps import q_from_c
from .mixtures import chi_squared_beta, inverse_chi_squared_beta, log_normal_beta

# The theory needs beta to vary much more slowly than u decorrelates; below this ratio of
# correlation times the result states that the separation does not hold.
SEPARATION_RATIO = 10.0
# Shortest window considered by the kurtosis criterion.
SHORTEST_WINDOW = 4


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
    """Result of ``superstatistics_from_series``; see the module docstring."""

    window: int
    window_from_kurtosis: bool  # False when given, or when the kurtosis never reached 3
    windows: np.ndarray  # candidate windows of the kurtosis criterion
    mean_kurtosis: np.ndarray  # mean local kurtosis at each candidate
    beta: np.ndarray  # local inverse variances, one per disjoint window
    c: float
    c_interval: tuple[float, float]
    b: float
    b_interval: tuple[float, float]
    q: float
    q_interval: tuple[float, float]
    confidence: float
    noise_c: float  # c of a constant beta seen through windows of T samples, (T - 1)/2
    classes: dict  # name -> BetaClassFit, for "chi-squared", "inverse chi-squared", "log-normal"
    preferred_class: str  # the class of least AIC
    increment_correlation_time: float  # samples
    beta_correlation_time: float  # samples
    separation_ratio: float
    separation_holds: bool
    statement: str


def _as_series(series) -> list[np.ndarray]:
    if isinstance(series, np.ndarray) and series.ndim == 1:
        pieces = [series]
    elif isinstance(series, np.ndarray) or not isinstance(series, Sequence):
        raise ValueError(
            "superstatistics_from_series: series must be a 1-D array or a sequence of them"
        )
    else:
        pieces = list(series)
    out = []
    for k, piece in enumerate(pieces):
        values = np.asarray(piece, dtype=np.float64)
        if values.ndim != 1 or values.size < 2 * SHORTEST_WINDOW:
            raise ValueError(
                f"superstatistics_from_series: series {k} must be 1-D with >= "
                f"{2 * SHORTEST_WINDOW} samples, got shape {values.shape}"
            )
        if not np.all(np.isfinite(values)):
            raise ValueError(f"superstatistics_from_series: series {k} has non-finite values")
        out.append(values)
    if not out:
        raise ValueError("superstatistics_from_series: no series given")
    return out


def _window_moments(values: np.ndarray, window: int, step: int):
    """Central second and fourth moments of the windows of ``window`` samples every ``step``."""
    power = [np.concatenate([[0.0], np.cumsum(values**p)]) for p in (1, 2, 3, 4)]
    starts = np.arange(0, values.size - window + 1, step)
    s1, s2, s3, s4 = ((p[starts + window] - p[starts]) / window for p in power)
    m2 = s2 - s1**2
    m4 = s4 - 4 * s1 * s3 + 6 * s1**2 * s2 - 3 * s1**4
    return m2, m4


def _mean_kurtosis(pieces, window: int) -> float:
    total, count = 0.0, 0
    for values in pieces:
        if values.size >= window:
            m2, m4 = _window_moments(values, window, 1)
            ok = m2 > 0
            total += float(np.sum(m4[ok] / m2[ok] ** 2))
            count += int(ok.sum())
    return total / count


def _autocorrelation(pieces, max_lag: int) -> np.ndarray:
    """Pooled autocorrelation at lags 0..max_lag (each series centred on the pooled mean)."""
    mean = np.concatenate(pieces).mean()
    products = np.zeros(max_lag + 1)
    pairs = np.zeros(max_lag + 1)
    for values in pieces:
        centred = values - mean
        size = fft.next_fast_len(2 * centred.size, real=True)
        spectrum = fft.rfft(centred, size)
        correlation = fft.irfft(spectrum * spectrum.conj(), size)[: min(max_lag + 1, centred.size)]
        products[: correlation.size] += correlation
        pairs[: correlation.size] += centred.size - np.arange(correlation.size)
    return products / pairs / (products[0] / pairs[0])


def _integrated_time(pieces) -> float:
    """1 + 2 sum of the autocorrelation up to (not including) its first value <= 0."""
    longest = max(p.size for p in pieces)
    rho = _autocorrelation(pieces, max(1, longest // 4))
    negative = np.flatnonzero(rho[1:] <= 0)
    stop = negative[0] + 1 if negative.size else rho.size
    return 1.0 + 2.0 * float(rho[1:stop].sum())


def _gamma_mle(values: np.ndarray) -> tuple[float, float]:
    """Shape and scale of a Gamma law: ln c - digamma(c) = ln mean - mean ln."""
    target = math.log(values.mean()) - float(np.log(values).mean())
    if target <= 0:
        raise ValueError("superstatistics_from_series: the window betas are all equal")
    shape = optimize.brentq(lambda c: math.log(c) - special.digamma(c) - target, 1e-8, 1e10)
    return shape, float(values.mean()) / shape


def _class_fit(name, distribution, parameters, beta) -> BetaClassFit:
    log_l = float(np.sum(distribution.logpdf(beta)))
    ks = stats.kstest(beta, distribution.cdf)
    return BetaClassFit(
        name, parameters, log_l, 4.0 - 2.0 * log_l, float(ks.statistic), float(ks.pvalue)
    )


def superstatistics_from_series(
    series, *, window: int | None = None, confidence: float = 0.95
) -> SuperstatisticsEstimate:
    """Beck's superstatistics of one series or several independent ones (module docstring).

    ``series``: a 1-D array, or a sequence of 1-D arrays (e.g. the increments of each track).
    ``window``: T in samples; by default where the mean local kurtosis crosses 3.
    """
    pieces = _as_series(series)
    if not 0.0 < confidence < 1.0:
        raise ValueError(
            f"superstatistics_from_series: confidence must lie in (0, 1), got {confidence}"
        )
    longest = max(p.size for p in pieces)
    # Kurtosis is scale free: standardise once, so the power sums stay well conditioned.
    pooled = np.concatenate(pieces)
    centre, spread = float(pooled.mean()), float(pooled.std())
    if spread == 0.0:
        raise ValueError("superstatistics_from_series: the series is constant")
    standard = [(p - centre) / spread for p in pieces]
    largest = max(SHORTEST_WINDOW + 1, longest // 20)  # >= 20 windows in the longest series
    windows = np.unique(np.round(np.geomspace(SHORTEST_WINDOW, largest, 40)).astype(np.int64))
    kurtosis = np.array([_mean_kurtosis(standard, int(t)) for t in windows])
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
            raise ValueError(
                f"superstatistics_from_series: window must be an integer in [2, {longest // 2}]"
            )
        chosen, from_kurtosis = int(window), False
    betas = []
    for values in standard:
        if values.size >= chosen:
            m2, _ = _window_moments(values, chosen, chosen)
            betas.append(1.0 / (m2 * chosen / (chosen - 1) * spread**2))
    beta_per_series = [b for b in betas if b.size]
    beta = np.concatenate(beta_per_series)
    if beta.size < 10 or not np.all(np.isfinite(beta)):
        raise ValueError(
            f"superstatistics_from_series: only {beta.size} usable windows of {chosen} samples "
            "(need >= 10 with non-zero variance)"
        )
    c, b = _gamma_mle(beta)
    information = beta.size * np.array([[special.polygamma(1, c), 1 / b], [1 / b, c / b**2]])
    se_c, se_b = np.sqrt(np.diag(np.linalg.inv(information)))
    z = stats.norm.ppf(0.5 + 0.5 * confidence)
    c_interval = (max(c - z * se_c, 1e-12), c + z * se_c)
    b_interval = (max(b - z * se_b, 1e-300), b + z * se_b)
    inverse_shape, inverse_scale = _gamma_mle(1.0 / beta)
    log_beta = np.log(beta)
    classes = {
        "chi-squared": _class_fit("chi-squared", chi_squared_beta(c, b), {"c": c, "b": b}, beta),
        "inverse chi-squared": _class_fit(
            "inverse chi-squared",
            inverse_chi_squared_beta(2 * inverse_shape, 1 / (inverse_shape * inverse_scale)),
            {"n": 2 * inverse_shape, "beta_mean_inverse": 1 / (inverse_shape * inverse_scale)},
            beta,
        ),
        "log-normal": _class_fit(
            "log-normal",
            log_normal_beta(math.exp(log_beta.mean()), float(log_beta.std())),
            {"beta_median": math.exp(log_beta.mean()), "log_width": float(log_beta.std())},
            beta,
        ),
    }
    preferred = min(classes, key=lambda name: classes[name].aic)
    tau_u = _integrated_time(standard)
    long_enough = [s for s in beta_per_series if s.size >= 2]
    if not long_enough:
        raise ValueError(
            "superstatistics_from_series: every series holds a single window; beta's "
            "correlation time needs series of at least 2 windows"
        )
    tau_beta = chosen * _integrated_time(long_enough)
    ratio = tau_beta / tau_u
    holds = ratio >= SEPARATION_RATIO
    noise_c = 0.5 * (chosen - 1)
    statement = f"window T = {chosen} samples"
    if not (from_kurtosis or window is not None):
        statement += " (the mean local kurtosis never reached 3: longest window tried)"
    statement += (
        f"; u decorrelates in {tau_u:.3g} samples, beta in {tau_beta:.3g} samples "
        f"(ratio {ratio:.3g}): "
    )
    if holds:
        statement += "the time-scale separation holds."
    else:
        statement += (
            "the time-scale separation superstatistics needs does NOT hold "
            f"(ratio < {SEPARATION_RATIO:g})."
        )
    if c_interval[1] >= noise_c:
        statement += (
            f" c = {c:.3g} reaches (T - 1)/2 = {noise_c:.3g}, the value of a constant beta: "
            "no fluctuation of beta is resolved."
        )
    q_low = q_from_c(c_interval[1])
    q_high = q_from_c(c_interval[0])
    return SuperstatisticsEstimate(
        window=chosen,
        window_from_kurtosis=from_kurtosis,
        windows=windows,
        mean_kurtosis=kurtosis,
        beta=beta,
        c=c,
        c_interval=c_interval,
        b=b,
        b_interval=b_interval,
        q=q_from_c(c),
        q_interval=(q_low, q_high),
        confidence=confidence,
        noise_c=noise_c,
        classes=classes,
        preferred_class=preferred,
        increment_correlation_time=tau_u,
        beta_correlation_time=tau_beta,
        separation_ratio=ratio,
        separation_holds=holds,
        statement=statement,
    )
