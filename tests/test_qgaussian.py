"""superstat.qgaussian against mpmath (tests/mpref.py), closed forms and scipy's own families."""

import math
import os
import warnings

import mpmath as mp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy import integrate, stats

import mpref
from superstat import qgaussian, tsallis_entropy, unit_variance_scale

EPS = np.finfo(float).eps
NEAR_ONE = [1 - 1e-12, 1.0, 1 + 1e-12]
Q_GRID = [-5.0, -1.0, 0.0, 0.5, 0.9, *NEAR_ONE, 1.2, 1.5, 5 / 3, 1.9, 2.0, 2.5, 2.9, 2.999]
X_GRID = [0.0, 1e-8, 0.3, 1.0, 2.0, 5.0, 37.0, 1e3, 1e8, 1e15, 1e30]


def _inside_support(q, x):
    return q >= 1 or x * x < 2 / (1 - q)


def _relative(value, reference):
    reference = mp.mpf(reference)
    return float(abs((mp.mpf(value) - reference) / reference))


@pytest.mark.parametrize("q", Q_GRID)
def test_logpdf_and_pdf_against_mpmath(q):
    x = np.array([v for v in X_GRID if _inside_support(q, v)] + [-2.0])
    x = x[[_inside_support(q, v) for v in x]]
    logpdf, pdf = qgaussian.logpdf(x, q), qgaussian.pdf(x, q)
    for xi, lp, p in zip(x, logpdf, pdf, strict=True):
        reference = mpref.logpdf(xi, q)
        assert _relative(lp, reference) <= 1e-12 or abs(lp - float(reference)) <= 1e-15
        if mp.exp(reference) > 1e-300:
            assert _relative(p, mp.exp(reference)) <= 1e-12, (q, xi)


@pytest.mark.parametrize("q", Q_GRID)
def test_cdf_and_sf_in_both_far_tails_against_mpmath(q):
    x = np.array([v for v in X_GRID if _inside_support(q, v)])
    x = np.concatenate([-x[::-1], x])
    cdf, sf = qgaussian.cdf(x, q), qgaussian.sf(x, q)
    checked = 0
    for xi, c, s in zip(x, cdf, sf, strict=True):
        for value, reference in ((c, mpref.cdf(xi, q)), (s, mpref.sf(xi, q))):
            if reference > 1e-300:
                assert _relative(value, reference) <= 1e-11, (q, xi, value, reference)
                checked += 1
    assert checked >= len(x)  # each point has at least one representable side


def test_upper_tail_is_not_one_minus_cdf():
    # numba-stats' 1 - cdf gives 0 here; the exact value is 1.7e-24.
    value = qgaussian.sf(np.array([1e8]), 1.5)[0]
    assert _relative(value, mpref.sf(1e8, 1.5)) <= 1e-12
    assert 1.6e-24 < value < 1.8e-24


@pytest.mark.parametrize("q", NEAR_ONE)
def test_continuity_across_q_equal_one(q):
    x = np.linspace(-8, 8, 161)
    normal = stats.norm
    # The exact change of ln f between q = 1 and q = 1 + d is d (x^4/8 + ...), here < 1e-9.
    np.testing.assert_allclose(qgaussian.logpdf(x, q), normal.logpdf(x), rtol=0, atol=1e-9)
    np.testing.assert_allclose(qgaussian.cdf(x, q), normal.cdf(x), rtol=1e-9, atol=0)
    np.testing.assert_allclose(qgaussian.sf(x, q), normal.sf(x), rtol=1e-9, atol=0)


def _round_trip_measurable(x, q, probability):
    """Is the quantile resolvable in float64? One float spacing must move the tail by < 1e-12."""
    inward = np.nextafter(x, 0.0)
    return np.isfinite(x) & (
        np.abs(qgaussian.cdf(inward, q) - qgaussian.cdf(x, q)) <= 1e-12 * probability
    )


