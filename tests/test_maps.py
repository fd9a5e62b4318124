"""The q <-> c <-> n <-> dof <-> nu <-> alpha maps: round trips, paper values, domains."""

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from superstat import maps
from superstat.qgaussian import qgaussian

superstatistical_q = st.floats(1.0 + 1e-9, 3.0 - 1e-9)


@given(superstatistical_q)
def test_round_trips(q):
    assert maps.q_from_c(maps.c_from_q(q)) == pytest.approx(q, rel=1e-12)
    assert maps.q_from_squared_gaussians(maps.squared_gaussians_from_q(q)) == pytest.approx(q)
    assert maps.q_from_student_dof(maps.student_dof_from_q(q)) == pytest.approx(q, rel=1e-12)
    assert maps.beta_prime_from_b(maps.b_from_beta_prime(2.0, q), q) == pytest.approx(2.0)


@given(st.floats(-20.0, 5.0 / 3.0 - 1e-9))
def test_msd_exponent_round_trip(q):
    alpha = maps.msd_exponent_from_q(q)
    assert maps.q_from_msd_exponent(alpha) == pytest.approx(q, rel=1e-9, abs=1e-9)
    assert maps.q_from_nlde_exponent(maps.nlde_exponent_from_q(q)) == pytest.approx(q)


def test_paper_values():
    # c = 3/2 <-> q = 3/2 <-> three squared Gaussians <-> Student t with 3 dof.
    assert maps.q_from_c(1.5) == 1.5
    assert maps.c_from_q(1.5) == 1.5
    assert maps.squared_gaussians_from_q(1.5) == 3.0
    assert maps.student_dof_from_q(1.5) == 3.0
    # <x^2> ~ t^(4/3) <-> q = 3/2; the 11 d outlet's 1.5 is q = 5/3, no finite variance.
    assert maps.q_from_msd_exponent(4.0 / 3.0) == pytest.approx(1.5, rel=1e-15)
    assert maps.q_from_msd_exponent(1.5) == pytest.approx(5.0 / 3.0, rel=1e-15)
    assert not maps.has_finite_variance(maps.q_from_msd_exponent(1.5))
    assert maps.nlde_exponent_from_q(1.5) == 0.5
    # Eq. 4.4 at c = 3/2, b = 2 is qgaussian(1.5, scale=0.5) (Eq. 4.5).
    assert maps.qgaussian_scale_from_chi_squared(1.5, 2.0) == 0.5


@pytest.mark.parametrize("dof", [0.5, 1.0, 3.0, 10.0, 1e4])
def test_student_dof_matches_scipy_t(dof):
    q = maps.q_from_student_dof(dof)
    x = np.linspace(-4, 4, 9)
    # qgaussian(q) is t(dof) rescaled by sqrt(2/(3 - q)).
    t = stats.t(dof, scale=math.sqrt(2 / (3 - q)))
    np.testing.assert_allclose(qgaussian.cdf(x, q), t.cdf(x), rtol=1e-12)


@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_moment_conditions_match_scipy(order):
    for q in (0.5, 1.2, 1.45, 1.6, 1.7, 1.95, 2.5):
        finite = maps.moment_is_finite(q, order)
        if q > 1:
            dof = maps.student_dof_from_q(q)
            assert finite == (order < dof)
        else:
            assert finite


@pytest.mark.parametrize(
    ("function", "argument", "fragment"),
    [
        (maps.c_from_q, 3.0, "q must lie in \\(1, 3\\)"),
        (maps.c_from_q, 1.0, "q must lie in \\(1, 3\\)"),
        (maps.q_from_c, -1.0, "c must be finite and > 0"),
        (maps.msd_exponent_from_q, 5.0 / 3.0, "q < 5/3"),
        (maps.q_from_msd_exponent, 0.0, "alpha must be finite and > 0"),
        (maps.q_from_nlde_exponent, 0.0, "nu must be finite and > 0"),
        (maps.student_dof_from_q, math.nan, "q must lie in"),
    ],
)
def test_domain_errors_name_the_parameter(function, argument, fragment):
    with pytest.raises(ValueError, match=fragment):
        function(argument)


# Issue 18: inputs at 1e-320 / 1e300 that left the documented ranges.
@pytest.mark.parametrize(
    ("function", "argument", "fragment"),
    [
        (maps.q_from_student_dof, 1e-320, "dof = 1e-320 is too small to resolve q < 3"),
        (maps.q_from_student_dof, 1e-16, "dof = 1e-16 is too small"),
        (maps.q_from_squared_gaussians, 1e-320, "n = 1e-320 is too small to resolve q < 3"),
        (maps.q_from_msd_exponent, 1e-320, "alpha must give a finite q < 3 .* got 1e-320"),
        (maps.q_from_msd_exponent, 1e300, "alpha must give a finite q < 3 .* got 1e\\+300"),
    ],
)
def test_maps_refuse_what_float64_cannot_map(function, argument, fragment):
    with pytest.raises(ValueError, match=fragment):
        function(argument)


