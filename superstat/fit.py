"""Fits of displacement samples: q-Gaussian MLE with profile-likelihood intervals, the
parameter-free test against Eq. 3.1, model comparison with a Gaussian, log-binned PDFs.
"""

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit, prange
from scipy import optimize, stats

from . import _cache, _checks, _kernels
from ._checks import InputError
from .qgaussian import _FITSTART_Q_RANGE, qgaussian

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


# Box of the standardised fit: ln(scale / spread of the data) and loc in data spreads.
_LOG_SCALE_BOUND = 30.0
# Below this |(q - 1) u| the q-derivatives of ln e_q use their Taylor series (see _terms).
_SERIES_BELOW = 1e-2
# Beyond this |y| (standardised), y^2 would lose range: ln(1 + (q - 1) y^2/2) in logarithms.
_HUGE_Y = 1e150
# Step of the central differences of ln Z_q in q (a scalar function, exact to ~1e-16).
_Q_STEP = 1e-4
# (q, ln scale, loc) of the heavy start that reaches any far value (see fit_qgaussian).
_CAUCHY_START = np.array([2.0, 0.0, 0.0])
# Damped Newton: the largest number of steps, and the Newton decrement where it stops.
_NEWTON_STEPS = 200
_NEWTON_DECREMENT = 1e-14
# Points per block of the likelihood's parallel sums (fixed: see _terms).
_TERMS_BLOCK = 8192
# Series coefficients of d/de and d2/de2 of h = -ln(1 + e u)/e, over u^2 and u^3 (a = e u).
_SERIES_1 = tuple((-1.0) ** j * (j - 1) / j for j in range(2, 12))
_SERIES_2 = tuple((-1.0) ** j * (j - 1) * (j - 2) / j for j in range(3, 13))


@njit(cache=True)
def _block_terms(x, epsilon, log_scale, loc, free_loc, out):
    """Into ``out``: the sum over ``x`` of h = ln e_q(-y^2/2), y = (x - loc)/scale, with
    its gradient and Hessian in (q, ln scale, loc) (value, g_q, g_s, g_m, h_qq, h_qs, h_qm,
    h_ss, h_sm, h_mm); False if a point lies outside a q < 1 support, or where its density
    is 0 in float64 (q = 1 exactly, |y| beyond 1.3e154: y^2/2 overflows).

    With u = y^2/2, a = (q - 1) u: ``h = -ln(1 + a)/(q - 1)``, ``dh/du = -1/(1 + a)``,
    ``d2h/du2 = (q - 1)/(1 + a)^2``, ``d2h/dq du = u/(1 + a)^2`` and
    ``dh/dq = (ln(1 + a) - a/(1 + a))/(q - 1)^2``,
    ``d2h/dq2 = (-2 ln(1 + a) + 2a/(1 + a) + a^2/(1 + a)^2)/(q - 1)^3``, which cancel for
    small a: there their Taylor series in a (over u^2 and u^3; q = 1 included).
    """
    inverse_scale = math.exp(-log_scale)
    # scalar accumulators (kept in registers): value, gradient g_*, Hessian h_**
    total = g_q = g_s = g_m = h_qq = h_qs = h_qm = h_ss = h_sm = h_mm = 0.0
    for value in x:
        y = (value - loc) * inverse_scale
        if abs(y) > _HUGE_Y and epsilon > 0.0:
            # 1 + a = a to all digits: ln(1 + a) = ln a, a/(1 + a) = 1
            log_a = math.log(0.5 * epsilon) + 2.0 * math.log(abs(y))
            total -= log_a / epsilon
            g_q += (log_a - 1.0) / (epsilon * epsilon)
            g_s += 2.0 / epsilon
            h_qq += (3.0 - 2.0 * log_a) / epsilon**3
            h_qs -= 2.0 / (epsilon * epsilon)
            continue
        u = 0.5 * y * y
        if u == math.inf:  # q <= 1 (q > 1 took the branch above): ln L = -inf
            return False
        a = epsilon * u
        w = 1.0 + a
        if w <= 0.0:
            return False
        inverse_w = 1.0 / w
        if abs(a) < _SERIES_BELOW:
            h = -u if a == 0.0 else -u * (math.log1p(a) / a)
            first, second, power = 0.0, 0.0, 1.0
            for j in range(10):
                first += _SERIES_1[j] * power
                second += _SERIES_2[j] * power
                power *= a
            d_q = u * u * first
            d_qq = u * u * u * second
        else:
            # u^2/a^2 = 1/(q - 1)^2: no overflow of u^3 for far points
            log_w = math.log1p(a)
            inverse_epsilon = 1.0 / epsilon
            h = -log_w * inverse_epsilon
            ratio = a * inverse_w
            d_q = (log_w - ratio) * inverse_epsilon * inverse_epsilon
            d_qq = (-2.0 * log_w + 2.0 * ratio + ratio * ratio) * inverse_epsilon**3
        # dh/du = -1/w, d2h/du2 = (q - 1)/w^2, d2h/dq du = u/w^2; du/ds = -2u, d2u/ds2 = 4u
        d_uu = epsilon * inverse_w * inverse_w
        d_qu = u * inverse_w * inverse_w
        u_s = -2.0 * u
        total += h
        g_q += d_q
        g_s -= inverse_w * u_s
        h_qq += d_qq
        h_qs += d_qu * u_s
        h_ss += d_uu * u_s * u_s - 4.0 * inverse_w * u
        if free_loc:
            u_m = -y * inverse_scale  # du/dloc; d2u/dloc2 = 1/scale^2, d2u/ds dloc = -2 u_m
            g_m -= inverse_w * u_m
            h_qm += d_qu * u_m
            h_sm += d_uu * u_s * u_m + 2.0 * inverse_w * u_m
            h_mm += d_uu * u_m * u_m - inverse_w * inverse_scale * inverse_scale
    out[0], out[1], out[2], out[3], out[4] = total, g_q, g_s, g_m, h_qq
    out[5], out[6], out[7], out[8], out[9] = h_qs, h_qm, h_ss, h_sm, h_mm
    return True