@pytest.mark.parametrize(
    "q", [-5.0, -0.5, 0.5, 0.99, *NEAR_ONE, 1.0018, 1.3, 1.5, 5 / 3, 2.0, 2.5, 2.9, 2.999]
)
def test_ppf_isf_round_trip_down_to_1e_300(q):
    probability = np.geomspace(1e-300, 0.5, 301)
    x = qgaussian.ppf(probability, q)
    measurable = _round_trip_measurable(x, q, probability)
    back = qgaussian.cdf(x[measurable], q)
    np.testing.assert_allclose(back, probability[measurable], rtol=1e-10)
    upper = qgaussian.isf(probability, q)
    np.testing.assert_array_equal(upper, -x)
    back_upper = qgaussian.sf(upper[measurable], q)
    np.testing.assert_allclose(back_upper, probability[measurable], rtol=1e-10)
    # Unresolvable quantiles are only those beyond the float range or so near the support
    # edge that one float spacing moves the tail by 1e-12: there the tail ~ (edge - |x|)^(m+1),
    # so the relative distance to the edge is below (m + 1) eps / 1e-12 ~ (m + 1) 2.2e-4.
    lost = x[~measurable]
    if q < 1:
        edge, shape = math.sqrt(2 / (1 - q)), 1 / (1 - q) + 1
        assert np.all(np.abs(lost) > edge * (1 - 1e-3 * shape))
    else:
        assert np.all(np.isinf(lost))


@pytest.mark.parametrize("q", [-1.0, 0.5, 1.0, 1.5, 2.5])
def test_ppf_against_mpmath_quantile(q):
    for probability in (1e-200, 1e-20, 0.01, 0.3, 0.7):
        x = qgaussian.ppf(np.array([probability]), q)
        if not _round_trip_measurable(x, q, probability)[0]:
            continue
        x = x[0]
        # The exact cdf at our quantile equals the probability to within the cdf's condition.
        assert _relative(mpref.cdf(x, q), probability) <= 1e-11


def test_paper_equation_3_1_is_q_three_halves_scale_half():
    u = np.linspace(-10, 10, 101)
    np.testing.assert_allclose(
        qgaussian.pdf(u, 1.5, scale=0.5), (2 / np.pi) / (1 + u**2) ** 2, rtol=1e-14
    )
    # ... which is Student's t with 3 degrees of freedom and scale 1/sqrt(3), unit variance.
    np.testing.assert_allclose(
        qgaussian.cdf(u, 1.5, scale=0.5), stats.t.cdf(u, 3, scale=1 / math.sqrt(3)), rtol=1e-13
    )
    assert unit_variance_scale(1.5) == 0.5
    assert qgaussian.var(1.5, scale=0.5) == pytest.approx(1.0, rel=1e-15)


def test_special_members_of_the_family():
    x = np.linspace(-5, 5, 41)
    np.testing.assert_allclose(qgaussian.pdf(x, 1.0), stats.norm.pdf(x), rtol=1e-15)
    # q = 2: (1 + x^2/2)^-1, a Cauchy of scale sqrt(2).
    cauchy = stats.cauchy(scale=math.sqrt(2))
    np.testing.assert_allclose(qgaussian.pdf(x, 2.0), cauchy.pdf(x), rtol=1e-14)
    # q = 0: e_0(-x^2/2) = 1 - x^2/2 on |x| <= sqrt(2), an Epanechnikov kernel.
    inside = x[np.abs(x) < math.sqrt(2)]
    expected = (1 - inside**2 / 2) / (4 * math.sqrt(2) / 3)
    np.testing.assert_allclose(qgaussian.pdf(inside, 0.0), expected, rtol=1e-14)
    assert qgaussian.support(0.0) == (-math.sqrt(2), math.sqrt(2))
    assert qgaussian.pdf(np.array([1.5]), 0.0)[0] == 0.0


