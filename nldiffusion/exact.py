"""The exact self-similar (Barenblatt / Tsallis) solution of dp/dt = D lap(p^nu).

From a point source of mass M at t = 0, in d dimensions (Barenblatt 1952; Tsallis & Bukman,
PRE 54, R2197, 1996):

    p(r, t) = (D t)^(-alpha) F(r (D t)^(-beta)),   F(xi) = [C - k xi^2]_+^(1/(nu - 1)),
    alpha = d / (d (nu - 1) + 2),   beta = alpha / d,   k = alpha (nu - 1) / (2 nu d).

Derivation sketch: the ansatz balances dp/dt ~ t^(-alpha - 1) against lap(p^nu) ~
t^(-alpha nu - 2 beta); mass conservation fixes alpha = d beta; the ODE for F integrates once
to F^(nu - 1) = C - k xi^2; C is fixed by the mass. For nu < 1, k < 0 and F is a fat-tailed
``(C + |k| xi^2)^(-1/(1 - nu))``.

Written with q = 2 - nu it is a q-Gaussian: ``F`` is proportional to ``e_q(-xi^2 / (2 s^2))``
with ``s^2 = C nu d / alpha``. So in 1D ``p(x, t) = M * qgaussian(2 - nu, scale=sigma(t)).pdf(x)``
with ``sigma(t) = s (D t)^beta``; this module computes sigma(t) and evaluates the profile in
that form, for every d, so that the 1D case *is* superstat's qgaussian.

A finite mass needs ``nu > (d - 2)/d`` (all nu > 0 in d = 1, 2); a finite second moment
``nu > d/(d + 2)`` (nu > 1/3 in 1D), and then ``<r^2> ~ t^(2 beta) = t^(2/(d (nu - 1) + 2))``.
"""

import math

import numpy as np
from scipy import special

from superstat import _checks
from superstat._checks import InputError
from superstat.qgaussian import qgaussian
from superstat.special import log_gamma_ratio


def _check(
    where: str, nu, diffusivity, mass, dimension, *, diffusivity_name: str = "D"
) -> tuple[float, float, float, int]:
    """Validated (nu, diffusivity, mass, dimension); each error names its parameter."""
    dimension = _checks.choice(where, "dimension", dimension, (1, 2, 3))
    nu = _checks.in_range(
        where, "nu", nu, 0.0, math.inf, note="nu <= 0 is not a forward diffusion with D > 0"
    )
    if not nu > (dimension - 2) / dimension:
        raise InputError(
            f"{where}: nu must exceed (d - 2)/d = {(dimension - 2) / dimension:.4g} in "
            f"d = {dimension} for a finite-mass Barenblatt solution, got {nu}"
        )
    diffusivity = _checks.positive(where, diffusivity_name, diffusivity)
    mass = _checks.positive(where, "mass", mass)
    return nu, diffusivity, mass, dimension


def _times(where: str, t) -> np.ndarray:
    t = _checks.real_array(where, "t", t)
    if np.any(t <= 0):
        raise InputError(
            f"{where}: t must be finite and > 0 (the source acts at t = 0), got min {t.min()}"
        )
    return t


def exponents(nu: float, dimension: int = 1) -> tuple[float, float]:
    """(alpha, beta): amplitude ~ t^-alpha, width ~ t^beta; <r^2> ~ t^(2 beta)."""
    nu, _, _, dimension = _check("exponents", nu, 1.0, 1.0, dimension)
    alpha = dimension / (dimension * (nu - 1.0) + 2.0)
    return alpha, alpha / dimension


def log_normalisation(q: float, dimension: int) -> float:
    """ln of int e_q(-r^2/2) d^d r (the d-dimensional q-Gaussian's Z at unit scale)."""
    half_d = 0.5 * dimension
    if q == 1.0:
        return half_d * math.log(2.0 * math.pi)
    if q > 1.0:
        p = 1.0 / (q - 1.0)
        if not p > half_d:
            return math.inf
        # (2 pi p)^(d/2) Gamma(p - d/2)/Gamma(p)
        return half_d * math.log(2.0 * math.pi) + log_gamma_ratio(p, -half_d, p - half_d)
    m = 1.0 / (1.0 - q)
    # (2 pi m)^(d/2) Gamma(m + 1)/Gamma(m + 1 + d/2)
    return (
        half_d * math.log(2.0 * math.pi)
        - log_gamma_ratio(m + 1.0, half_d, m + 1.0 + half_d)
        - half_d * math.log1p(1.0 / m)
    )