@njit(cache=True, parallel=True)
def _terms(x, epsilon, log_scale, loc, free_loc):
    """:func:`_block_terms` of the data (value, gradient, Hessian; -inf outside a q < 1
    support), summed over blocks of ``_TERMS_BLOCK`` points in parallel and then in block
    order: the blocks are fixed, so the sums do not depend on the thread count."""
    blocks = max(1, (x.size + _TERMS_BLOCK - 1) // _TERMS_BLOCK)
    sums = np.zeros((blocks, 10))
    inside = np.ones(blocks, dtype=np.bool_)
    for b in prange(blocks):
        stop = min(x.size, (b + 1) * _TERMS_BLOCK)
        inside[b] = _block_terms(x[b * _TERMS_BLOCK : stop], epsilon, log_scale, loc,
                                 free_loc, sums[b])  # fmt: skip
    if not inside.all():
        return -math.inf, np.zeros(3), np.zeros((3, 3))
    s = np.zeros(10)
    for b in range(blocks):
        s += sums[b]
    gradient = np.array([s[1], s[2], s[3]])
    hessian = np.array([[s[4], s[5], s[6]], [s[5], s[7], s[8]], [s[6], s[8], s[9]]])
    return s[0], gradient, hessian


class _Likelihood:
    """ln L of standardised data in theta = (q, ln scale, loc), with gradient and Hessian.

    ``ln L = sum_i ln e_q(-y_i^2/2) - n ln Z_q - n ln scale``: the data sum analytically
    (``_terms``), ``ln Z_q`` (one scalar function of q) by central differences.
    """

    def __init__(self, sample: np.ndarray, free_loc: bool):
        self.sample, self.free_loc, self.n = sample, free_loc, sample.size
        # loc 0 (the centre) is inside, also where loc is held there
        self.lower = np.array([Q_MIN, -_LOG_SCALE_BOUND, min(float(sample.min()), 0.0)])
        self.upper = np.array([Q_MAX, _LOG_SCALE_BOUND, max(float(sample.max()), 0.0)])

    def __call__(self, theta):
        q, log_scale, loc = theta
        total, gradient, hessian = _terms(self.sample, q - 1.0, log_scale, loc, self.free_loc)
        if not (np.isfinite(gradient).all() and np.isfinite(hessian).all()):
            # q = 1 exactly (its series branch) and a point beyond ~1e77 spreads: d ln L/dq
            # ~ y^4/8 overflows (ln L itself may still be finite). No Newton step can be
            # taken from here, so the point is refused as if outside the support (a step to
            # it is declined, a start there skipped)
            total = -math.inf
        if total == -math.inf:
            return total, gradient, hessian
        h = min(_Q_STEP, 0.5 * (3.0 - q))
        middle = _kernels.log_normalisation(q)
        above = _kernels.log_normalisation(q + h)
        below = _kernels.log_normalisation(q - h)
        total -= self.n * (middle + log_scale)
        gradient[0] -= self.n * (above - below) / (2.0 * h)
        gradient[1] -= self.n
        hessian[0, 0] -= self.n * (above - 2.0 * middle + below) / (h * h)
        return total, gradient, hessian

    def feasible(self, theta):
        """theta with the scale raised, if a q < 1 support must cover every point."""
        q, log_scale, loc = theta
        if q >= 1.0:
            return theta
        reach = float(np.max(np.abs(self.sample - loc))) * math.sqrt(0.5 * (1.0 - q))
        needed = math.log(reach) + 1e-3 if reach > 0.0 else -_LOG_SCALE_BOUND
        return np.array([q, max(log_scale, needed), loc])

    def maximise(self, theta, free):
        """Damped (Levenberg-Marquardt) Newton ascent over the components ``free`` of theta,
        inside the box; returns (theta, ln L, Hessian, components resting on a bound)."""
        theta = np.clip(self.feasible(np.asarray(theta, dtype=float)), self.lower, self.upper)
        value, gradient, hessian = self(theta)
        if value == -math.inf:
            raise InputError("fit_qgaussian: no start of the search inside the support")
        damping = 0.0
        on_bound = np.zeros(3, dtype=bool)
        for _ in range(_NEWTON_STEPS):
            # a bound holds a component whose gradient pushes it out of the box
            on_bound = ((theta <= self.lower) & (gradient < 0)) | (
                (theta >= self.upper) & (gradient > 0)
            )
            moving = free & ~on_bound
            if not moving.any():
                break
            g = gradient[moving]
            curvature = -hessian[np.ix_(moving, moving)]
            step = None
            while step is None:
                try:
                    shifted = curvature + damping * np.diag(np.abs(np.diag(curvature)) + 1.0)
                    factor = np.linalg.cholesky(shifted)
                    step = np.linalg.solve(factor.T, np.linalg.solve(factor, g))
                    if not np.all(np.isfinite(step)):
                        raise np.linalg.LinAlgError
                except np.linalg.LinAlgError:
                    damping = max(10.0 * damping, 1e-3)
            decrement = float(g @ step)
            trial = theta.copy()
            trial[moving] += step
            trial = np.clip(trial, self.lower, self.upper)
            trial_value, trial_gradient, trial_hessian = self(trial)
            if trial_value >= value - 1e-12 * abs(value):
                converged = decrement <= _NEWTON_DECREMENT * max(1.0, abs(value))
                theta, value, gradient, hessian = trial, trial_value, trial_gradient, trial_hessian
                damping = 0.0 if damping <= 1e-3 else 0.1 * damping
                if converged or np.all(np.abs(step) < 1e-13):
                    break
            else:
                damping = max(10.0 * damping, 1e-3)
                if damping > 1e12:
                    break
        return theta, value, hessian, on_bound & free


def _crossing(drop, at: float, step: float, limit: float, name: str) -> float:
    """The first x from ``at`` towards ``limit`` where ``drop`` (< 0 at ``at``) turns > 0,
    by brentq in a bracket grown from ``step``; ``limit`` if it never does. An InputError
    naming the parameter ``name`` if ``drop`` is not below 0 where it must be (a profile
    maximum the search could not return to) or is NaN."""
    inner, outer = at, at + step
    while (limit - outer) * math.copysign(1.0, step) > 0 and drop(outer) < 0:
        inner, outer = outer, outer + step
        step *= 2.0
    if (limit - outer) * math.copysign(1.0, step) <= 0:
        outer = limit
        if drop(limit) < 0:
            return limit
    try:
        return optimize.brentq(drop, inner, outer, xtol=1e-7, rtol=1e-10)
    except ValueError:  # no sign change in the bracket
        raise InputError(
            f"fit_qgaussian: the profile likelihood of {name} does not fall below its "
            "maximum on either side of the estimate (a maximum the search could not return "
            "to): no interval; the values are far from any q-Gaussian"
        ) from None


def fit_qgaussian(
    values, *, loc: float | None = 0.0, confidence: float = 0.95, intervals: bool = True
) -> QGaussianFit:
    """Maximum-likelihood q, scale (and loc, when ``loc=None``) of a q-Gaussian.

    The fit is scale-free: it runs on ``(values - centre)/spread`` (centre: ``loc`` or the
    median, spread: the interquartile range over 1.349, or the standard deviation) and its
    scale, loc and log-likelihood are mapped back, so ``values * c`` gives the same q for
    every c > 0 down to the float range. The maximum is found by damped Newton steps on the
    analytic score and Hessian in (q, ln scale, loc) inside the box q in [Q_MIN, Q_MAX];
    an estimate on a bound of that box (the likelihood still growing at its edge, as for
    values concentrated on a few points or more uniform than q = Q_MIN) is refused.

    Intervals are profile-likelihood intervals: the parameter values where twice the drop of
    the profiled log-likelihood reaches the chi-squared(1) quantile of ``confidence``
    (Wilks), found by brentq. Where the profile never falls that far before the search box's
    edge, the interval is open on that side and says so: its bound is the end of the
    parameter's range, -inf or 3 for q (q < 3 for a normalisable law), 0 or inf for the scale
    (the box's edge, -10 or 2.95, would read like a measured bound).
    They are asymptotic; their measured coverage is in docs/superstat.md. With
    ``intervals=False`` only the estimates are computed (the profile searches are most of the
    cost: a jackknife or bootstrap of q needs the estimates alone) and both intervals are NaN.
    """
    sample = _sample(values, "fit_qgaussian")
    loc = None if loc is None else _checks.finite("fit_qgaussian", "loc", loc)
    confidence = _checks.in_range("fit_qgaussian", "confidence", confidence, 0.0, 1.0)
    intervals = _checks.flag("fit_qgaussian", "intervals", intervals)
    if np.ptp(sample) == 0.0:
        # every value equal: the likelihood grows without bound as scale -> 0
        raise InputError("fit_qgaussian: values has zero spread (all values equal)")
    free_loc = loc is None
    centre = float(np.median(sample)) if free_loc else float(loc)
    # spread from the centred values: values * 1e305 or * 1e-305 stay in range
    centred = sample - centre
    spread = float(stats.iqr(centred)) / 1.349 or float(np.std(centred)) or float(np.ptp(sample))
    standard = centred / spread
    likelihood = _Likelihood(standard, free_loc)
    free = np.array([True, True, free_loc])

    start_q, start_loc, start_scale = qgaussian._fitstart(standard)
    starts = [np.array([min(max(start_q, Q_MIN), Q_MAX), math.log(start_scale),
                        start_loc if free_loc else 0.0])]  # fmt: skip
    if not _FITSTART_Q_RANGE[0] < start_q < _FITSTART_Q_RANGE[1]:
        # no q-Gaussian has the sample's quantile ratio (a bimodal body, say): that start can
        # lie far from the maximum (q = -6.7 where it is at 1.06: ln L lower by 4.5e4),
        # so the Gaussian and the Cauchy are further starts and the highest maximum is kept
        # (a far outlier: the Gaussian's search ends on the scale bound, the Cauchy's finds
        # the heavy tail)
        starts += [np.array([1.0, 0.0, 0.0]), _CAUCHY_START]
    found = []
    for start in starts:
        try:
            found.append(likelihood.maximise(start, free))
        except InputError:  # no finite ln L there (see _Likelihood.__call__)
            pass
    if not found:
        # a compact start whose support cannot reach a far point: the Cauchy's reaches
        # every float64 (if it was among the starts, it raises here again: no fit)
        found.append(likelihood.maximise(_CAUCHY_START, free))
    theta, log_l, hessian, on_bound = max(found, key=lambda result: result[1])
    if on_bound.any():
        if on_bound[0] and theta[0] <= Q_MIN:
            why = f"more uniform than the q = {Q_MIN:g} q-Gaussian (compact, flat-topped)"
        else:
            why = "concentrated on a few points (q -> 3 and scale -> 0 make ln L unbounded)"
        names = " and ".join(np.array(["q", "scale", "loc"])[on_bound])
        raise InputError(
            f"fit_qgaussian: the maximum-likelihood {names} lies on the bound of the search "
            f"(q in [{Q_MIN:g}, {Q_MAX:g}], scale within e^{_LOG_SCALE_BOUND:g} of the values' "
            f"spread), where the likelihood still grows: the values are {why}; no q-Gaussian "
            "fits them"
        )
    if not intervals:
        return _fit_result(theta, log_l, spread, centre, sample.size, free_loc, confidence,
                           (math.nan, math.nan), (math.nan, math.nan))  # fmt: skip
    threshold = 0.5 * stats.chi2.ppf(confidence, 1)
    # Wald standard errors: the first brackets of the profile bounds
    covariance = np.linalg.inv(-hessian[np.ix_(free, free)])
    errors = np.sqrt(np.maximum(np.diag(covariance), 1e-30))

    def profile(index):
        """ln L maximised over the other components with component ``index`` held."""
        others = free.copy()
        others[index] = False
        # the nuisance optimum moves linearly with the held value, to first order
        slope = np.zeros(3)
        block = -hessian[np.ix_(others, others)]
        slope[others] = np.linalg.solve(block, hessian[others, index])

        def drop(value):
            guess = theta + slope * (value - theta[index])
            guess[index] = value
            return log_l - likelihood.maximise(guess, others)[1] - threshold

        return drop

    bounds = []
    for index, (low, high) in enumerate(((Q_MIN, Q_MAX), (theta[1] - 20.0, theta[1] + 20.0))):
        drop = profile(index)
        step = 1.5 * math.sqrt(2.0 * threshold) * errors[index]  # ~1.5 Wald half-widths
        name = ("q", "scale")[index]
        bounds.append(
            (
                _crossing(drop, theta[index], -step, low, name),
                _crossing(drop, theta[index], step, high, name),
            )
        )
    # a search that reached its box edge found no bound there: the interval is open
    (q_low, q_high), (log_scale_low, log_scale_high) = (
        (ends[0] if low == edges[0] else low, ends[1] if high == edges[1] else high)
        for (low, high), edges, ends in zip(
            bounds,
            ((Q_MIN, Q_MAX), (theta[1] - 20.0, theta[1] + 20.0)),
            ((-math.inf, 3.0), (-math.inf, math.inf)),
            strict=True,
        )
    )
    return _fit_result(theta, log_l, spread, centre, sample.size, free_loc, confidence,
                       (q_low, q_high), (log_scale_low, log_scale_high))  # fmt: skip


def _fit_result(theta, log_l, spread, centre, n, free_loc, confidence, q_bounds,
                log_scale_bounds) -> QGaussianFit:  # fmt: skip
    """The fit of the standardised values ``(x - centre)/spread`` mapped back to x."""
    log_l -= n * math.log(spread)
    parameters = 3 if free_loc else 2
    return QGaussianFit(
        q=float(theta[0]),
        scale=spread * math.exp(theta[1]),
        loc=centre + spread * float(theta[2]),
        q_interval=(float(q_bounds[0]), float(q_bounds[1])),
        scale_interval=tuple(spread * math.exp(b) for b in log_scale_bounds),
        confidence=confidence,
        log_likelihood=float(log_l),
        aic=2 * parameters - 2 * float(log_l),
        n=n,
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
    # the test is scale-free: work in units of a power of two near the largest |value|
    # (exact), so that values * 1e300 or * 1e-300 neither overflow nor underflow
    exponent = math.frexp(float(np.max(np.abs(sample))))[1]
    unit = math.ldexp(1.0, exponent)
    scaled = sample / unit
    mean, std = float(np.mean(scaled)), float(np.std(scaled, ddof=1))
    if std == 0.0:
        raise InputError("compare_to_equation_3_1: values has zero spread (all values equal)")
    statistic = float(_rescaled_ks_statistics(scaled[np.newaxis, :])[0])
    mean, std = mean * unit, std * unit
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
