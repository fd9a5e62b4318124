"""Special functions callable from numba, and the stable differences the q-Gaussian needs.

scipy's incomplete beta functions (Boost) are bound as external symbols so that numba kernels
that call them can still be cached to disk: a ctypes pointer would make every kernel a
"dynamic global" and force a recompilation in each process.

The Gamma and digamma *differences* are written with Stirling series for large arguments:
near q = 1 the q-Gaussian's normalisation is ``lgamma(p - 1/2) - lgamma(p)`` with
``p = 1/(q - 1) ~ 1e12``, where the plain difference loses every digit. Below the series
range (an argument under 10) both are shifted up into it by the recurrence of Gamma.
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
# Below, both functions shift their arguments up into that range by the recurrence
# Gamma(x + 1) = x Gamma(x) (psi(x + 1) = psi(x) + 1/x): at most 10 steps.
_ASYMPTOTIC_FROM = 10.0
_SMALLEST_NORMAL = 2.2250738585072014e-308
_LARGEST = 1.7976931348623157e308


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
def _log_ratio(num: float, den: float, diff: float) -> float:
    """ln(num/den) for num = den + diff, both > 0: log1p(diff/den) where num is near den,
    else the log of the ratio (log1p loses the digits of num/den when num << den)."""
    r = diff / den
    if -0.5 < r < 1.0:
        return math.log1p(r)
    ratio = num / den
    if _SMALLEST_NORMAL <= ratio <= _LARGEST:
        return math.log(ratio)
    return math.log(num) - math.log(den)  # the ratio leaves the normal float64 range


@njit(cache=True)
def _stirling_ratio(x: float, a: float, x_plus_a: float) -> float:
    """log_gamma_ratio for x, x + a >= 10, from the Stirling series of both."""
    # (x + a - 1/2) ln(x + a) - (x - 1/2) ln x - a - a ln x, regrouped to keep log1p's accuracy.
    return (
        (x_plus_a - 0.5) * _log_ratio(x_plus_a, x, a) - a + _lgamma_tail(x_plus_a) - _lgamma_tail(x)
    )


@njit(cache=True)
def _digamma_series_difference(x: float, a: float) -> float:
    """digamma_difference for x >= 10, a > 0, from psi(y) = ln y - 1/(2y) - tail(y)."""
    log_ratio = math.log1p(a / x)  # ln(x + a) - ln x
    total = log_ratio + 0.5 * (a / (x + a)) / x  # 1/(2x) - 1/(2(x + a))
    # tail(x) - tail(x + a) = sum_k c_k x^-2k (1 - (1 + a/x)^-2k), each term exact by expm1
    # (the plain difference of the two tails keeps no digit of it for a << x)
    inv2 = 1.0 / (x * x)
    power = inv2
    order = 2.0
    for c in _DIGAMMA_SERIES:
        total -= c * power * math.expm1(-order * log_ratio)
        power *= inv2
        order += 2.0
    return total


@njit(cache=True)
def log_gamma_ratio(x: float, a: float, x_plus_a: float) -> float:
    """ln[Gamma(x + a) / Gamma(x)] - a ln x, accurate in absolute terms for all x > max(0, -a).

    For x -> inf the value goes to 0 like a(a - 1)/(2x), so it is the quantity to compute:
    the plain ``lgamma`` difference would carry an absolute error of ``eps * x ln x``.
    ``x_plus_a`` is passed by the caller, who can often form it without the rounding of
    ``x + a`` (which matters where x + a is near 0). Where x or x + a is below 10, both are
    shifted up by k = ceil(10 - min(x, x + a)) <= 10 steps of Gamma(x + 1) = x Gamma(x).
    Measured against mpmath: an absolute error below 1.5 eps (1 + |a| + |value|); the eps |a|
    is the series' own (x = 1e12, a = 1e6: 7e-11 on a value of 0.5), and below the series
    range the error is under 4 eps (1 + |value|).
    """
    smaller = min(x, x_plus_a)
    if smaller >= _ASYMPTOTIC_FROM:
        return _stirling_ratio(x, a, x_plus_a)
    if not smaller > 0.0:  # outside the domain (or nan): the plain difference, as it always was
        return math.lgamma(x_plus_a) - math.lgamma(x) - a * math.log(x)
    steps = math.ceil(_ASYMPTOTIC_FROM - smaller)
    # ln Gamma(z) = ln Gamma(z + k) - sum_j ln(z + j); a ln((x + k)/x) moves a ln x to x + k
    shift = math.log1p(steps / x) if x > 1.0 else math.log(x + steps) - math.log(x)
    total = _stirling_ratio(x + steps, a, x_plus_a + steps) + a * shift
    for j in range(steps):
        total -= _log_ratio(x_plus_a + j, x + j, a)
    return total


@njit(cache=True)
def digamma_difference(x: float, a: float) -> float:
    """psi(x + a) - psi(x) for a > 0, accurate relative to itself for all x > 0.

    Below x = 10, psi(x) = psi(x + k) - sum_j 1/(x + j) shifts x into the series range: the
    difference is then a sum of positive terms, a/((x + j)(x + j + a)), with no cancellation.
    """
    if x >= _ASYMPTOTIC_FROM:
        return _digamma_series_difference(x, a)
    if not x > 0.0:  # outside the domain (or nan): the plain difference, as it always was
        return psi(x + a) - psi(x)
    steps = math.ceil(_ASYMPTOTIC_FROM - x)
    total = _digamma_series_difference(x + steps, a)
    for j in range(steps):
        shifted = x + j
        total += (a / (shifted + a)) / shifted
    return total
