"""numba kernels behind :mod:`superstat.qgaussian`.

The standard q-Gaussian is ``f(y; q) = e_q(-y^2/2) / Z_q`` with
``e_q(u) = [1 + (1 - q) u]_+^(1/(1 - q))``. With ``z = |1 - q| y^2 / 2`` it has three regimes:

* ``q > 1`` (heavy): ``e_q = (1 + z)^(-p)``, ``p = 1/(q - 1)``; a Student t with
  ``nu = (3 - q)/(q - 1)`` degrees of freedom, rescaled by ``sqrt(2/(3 - q))``.
* ``q = 1`` (normal): ``e_q = exp(-y^2/2)``.
* ``q < 1`` (compact): ``e_q = (1 - z)_+^m``, ``m = 1/(1 - q)``; ``y^2 / a^2`` with
  ``a^2 = 2/(1 - q)`` is Beta(1/2, m + 1).

Every tail probability is written as an incomplete beta function whose argument is small
where the probability is small, so both far tails keep full relative precision and the
upper tail is never ``1 - cdf``:

* heavy: ``P(Y < -y) = I_w(nu/2, 1/2) / 2`` with ``w = 1/(1 + z)``, or equivalently
  ``(1 - I_v(1/2, nu/2)) / 2`` with ``v = z/(1 + z)``;
* compact: ``P(Y < -y) = (1 - I_z(1/2, m + 1)) / 2 = I_(1 - z)(m + 1, 1/2) / 2``.

Where nu = 1, 2, 3 (q = 2, 5/3 and the paper's 3/2) the Student-t cdf and quantile are
elementary, and these closed forms replace scipy's stdtr and stdtrit. The density itself is
not a numba kernel: numpy's SIMD log1p and exp beat scalar libm calls in a loop
(docs/performance.md), so :mod:`superstat.qgaussian` evaluates it with numpy.
"""

import math

import numpy as np
from numba import njit, prange

from ._special import (
    betainc,
    betaincc,
    betainccinv,
    betaincinv,
    digamma_difference,
    log_gamma_ratio,
    log_ndtr,
    ndtri,
    stdtr,
    stdtrit,
)

HEAVY, NORMAL, COMPACT = 1, 0, -1
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_SQRT_HALF = math.sqrt(0.5)
_SQRT2 = math.sqrt(2.0)
_SQRT3 = math.sqrt(3.0)
# nu/2 of the Student t laws with elementary cdf and quantile: nu = 1 (q = 2), 2 (q = 5/3),
# 3 (q = 3/2). A shape within this many ulps of one of them is taken as it: 5/3 in float64
# gives nu/2 = 1 - 1.1e-16, a difference in nu far below what the float q itself carries.
_CLOSED_SHAPES = (0.5, 1.0, 1.5)
_SNAP_ULPS = 4.0
# Below this phi the t3 quantile is the series inversion of phi - sin(phi) (error phi^6/25200).
_SERIES_PHI = 1e-3
_INVERSE_ODD_FACTORIALS = tuple(1.0 / math.factorial(2 * n + 3) for n in range(9))
# Beyond this |y| the square would lose range; ln(1 + z) is ln z to all digits long before.
_HUGE = 1e100
# Below this w = 1/(1 + z) the O(w) correction to the far-tail leading term is under 1e-17.
_TINY_W = 1e-17
# Tail probabilities from which scipy's stdtrit is used unchecked (see _tail_quantile).
_TRUST_STDTRIT = 1e-30
# Where 1 - I loses more than three digits, the complement is computed directly instead.
_CANCELLATION = 1e-3
# Above this a tail probability is a normal float of full precision: its log is taken as is.
_LOG_DIRECT = 1e-290
# The far-tail series of _log_lower_tail stops at this relative size of its terms.
_SERIES_TOLERANCE = 1e-17


