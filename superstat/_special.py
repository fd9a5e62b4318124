"""Special functions callable from numba, and the stable differences the q-Gaussian needs.

scipy's incomplete beta functions (Boost) are bound as external symbols so that numba kernels
that call them can still be cached to disk: a ctypes pointer would make every kernel a
"dynamic global" and force a recompilation in each process.

The Gamma and digamma *differences* are written with Stirling series for large arguments:
near q = 1 the q-Gaussian's normalisation is ``lgamma(p - 1/2) - lgamma(p)`` with
``p = 1/(q - 1) ~ 1e12``, where the plain difference loses every digit.
"""

import math

import llvmlite.binding as llvm
from numba import njit, types
from numba.extending import get_cython_function_address


def _bind(cython_name: str, nargs: int) -> types.ExternalFunction:
    symbol = "superstat_" + cython_name.removeprefix("__pyx_fuse_0").removeprefix("__pyx_fuse_1")
    address = get_cython_function_address("scipy.special.cython_special", cython_name)
    llvm.add_symbol(symbol, address)
    return types.ExternalFunction(symbol, types.float64(*([types.float64] * nargs)))


# __pyx_fuse_0 is the double-precision specialisation of scipy's real fused functions;
# tests/test_special.py checks every binding against scipy.special itself.
betainc = _bind("__pyx_fuse_0betainc", 3)  # I_x(a, b)
betaincc = _bind("__pyx_fuse_0betaincc", 3)  # 1 - I_x(a, b), computed directly
betaincinv = _bind("__pyx_fuse_0betaincinv", 3)  # x with I_x(a, b) = y
betainccinv = _bind("__pyx_fuse_0betainccinv", 3)  # x with 1 - I_x(a, b) = y
ndtri = _bind("ndtri", 1)  # inverse of the standard normal cdf
log_ndtr = _bind("__pyx_fuse_1log_ndtr", 1)  # ln of the standard normal cdf (fuse_0: complex)
psi = _bind("__pyx_fuse_1psi", 1)  # digamma (fuse_0 is its complex version)
stdtr = _bind("__pyx_fuse_0stdtr", 2)  # Student-t cdf (df, t)
stdtrit = _bind("__pyx_fuse_0stdtrit", 2)  # Student-t quantile (df, p)

# Stirling coefficients B_2k / (2k (2k - 1)) of ln Gamma and B_2k / (2k) of digamma, k = 1..7.
_LGAMMA_SERIES = (
    1.0 / 12.0,
    -1.0 / 360.0,
    1.0 / 1260.0,
    -1.0 / 1680.0,
    1.0 / 1188.0,
    -691.0 / 360360.0,
    1.0 / 156.0,
)
_DIGAMMA_SERIES = (
    1.0 / 12.0,
    -1.0 / 120.0,
    1.0 / 252.0,
    -1.0 / 240.0,
    1.0 / 132.0,
    -691.0 / 32760.0,
    1.0 / 12.0,
)
# At x >= 10 the first omitted Stirling term is below 4e-17: the series is exact in float64.
_ASYMPTOTIC_FROM = 10.0


@njit(cache=True)
def _lgamma_tail(x: float) -> float:
    """Stirling remainder ln Gamma(x) - [(x - 1/2) ln x - x + ln(2 pi)/2]."""
    inv = 1.0 / x
    inv2 = inv * inv
    total = 0.0
    power = inv
    for c in _LGAMMA_SERIES:
        total += c * power
        power *= inv2
    return total


@njit(cache=True)
def _digamma_tail(x: float) -> float:
    """Remainder ln x - psi(x) - 1/(2x), as its Bernoulli series."""
    inv2 = 1.0 / (x * x)
    total = 0.0
    power = inv2
    for c in _DIGAMMA_SERIES:
        total += c * power
        power *= inv2
    return total


@njit(cache=True)
def log_gamma_ratio(x: float, a: float, x_plus_a: float) -> float:
    """ln[Gamma(x + a) / Gamma(x)] - a ln x, accurate in absolute terms for all x > max(0, -a).

    For x -> inf the value goes to 0 like a(a - 1)/(2x), so it is the quantity to compute:
    the plain ``lgamma`` difference would carry an absolute error of ``eps * x ln x``.
    ``x_plus_a`` is passed by the caller, who can often form it without the rounding of
    ``x + a`` (which matters where x + a is near 0).
    """
    if x_plus_a < _ASYMPTOTIC_FROM:
        return math.lgamma(x_plus_a) - math.lgamma(x) - a * math.log(x)
    # (x + a - 1/2) ln(x + a) - (x - 1/2) ln x - a - a ln x, regrouped to keep log1p's accuracy.
    return (x + a - 0.5) * math.log1p(a / x) - a + _lgamma_tail(x_plus_a) - _lgamma_tail(x)


@njit(cache=True)
def digamma_difference(x: float, a: float) -> float:
    """psi(x + a) - psi(x) for a > 0, accurate relative to itself for all x > 0."""
    if x < _ASYMPTOTIC_FROM:
        return psi(x + a) - psi(x)
    # psi(y) = ln y - 1/(2y) - tail(y); each difference below is of its own small size.
    return math.log1p(a / x) + 0.5 * a / (x * (x + a)) - (_digamma_tail(x + a) - _digamma_tail(x))
