"""The Barenblatt solution against an independent mpmath construction and the PDE itself."""

import math

import mpmath as mp
import numpy as np
import pytest

from nldiffusion import exact


def _mp_barenblatt(nu, dimension=1, D=1, mass=1):
    """p(r, t) = (D t)^-alpha [C - k xi^2]_+^(1/(nu - 1)), with C found from the mass by
    mpmath quadrature and root finding: nothing shared with nldiffusion.exact."""
    nu, D, mass = mp.mpf(nu), mp.mpf(D), mp.mpf(mass)
    d = dimension
    alpha = d / (d * (nu - 1) + 2)
    beta = alpha / d
    k = alpha * (nu - 1) / (2 * nu * d)
    area = 2 * mp.pi ** (mp.mpf(d) / 2) / mp.gamma(mp.mpf(d) / 2)

    def profile(xi, c):
        base = c - k * xi**2
        return base ** (1 / (nu - 1)) if base > 0 else mp.mpf(0)

    def total(c):
        if nu > 1:
            edge = mp.sqrt(c / k)
            return area * mp.quad(lambda r: r ** (d - 1) * profile(r, c), [0, edge / 2, edge])
        return area * mp.quad(lambda r: r ** (d - 1) * profile(r, c), [0, 1, 10, mp.inf])

    c = mp.findroot(lambda c: total(c) - mass, mp.mpf(1))
    return lambda r, t: (D * t) ** (-alpha) * profile(r * (D * t) ** (-beta), c)


@pytest.mark.parametrize("nu", [0.4, 0.5, 0.8, 1.5, 2.0, 3.0])
@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_barenblatt_against_independent_mpmath(nu, dimension):
    if nu <= (dimension - 2) / dimension:
        pytest.skip("no finite-mass solution")
    reference = _mp_barenblatt(nu, dimension, D=1.7, mass=2.5)
    t = 3.0
    front = float(exact.front_position(t, nu, 1.7, 2.5, dimension))
    r = np.linspace(0, min(5.0, 0.95 * front), 9)
    ours = exact.barenblatt(r, t, nu, 1.7, 2.5, dimension)
    for value, point in zip(ours, r, strict=True):
        assert value == pytest.approx(float(reference(point, t)), rel=1e-10)


@pytest.mark.parametrize("nu", [0.5, 2.0])
@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_barenblatt_solves_the_pde(nu, dimension):
    # residual of p_t - D r^(1-d) (r^(d-1) (p^nu)_r)_r by mpmath differentiation, D = 0.7
    d, D = dimension, 0.7
    sigma = lambda t: float(exact.barenblatt_scale(t, nu, D, 1.0, d))  # noqa: E731

    def p(r, t):
        with mp.workdps(30):
            return mp.mpf(float(exact.barenblatt(np.array([float(r)]), float(t), nu, D, 1.0, d)[0]))

    # The float implementation limits the finite differences: compare the two sides of the
    # PDE at a relative step of 1e-4, where truncation and rounding are both ~1e-7.
    t = 2.0
    for r in (0.3 * sigma(t), 1.1 * sigma(t)):
        h_t, h_r = 1e-4 * t, 1e-4 * sigma(t)
        dp_dt = (p(r, t + h_t) - p(r, t - h_t)) / (2 * h_t)

        def flux(x, h=h_r):
            u = lambda y: p(y, t) ** nu  # noqa: E731
            return x ** (d - 1) * (u(x + h / 2) - u(x - h / 2)) / h

        rhs = D * (flux(r + h_r / 2) - flux(r - h_r / 2)) / h_r / r ** (d - 1)
        assert float(dp_dt) == pytest.approx(float(rhs), rel=2e-5)


def test_one_dimensional_solution_is_the_textbook_barenblatt_profile():
    # Written out, not through qgaussian (which barenblatt uses): p = t^-1/3 F(x t^-1/3),
    # F = (C - k xi^2)_+^(1/(nu - 1)) with k = (nu - 1)/(2 D nu (nu + 1)); the mass gives C
    t, D, mass = 4.0, 2.0, 3.0
    x = np.linspace(-12.0, 12.0, 49)
    xi = x * t ** (-1 / 3)
    # nu = 2, the porous medium equation: int (C - k xi^2)_+ = 4 C^(3/2) / (3 sqrt(k))
    k = 1 / (12 * D)
    c = (3 * mass * math.sqrt(k) / 4) ** (2 / 3)
    medium = t ** (-1 / 3) * np.maximum(c - k * xi**2, 0.0)
    # (x = +-6 lies on the front itself, where C - k xi^2 rounds to +-1e-16)
    np.testing.assert_allclose(exact.barenblatt(x, t, 2.0, D, mass), medium, rtol=1e-13,
                               atol=1e-14 * medium.max())  # fmt: skip
    # nu = 1/2, fast diffusion (q = 3/2): F = (C + a xi^2)^-2, a = 1/(3 D) (beta = 2/3 here:
    # p = t^-2/3 F(x t^-2/3)); int = pi / (2 C^(3/2) sqrt(a))
    a = 1 / (3 * D)
    c = (math.pi / (2 * mass * math.sqrt(a))) ** (2 / 3)
    xi = x * t ** (-2 / 3)
    fast = t ** (-2 / 3) * (c + a * xi**2) ** -2
    np.testing.assert_allclose(exact.barenblatt(x, t, 0.5, D, mass), fast, rtol=1e-13)


