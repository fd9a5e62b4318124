"""The q-Gaussian (Tsallis) distribution as a :class:`scipy.stats.rv_continuous`.

Convention: the standard density is ``f(x; q) = e_q(-x^2/2) / Z_q`` with the q-exponential
``e_q(u) = [1 + (1 - q) u]_+^(1/(1 - q))`` (Eq. 4.7 with beta' = 1). So ``q = 1`` is the
standard normal and ``scale`` is its sigma, ``q = 2`` is a Cauchy, ``q < 1`` has compact
support ``|x| <= sqrt(2/(1 - q))`` and ``1 < q < 3`` is a rescaled Student t with
``nu = (3 - q)/(q - 1)`` degrees of freedom. The paper's Eq. 3.1,
``P(u) = (2/pi) / (1 + u^2)^2``, is ``qgaussian(1.5, scale=0.5)``.
"""

import math
from numbers import Real

import numpy as np
from scipy import stats

from . import _kernels

# Samples in one call of the generalised Box-Muller transform: bounded memory for any size.
_RVS_CHUNK = 1 << 20


def _q_prime(q):
    """Index of the q-logarithm in the generalised Box-Muller method (Thistleton et al. 2007)."""
    return (1.0 + q) / (3.0 - q)


def _q_log(u, q):
    """ln_q(u) = (u^(1-q) - 1)/(1 - q), continuous through q = 1."""
    one_minus_q = 1.0 - q
    log_u = np.log(u)
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = np.expm1(one_minus_q * log_u) / one_minus_q
    return np.where(one_minus_q == 0.0, log_u, scaled)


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
    sf and quantiles, each tail computed from its own small argument; the generalised
    Box-Muller transform of Thistleton, Marsh, Nelson & Tsallis (2007) for sampling.

    Calls with a scalar ``q``, ``loc`` and ``scale`` and an ndarray ``x`` go straight to
    parallel numba kernels; anything else uses scipy's generic broadcasting.

    %(after_notes)s

    %(example)s
    """

    def _shape_info(self):
        return [stats._distn_infrastructure._ShapeInfo("q", False, (-np.inf, 3.0), (False, False))]

    def _argcheck(self, q):
        return np.isfinite(q) & (q < 3.0)

    def _get_support(self, q):
        with np.errstate(divide="ignore", invalid="ignore"):
            edge = np.where(q < 1.0, np.sqrt(2.0 / (1.0 - q)), np.inf)
        return -edge, edge

    # -- scipy's generic path: x and q arrive broadcast, usually with one q value -----------
    @staticmethod
    def _per_q(kernel, x, q, *flags):
        x, q = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(q, dtype=float))
        out = np.empty(x.shape)
        for q_value in np.unique(q):
            selected = q == q_value
            out[selected] = kernel(np.ascontiguousarray(x[selected]), q_value, 0.0, 1.0, *flags)
        return out

    def _pdf(self, x, q):
        return self._per_q(_kernels.pdf, x, q)

    def _logpdf(self, x, q):
        return self._per_q(_kernels.logpdf, x, q)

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
            radius = np.sqrt(-2.0 * _q_log(radius_u, _q_prime(part)))
            # Thistleton's variate has beta = 1/(3 - q); rescale to e_q(-x^2/2).
            out[start : start + part.size] = (
                radius * np.cos(2.0 * np.pi * angle_u) * np.sqrt(2.0 / (3.0 - part))
            )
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
        return np.vectorize(_kernels.entropy, otypes=[float])(q)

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
        if not (q < 3.0 and scale > 0.0) or not isinstance(x, np.ndarray):
            return None
        if x.dtype != np.float64:
            if x.dtype.kind not in "iuf":
                return None
            x = x.astype(np.float64)
        return np.ascontiguousarray(x), float(q), float(loc), float(scale)

    def pdf(self, x, *args, **kwds):
        fast = self._fast(x, args, kwds)
        return super().pdf(x, *args, **kwds) if fast is None else _kernels.pdf(*fast)

    def logpdf(self, x, *args, **kwds):
        fast = self._fast(x, args, kwds)
        return super().logpdf(x, *args, **kwds) if fast is None else _kernels.logpdf(*fast)

    def cdf(self, x, *args, **kwds):
        fast = self._fast(x, args, kwds)
        return super().cdf(x, *args, **kwds) if fast is None else _kernels.cdf(*fast, False)

    def sf(self, x, *args, **kwds):
        fast = self._fast(x, args, kwds)
        return super().sf(x, *args, **kwds) if fast is None else _kernels.cdf(*fast, True)

    def ppf(self, q, *args, **kwds):
        fast = self._fast(q, args, kwds)
        return super().ppf(q, *args, **kwds) if fast is None else _kernels.ppf(*fast, False)

    def isf(self, q, *args, **kwds):
        fast = self._fast(q, args, kwds)
        return super().isf(q, *args, **kwds) if fast is None else _kernels.ppf(*fast, True)

    def freeze(self, *args, **kwds):
        frozen = super().freeze(*args, **kwds)
        q = frozen.args[0] if frozen.args else frozen.kwds.get("q")
        if q is None or not np.all(np.isfinite(q) & (np.asarray(q) < 3.0)):
            raise ValueError(f"qgaussian: the shape parameter q must be finite and < 3, got {q!r}")
        return frozen


qgaussian = qgaussian_gen(name="qgaussian", shapes="q")


def unit_variance_scale(q: float) -> float:
    """The ``scale`` that gives ``qgaussian(q)`` unit variance: sqrt((5 - 3q)/2), for q < 5/3."""
    if not q < 5.0 / 3.0:
        raise ValueError(f"unit_variance_scale: the variance is finite only for q < 5/3, got q={q}")
    return math.sqrt((5.0 - 3.0 * q) / 2.0)


def tsallis_entropy(q: float, scale: float = 1.0) -> float:
    """Tsallis entropy ``S_q = (1 - int f^q dx)/(q - 1)`` of ``qgaussian(q, scale=scale)``.

    With ``int f^q dx = (3 - q)/2 (scale Z_q)^(1 - q)`` (closed form, both regimes) and
    ``L = ln(scale Z_q)``, ``S_q = -expm1(-(q - 1) L)/(q - 1) + exp(-(q - 1) L)/2``, which is
    continuous through q = 1, where it is the Shannon entropy ``L + 1/2``.
    """
    if not (math.isfinite(q) and q < 3.0):
        raise ValueError(f"tsallis_entropy: q must be finite and < 3, got {q}")
    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"tsallis_entropy: scale must be finite and > 0, got {scale}")
    log_width = math.log(scale) + _kernels.log_normalisation(q)
    epsilon = q - 1.0
    if epsilon == 0.0:
        return log_width + 0.5
    return -math.expm1(-epsilon * log_width) / epsilon + 0.5 * math.exp(-epsilon * log_width)