def test_maps_just_inside_float64_against_mpmath():
    import mpmath as mp

    with mp.workdps(40):
        # (dof and n of 1e300 gave q = 1.0, outside 1 < q < 3: now refused, tested below)
        for dof in (1e-15, 1e-10, 1e16, maps.LARGEST_STUDENT_DOF):
            exact = (mp.mpf(dof) + 3) / (mp.mpf(dof) + 1)
            assert maps.q_from_student_dof(dof) == pytest.approx(float(exact), rel=1e-15)
        for n in (1e-15, 1e15, maps.LARGEST_SQUARED_GAUSSIANS):
            exact = 1 + 2 / (mp.mpf(n) + 1)
            assert maps.q_from_squared_gaussians(n) == pytest.approx(float(exact), rel=1e-15)
        for alpha in (1e-300, 2.3e-308, 1e15):
            exact = 3 - 2 / mp.mpf(alpha)
            assert maps.q_from_msd_exponent(alpha) == pytest.approx(float(exact), rel=1e-15)
        for c, b in ((1e-320, 1e-320), (1e308, 1e308), (1e-320, 1e308), (1.5, 2.0)):
            exact = 1 / mp.sqrt(mp.mpf(b) * (mp.mpf(c) + mp.mpf(1) / 2))
            scale = maps.qgaussian_scale_from_chi_squared(c, b)
            assert scale == pytest.approx(float(exact), rel=1e-15)


@pytest.mark.parametrize(
    ("function", "value", "q", "fragment"),
    [
        (maps.b_from_beta_prime, 1e-320, 1 + 2**-52, "b = 0.0 from 1e-320"),
        (maps.b_from_beta_prime, 1.7e308, 2.5, "b = inf from 1.7e\\+308"),
        (maps.beta_prime_from_b, 1e300, 1 + 2**-52, "beta_prime = inf from 1e\\+300"),
    ],
)
def test_scale_maps_refuse_results_outside_float64(function, value, q, fragment):
    with pytest.raises(ValueError, match=fragment):
        function(value, q)


def test_moment_condition_for_huge_orders_against_mpmath():
    import mpmath as mp

    # q < 1 + 2/(order + 1), decided in 40 digits; 1 + 2/(order + 1) rounds to 1 in float64
    for q in (0.5, 1.0, 1 + 2**-52, 1 + 1e-10, 1.5):
        for order in (0.0, 2.0, 1e10, 1e17, 1e300):
            with mp.workdps(400):
                exact = mp.mpf(q) < 1 + 2 / (mp.mpf(order) + 1)
            assert maps.moment_is_finite(q, order) == bool(exact), (q, order)


# Review: 1/(q - 1) - 1/2 cancels near q = 3 (5e-9 relative at q = 3 - 1e-8). (3 - q) and
# (q - 1) are exact in float64 for 1 < q < 3, so c is one division: correctly rounded.
@pytest.mark.parametrize(
    "q",
    [3.0 - 1e-8, 3.0 - 1e-12, float(np.nextafter(3.0, 0.0)), 2.999, 2.5, 1.5, 1.1, 1 + 1e-9,
     1 + 2**-52],
)  # fmt: skip
def test_c_from_q_is_correctly_rounded(q):
    from fractions import Fraction

    exact = 1 / (Fraction(q) - 1) - Fraction(1, 2)
    assert maps.c_from_q(q) == float(exact)
    assert maps.squared_gaussians_from_q(q) == float(2 * exact)


@given(superstatistical_q)
def test_c_from_q_against_exact_rationals(q):
    from fractions import Fraction

    assert maps.c_from_q(q) == float(1 / (Fraction(q) - 1) - Fraction(1, 2))


# Review: q_from_c, q_from_student_dof and q_from_squared_gaussians returned q = 1.0 from 1e17
# on, outside the 1 < q < 3 they promise (then c_from_q(q_from_c(1e17)) raised).
@pytest.mark.parametrize(
    ("function", "name", "largest", "exact"),
    [
        (maps.q_from_c, "c", maps.LARGEST_C, lambda c: 1 + 1 / (c + 0.5)),
        (maps.q_from_squared_gaussians, "n", maps.LARGEST_SQUARED_GAUSSIANS,
         lambda n: 1 + 2 / (n + 1)),
        (maps.q_from_student_dof, "dof", maps.LARGEST_STUDENT_DOF, lambda d: (d + 3) / (d + 1)),
    ],
)  # fmt: skip
def test_maps_refuse_arguments_whose_q_rounds_to_one(function, name, largest, exact):
    import mpmath as mp

    # the largest allowed argument is the last float64 whose q comes out above 1: 1 + 2^-52,
    # within an ulp of the exact q
    assert function(largest) == float(np.nextafter(1.0, 2.0))
    with mp.workdps(40):
        assert abs(mp.mpf(function(largest)) - exact(mp.mpf(largest))) <= 2.0**-52
    assert 1 < maps.q_from_c(maps.c_from_q(function(largest))) < 3
    for too_large in (float(np.nextafter(largest, np.inf)), 1e17, 1e300):
        with pytest.raises(ValueError, match=f"{name} must be at most {re.escape(repr(largest))} "):
            function(too_large)


def test_a_limit_in_an_error_is_printed_exactly():
    # "< 1.66667" read as if q = 1.6666666666666667 (the float just above 5/3) were allowed
    with pytest.raises(ValueError, match=r"q must be finite and < 1.6666666666666667 "):
        maps.msd_exponent_from_q(5 / 3)
    with pytest.raises(ValueError, match=r"q must lie in \(1, 3\) "):  # short where exact
        maps.c_from_q(3.0)