def test_scale_is_continuous_through_nu_equal_one():
    at_one = float(exact.barenblatt_scale(5.0, 1.0, 0.5))
    assert at_one == pytest.approx(math.sqrt(2 * 0.5 * 5.0), rel=1e-15)  # heat kernel
    for nu in (1 - 1e-9, 1 + 1e-9):
        assert float(exact.barenblatt_scale(5.0, nu, 0.5)) == pytest.approx(at_one, rel=1e-8)


@pytest.mark.parametrize("dimension", [1, 2, 3])
@pytest.mark.parametrize("nu", [0.7, 1.0, 2.5])
def test_moments_and_cell_masses(dimension, nu):
    t = 1.5
    r = np.concatenate([[0.0], np.geomspace(1e-3, 1e4, 3000)])
    if dimension == 1:
        r = np.concatenate([-r[::-1], r[1:]])
    masses = exact.cell_masses(r, t, nu, 1.0, 2.0, dimension)
    assert masses.sum() == pytest.approx(
        2.0 * (1 - exact.share_beyond(1e4, t, nu, 1.0, 2.0, dimension))
    )
    assert np.all(masses >= 0)
    # second moment: integrate the exact density with mpmath
    area = 2 * mp.pi ** (dimension / 2) / mp.gamma(dimension / 2) if dimension > 1 else 2
    density = lambda x: float(exact.barenblatt(np.array([float(x)]), t, nu, 1.0, 2.0, dimension)[0])  # noqa: E731
    front = float(exact.front_position(t, nu, 1.0, 2.0, dimension))
    upper = front if np.isfinite(front) else mp.inf
    m2 = area * mp.quad(lambda x: x ** (dimension + 1) * density(x), [0, 1, upper])
    assert float(exact.second_moment(t, nu, 1.0, 2.0, dimension)) == pytest.approx(
        float(m2) / 2.0, rel=1e-8
    )


def test_msd_exponent_and_its_domain():
    assert exact.msd_exponent(0.5) == pytest.approx(4 / 3)  # q = 3/2: the paper's t^1.33
    assert exact.msd_exponent(1.5, dimension=2) == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="infinite for nu <= d/\\(d \\+ 2\\)"):
        exact.msd_exponent(1 / 3)
    assert np.isinf(exact.second_moment(1.0, 0.3))


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"nu": 0.0}, "not a forward diffusion"),
        ({"nu": -1.0}, "not a forward diffusion"),
        ({"nu": 0.3, "dimension": 3}, "finite-mass"),
        ({"nu": 0.5, "D": -1.0}, "D must be"),
        ({"nu": 0.5, "mass": 0.0}, "mass must be"),
        ({"nu": 0.5, "dimension": 4}, "dimension must be"),
    ],
)
def test_invalid_parameters_are_refused(kwargs, fragment):
    args = {"x": np.array([0.0]), "t": 1.0, **kwargs}
    with pytest.raises(ValueError, match=fragment):
        exact.barenblatt(**args)