@njit(cache=True)
def constants(q: float) -> tuple[int, float, float, float, float, float, float]:
    """Per-q constants: (regime, k, exponent, log Z_q, beta shape, switch tail, log tail coef).

    ``z = k y^2``; ``exponent`` is p or m; ``beta shape`` is nu/2 (heavy) or m + 1
    (compact); ``switch tail`` is the tail probability where the quantile changes
    formulation (z = 1 heavy, z = 1/2 compact); ``log tail coef`` is ln(a B(a, 1/2)) of
    the far tail ``I_x(a, 1/2) = x^a / (a B(a, 1/2)) (1 + O(x))``, with a = nu/2, x = w
    (heavy) or a = m + 1, x = 1 - z (compact).
    """
    if q == 1.0:
        return NORMAL, 0.5, 0.0, _LOG_SQRT_2PI, 0.0, 0.0, 0.0
    if q > 1.0:
        p = 1.0 / (q - 1.0)
        # nu/2 = p - 1/2, formed without cancelling near q = 3 (3 - q is exact there).
        shape = (3.0 - q) / (2.0 * (q - 1.0))
        # Z = sqrt(2 pi p) Gamma(p - 1/2) / Gamma(p), the Student-t normalisation
        for closed in _CLOSED_SHAPES:
            if abs(shape - closed) <= _SNAP_ULPS * 2.2e-16 * closed:
                shape = closed
        log_z = _LOG_SQRT_2PI + log_gamma_ratio(p, -0.5, shape)
        switch = 0.5 * betainc(shape, 0.5, 0.5)
        log_coef = 0.5 * math.log(math.pi * shape) - log_gamma_ratio(shape, 0.5, shape + 0.5)
        return HEAVY, 0.5 * (q - 1.0), p, log_z, shape, switch, log_coef
    m = 1.0 / (1.0 - q)
    # Z = sqrt(2 m) sqrt(pi) Gamma(m + 1) / Gamma(m + 3/2)
    ratio = log_gamma_ratio(m + 1.0, 0.5, m + 1.5)
    log_z = _LOG_SQRT_2PI - ratio - 0.5 * math.log1p(1.0 / m)
    switch = 0.5 * betaincc(0.5, m + 1.0, 0.5)
    log_coef = 0.5 * math.log(math.pi * (m + 1.0)) - ratio
    return COMPACT, 0.5 * (1.0 - q), m, log_z, m + 1.0, switch, log_coef


@njit(cache=True, inline="always")
def _log_eq(y: float, regime: int, k: float, exponent: float) -> float:
    """ln e_q(-y^2/2)."""
    if regime == NORMAL:
        return -0.5 * y * y
    ay = abs(y)
    if regime == HEAVY:
        if ay > _HUGE:
            return -exponent * (math.log(k) + 2.0 * math.log(ay))
        return -exponent * math.log1p(k * ay * ay)
    z = k * ay * ay
    if z >= 1.0:
        return -math.inf
    return exponent * math.log1p(-z)


@njit(cache=True, inline="always")
def _phi_minus_sin(phi: float) -> float:
    """phi - sin(phi) for 0 <= phi <= pi, to full relative precision (Taylor series below 1)."""
    if phi >= 1.0:
        return phi - math.sin(phi)
    # phi^3 sum_n (-phi^2)^n / (2n + 3)!: nine terms reach 1/19! < 1e-17.
    square = phi * phi
    total = 0.0
    for n in range(8, -1, -1):
        total = _INVERSE_ODD_FACTORIALS[n] - square * total
    return phi * square * total


