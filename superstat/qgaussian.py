"""The q-Gaussian (Tsallis) distribution as a :class:`scipy.stats.rv_continuous`.

Convention: the standard density is ``f(x; q) = e_q(-x^2/2) / Z_q`` with the q-exponential
``e_q(u) = [1 + (1 - q) u]_+^(1/(1 - q))`` (Eq. 4.7 with beta' = 1). So ``q = 1`` is the
standard normal and ``scale`` is its sigma, ``q = 2`` is a Cauchy, ``q < 1`` has compact
support ``|x| <= sqrt(2/(1 - q))`` and ``1 < q < 3`` is a rescaled Student t with
``nu = (3 - q)/(q - 1)`` degrees of freedom. The paper's Eq. 3.1,
``P(u) = (2/pi) / (1 + u^2)^2``, is ``qgaussian(1.5, scale=0.5)``.
"""

import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from numbers import Real

import numba
import numpy as np
from scipy import optimize, stats

from . import _checks, _kernels
from ._checks import InputError, InputTypeError
from ._threads import ThreadChoice

# Samples in one call of the generalised Box-Muller transform: bounded memory for any size.
_RVS_CHUNK = 1 << 20
# ln of the largest float: exp of more overflows.
_LOG_FLOAT_MAX = math.log(np.finfo(float).max)
# Points per block of the density: its temporaries stay in the core's cache.
_DENSITY_BLOCK = 1 << 15
#: The density's thread choice, one for each thread count numba's callers set.
_DENSITY_THREADS: dict[int, ThreadChoice] = {}
_POOLS: dict[int, ThreadPoolExecutor] = {}
# A forked child inherits the pools but not their threads: a task given to one would wait
# for ever (multiprocessing forks on Linux). The child starts its own.
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_POOLS.clear)
# p = 1/(q - 1) or m = 1/(1 - q) whose density needs no log and exp (_log_density_block).
_RATIONAL_POWERS = (1.0, 2.0, 3.0, 4.0)


def _valid_q(q):
    """The family's shapes: finite q < 3."""
    return np.isfinite(q) & (np.asarray(q) < 3.0)


def _q_prime(q):
    """Index of the q-logarithm in the generalised Box-Muller method (Thistleton et al. 2007)."""
    return (1.0 + q) / (3.0 - q)


def _q_log(u, q):
    """ln_q(u) = (u^(1-q) - 1)/(1 - q), continuous through q = 1 (inf where it overflows)."""
    one_minus_q = 1.0 - q
    log_u = np.log(u)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        scaled = np.expm1(one_minus_q * log_u) / one_minus_q
    return np.where(one_minus_q == 0.0, log_u, scaled)


def _log_far_radius(u, q_prime):
    """ln sqrt(-2 ln_q'(u)) where ln_q'(u) overflows (q' > 1, u tiny): the draw fits in
    float64 long after the square of its radius does not (q >~ 2.8 reaches there)."""
    exponent = (1.0 - q_prime) * np.log(u)  # > 709: u^(1 - q') - 1 = e^exponent to all digits
    return 0.5 * (np.log(2.0 / (q_prime - 1.0)) + exponent)


def _integer_power(values: np.ndarray, power: int) -> None:
    """values**power in place, by multiplications (power 1..4)."""
    base = values.copy() if power == 3 else values
    if power >= 2:
        np.multiply(values, values, out=values)
    if power == 3:
        values *= base
    elif power == 4:
        np.multiply(values, values, out=values)


def _log_k_y2(x: np.ndarray, loc: float, scale: float, k: float) -> np.ndarray:
    """ln(k y^2), y = (x - loc)/scale, without forming y: ln|x - loc| - ln scale, finite where
    y or y^2 overflows (a tiny scale)."""
    with np.errstate(over="ignore"):
        distance = np.abs(np.subtract(x, loc))
    return math.log(k) + 2.0 * (np.log(distance) - math.log(scale))