def _mp_barenblatt_closed_form(r, t, nu, dimension, D=1, mass=1):
    """p(r, t) = (D t)^-alpha [C - k xi^2]_+^(1/(nu - 1)) with C from the mass integral in
    closed form (a Beta function), in mpmath at 60 digits: usable where the quadrature of
    ``_mp_barenblatt`` cannot follow (sigma ~ exp(-1e6) near the finite-mass bound)."""
    with mp.workdps(60):
        nu, t, D, mass, r = (mp.mpf(v) for v in (nu, t, D, mass, r))
        d, half_d = dimension, mp.mpf(dimension) / 2
        alpha = d / (d * (nu - 1) + 2)
        k = alpha * (nu - 1) / (2 * nu * d)
        area = 2 * mp.pi**half_d / mp.gamma(half_d) if d > 1 else mp.mpf(2)
        xi2 = (r * (D * t) ** (-alpha / d)) ** 2
        if nu < 1:  # mass = area C^(d/2 - p) |k|^(-d/2) B(d/2, p - d/2) / 2
            p = 1 / (1 - nu)
            beta_function = mp.beta(half_d, p - half_d) / 2
            log_c = (mp.log(mass / (area * beta_function)) + half_d * mp.log(-k)) / (half_d - p)
            return float((D * t) ** (-alpha) * (mp.exp(log_c) - k * xi2) ** (-p))
        m = 1 / (nu - 1)  # mass = area C^(d/2 + m) k^(-d/2) B(d/2, m + 1) / 2
        beta_function = mp.beta(half_d, m + 1) / 2
        log_c = (mp.log(mass / (area * beta_function)) + half_d * mp.log(k)) / (half_d + m)
        base = mp.exp(log_c) - k * xi2
        return float((D * t) ** (-alpha) * base**m) if base > 0 else 0.0


@pytest.mark.parametrize(
    ("nu", "dimension"),
    [
        (1 / 3 + 1e-6, 3),  # issue 18: "math domain error"
        (1 / 3 + 1e-12, 3),
        (float(np.nextafter(1 / 3, 1)), 3),  # the first float above the bound
        (1e-6, 2),
        (1e-20, 2),
        (0.5, 3),  # an ordinary case through the same reference
    ],
)
def test_barenblatt_near_the_finite_mass_bound(nu, dimension):
    # sigma(t) is exp(-1e6) or smaller there; beyond the core the density is finite
    r = np.array([0.5, 1.0, 3.0])
    ours = exact.barenblatt(r, 1.3, nu, 0.8, 2.0, dimension)
    expected = [_mp_barenblatt_closed_form(x, 1.3, nu, dimension, 0.8, 2.0) for x in r]
    np.testing.assert_allclose(ours, expected, rtol=1e-12)


def test_width_outside_float64_is_refused_by_name():
    with pytest.raises(ValueError, match=r"barenblatt_scale: the width sigma\(t\) = exp\(-9"):
        exact.barenblatt_scale(1.0, 1 / 3 + 1e-6, dimension=3)
    with pytest.raises(ValueError, match=r"cell_masses: the width sigma\(t\)"):
        exact.cell_masses([0.0, 1.0], 1.0, 1 / 3 + 1e-6, dimension=3)
    # D t overflows where ln sigma does not: refused, not sigma = inf
    with pytest.raises(ValueError, match=r"second_moment: the width sigma\(t\) = exp\(92"):
        exact.second_moment(1e300, 0.5, 1e300)
    with pytest.raises(ValueError, match=r"barenblatt: nu = 1e-320 is too close"):
        exact.barenblatt([1.0], 1.0, 1e-320, dimension=2)


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_mesa_limit_of_a_huge_exponent(dimension):
    # nu -> inf: the porous-medium solution tends to a plateau of height 1 (issue 18: nan)
    r = np.array([0.0, 0.3]) if dimension > 1 else np.array([-0.3, 0.0, 0.3, 0.9])
    ours = exact.barenblatt(r, 1.0, 1e300, dimension=dimension)
    expected = [_mp_barenblatt_closed_form(abs(x), 1.0, 1e300, dimension) for x in r]
    np.testing.assert_allclose(ours, expected, rtol=1e-12)
    if dimension == 1:  # the plateau holds the mass: [-M/2, M/2] at height 1
        np.testing.assert_allclose(ours, [1.0, 1.0, 1.0, 0.0], rtol=1e-12)
        assert float(exact.front_position(1.0, 1e300, mass=2.0)) == pytest.approx(1.0, rel=1e-12)


def _mp_beta_split(a, b, v, w):
    """(I_v(a, b), 1 - I_v(a, b)) from mpmath's hypergeometric series of positive terms,
    x^a (1 - x)^b 2F1(a + b, 1; a + 1; x) / (a B(a, b)), on the smaller of v and w = 1 - v."""
    a, b = mp.mpf(a), mp.mpf(b)

    def regularised(x, a, b):
        series = mp.hyp2f1(a + b, 1, a + 1, x, maxterms=10**5)
        return x**a * (1 - x) ** b * series / (a * mp.beta(a, b))

    if v == 0:
        return mp.mpf(0), mp.mpf(1)
    if v < 0.5:
        below = regularised(v, a, b)
        return below, 1 - below
    above = regularised(w, b, a) if w > 0 else mp.mpf(0)
    return 1 - above, above


