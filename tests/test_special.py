"""The numba bindings of scipy.special and the stable Gamma/digamma differences."""

import math

import mpmath as mp
import numpy as np
import pytest
from numba import njit
from scipy import special

from superstat import _special


@njit
def _call(which, a, b, c):
    if which == 0:
        return _special.betainc(a, b, c)
    if which == 1:
        return _special.betaincc(a, b, c)
    if which == 2:
        return _special.betaincinv(a, b, c)
    if which == 3:
        return _special.betainccinv(a, b, c)
    if which == 4:
        return _special.stdtr(a, b)
    if which == 5:
        return _special.stdtrit(a, b)
    if which == 6:
        return _special.ndtri(a)
    if which == 7:
        return _special.psi(a)
    return _special.log_ndtr(a)


@pytest.mark.parametrize(
    ("which", "reference", "args"),
    [
        (0, special.betainc, (2.5, 0.5, 0.3)),
        (1, special.betaincc, (0.5, 2.5, 0.3)),
        (2, special.betaincinv, (2.5, 0.5, 0.3)),
        (3, special.betainccinv, (0.5, 2.5, 0.3)),
        (4, special.stdtr, (3.0, -1.5)),
        (5, special.stdtrit, (3.0, 0.1)),
        (6, special.ndtri, (0.1,)),
        (7, special.psi, (1.5,)),
        (8, special.log_ndtr, (-40.0,)),
    ],
)
def test_bindings_are_the_double_precision_scipy_functions(which, reference, args):
    padded = (*args, 0.0, 0.0)[:3]
    assert _call(which, *padded) == reference(*args)


@pytest.mark.parametrize("x", [0.7, 5.0, 9.9, 10.0, 19.9, 20.0, 21.0, 1e3, 1e8, 1e12, 1e15])
@pytest.mark.parametrize("a", [-0.5, 0.5, 1.5])
def test_log_gamma_ratio_against_mpmath(x, a):
    with mp.workdps(60):
        mx, ma = mp.mpf(x), mp.mpf(a)
        reference = mp.loggamma(mx + ma) - mp.loggamma(mx) - ma * mp.log(mx)
    value = _special.log_gamma_ratio(x, a, x + a)
    # Below the Stirling range the value is an lgamma difference: a few ulps of lgamma(x).
    ulps_of_lgamma = 4 * np.finfo(float).eps * (1.0 + abs(math.lgamma(x)) if x + a < 10 else 1.0)
    assert abs(value - float(reference)) <= ulps_of_lgamma


@pytest.mark.parametrize("x", [0.25, 1.5, 19.9, 20.0, 50.0, 1e4, 1e12, 1e15])
def test_digamma_difference_against_mpmath(x):
    with mp.workdps(60):
        reference = mp.digamma(mp.mpf(x) + mp.mpf(1) / 2) - mp.digamma(mp.mpf(x))
    value = _special.digamma_difference(x, 0.5)
    assert value == pytest.approx(float(reference), rel=1e-14)


def test_plain_lgamma_difference_would_fail_near_q_equal_one():
    # The reason log_gamma_ratio exists: at p = 1e12 the naive difference has no digits left.
    p = 1e12
    naive = math.lgamma(p - 0.5) - math.lgamma(p) + 0.5 * math.log(p)
    exact = _special.log_gamma_ratio(p, -0.5, p - 0.5)
    assert abs(naive - exact) > 1e-6
    assert np.isfinite(exact)


def test_public_home_of_log_gamma_ratio_is_callable_from_numba():
    # superstat.special is the seam other packages import (nldiffusion.exact): it must work
    # inside their numba kernels, and agree with mpmath like the private one.
    from numba import njit

    from superstat.special import log_gamma_ratio

    @njit
    def inside_a_kernel(x):
        return log_gamma_ratio(x, 1.5, x + 1.5)

    with mp.workdps(40):
        reference = mp.loggamma(mp.mpf(3.5)) - mp.loggamma(mp.mpf(2)) - mp.mpf(1.5) * mp.log(2)
    assert inside_a_kernel(2.0) == pytest.approx(float(reference), rel=1e-14)
    assert log_gamma_ratio(2.0, 1.5, 3.5) == pytest.approx(float(reference), rel=1e-14)


# Review: the Stirling series was used where x + a >= 10 alone, so that a small x with a large
# x + a came out wrong: (0.5, 9.5) gave -30.14 for 18.81, (2^-10, 20) -6.4e36 for 170.6, (1, 9)
# was off by 5e-3. Dyadic x and a, so that x + a is exact and the reference is that of the call.
@pytest.mark.parametrize(
    ("x", "a"),
    [
        (0.5, 9.5),
        (2.0**-10, 20.0),
        (1.0, 9.0),
        (2.0, 8.5),
        (5.0, 5.0),
        (9.5, 0.5),
        (9.75, 0.5),
        (0.25, 1e4),
        (3.0, 2.0**20),
        (2.0**-40, 1.5),
        (1e-300, 1.5),
        (1e15, 0.5 - 1e15),  # x + a = 1/2, far below the series range, x far above it
        (1e6, 10.5 - 1e6),
    ],
)
def test_log_gamma_ratio_with_one_argument_below_the_stirling_range(x, a):
    with mp.workdps(60):
        mx, ma = mp.mpf(x), mp.mpf(a)
        assert mx + ma == mp.mpf(x + a)  # the call's x_plus_a is exact
        reference = mp.loggamma(mx + ma) - mp.loggamma(mx) - ma * mp.log(mx)
    value = _special.log_gamma_ratio(x, a, x + a)
    assert abs(value - float(reference)) <= 8 * np.finfo(float).eps * (1.0 + abs(float(reference)))


# Review: psi(x + a) - psi(x) was a plain difference below x = 10 (1.4e-3 relative at x = 9.9,
# a = 1e-12), and above it the difference of the two Stirling tails lost the same digits.
@pytest.mark.parametrize("x", [1e-3, 0.1, 1.0, 5.0, 9.9, 10.0, 10.5, 20.0, 100.0, 1e6])
@pytest.mark.parametrize("a", [1e-15, 1e-12, 1e-6, 1e-3, 5.0])
def test_digamma_difference_is_relatively_exact_for_small_a(x, a):
    with mp.workdps(80):
        reference = mp.digamma(mp.mpf(x) + mp.mpf(a)) - mp.digamma(mp.mpf(x))
    value = _special.digamma_difference(x, a)
    assert value == pytest.approx(float(reference), rel=8 * np.finfo(float).eps, abs=0.0)