@pytest.mark.parametrize("q", [-3.0, 0.0, 0.7, 1.0, 1.3, 1.6, 1.9, 2.5])
def test_density_integrates_to_one_and_moments(q):
    low, high = qgaussian.support(q)
    total, _ = integrate.quad(lambda v: qgaussian.pdf(np.array([v]), q)[0], low, high)
    assert total == pytest.approx(1.0, abs=1e-8)
    mean, variance, skewness, kurtosis = qgaussian.stats(q, moments="mvsk")
    if q < 5 / 3:
        second, _ = integrate.quad(lambda v: v * v * qgaussian.pdf(np.array([v]), q)[0], low, high)
        assert variance == pytest.approx(second, rel=1e-7)
        assert variance == pytest.approx(2 / (5 - 3 * q), rel=1e-14)
    elif q < 2:
        assert variance == np.inf
    else:
        assert np.isnan(variance) and np.isnan(mean)
    assert skewness == 0.0 if q < 1.5 else np.isnan(skewness)
    if q < 1.4:
        fourth, _ = integrate.quad(lambda v: v**4 * qgaussian.pdf(np.array([v]), q)[0], low, high)
        assert kurtosis == pytest.approx(fourth / variance**2 - 3, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("q", [-5.0, 0.5, *NEAR_ONE, 1.5, 2.0, 2.9])
def test_entropy_against_mpmath(q):
    assert qgaussian.entropy(q) == pytest.approx(float(mpref.entropy(q)), rel=1e-9)


@pytest.mark.parametrize("q", [2.9999, 2.99999, 3 - 1e-7, 3 - 7e-9])
def test_entropy_near_q_equal_three_keeps_its_digits(q):
    # ln Z + p (psi(p) - psi(p - 1/2)), with p - 1/2 = (3 - q)/(2 (q - 1)) in mpmath; the
    # argument formed as p - 1/2 in float64 lost 1e-9-4e-9 of the entropy (issue 16 review)
    with mp.workdps(40):
        q_mp = mp.mpf(q)
        p, shape = 1 / (q_mp - 1), (3 - q_mp) / (2 * (q_mp - 1))
        log_z = mp.log(mp.sqrt(2 * mp.pi * p) * mp.gamma(shape) / mp.gamma(p))
        reference = log_z + p * (mp.digamma(p) - mp.digamma(shape))
    assert qgaussian.entropy(q) == pytest.approx(float(reference), rel=1e-13)


@pytest.mark.parametrize("q", [-2.0, 0.5, 1.0, 1 + 1e-12, 1.5, 2.5])
@pytest.mark.parametrize("scale", [0.3, 2.0])
def test_tsallis_entropy_against_mpmath(q, scale):
    log_z = mpref.log_normalisation(q)
    if q == 1 or abs(q - 1) < 1e-9:
        reference = log_z + mp.log(scale) + mp.mpf(1) / 2  # Shannon (to O(q - 1))
        assert tsallis_entropy(q, scale) == pytest.approx(float(reference), rel=1e-9)
        return

    def density_power(v):
        lp = mpref.logpdf(v / scale, q) - mp.log(scale)
        return mp.exp(q * lp) if lp > -mp.inf else mp.mpf(0)

    if q < 1:
        edge = scale * mp.sqrt(2 / (1 - mp.mpf(q)))
        integral = mp.quad(density_power, [-edge, 0, edge])
    else:
        integral = 2 * mp.quad(density_power, [0, scale, 10 * scale, mp.inf])
    reference = (1 - integral) / (mp.mpf(q) - 1)
    assert tsallis_entropy(q, scale) == pytest.approx(float(reference), rel=1e-10)


def test_scipy_machinery_works_through_the_generic_path():
    frozen = qgaussian(1.5, loc=2.0, scale=0.5)
    low, high = frozen.interval(0.9)
    assert frozen.cdf(high) - frozen.cdf(low) == pytest.approx(0.9, rel=1e-12)
    assert frozen.expect(lambda v: (v - 2.0) ** 2) == pytest.approx(1.0, rel=1e-7)
    assert frozen.median() == pytest.approx(2.0, abs=1e-14)
    # Lists, scalars and broadcast q take scipy's generic path and agree with the fast one.
    x = np.linspace(-3, 3, 7)
    np.testing.assert_allclose(qgaussian.pdf(list(x), 1.3), qgaussian.pdf(x, 1.3), rtol=1e-15)
    grid = qgaussian.cdf(x[:, None], np.array([0.5, 1.0, 1.5]))
    for column, q in enumerate((0.5, 1.0, 1.5)):
        np.testing.assert_allclose(grid[:, column], qgaussian.cdf(x, q), rtol=1e-15)
    assert qgaussian.pdf(0.0, 1.5) == pytest.approx(qgaussian.pdf(np.array([0.0]), 1.5)[0])


def test_invalid_shape():
    assert np.isnan(qgaussian.pdf(0.5, 3.0))
    assert np.isnan(qgaussian.cdf(np.array([0.5]), 3.5)).all()
    assert np.isnan(qgaussian.pdf(np.array([0.5]), np.nan)).all()
    with pytest.raises(ValueError, match=r"q must be finite and < 3"):
        qgaussian(3.0)
    with pytest.raises(ValueError, match=r"q must be finite and < 3"):
        qgaussian(q=4.0, scale=2.0)
    with pytest.raises(ValueError, match="q < 5/3"):
        unit_variance_scale(5 / 3)


def test_huge_arguments_stay_finite_and_exact():
    x = np.array([1e100, 1e200, 1e300])
    for q in (1.5, 2.5):
        for xi, lp, s in zip(x, qgaussian.logpdf(x, q), qgaussian.sf(x, q), strict=True):
            assert _relative(lp, mpref.logpdf(xi, q)) <= 1e-13
            reference = mpref.sf(xi, q)
            if reference > 1e-300:
                assert _relative(s, reference) <= 1e-12


@pytest.mark.parametrize("x", [1e160, np.array([1e160, -1e200, 1.0])])
def test_far_tails_of_a_tiny_scale_stay_finite(x):
    # (x - loc)/scale overflows: ln f read -inf (a scalar through scipy's path, an array
    # through ours), where it is finite (a read-only probe: chi_squared_marginal(0.5, 1e300))
    scale = 1e-150
    for q in (1.5, 2.5):
        values = np.atleast_1d(qgaussian.logpdf(x, q, scale=scale))
        for xi, lp in zip(np.atleast_1d(x), values, strict=True):
            reference = mpref.logpdf(mp.mpf(xi) / scale, q) - mp.log(scale)
            assert _relative(lp, reference) <= 1e-13


@pytest.mark.parametrize(("q", "x", "loc"), [(1.5, 1e-200, 0.0), (2.0, -2.0000000002, -2.0)])
def test_a_rational_density_at_a_tiny_scale_is_not_zero(q, x, loc):
    # the rational (1/Z)/(1 + z)^p: (1 + z)^p overflowed where 1/(Z scale) was still huge,
    # and pdf read 0 for 5.1e-100 (a read-only review)
    scale = 1e-300
    reference = mp.exp(mpref.logpdf((mp.mpf(x) - loc) / scale, q)) / scale
    for value in (x, np.array([x])):
        density = np.atleast_1d(qgaussian.pdf(value, q, loc=loc, scale=scale))[0]
        # through ln f = -230 and -647: e^(ln f) keeps |ln f| eps, 1.4e-13 at most here
        assert _relative(density, reference) <= 4 * float(abs(mp.log(reference))) * 2.2e-16


@pytest.mark.parametrize("q", [-2.0, 0.5, 1.0, 1.5, 2.5])
def test_sampler_matches_the_distribution(q):
    rng = np.random.default_rng(20261212)
    sample = qgaussian.rvs(q, size=20_000, random_state=rng)
    assert stats.kstest(sample, lambda v: qgaussian.cdf(np.asarray(v), q)).pvalue > 1e-3
    again = qgaussian.rvs(q, size=20_000, random_state=np.random.default_rng(20261212))
    np.testing.assert_array_equal(sample, again)


@pytest.mark.parametrize("q", [2.95, 2.97])
def test_sampler_reaches_the_far_tail_near_q_3(q):
    # the square of the radius overflows beyond ~1e154 (q >~ 2.8): those draws were inf,
    # now only those beyond float64 are; counts against the closed-form sf (Poisson, 5 sd)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sample = qgaussian.rvs(q, size=10**6, random_state=np.random.default_rng(7))
    largest = np.finfo(float).max
    for threshold, count in ((1e150, np.sum(np.abs(sample) > 1e150)),
                             (largest, np.sum(np.isinf(sample)))):  # fmt: skip
        expected = 2e6 * qgaussian.sf(threshold, q)
        assert abs(count - expected) < 5 * math.sqrt(expected) + 1
    assert np.sum(np.abs(sample) > 1e150) > 50  # the tail is there, not cut off


unit_q = st.floats(-5.0, 2.99, allow_nan=False)
finite_x = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(q=unit_q, a=finite_x, b=finite_x)
def test_cdf_is_monotone(q, a, b):
    low, high = sorted((a, b))
    c = qgaussian.cdf(np.array([low, high]), q)
    assert c[0] <= c[1]


@settings(max_examples=200, deadline=None)
@given(q=unit_q, x=st.floats(-5.0, 5.0))
def test_cdf_plus_sf_is_one_and_symmetric(q, x):
    point = np.array([x])
    cdf, sf = qgaussian.cdf(point, q)[0], qgaussian.sf(point, q)[0]
    assert cdf + sf == pytest.approx(1.0, abs=4 * EPS)
    assert qgaussian.cdf(-point, q)[0] == sf
    assert qgaussian.pdf(-point, q)[0] == qgaussian.pdf(point, q)[0]


@settings(max_examples=200, deadline=None)
@given(q=unit_q, probability=st.floats(1e-12, 1 - 1e-12))
def test_ppf_inverts_cdf(q, probability):
    x = qgaussian.ppf(np.array([probability]), q)
    assume(np.isfinite(x[0]))  # near q = 3 most quantiles lie beyond 1e308
    assert qgaussian.cdf(x, q)[0] == pytest.approx(probability, rel=1e-10)


@settings(max_examples=200, deadline=None)
@given(
    q=unit_q,
    x=st.floats(-50.0, 50.0),
    loc=st.floats(-10.0, 10.0),
    scale=st.floats(1e-3, 1e3),
)
def test_location_scale_invariance(q, x, loc, scale):
    point = np.array([loc + scale * x])
    # the standard point of the rounded one: near the edge of a q < 1 support a rounding of
    # x moves the CDF by any factor (q = -1, x = -1, loc = -1, scale = 1e-3 lands 1.1e-13
    # inside, where the CDF is 2.2e-20, not 0)
    standard = (point - loc) / scale
    assert qgaussian.cdf(point, q, loc, scale)[0] == pytest.approx(
        qgaussian.cdf(standard, q)[0], rel=1e-9, abs=1e-300
    )
    assert qgaussian.pdf(point, q, loc=loc, scale=scale)[0] * scale == pytest.approx(
        qgaussian.pdf(standard, q)[0], rel=1e-9, abs=1e-300
    )


@settings(max_examples=200, deadline=None)
@given(q=unit_q, x=st.floats(-20.0, 20.0))
def test_cdf_then_ppf_returns_x(q, x):
    point = np.array([x])
    probability = qgaussian.cdf(point, q)
    # keep to where the cdf can resolve x: inside the support and off its flat far tails
    assume(1e-200 < probability[0] < 1 - 1e-12 and qgaussian.pdf(point, q)[0] > 1e-200)
    back = qgaussian.ppf(probability, q)[0]
    # the relative spacing of the probability limits how well x is determined
    condition = probability[0] / (qgaussian.pdf(point, q)[0] * max(abs(x), 1e-3))
    assert back == pytest.approx(x, rel=1e-12 * max(condition, 1.0), abs=1e-12)


def _log_lower_tail_reference(x, q):
    """ln P(X < -|x|) in mpmath, where the tail itself is far below the float range."""
    q, x = mp.mpf(q), abs(mp.mpf(x))
    with mp.workdps(60):
        if q == 1:
            return mp.log(mp.erfc(x / mp.sqrt(2)) / 2)
        z = abs(1 - q) * x * x / 2
        if q > 1:
            shape, argument = (3 - q) / (q - 1) / 2, 1 / (1 + z)
        else:
            shape, argument = 1 / (1 - q) + 1, 1 - z
        return mp.log(mp.betainc(shape, mp.mpf(1) / 2, 0, argument, regularized=True) / 2)


@pytest.mark.parametrize(
    ("q", "xs"),
    [
        (1.0, [3.0, 38.0, 40.0, 100.0, 1e3]),
        (1.0001, [3.0, 30.0, 40.0, 60.0]),
        # the tail underflows at z = (q - 1) x^2/2 << 1: ln z and ln(1 + 1/z) cancelled there,
        # times 1/(q - 1) (logsf(37) was off by 0.016; issue 16 review)
        (1 + 1e-13, [36.4, 36.6, 37.0, 40.0, 60.0]),
        (1 + 1e-10, [37.0, 60.0]),
        (1.01, [5.0, 40.0, 100.0, 1e3]),
        (1.5, [10.0, 1e80, 1e120, 1e200]),
        (2.5, [1e10, 1e250, 1e300]),
        (0.999, [30.0, 40.0, 44.0]),
        (0.9, [4.0, 4.4, 4.47]),
        (0.3, [1.5, 1.65, 1.689]),
    ],
)
def test_logcdf_and_logsf_in_closed_form_where_the_tail_underflows(q, xs):
    # scipy's generic logsf is log(sf): -inf once sf underflows (q = 1: beyond |x| ~ 38).
    x = np.array(xs)
    reference = np.array([float(_log_lower_tail_reference(v, q)) for v in xs])
    assert qgaussian.logcdf(-x, q) == pytest.approx(reference, rel=1e-13)
    assert qgaussian.logsf(x, q) == pytest.approx(reference, rel=1e-13)
    # the scipy path (list input, array q) uses the same closed form
    assert qgaussian.logsf(list(xs), np.full(x.size, q)) == pytest.approx(reference, rel=1e-13)
    # the near side: ln(1 - tail), as precise as the tail itself (see the edge test below)
    rel = 1e-13 if q >= 1 else max(1e-13, _edge_error_bound(x, q).max())
    assert qgaussian.logcdf(x, q) == pytest.approx(np.log1p(-np.exp(reference)), rel=rel, abs=0)


def _edge_error_bound(x, q):
    """4 (m + 1) eps / delta, delta = 1 - |x|/a: the q < 1 problem's own conditioning.

    An ulp of x (or of the edge a = sqrt(2/(1 - q)) itself) moves ln(tail) by
    (m + 1)/delta ulps, m = 1/(1 - q): no method on float64 input does better.
    """
    delta = 1.0 - np.abs(x) / math.sqrt(2.0 / (1.0 - q))
    return 4.0 * (1.0 / (1.0 - q) + 1.0) * np.finfo(float).eps / delta


@pytest.mark.parametrize("q", [0.9, 0.5, 0.3, -2.0])
def test_precision_near_the_compact_edge_is_the_stated_conditioning(q):
    edge = math.sqrt(2.0 / (1.0 - q))
    x = edge * (1.0 - np.array([1e-1, 1e-3, 1e-6, 1e-9, 1e-12]))
    tail = np.array([float(mpref.lower_tail(v, q)) for v in x])
    density = np.array([float(mp.exp(mpref.logpdf(v, q))) for v in x])
    bound = _edge_error_bound(x, q)
    assert np.all(np.abs(qgaussian.cdf(-x, q) / tail - 1.0) <= bound)
    assert np.all(np.abs(qgaussian.sf(x, q) / tail - 1.0) <= bound)
    assert np.all(np.abs(qgaussian.pdf(x, q) / density - 1.0) <= bound)


def test_logsf_at_q_equal_one_is_scipy_norm_logsf():
    assert qgaussian.logsf(100.0, 1.0) == pytest.approx(stats.norm.logsf(100.0), rel=1e-15)
    assert qgaussian.logsf(100, 1) == pytest.approx(-5005.524208694205, rel=1e-15)


def test_q_equal_one_as_python_scalar_through_scipy_machinery():
    import pickle

    sample = stats.norm.rvs(size=200, random_state=np.random.default_rng(5))
    for q in (1, 1.0):
        frozen = qgaussian(q)
        assert frozen.support() == (-np.inf, np.inf)
        assert frozen.cdf(0.3) == pytest.approx(stats.norm.cdf(0.3), rel=1e-15)
        assert pickle.loads(pickle.dumps(frozen)).ppf(0.975) == pytest.approx(1.959963984540054)
        assert qgaussian.nnlf((q, 0.0, 1.0), sample) == pytest.approx(
            -stats.norm.logpdf(sample).sum(), rel=1e-13
        )
        assert qgaussian.expect(lambda y: y**2, args=(q,)) == pytest.approx(1.0, rel=1e-10)


def test_keyword_q_is_the_shape_in_every_method():
    assert qgaussian.ppf(0.9, q=1.5) == qgaussian.ppf(0.9, 1.5)
    assert qgaussian.isf(0.9, q=1.5, scale=2.0) == qgaussian.isf(0.9, 1.5, 0.0, 2.0)
    assert qgaussian(q=1.5).median() == 0.0
    low, high = qgaussian(q=1.5).interval(0.9)
    # q = 3/2 is a Student t with nu = 3 whose variate is t = y sqrt((q - 1) nu / 2)
    nu = 3.0
    expected = stats.t.ppf(0.95, nu) / math.sqrt(0.5 * nu * 0.5)
    assert (low, high) == pytest.approx((-expected, expected), rel=1e-14)
    assert qgaussian.interval(0.9, q=1.5) == pytest.approx((-expected, expected), rel=1e-14)
    with pytest.raises(TypeError, match="both by position and keyword"):
        qgaussian.ppf(0.5, 1.5, q=1.5)
    with pytest.raises(TypeError, match="probability as the first positional"):
        qgaussian.ppf(q=0.5)


@pytest.mark.parametrize("method", ["pdf", "logpdf", "cdf", "sf", "logcdf", "logsf", "ppf", "isf"])
def test_zero_dimensional_input_returns_a_scalar_like_scipy(method):
    ours = getattr(qgaussian, method)(np.array(0.25), 1.5)
    reference = getattr(stats.t, method)(np.array(0.25), 3.0)  # scipy's own 0-d behaviour
    assert np.ndim(ours) == np.ndim(reference) == 0
    assert ours == getattr(qgaussian, method)(np.array([0.25]), 1.5)[0]


def test_invalid_shapes_give_nan_like_scipy():
    assert np.isnan(qgaussian.entropy(np.inf))
    with np.errstate(invalid="ignore"):
        assert np.isnan(stats.t.entropy(-1.0))  # scipy's own contract for an invalid shape
    with np.errstate(all="ignore"), pytest.warns(integrate.IntegrationWarning):
        assert np.isnan(qgaussian.expect(lambda y: y, args=(-np.inf,)))


@pytest.mark.parametrize("q", [0.5, 1.0, 1.5, 2.5, 2.9])
def test_scipy_fit_from_the_quantile_start_does_not_run_away(q):
    sample = qgaussian.rvs(q, loc=1.0, scale=2.0, size=2000, random_state=np.random.default_rng(7))
    fitted = qgaussian.fit(sample)
    # q of 2000 draws is known to ~0.1 (profile-likelihood width measured in test_fit)
    assert fitted[0] == pytest.approx(q, abs=0.15)
    # a maximum of the likelihood is at least as likely as the truth (a run-away is not)
    assert qgaussian.nnlf(fitted, sample) <= qgaussian.nnlf((q, 1.0, 2.0), sample)
    assert fitted[2] == pytest.approx(2.0, rel=0.2)


# nu = 3, 2, 1 (q = 3/2, 5/3, 2): the cdf and quantile are elementary (closed forms in the
# kernels). q = 5/3 in float64 is nu = 2 - 4e-16, which the kernels take as nu = 2: the
# answers are those of the exact q = 5/3, the q that rounds to the float given, so the
# references are computed at the exact q (at the float q they differ by up to
# 4e-16 ln(t), the far tail's own condition in q).
CLOSED_FORM_Q = [1.5, 5 / 3, 2.0]
EXACT_Q = {1.5: mp.mpf(3) / 2, 5 / 3: mp.mpf(5) / 3, 2.0: mp.mpf(2)}


@pytest.mark.parametrize("q", CLOSED_FORM_Q)
def test_closed_form_cdf_and_sf_against_mpmath(q):
    x = np.concatenate([[0.0, 1e-12, 1e-3], np.geomspace(0.01, 1e150, 60)])
    lower, upper = qgaussian.cdf(-x, q), qgaussian.sf(x, q)
    np.testing.assert_array_equal(lower, upper)  # one tail, both directions
    for xi, value, near in zip(x, lower, qgaussian.cdf(x, q), strict=True):
        reference = mpref.lower_tail(xi, EXACT_Q[q])
        if reference > 1e-300:
            assert _relative(value, reference) <= 2e-15, (q, xi, value)
        assert _relative(near, 1 - reference) <= 2 * EPS, (q, xi)  # one rounding of 1 - P


@pytest.mark.parametrize("q", CLOSED_FORM_Q)
def test_closed_form_quantile_against_mpmath(q):
    # both formulations of the nu = 3 root: the series inversion (tail < 3e-11) and the
    # Halley steps, up to the centre
    tail = np.concatenate(
        [np.geomspace(1e-300, 0.4, 200), 0.5 - np.geomspace(1e-1, 1e-15, 15), [0.5]]
    )
    y = -qgaussian.ppf(tail, q)
    assert y[-1] == 0.0
    # the tail's relative condition in y, y f(y)/P (at most nu), turns y's rounding into P's
    condition = y[:-1] * qgaussian.pdf(y[:-1], q) / tail[:-1]
    for t, yi, c in zip(tail[:-1], y[:-1], condition, strict=True):
        reference = mpref.lower_tail(yi, EXACT_Q[q])  # the exact tail at our quantile
        assert _relative(reference, t) <= 4 * EPS * (1.0 + c), (q, t, yi)
    np.testing.assert_array_equal(qgaussian.isf(tail, q), y)
    # near the centre the quantile keeps its own relative precision, y ~ (p - 1/2)/f(0)
    for p in 0.5 + np.geomspace(1e-15, 0.2, 15):
        yi = qgaussian.ppf(p, q)
        relative_y = (mpref.cdf(yi, EXACT_Q[q]) - mp.mpf(p)) / (
            mp.exp(mpref.logpdf(yi, EXACT_Q[q])) * yi
        )
        assert abs(relative_y) <= 4 * EPS, (q, p, yi)


@pytest.mark.parametrize("q", [2.0, 1.5, 1.25])
def test_rational_density_against_mpmath(q):
    # p = 1/(q - 1) = 1, 2, 4 exactly: the density is evaluated without a logarithm, so
    # p + 1 roundings bound its error, also where ln f ~ -1e3 (exp would cost 1e3 ulps)
    x = np.array([0.0, 1e-8, 0.3, 1.0, 7.0, 1e3, 1e20, 1e60, 1e150, 1e160, 1e300])
    for xi, value in zip(x, qgaussian.pdf(x, q, loc=0.0, scale=1.0), strict=True):
        reference = mp.exp(mpref.logpdf(xi, q))
        if reference > 1e-300:
            assert _relative(value, reference) <= 4 * (1 / (q - 1) + 1) * EPS, (q, xi)
        else:
            assert value <= 1e-300


def test_density_does_not_depend_on_the_thread_count(numba_threads, monkeypatch):
    import importlib

    import superstat._threads

    module = importlib.import_module("superstat.qgaussian")
    # the count is measured (superstat._threads); with empty probes and holds the calls
    # alternate 1 thread, 2 threads, the faster one
    monkeypatch.setattr(superstat._threads, "PROBE_SECONDS", 0.0)
    monkeypatch.setattr(superstat._threads, "HOLD", 0)
    monkeypatch.setattr(module, "_DENSITY_THREADS", {})
    x = qgaussian.rvs(1.3, size=300_000, random_state=np.random.default_rng(4))
    numba_threads(1)
    single = qgaussian.logpdf(x, 1.3, 0.5, 2.0), qgaussian.pdf(x, 1.5)
    assert module._DENSITY_THREADS == {}  # one thread: nothing to choose
    numba_threads(2)
    for _ in range(3):
        double = qgaussian.logpdf(x, 1.3, 0.5, 2.0), qgaussian.pdf(x, 1.5)
        for one, two in zip(single, double, strict=True):
            np.testing.assert_array_equal(one, two)
    assert all(t > 0 for t in module._DENSITY_THREADS[2].per_unit.values())  # both ran


def _density_in_child(x, expected):
    np.testing.assert_array_equal(qgaussian.pdf(x, 1.5), expected)  # else exit code 1


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this system")
def test_a_forked_child_evaluates_the_density_on_threads_of_its_own(numba_threads, monkeypatch):
    # the parent's pool has live threads; a child forked from it inherits the pool object
    # but none of its threads, and a task given to that pool would never run
    import importlib
    import multiprocessing

    module = importlib.import_module("superstat.qgaussian")
    monkeypatch.setattr(module.ThreadChoice, "next", lambda self: (2, 1))  # always 2 threads
    numba_threads(2)
    x = np.linspace(-5.0, 5.0, 200_000)
    expected = qgaussian.pdf(x, 1.5)
    assert 2 in module._POOLS
    child = multiprocessing.get_context("fork").Process(target=_density_in_child,
                                                         args=(x, expected))  # fmt: skip
    child.start()
    child.join(30)
    if child.is_alive():
        child.kill()
    assert child.exitcode == 0


@pytest.mark.parametrize("size", [-1, (2, -1), 2.5])
def test_rvs_refuses_a_size_that_is_no_shape_naming_it(size):
    with pytest.raises(ValueError, match=r"qgaussian\.rvs: size must be an integer >= 0"):
        qgaussian(1.5).rvs(size=size, random_state=np.random.default_rng(0))


def test_rvs_takes_numpy_integer_sizes_as_python_ones():
    draws = [qgaussian.rvs(1.5, size=s, random_state=np.random.default_rng(4))
             for s in (np.int64(5), 5, (np.int32(5),))]  # fmt: skip
    np.testing.assert_array_equal(draws[0], draws[1])
    np.testing.assert_array_equal(draws[0], draws[2])


@pytest.mark.parametrize("q", [2.0, 1.5, 4 / 3, 1.25, 0.5, 2.0000001, 1.0])
def test_pdf_at_a_subnormal_scale(q):
    # the rational densities (p or m in 1..4) raised OverflowError: 1/(Z scale) > 1e308
    scale, x = 1e-310, np.array([0.0, 1e-300, 3e-310])
    expected = [float(mp.exp(mpref.logpdf(v / scale, q)) / scale) if _inside_support(q, v / scale)
                else 0.0 for v in x]  # fmt: skip
    with np.errstate(over="ignore"):  # the density at 0 is beyond the float range: inf
        ours = qgaussian.pdf(x, q, scale=scale)
    assert ours[0] == math.inf
    np.testing.assert_allclose(ours[1:], expected[1:], rtol=1e-12)