def _mp_radial(r, q, dimension, weight=0):
    """(P(R <= r), P(R > r)) of the radial standard q-Gaussian (weight 2: of its r^2-weighted
    law) at 80 digits: v = z/(1 + z) (q > 1) or z (q < 1), z = |1 - q| r^2/2, is Beta."""
    with mp.workdps(80):  # P(R > r) ~ 1e-32 as 1 - P(R <= r) needs the digits
        q, r = mp.mpf(q), mp.mpf(r)
        a = mp.mpf(dimension) / 2 + weight / 2
        z = abs(1 - q) * r**2 / 2
        if q > 1:
            return _mp_beta_split(a, 1 / (q - 1) - mp.mpf(dimension) / 2 - weight / 2,
                                  z / (1 + z), 1 / (1 + z))  # fmt: skip
        v = min(z, mp.mpf(1))
        return _mp_beta_split(a, 1 / (1 - q) + 1, v, 1 - v)


def test_the_radial_beta_law_reference_against_quadrature():
    # the reference's Beta law, checked once against the profile integrated directly
    q, dimension, r = 1.5, 2, 2.0
    with mp.workdps(30):
        profile = lambda s: s ** (dimension - 1) * (1 + (q - 1) * s * s / 2) ** (-1 / (q - 1))  # noqa: E731
        inside = mp.quad(profile, [0, r])
        below = inside / (inside + mp.quad(profile, [r, 10, 1e3, mp.inf]))
    assert float(_mp_radial(r, q, dimension)[0]) == pytest.approx(float(below), rel=1e-20)


@pytest.mark.parametrize(
    ("nu", "dimension", "radii"),
    [
        # near nu = 1 one of the two probabilities is within 1e-14 of 1 (issue 16 review:
        # the masses summed to 0.997-1.0046 at nu = 1 -+ 1e-14)
        (1 - 1e-14, 2, [0.0, 0.5, 2.0, 8.0, 12.0]),
        (1 + 1e-14, 2, [0.0, 0.5, 2.0, 8.0, 12.0]),
        (1 - 1e-10, 3, [0.0, 0.5, 2.0, 8.0, 12.0]),
        (1 + 1e-10, 3, [0.0, 0.5, 2.0, 8.0, 12.0]),
        # heavy tails: the median lies beyond 1e8 sigma, where z/(1 + z) rounds to 1
        (0.34, 3, [0.0, 1.0, 1e3, 1e9, 1e10, 1e12, 1e30]),
        (0.4, 3, [0.0, 1.0, 1e3, 1e9, 1e12]),
        (0.5, 2, [0.0, 0.5, 2.0, 1e3, 1e9]),
        (2.0, 3, [0.0, 0.5, 1.0, 1.4, 2.0]),  # compact support: edge at sqrt(2) sigma
    ],
)
def test_radial_cell_masses_near_nu_one_and_in_heavy_tails(nu, dimension, radii):
    sigma = float(exact.barenblatt_scale(1.0, nu, dimension=dimension))
    radii = np.array(radii)
    masses = exact.cell_masses(radii * sigma, 1.0, nu, dimension=dimension)
    split = [_mp_radial(r, 2 - nu, dimension) for r in radii]
    below, beyond = [float(s[0]) for s in split], [float(s[1]) for s in split]
    # each cell from the side where its probabilities are small, as cell_masses does
    expected = [
        float(split[i + 1][0] - split[i][0] if beyond[i] >= 0.5 else split[i][1] - split[i + 1][1])
        for i in range(len(radii) - 1)
    ]
    np.testing.assert_allclose(masses, expected, rtol=1e-11, atol=1e-300)
    for r, far in zip(radii, beyond, strict=True):
        assert exact.share_beyond(r * sigma, 1.0, nu, dimension=dimension) == pytest.approx(
            far, rel=1e-11, abs=1e-300
        )
    assert below[0] == 0.0


@pytest.mark.parametrize("nu", [1 - 1e-14, 1 + 1e-14, 0.7, 2.0])
@pytest.mark.parametrize("dimension", [2, 3])
def test_share_of_the_second_moment_beyond_a_radius(nu, dimension):
    sigma = float(exact.barenblatt_scale(1.0, nu, dimension=dimension))
    for r in (0.5, 1.2, 6.0):
        expected = float(_mp_radial(r, 2 - nu, dimension, weight=2)[1])
        ours = exact.share_beyond(r * sigma, 1.0, nu, dimension=dimension, order=2)
        assert ours == pytest.approx(expected, rel=1e-11, abs=1e-300)