def _sigma(t: np.ndarray, nu: float, diffusivity: float, mass: float, dimension: int):
    """sigma(t) from validated arguments (see :func:`barenblatt_scale`)."""
    alpha, beta = exponents(nu, dimension)
    q = 2.0 - nu
    # s^2 = C nu d / alpha and M = C^(1/(nu - 1)) s^d Z  =>  ln s below (exact also at nu = 1)
    log_nu_d_over_alpha = math.log(nu * dimension / alpha)
    log_s = 0.5 * log_nu_d_over_alpha + alpha * (nu - 1.0) / dimension * (
        math.log(mass) - 0.5 * dimension * log_nu_d_over_alpha - log_normalisation(q, dimension)
    )
    return np.exp(log_s + beta * np.log(diffusivity * t))


def barenblatt_scale(
    t, nu: float, diffusivity: float = 1.0, mass: float = 1.0, dimension: int = 1
) -> np.ndarray:
    """sigma(t): the profile is ``mass * e_q(-r^2/(2 sigma^2)) / (sigma^d Z_q)``, q = 2 - nu."""
    where = "barenblatt_scale"
    nu, diffusivity, mass, dimension = _check(
        where, nu, diffusivity, mass, dimension, diffusivity_name="diffusivity"
    )
    return _sigma(_times(where, t), nu, diffusivity, mass, dimension)


def barenblatt(
    x, t, nu: float, D: float = 1.0, mass: float = 1.0, dimension: int = 1
) -> np.ndarray:
    """The exact density p(x, t) (1D, x signed) or p(r, t) (radial, d = 2, 3)."""
    where = "barenblatt"
    nu, D, mass, dimension = _check(where, nu, D, mass, dimension)
    sigma = float(_sigma(_checks.positive(where, "t", t), nu, D, mass, dimension))
    x = _checks.real_array(where, "x", x)
    if dimension > 1 and np.any(x < 0):
        raise InputError(
            f"{where}: x is the radius r >= 0 in dimension {dimension}, got min {x.min()}"
        )
    q = 2.0 - nu
    if dimension == 1:
        return mass * qgaussian.pdf(np.atleast_1d(x), q, 0.0, sigma).reshape(x.shape)
    # e_q(-r^2/(2 sigma^2)) / (sigma^d Z_d), through the 1D kernel: pdf_1 * Z_1 = e_q.
    standard = np.atleast_1d(x / sigma)
    log_eq = qgaussian.logpdf(standard, q) + log_normalisation(q, 1)
    log_density = log_eq - dimension * math.log(sigma) - log_normalisation(q, dimension)
    return (mass * np.exp(log_density)).reshape(x.shape)


def _radial_probabilities(r, q: float, dimension: int):
    """(P(R <= r), P(R > r)) of the d-dimensional standard q-Gaussian, each computed directly.

    ``z = |1 - q| r^2 / 2``: for q > 1, z/(1 + z) ~ Beta(d/2, 1/(q - 1) - d/2); for q < 1,
    z ~ Beta(d/2, 1/(1 - q) + 1); for q = 1, r^2/2 ~ Gamma(d/2).
    """
    half_d = 0.5 * dimension
    if q == 1.0:
        y = 0.5 * r * r
        return special.gammainc(half_d, y), special.gammaincc(half_d, y)
    z = 0.5 * abs(1.0 - q) * r * r
    if q > 1.0:
        shape = 1.0 / (q - 1.0) - half_d
        with np.errstate(over="ignore", invalid="ignore"):
            v, w = z / (1.0 + z), 1.0 / (1.0 + z)
        return special.betainc(half_d, shape, v), special.betainc(shape, half_d, w)
    z = np.minimum(z, 1.0)
    shape = 1.0 / (1.0 - q) + 1.0
    return special.betainc(half_d, shape, z), special.betainc(shape, half_d, 1.0 - z)


def share_beyond(
    radius: float,
    t: float,
    nu: float,
    D: float = 1.0,
    mass: float = 1.0,
    dimension: int = 1,
    order: int = 0,
) -> float:
    """Exact share of the mass (order 0) or of <r^2> (order 2) at |x| or r beyond ``radius``.

    Weighting by r^2 turns the radial Beta(d/2, b) law of the heavy (or compact) regime into
    Beta(d/2 + 1, b - 1) (or Beta(d/2 + 1, m + 1)): both shares are incomplete beta functions.
    """
    where = "share_beyond"
    nu, D, mass, dimension = _check(where, nu, D, mass, dimension)
    order = _checks.choice(where, "order", order, (0, 2))
    radius = _checks.non_negative(where, "radius", radius)
    t = _checks.positive(where, "t", t)
    sigma = float(_sigma(t, nu, D, mass, dimension))
    q = 2.0 - nu
    r = radius / sigma
    if order == 0:
        return float(_radial_probabilities(np.array(r), q, dimension)[1])
    if not np.isfinite(float(second_moment(t, nu, D, mass, dimension))):
        return 1.0
    half_d = 0.5 * dimension
    if q == 1.0:
        return float(special.gammaincc(half_d + 1.0, 0.5 * r * r))
    z = 0.5 * abs(1.0 - q) * r * r
    if q > 1.0:
        return float(special.betainc(1.0 / (q - 1.0) - half_d - 1.0, half_d + 1.0, 1.0 / (1.0 + z)))
    return 0.0 if z >= 1.0 else float(special.betaincc(half_d + 1.0, 1.0 / (1.0 - q) + 1.0, z))