@njit(cache=True)
def _t3_upper_quantile(tail: float) -> float:
    """The t > 0 with P(T3 < -t) = tail, 0 < tail < 1/2, for Student's t with 3 dof.

    The tail is ``(phi - sin phi)/(2 pi)`` with ``phi = 2 atan(sqrt3/t)``: Kepler's equation
    at eccentricity 1. In the tail its root starts from the series inversion
    ``phi = c + c^3/60 + c^5/1400`` (``c`` the cube root of ``12 pi tail``), which is the
    answer for small c, and is polished by Halley steps (phi - sin phi is convex on [0, pi]).
    Towards the centre (tail > 1/4) it is solved for ``psi = pi - phi`` instead,
    ``psi + sin psi = 2 pi (1/2 - tail)`` (1/2 - tail exact there), and ``t = sqrt3 tan(psi/2)``
    keeps its relative precision as t -> 0.
    """
    if tail > 0.25:
        target = 2.0 * math.pi * (0.5 - tail)
        half = 0.5 * target
        psi = half * (1.0 + half * half / 12.0)  # psi + sin psi = 2 psi - psi^3/6 + ...
        for _ in range(8):
            residual = psi + math.sin(psi) - target
            half_cos = math.cos(0.5 * psi)
            slope = 2.0 * half_cos * half_cos  # 1 + cos(psi)
            step = residual / (slope + 0.5 * residual * math.sin(psi) / slope)
            psi -= step
            if abs(step) <= 4e-16 * psi:
                break
        return _SQRT3 * math.tan(0.5 * psi)
    target = 2.0 * math.pi * tail
    c = (6.0 * target) ** (1.0 / 3.0)
    c -= (c - 6.0 * target / (c * c)) / 3.0  # pow's rounded 1/3 costs ln(x) eps: one Newton step
    square = c * c
    phi = c * (1.0 + square / 60.0 + square * square / 1400.0)
    if c >= _SERIES_PHI:
        phi = min(phi, math.pi)
        for _ in range(8):
            residual = _phi_minus_sin(phi) - target
            half_sin = math.sin(0.5 * phi)
            slope = 2.0 * half_sin * half_sin  # 1 - cos(phi), without cancelling
            step = residual / (slope - 0.5 * residual * math.sin(phi) / slope)
            phi -= step
            if abs(step) <= 4e-16 * phi:
                break
    return _SQRT3 / math.tan(0.5 * phi)


@njit(cache=True, inline="always")
def _lower_tail(y: float, regime: int, k: float, shape: float, log_coef: float) -> float:
    """P(Y < -|y|) for the standard q-Gaussian."""
    ay = abs(y)
    if regime == NORMAL:
        return 0.5 * math.erfc(ay * _SQRT_HALF)
    if regime == HEAVY:
        t = ay * math.sqrt(2.0 * k * shape)  # the Student-t variate, t^2 / nu = z
        # Closed forms, exact (in both far tails too) and several times faster than stdtr:
        if shape == 0.5:  # nu = 1, Cauchy (where stdtr also loses digits near the centre)
            return math.atan2(1.0, t) / math.pi
        if shape == 1.0:  # nu = 2: 1/2 - t/(2r) = 1/(r (r + t)), r = sqrt(2 + t^2)
            r = math.hypot(_SQRT2, t)
            return (1.0 / r) / (r + t)
        if shape == 1.5:  # nu = 3: (phi - sin phi)/(2 pi), phi = 2 atan(sqrt3/t)
            return _phi_minus_sin(2.0 * math.atan2(_SQRT3, t)) / (2.0 * math.pi)
        if ay > _HUGE:  # w < 1e-200: the leading term of the series is exact in float64
            return 0.5 * math.exp(-shape * (math.log(k) + 2.0 * math.log(ay)) - log_coef)
        return stdtr(2.0 * shape, -t)
    z = k * ay * ay
    if z >= 1.0:
        return 0.0
    if z >= 0.5:
        return 0.5 * betainc(shape, 0.5, 1.0 - z)
    # 1 - I_z(1/2, m + 1) is fast; where it cancels, the slower direct complement.
    complement = 1.0 - betainc(0.5, shape, z)
    if complement < _CANCELLATION:
        complement = betaincc(0.5, shape, z)
    return 0.5 * complement