def _log_density_block(x, out, regime, k, exponent, offset, loc, scale, exponentiate):
    """ln f (or f) of ``(x - loc)/scale`` into ``out``, by numpy's vectorised ufuncs.

    The same formulas as the kernels' ``_log_eq``: ``-p log1p(z)`` (heavy), ``-y^2/2``
    (normal), ``m log1p(-z)`` (compact, -inf outside the support), ``z = k y^2``; the
    density of a heavy q with p = 1/(q - 1) in 1..4 (q = 2, 3/2, 4/3, 5/4) is the rational
    ``(1/Z) / (1 + z)^p``, exact to p ulps, without a logarithm and an exponential.
    """
    y = x  # as it is for the standard law (scipy's generic path): two passes less
    with np.errstate(over="ignore"):  # y or y^2 beyond float64: the far tail, below
        if not (loc == 0.0 and scale == 1.0):
            y = np.subtract(x, loc, out=out)
            y /= scale
        np.multiply(y, y, out=out)
    # 1/(Z scale) itself must be finite (not for a scale below ~1e-308)
    rational = exponentiate and exponent in _RATIONAL_POWERS and -offset < _LOG_FLOAT_MAX
    if regime == _kernels.NORMAL:
        out *= -0.5
    elif regime == _kernels.HEAVY:
        out *= k
        if rational:
            out += 1.0
            with np.errstate(over="ignore"):  # (1 + z)^p = inf: refined below
                _integer_power(out, int(exponent))
            overflowed = np.isinf(out)
            np.divide(math.exp(-offset), out, out=out)
            if overflowed.any():
                # (1 + z)^p beyond float64 while 1/(Z scale) is huge (a scale of 1e-300):
                # the density e^(-p ln(k y^2) - offset), in logs, need not be 0
                log_z = _log_k_y2(x[overflowed], loc, scale, k)
                with np.errstate(under="ignore"):
                    out[overflowed] = np.exp(-exponent * log_z - offset)
            return
        np.log1p(out, out=out)
        out *= -exponent
        # y^2 overflows beyond |y| ~ 1e154, where ln(1 + z) is ln k + 2 ln|y| to all digits;
        # ln|y| = ln|x - loc| - ln scale, as y itself overflows for a tiny scale (1e160 at
        # scale 1e-150 read -inf)
        if np.fmin.reduce(out, initial=0.0) == -math.inf:
            with np.errstate(over="ignore"):
                huge = np.abs(np.subtract(x, loc)) / scale > _kernels._HUGE
            out[huge] = -exponent * _log_k_y2(x[huge], loc, scale, k)
    else:
        out *= k
        if rational:  # m = 1/(1 - q) = 1..4
            np.subtract(1.0, out, out=out)
            np.maximum(out, 0.0, out=out)  # outside the support
            _integer_power(out, int(exponent))
            out *= math.exp(-offset)
            return
        np.minimum(out, 1.0, out=out)  # z >= 1: outside the support, ln(0) = -inf
        np.negative(out, out=out)
        with np.errstate(divide="ignore"):
            np.log1p(out, out=out)
        out *= exponent
    out -= offset
    if exponentiate:
        np.exp(out, out=out)


def _log_density(x: np.ndarray, q: float, loc: float, scale: float, exponentiate: bool):
    """ln f or f of a float64 array, in cache-sized blocks, on one thread or numba's
    count, whichever its calls measure faster (``superstat._threads``)."""
    regime, k, exponent, log_z, _, _, _ = _kernels.constants(q)
    constants = (regime, k, exponent, log_z + math.log(scale), loc, scale, exponentiate)
    flat = x.ravel()
    out = np.empty(flat.size)
    starts = range(0, flat.size, _DENSITY_BLOCK)

    def block(start):
        stop = start + _DENSITY_BLOCK
        _log_density_block(flat[start:stop], out[start:stop], *constants)

    most = min(numba.get_num_threads(), len(starts))
    if most == 1:
        for start in starts:
            block(start)
        return out.reshape(x.shape)
    # numpy's ufuncs release the GIL; but beside a busy core the call waits for the
    # thread whose core was taken (2-4x one thread's time): the count is measured
    choice = _DENSITY_THREADS.get(most) or _DENSITY_THREADS.setdefault(most, ThreadChoice(most))
    threads, _ = choice.next()
    started = time.perf_counter()
    if threads > 1:
        # each thread an interleaved share of the blocks, on a pool kept between calls:
        # a pool made per call, or one task a block, cost more than the second core gave
        # (1e6 points, idle cores: 2.9 ms against 1.1-2.3 ms on one thread)
        pool = _POOLS.get(threads) or _POOLS.setdefault(threads, ThreadPoolExecutor(threads))
        share = lambda first: [block(start) for start in starts[first::threads]]  # noqa: E731
        list(pool.map(share, range(threads)))
    else:
        for start in starts:
            block(start)
    choice.record(flat.size, time.perf_counter() - started)
    return out.reshape(x.shape)