def cell_masses(
    faces, t: float, nu: float, D: float = 1.0, mass: float = 1.0, dimension: int = 1
) -> np.ndarray:
    """Exact mass of the solution in each cell between consecutive ``faces``.

    Differences are taken of the cdf on the inner side and of the survival function on the
    outer side, so that tail cells keep their full relative precision (a difference of two
    numbers near 1 would lose it). In 1D the faces are signed x; radially, r >= 0.
    """
    where = "cell_masses"
    nu, D, mass, dimension = _check(where, nu, D, mass, dimension)
    faces = _checks.real_array(where, "faces", faces, (-1,))
    if faces.size < 2:
        raise InputError(f"{where}: faces must hold at least 2 positions, got {faces.size}")
    if np.any(np.diff(faces) <= 0):
        raise InputError(
            f"{where}: faces must be strictly increasing (each cell between two faces)"
        )
    if dimension > 1 and faces[0] < 0:
        raise InputError(
            f"{where}: faces are radii r >= 0 in dimension {dimension}, got {faces[0]}"
        )
    sigma = float(_sigma(_checks.positive(where, "t", t), nu, D, mass, dimension))
    q = 2.0 - nu
    if dimension == 1:
        # superstat's qgaussian: each tail from its own small argument, exact near q = 1
        lower = qgaussian.cdf(faces, q, 0.0, sigma)  # P(X <= x)
        upper = qgaussian.sf(faces, q, 0.0, sigma)  # P(X > x)
        left_half = 0.5 * (faces[:-1] + faces[1:]) < 0
    else:
        lower, upper = _radial_probabilities(faces / sigma, q, dimension)
        left_half = upper[:-1] >= 0.5
    from_lower, from_upper = np.diff(lower), -np.diff(upper)
    masses = np.where(left_half, from_lower, from_upper)
    return mass * masses


def second_moment(t, nu: float, D: float = 1.0, mass: float = 1.0, dimension: int = 1):
    """<x^2> (1D) or <r^2> (radial) of the exact solution; inf where it diverges.

    ``<r^2> = 2 d sigma^2 / (2 - (q - 1)(d + 2))``, finite for nu > d/(d + 2).
    """
    where = "second_moment"
    nu, D, mass, dimension = _check(where, nu, D, mass, dimension)
    sigma = _sigma(_times(where, t), nu, D, mass, dimension)
    q = 2.0 - nu
    denominator = 2.0 - (q - 1.0) * (dimension + 2)
    if denominator <= 0:
        return np.full_like(sigma, np.inf)
    return 2.0 * dimension * sigma**2 / denominator


def front_position(t, nu: float, D: float = 1.0, mass: float = 1.0, dimension: int = 1):
    """Edge of the support for nu > 1 (porous medium): sigma sqrt(2/(nu - 1)); inf otherwise."""
    where = "front_position"
    nu, D, mass, dimension = _check(where, nu, D, mass, dimension)
    sigma = _sigma(_times(where, t), nu, D, mass, dimension)
    if nu <= 1:
        return np.full_like(sigma, np.inf)
    return sigma * math.sqrt(2.0 / (nu - 1.0))


def msd_exponent(nu: float, dimension: int = 1) -> float:
    """2 beta = 2/(d (nu - 1) + 2), the exponent of <r^2> ~ t^(2 beta) (finite moment only)."""
    nu, _, _, dimension = _check("msd_exponent", nu, 1.0, 1.0, dimension)
    if not nu > dimension / (dimension + 2):
        raise InputError(
            f"msd_exponent: <r^2> is infinite for nu <= d/(d + 2) = "
            f"{dimension / (dimension + 2):.4g} "
            f"(q = 2 - nu >= {2 - dimension / (dimension + 2):.4g}); got nu = {nu}"
        )
    return 2.0 * exponents(nu, dimension)[1]