@njit(cache=True)
def _log_lower_tail(y: float, regime: int, k: float, shape: float, log_coef: float) -> float:
    """ln P(Y < -|y|), finite wherever the tail itself underflows.

    Where the tail is below 1e-290 it is ``I_x(a, 1/2)/2`` (x = w heavy, 1 - z compact),
    written with Pfaff's transformation as
    ``x^a (1 - x)^(-1/2) / (a B(a, 1/2)) * 2F1(1, 1/2; a + 1; -x/(1 - x))``, and the
    hypergeometric series is summed in logarithms: there ``x/(1 - x)`` (= 1/z heavy) over
    a + 1 is small, so the series converges in a few terms (DLMF 15.12.2, large a).
    """
    ay = abs(y)
    if regime == NORMAL:
        return log_ndtr(-ay)
    tail = _lower_tail(y, regime, k, shape, log_coef)
    if tail >= _LOG_DIRECT:
        return math.log(tail)
    if regime == HEAVY:
        log_z = math.log(k) + 2.0 * math.log(ay)
        inverse_z = math.exp(-log_z)
        # x = w = 1/(1 + z); near q = 1 the tail underflows at z << 1, where ln z and
        # ln(1 + 1/z) cancel (and the error is multiplied by shape ~ 1/(q - 1))
        log_x = -math.log1p(math.exp(log_z)) if log_z < 0.0 else -(log_z + math.log1p(inverse_z))
        log_one_minus_x = -math.log1p(inverse_z)
        ratio = inverse_z  # x / (1 - x)
    else:
        z = k * ay * ay
        if z >= 1.0:
            return -math.inf
        log_x = math.log1p(-z)
        log_one_minus_x = math.log(z)
        ratio = (1.0 - z) / z
    total, term = 1.0, 1.0
    for n in range(200):
        term *= -(n + 0.5) / (shape + 1.0 + n) * ratio
        total += term
        if abs(term) < _SERIES_TOLERANCE * total:
            break
    return -math.log(2.0) + shape * log_x - 0.5 * log_one_minus_x - log_coef + math.log(total)


@njit(cache=True, inline="always")
def _tail_quantile(
    tail: float,
    regime: int,
    k: float,
    exponent: float,
    log_z: float,
    shape: float,
    switch: float,
    log_coef: float,
) -> float:
    """The y >= 0 with P(Y < -y) = tail, for 0 <= tail <= 1/2."""
    if tail <= 0.0:
        return math.inf if regime != COMPACT else math.sqrt(1.0 / k)
    if tail == 0.5:
        return 0.0
    if regime == NORMAL:
        return -ndtri(tail)
    if regime == HEAVY:
        t_per_y = math.sqrt(2.0 * k * shape)
        if shape == 0.5:  # nu = 1, Cauchy: cot(pi tail), from 1/2 - tail (exact) near the centre
            if tail > 0.25:
                return math.tan(math.pi * (0.5 - tail)) / t_per_y
            return 1.0 / (math.tan(math.pi * tail) * t_per_y)
        if shape == 1.0:  # nu = 2: t = (1 - 2 tail)/sqrt(2 tail (1 - tail))
            return (1.0 - 2.0 * tail) / math.sqrt(2.0 * tail * (1.0 - tail)) / t_per_y
        if shape == 1.5:  # nu = 3
            return _t3_upper_quantile(tail) / t_per_y
        # scipy's stdtrit is fast, and exact in the bulk, but wrong (even +inf, or huge and
        # finite) in far tails: there its answer is checked against stdtr and, if off, the
        # incomplete-beta inverse is polished by Newton steps on ln P(Y < -y).
        t = -stdtrit(2.0 * shape, tail)
        trusted = tail >= _TRUST_STDTRIT and t < _HUGE
        if trusted or abs(stdtr(2.0 * shape, -t) - tail) <= 1e-13 * tail:
            return t / t_per_y
        if tail >= switch:  # z <= 1: solve for v = z/(1 + z)
            v = betainccinv(0.5, shape, 2.0 * tail)
            y = math.sqrt(v / (1.0 - v) / k)
        else:
            w = betaincinv(shape, 0.5, 2.0 * tail)
            if w < _TINY_W:
                # Far tail, where w can underflow: invert the leading term in logarithms;
                # exact there, and a quantile beyond the float range is honestly inf.
                log_w = (math.log(2.0 * tail) + log_coef) / shape
                return math.exp(-0.5 * (log_w + math.log(k)))
            y = math.sqrt((1.0 - w) / w / k)
        log_tail = math.log(tail)
        for _ in range(2):
            tail_y = _lower_tail(y, regime, k, shape, log_coef)
            density = math.exp(_log_eq(y, regime, k, exponent) - log_z)
            if not (tail_y > 0.0 and density > 0.0):
                break
            y += (math.log(tail_y) - log_tail) * tail_y / density
        return y
    if tail >= switch:  # z <= 1/2
        z = betainccinv(0.5, shape, 2.0 * tail)
    else:
        z = 1.0 - betaincinv(shape, 0.5, 2.0 * tail)
    return math.sqrt(z / k)