def _density_kernel(exponentiate: bool):
    return lambda x, q, loc, scale: _log_density(x, q, loc, scale, exponentiate)


_pdf = _density_kernel(True)
_logpdf = _density_kernel(False)


class qgaussian_gen(stats.rv_continuous):
    r"""A q-Gaussian (Tsallis) continuous random variable.

    %(before_notes)s

    Notes
    -----
    The probability density function is

    .. math::

        f(x; q) = \frac{1}{Z_q} \left[1 - (1 - q) \frac{x^2}{2}\right]_+^{1/(1-q)}

    for ``q < 3``, with the normalisation ``Z_q``; ``q = 1`` is the normal distribution.
    The variance is ``2/(5 - 3q)`` for ``q < 5/3``, infinite for ``5/3 <= q < 2`` and
    undefined for ``q >= 2``, where the mean is undefined too.

    All methods are closed forms: Student-t / Beta incomplete-beta functions for the cdf,
    sf and quantiles, each tail computed from its own small argument, and elementary
    functions where nu = (3 - q)/(q - 1) is 1, 2 or 3 (q = 2, 5/3, 3/2); the generalised
    Box-Muller transform of Thistleton, Marsh, Nelson & Tsallis (2007) for sampling.

    Calls with a scalar ``q``, ``loc`` and ``scale`` and an ndarray ``x`` go straight to
    parallel numba kernels (the density: numpy's vectorised ufuncs, in blocks on numba's
    thread count); anything else uses scipy's generic broadcasting.

    %(after_notes)s

    %(example)s
    """

    def _shape_info(self):
        return [stats._distn_infrastructure._ShapeInfo("q", False, (-np.inf, 3.0), (False, False))]

    def _argcheck(self, q):
        return _valid_q(q)

    def _get_support(self, q):
        # An array even for a Python scalar q, where 2/(1 - 1.0) would raise.
        q = np.asarray(q, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            edge = np.where(q < 1.0, np.sqrt(2.0 / (1.0 - q)), np.inf)
        return -edge, edge

    # -- scipy's generic path: x and q arrive broadcast, usually with one q value -----------
    @staticmethod
    def _per_q(kernel, x, q, *flags):
        x, q = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(q, dtype=float))
        out = np.empty(x.shape)
        out[~_valid_q(q)] = np.nan  # scipy evaluates invalid shapes too (expect, entropy)
        for q_value in np.unique(q[_valid_q(q)]):
            selected = q == q_value
            out[selected] = kernel(np.ascontiguousarray(x[selected]), q_value, 0.0, 1.0, *flags)
        return out

    def _pdf(self, x, q):
        return self._per_q(_pdf, x, q)

    def _logpdf(self, x, q):
        return self._per_q(_logpdf, x, q)

    def _cdf(self, x, q):
        return self._per_q(_kernels.cdf, x, q, False)

    def _sf(self, x, q):
        return self._per_q(_kernels.cdf, x, q, True)

    def _ppf(self, p, q):
        return self._per_q(_kernels.ppf, p, q, False)

    def _isf(self, p, q):
        return self._per_q(_kernels.ppf, p, q, True)

    def _rvs(self, q, size=None, random_state=None):
        q = np.broadcast_to(np.asarray(q, dtype=float), size)
        flat_q = q.ravel()
        out = np.empty(flat_q.size)
        for start in range(0, flat_q.size, _RVS_CHUNK):
            part = flat_q[start : start + _RVS_CHUNK]
            # 1 - U lies in (0, 1]: ln_q' of it is finite.
            radius_u = 1.0 - random_state.random(part.size)
            angle_u = random_state.random(part.size)
            q_prime = _q_prime(part)
            radius = np.sqrt(-2.0 * _q_log(radius_u, q_prime))
            # Thistleton's variate has beta = 1/(3 - q); rescale to e_q(-x^2/2).
            with np.errstate(over="ignore"):  # inf: a draw beyond float64 (q near 3)
                draws = radius * np.cos(2.0 * np.pi * angle_u) * np.sqrt(2.0 / (3.0 - part))
            far = np.isinf(radius)
            if far.any():  # in logarithms: inf only where the draw itself is beyond float64
                cosine = np.cos(2.0 * np.pi * angle_u[far])
                log_size = (_log_far_radius(radius_u[far], q_prime[far]) + np.log(np.abs(cosine))
                            + 0.5 * np.log(2.0 / (3.0 - part[far])))  # fmt: skip
                with np.errstate(over="ignore"):
                    draws[far] = np.copysign(np.exp(log_size), cosine)
            out[start : start + part.size] = draws
        return out.reshape(q.shape)

    def _stats(self, q):
        q = np.asarray(q, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            mean = np.where(q < 2.0, 0.0, np.nan)
            variance = np.where(
                q < 5.0 / 3.0, 2.0 / (5.0 - 3.0 * q), np.where(q < 2, np.inf, np.nan)
            )
            skewness = np.where(q < 1.5, 0.0, np.nan)
            kurtosis = np.where(
                q < 1.4,
                6.0 * (q - 1.0) / (7.0 - 5.0 * q),
                np.where(q < 5.0 / 3.0, np.inf, np.nan),
            )
        return mean, variance, skewness, kurtosis

    def _entropy(self, q):
        q = np.asarray(q, dtype=float)
        entropy = np.vectorize(_kernels.entropy, otypes=[float])
        return np.where(_valid_q(q), entropy(np.where(_valid_q(q), q, 0.0)), np.nan)

    def _logcdf(self, x, q):
        return self._per_q(_kernels.logcdf, x, q, False)

    def _logsf(self, x, q):
        return self._per_q(_kernels.logcdf, x, q, True)

    def _fitstart(self, data, args=None):
        """Start of scipy's fit: q from a quantile ratio, robust to any tail weight.

        The default (q = 1, loc and scale from the moments) fails on heavy tails, where
        the sample moments diverge (a q = 2.9 fit ran away to loc ~ 5e35). Here q solves
        ``r(q) = ppf(0.95; q)/ppf(0.75; q)`` against the same ratio of the sample's
        half-ranges, loc is the median and scale matches the interquartile range.
        """
        if isinstance(data, stats.CensoredData):
            data = data._uncensor()
        data = np.asarray(data, dtype=float).ravel()
        low, quartile_low, centre, quartile_high, high = np.quantile(
            data, [0.05, 0.25, 0.5, 0.75, 0.95]
        )
        half_iqr = 0.5 * (quartile_high - quartile_low)
        if args is not None and len(args):
            q = float(args[0])
        elif half_iqr > 0.0:
            observed = 0.5 * (high - low) / half_iqr
            lowest, highest = _FITSTART_Q_RANGE
            ratio = lambda q: _quantile_ratio(q) - observed  # noqa: E731
            observed_in_range = ratio(lowest) < 0.0 < ratio(highest)
            if observed_in_range:
                q = optimize.brentq(ratio, lowest, highest, xtol=1e-6)
            else:
                q = lowest if ratio(lowest) >= 0.0 else highest
        else:
            q = 1.0
        quartile = float(_kernels.ppf(np.array([0.75]), q, 0.0, 1.0, False)[0])
        scale = half_iqr / quartile if half_iqr > 0.0 else float(np.std(data)) or 1.0
        if q < 1.0:  # every point inside the compact support, or the likelihood is 0
            edge = math.sqrt(2.0 / (1.0 - q))
            scale = max(scale, 1.01 * float(np.max(np.abs(data - centre))) / edge)
        return (q, float(centre), scale)

    # -- the fast path: plain arrays and scalar parameters skip scipy's machinery ----------
    def _fast(self, x, args, kwds):
        if kwds.keys() - {"q", "loc", "scale"} or len(args) > 3:
            return None
        names = ("q", "loc", "scale")
        values = dict(zip(names, args, strict=False))
        if values.keys() & kwds.keys():
            return None
        values.update(kwds)
        q = values.get("q")
        loc = values.get("loc", 0.0)
        scale = values.get("scale", 1.0)
        if not all(isinstance(v, Real) and math.isfinite(v) for v in (q, loc, scale)):
            return None
        # a scalar too: scipy's path standardises it in float64 first, where (x - loc)/scale
        # overflows (1e160 at scale 1e-150: -inf)
        if isinstance(x, Real) and not isinstance(x, bool | np.bool_):
            x = np.asarray(x, dtype=np.float64)
        if not (q < 3.0 and scale > 0.0) or not isinstance(x, np.ndarray):
            return None
        if x.dtype != np.float64:
            if x.dtype.kind not in "iuf":
                return None
            x = x.astype(np.float64)
        # 0-d input: the kernels run on shape (1,) (one compiled signature), a scalar returns.
        return np.ascontiguousarray(x.reshape(x.shape or (1,))), float(q), float(loc), float(scale)

    def _evaluate(self, method, kernel, flags, x, args, kwds):
        """Validate the types, then the numba kernel (fast path) or scipy's generic one."""
        where = f"qgaussian.{method}"
        _checks.real_values(where, _FIRST_ARGUMENT[method], x)
        for name, value in zip(("q", "loc", "scale"), args, strict=False):
            _checks.real_values(where, name, value)
        for name, value in kwds.items():
            _checks.real_values(where, name, value)
        fast = self._fast(x, args, kwds)
        if fast is None:
            try:
                return getattr(super(), method)(x, *args, **kwds)
            except ValueError as error:
                if "broadcast" not in str(error):
                    raise
                raise InputError(
                    f"qgaussian.{method}: {_FIRST_ARGUMENT[method]}, q, loc and scale must "
                    f"broadcast to one shape ({error})"
                ) from None
        out = kernel(*fast, *flags)
        return out[0] if np.ndim(x) == 0 else out

    def pdf(self, x, *args, **kwds):
        return self._evaluate("pdf", _pdf, (), x, args, kwds)

    def logpdf(self, x, *args, **kwds):
        return self._evaluate("logpdf", _logpdf, (), x, args, kwds)

    def cdf(self, x, *args, **kwds):
        return self._evaluate("cdf", _kernels.cdf, (False,), x, args, kwds)

    def sf(self, x, *args, **kwds):
        return self._evaluate("sf", _kernels.cdf, (True,), x, args, kwds)

    def logcdf(self, x, *args, **kwds):
        return self._evaluate("logcdf", _kernels.logcdf, (False,), x, args, kwds)

    def logsf(self, x, *args, **kwds):
        return self._evaluate("logsf", _kernels.logcdf, (True,), x, args, kwds)

    # scipy names the probability of ppf/isf ``q``, which is this family's shape. Here the
    # probability is always the first positional argument and the keyword ``q`` always the
    # shape; scipy's median, interval and frozen methods pass the probability by position.
    def ppf(self, *args, **kwds):
        probability, args = _probability_and_shape("ppf", args, kwds)
        return self._evaluate("ppf", _kernels.ppf, (False,), probability, args, kwds)

    def isf(self, *args, **kwds):
        probability, args = _probability_and_shape("isf", args, kwds)
        return self._evaluate("isf", _kernels.ppf, (True,), probability, args, kwds)

    def rvs(self, *args, **kwds):
        # scipy's own check says "all elements of broadcast shape must be non-negative"
        size = kwds.get("size")
        if size is not None:
            for n in size if isinstance(size, tuple | list) else (size,):
                _checks.integer("qgaussian.rvs", "size", n, 0)
        return super().rvs(*args, **kwds)

    def freeze(self, *args, **kwds):
        for name, value in zip(("q", "loc", "scale"), args, strict=False):
            _checks.real_values("qgaussian", name, value)
        for name, value in kwds.items():
            _checks.real_values("qgaussian", name, value)
        frozen = super().freeze(*args, **kwds)
        q = frozen.args[0] if frozen.args else frozen.kwds.get("q")
        if q is None or not np.all(np.isfinite(q) & (np.asarray(q) < 3.0)):
            raise InputError(f"qgaussian: the shape parameter q must be finite and < 3, got {q!r}")
        # a frozen law is made to be used: nan in every method would be a silent failure
        loc = frozen.kwds.get("loc", frozen.args[1] if len(frozen.args) > 1 else 0.0)
        scale = frozen.kwds.get("scale", frozen.args[2] if len(frozen.args) > 2 else 1.0)
        if not np.all(np.isfinite(loc)):
            raise InputError(f"qgaussian: loc must be finite, got loc={loc!r}")
        if not np.all(np.isfinite(scale) & (np.asarray(scale) > 0.0)):
            raise InputError(f"qgaussian: scale must be finite and > 0, got scale={scale!r}")
        return frozen


_FIRST_ARGUMENT = dict.fromkeys(("pdf", "logpdf", "cdf", "sf", "logcdf", "logsf"), "x")
_FIRST_ARGUMENT.update(ppf="probability", isf="probability")
# q searched by _fitstart; beyond 2.95 the quantile ratio exceeds any sample's resolution.
_FITSTART_Q_RANGE = (-10.0, 2.95)


def _quantile_ratio(q: float) -> float:
    """ppf(0.95; q)/ppf(0.75; q) of the standard q-Gaussian, increasing in q."""
    upper, quartile = _kernels.ppf(np.array([0.95, 0.75]), q, 0.0, 1.0, False)
    return float(upper / quartile)


def _probability_and_shape(method: str, args: tuple, kwds: dict) -> tuple:
    """Split ppf/isf arguments: the probability first by position, the shape q by keyword."""
    if not args:
        raise InputTypeError(
            f"qgaussian.{method}: pass the probability as the first positional argument "
            "(the keyword q is the shape)"
        )
    probability, shapes = args[0], args[1:]
    if "q" in kwds:
        if shapes:
            raise InputTypeError(
                f"qgaussian.{method}: the shape q given both by position and keyword"
            )
        shapes = (kwds.pop("q"),)
    return probability, shapes


qgaussian = qgaussian_gen(name="qgaussian", shapes="q")


def unit_variance_scale(q: float) -> float:
    """The ``scale`` that gives ``qgaussian(q)`` unit variance: sqrt((5 - 3q)/2), for q < 5/3."""
    q = _checks.in_range(
        "unit_variance_scale",
        "q",
        q,
        -math.inf,
        5.0 / 3.0,
        note="the variance is finite only for q < 5/3",
    )
    return math.sqrt((5.0 - 3.0 * q) / 2.0)


def tsallis_entropy(q: float, scale: float = 1.0) -> float:
    """Tsallis entropy ``S_q = (1 - int f^q dx)/(q - 1)`` of ``qgaussian(q, scale=scale)``.

    With ``int f^q dx = (3 - q)/2 (scale Z_q)^(1 - q)`` (closed form, both regimes) and
    ``L = ln(scale Z_q)``, ``S_q = -expm1(-(q - 1) L)/(q - 1) + exp(-(q - 1) L)/2``, which is
    continuous through q = 1, where it is the Shannon entropy ``L + 1/2``. Where the value
    lies beyond the float range (e.g. q = 2.9, scale = 1e-300) it is returned as the
    infinity of its sign, like a quantile beyond the float range.
    """
    q = _checks.in_range("tsallis_entropy", "q", q, -math.inf, 3.0)
    scale = _checks.positive("tsallis_entropy", "scale", scale)
    log_width = math.log(scale) + _kernels.log_normalisation(q)
    epsilon = q - 1.0
    if epsilon == 0.0:
        return log_width + 0.5
    exponent = -epsilon * log_width
    if exponent > _LOG_FLOAT_MAX:
        # S_q = exp(exponent) (1/2 - 1/epsilon) beyond the float range: its signed infinity
        return math.copysign(math.inf, 0.5 - 1.0 / epsilon)
    return -math.expm1(exponent) / epsilon + 0.5 * math.exp(exponent)