@njit(cache=True, parallel=True)
def cdf(x, q, loc, scale, upper):
    """cdf, or the survival function when ``upper``; each from its own small tail."""
    regime, k, _, _, shape, _, log_coef = constants(q)
    flat = x.ravel()
    out = np.empty(flat.size)
    for i in prange(flat.size):
        y = (flat[i] - loc) / scale
        if upper:
            y = -y
        tail = _lower_tail(y, regime, k, shape, log_coef)
        out[i] = tail if y < 0.0 else (1.0 - tail if y >= 0.0 else math.nan)
    return out.reshape(x.shape)


@njit(cache=True, parallel=True)
def logcdf(x, q, loc, scale, upper):
    """ln cdf, or ln sf when ``upper``: the near side by log1p, the far side in logarithms."""
    regime, k, _, _, shape, _, log_coef = constants(q)
    flat = x.ravel()
    out = np.empty(flat.size)
    for i in prange(flat.size):
        y = (flat[i] - loc) / scale
        if upper:
            y = -y
        if y < 0.0:
            out[i] = _log_lower_tail(y, regime, k, shape, log_coef)
        elif y >= 0.0:
            out[i] = math.log1p(-_lower_tail(y, regime, k, shape, log_coef))
        else:
            out[i] = math.nan
    return out.reshape(x.shape)


@njit(cache=True, parallel=True)
def ppf(probability, q, loc, scale, upper):
    """Quantile function, or the inverse survival function when ``upper``."""
    regime, k, exponent, log_z, shape, switch, log_coef = constants(q)
    flat = probability.ravel()
    out = np.empty(flat.size)
    for i in prange(flat.size):
        prob = flat[i]
        if not (0.0 <= prob <= 1.0):
            out[i] = math.nan
            continue
        # 1 - prob is exact for prob >= 1/2 (Sterbenz), so no tail information is lost.
        if prob <= 0.5:
            y = -_tail_quantile(prob, regime, k, exponent, log_z, shape, switch, log_coef)
        else:
            y = _tail_quantile(1.0 - prob, regime, k, exponent, log_z, shape, switch, log_coef)
        out[i] = loc + scale * (-y if upper else y)
    return out.reshape(probability.shape)


@njit(cache=True)
def entropy(q: float) -> float:
    """Differential (Shannon) entropy of the standard q-Gaussian, -E[ln f]."""
    regime, _, exponent, log_z, shape, _, _ = constants(q)
    if regime == NORMAL:
        return log_z + 0.5
    # shape = p - 1/2 (heavy) or m + 1 (compact), formed without cancelling near q = 3
    # E[ln(1 + z)] = psi(p) - psi(p - 1/2) for the Student-t form;
    # E[ln(1 - z)] = psi(m + 1) - psi(m + 3/2) for z ~ Beta(1/2, m + 1).
    return log_z + exponent * digamma_difference(shape, 0.5)


@njit(cache=True)
def log_normalisation(q: float) -> float:
    """ln Z_q of the standard q-Gaussian."""
    return constants(q)[3]
