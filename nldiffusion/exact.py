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


# 1/3 - float(1/3): near the 3D bound nu = 1/3, nu - 1/3 keeps every digit with it.
_THIRD_LOW = 2.0**-54 / 3.0


def _excess(nu: float, dimension: int) -> float:
    """e = nu - (d - 2)/d > 0, to full relative precision (alpha = 1/e, beta = 1/(d e)).

    Near the finite-mass bound alpha grows like 1/e, and the exponents that must cancel
    against it (2p - d below) are all formed from this one e.
    """
    if dimension == 3:
        return (nu - 1.0 / 3.0) - _THIRD_LOW  # the first difference is exact (Sterbenz)
    return nu - (dimension - 2) / dimension  # nu + 1 or nu: no cancellation


def exponents(nu: float, dimension: int = 1) -> tuple[float, float]:
    """(alpha, beta): amplitude ~ t^-alpha, width ~ t^beta; <r^2> ~ t^(2 beta)."""
    nu, _, _, dimension = _check("exponents", nu, 1.0, 1.0, dimension)
    excess = _excess(nu, dimension)
    return 1.0 / excess, 1.0 / (dimension * excess)


def log_normalisation(q: float, dimension: int) -> float:
    """ln of int e_q(-r^2/2) d^d r (the d-dimensional q-Gaussian's Z at unit scale)."""
    return _log_normalisation(2.0 - q, dimension)  # exact for 0 <= q <= 4 (Sterbenz)


def _log_normalisation(nu: float, dimension: int) -> float:
    """ln Z of :func:`log_normalisation` at q = 2 - nu, from nu itself: for q > 1 the
    Gamma argument p - d/2 = d e/(2 (1 - nu)) comes from :func:`_excess`, not from a
    difference that loses it near the finite-mass bound (or loses nu when q rounds to 2)."""
    half_d = 0.5 * dimension
    if nu == 1.0:
        return half_d * math.log(2.0 * math.pi)
    if nu < 1.0:
        p = 1.0 / (1.0 - nu)
        gamma_argument = dimension * _excess(nu, dimension) / (2.0 * (1.0 - nu))  # p - d/2
        if not gamma_argument > 0:
            return math.inf
        # (2 pi p)^(d/2) Gamma(p - d/2)/Gamma(p)
        return half_d * math.log(2.0 * math.pi) + log_gamma_ratio(p, -half_d, gamma_argument)
    m = 1.0 / (nu - 1.0)
    # (2 pi m)^(d/2) Gamma(m + 1)/Gamma(m + 1 + d/2), with m/(m + 1) = 1/nu
    return (
        half_d * math.log(2.0 * math.pi)
        - log_gamma_ratio(m + 1.0, half_d, m + 1.0 + half_d)
        - half_d * math.log(nu)
    )


def _log_sigma(t, nu: float, diffusivity: float, mass: float, dimension: int):
    """ln sigma(t) from validated arguments (see :func:`barenblatt_scale`).

    Kept as a logarithm: near the finite-mass bound sigma is far outside float64 (ln sigma
    ~ -1e6 at nu = 1/3 + 1e-6 in 3D) although the density beyond the core is not.
    """
    excess = _excess(nu, dimension)
    # s^2 = C nu d / alpha and M = C^(1/(nu - 1)) s^d Z  =>  ln s below (exact also at nu = 1);
    # nu d / alpha = nu d e and alpha (nu - 1)/d = (nu - 1)/(d e), formed so none overflows.
    log_nu_d_over_alpha = math.log(nu) + math.log(dimension * excess)
    log_s = 0.5 * log_nu_d_over_alpha + (nu - 1.0) / (dimension * excess) * (
        math.log(mass) - 0.5 * dimension * log_nu_d_over_alpha - _log_normalisation(nu, dimension)
    )
    # ln D + ln t: D t may overflow where sigma does not
    return log_s + (math.log(diffusivity) + np.log(t)) / (dimension * excess)


def _sigma(where: str, t, nu: float, diffusivity: float, mass: float, dimension: int):
    """sigma(t), refused where it is not a positive normal float64 (see :func:`_log_sigma`)."""
    log_sigma = np.asarray(_log_sigma(t, nu, diffusivity, mass, dimension))
    tiny, huge = math.log(np.finfo(float).tiny), math.log(np.finfo(float).max)
    outside = (log_sigma < tiny) | (log_sigma > huge)
    if np.any(outside):
        bound = (dimension - 2) / dimension
        raise InputError(
            f"{where}: the width sigma(t) = exp({float(log_sigma[outside][0]):.6g}) of the "
            f"solution at nu = {nu!r} in d = {dimension} is outside float64 (it vanishes as nu -> "
            f"(d - 2)/d = {bound:.4g}); barenblatt still evaluates the density"
        )
    return np.exp(log_sigma)


def barenblatt_scale(
    t, nu: float, diffusivity: float = 1.0, mass: float = 1.0, dimension: int = 1
) -> np.ndarray:
    """sigma(t): the profile is ``mass * e_q(-r^2/(2 sigma^2)) / (sigma^d Z_q)``, q = 2 - nu."""
    where = "barenblatt_scale"
    nu, diffusivity, mass, dimension = _check(
        where, nu, diffusivity, mass, dimension, diffusivity_name="diffusivity"
    )
    return _sigma(where, _times(where, t), nu, diffusivity, mass, dimension)


def barenblatt(
    x, t, nu: float, D: float = 1.0, mass: float = 1.0, dimension: int = 1
) -> np.ndarray:
    """The exact density p(x, t) (1D, x signed) or p(r, t) (radial, d = 2, 3).

    Near the finite-mass bound nu -> (d - 2)/d, sigma(t) leaves float64 while the density
    beyond the core does not (the mass collapses into the core, the tail stays finite):
    there it is evaluated from ln sigma (see :func:`_log_profile`).
    """
    where = "barenblatt"
    nu, D, mass, dimension = _check(where, nu, D, mass, dimension)
    t = _checks.positive(where, "t", t)
    x = _checks.real_array(where, "x", x)
    if dimension > 1 and np.any(x < 0):
        raise InputError(
            f"{where}: x is the radius r >= 0 in dimension {dimension}, got min {x.min()}"
        )
    log_sigma = float(_log_sigma(t, nu, D, mass, dimension))
    if not math.isfinite(log_sigma):
        raise InputError(
            f"{where}: nu = {nu!r} is too close to the finite-mass bound (d - 2)/d = "
            f"{(dimension - 2) / dimension:.4g} in d = {dimension}: even ln sigma(t) overflows"
        )
    if not math.log(np.finfo(float).tiny) <= log_sigma <= math.log(np.finfo(float).max):
        log_density = _log_profile(np.abs(x).ravel(), nu, log_sigma, dimension)
        with np.errstate(over="ignore"):  # the core's density itself exceeds float64: inf
            return (mass * np.exp(log_density)).reshape(x.shape)
    sigma = math.exp(log_sigma)
    q = 2.0 - nu
    if dimension == 1:
        return mass * qgaussian.pdf(np.atleast_1d(x), q, 0.0, sigma).reshape(x.shape)
    # e_q(-r^2/(2 sigma^2)) / (sigma^d Z_d), through the 1D kernel: pdf_1 * Z_1 = e_q.
    standard = np.atleast_1d(x / sigma)
    log_eq = qgaussian.logpdf(standard, q) + log_normalisation(q, 1)
    log_density = log_eq - dimension * log_sigma - _log_normalisation(nu, dimension)
    return (mass * np.exp(log_density)).reshape(x.shape)


def _log_profile(r: np.ndarray, nu: float, log_sigma: float, dimension: int) -> np.ndarray:
    """ln[e_q(-r^2/(2 sigma^2)) / (sigma^d Z)], q = 2 - nu, from ln sigma alone.

    For q > 1 and ``w = (q - 1) r^2/(2 sigma^2) > 1`` it is written as
    ``(2p - d) ln sigma - ln Z - p ln((q - 1) r^2/2) - p ln(1 + 1/w)``, p = 1/(q - 1): near the
    bound ln sigma ~ 1/e and ln Z are huge and cancel (exactly, as (2p - d) alpha (nu - 1)/d
    = -1); both factors come from the same e = nu - (d - 2)/d, so the product cancels too.
    """
    log_z = _log_normalisation(nu, dimension)
    with np.errstate(divide="ignore"):
        log_r2 = 2.0 * np.log(r)
    if nu == 1.0:
        return -0.5 * np.exp(log_r2 - 2.0 * log_sigma) - dimension * log_sigma - log_z
    if nu > 1.0:  # compact support
        w = np.exp(math.log(0.5 * (nu - 1.0)) + log_r2 - 2.0 * log_sigma)
        with np.errstate(divide="ignore", invalid="ignore"):
            inside = np.log1p(-np.minimum(w, 1.0)) / (nu - 1.0)
        return np.where(w < 1.0, inside, -np.inf) - dimension * log_sigma - log_z
    p = 1.0 / (1.0 - nu)
    log_w = math.log(0.5 * (1.0 - nu)) + log_r2 - 2.0 * log_sigma
    core = -p * np.log1p(np.exp(np.minimum(log_w, 0.0))) - dimension * log_sigma
    tail_exponent = dimension * _excess(nu, dimension) / (1.0 - nu)  # 2p - d
    tail = (
        tail_exponent * log_sigma
        - p * (math.log(0.5 * (1.0 - nu)) + log_r2)
        - p * np.log1p(np.exp(-np.maximum(log_w, 0.0)))
    )
    return np.where(log_w > 0.0, tail, core) - log_z


def _radial_probabilities(r, q: float, dimension: int):
    """(P(R <= r), P(R > r)) of the d-dimensional standard q-Gaussian, each computed directly.

    ``z = |1 - q| r^2 / 2``: for q > 1, v = z/(1 + z) ~ Beta(d/2, 1/(q - 1) - d/2); for q < 1,
    v = z ~ Beta(d/2, 1/(1 - q) + 1); for q = 1, r^2/2 ~ Gamma(d/2). Both probabilities come
    from the smaller of v and w = 1 - v (computed without the subtraction for q > 1), through
    the incomplete beta function and its complement: near q = 1 one of them is within 1e-14
    of 1, and for heavy tails v rounds to 1 while much of the mass lies farther out.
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
    else:
        shape = 1.0 / (1.0 - q) + 1.0
        v = np.minimum(z, 1.0)
        w = 1.0 - v
    return _beta_probabilities(half_d, shape, v, w)


def _beta_probabilities(a: float, b: float, v, w):
    """(P(V <= v), P(V > v)) of V ~ Beta(a, b), given v and w = 1 - v: each from the smaller."""
    near = v < 0.5
    lower = np.where(near, special.betainc(a, b, v), special.betaincc(b, a, w))
    upper = np.where(near, special.betaincc(a, b, v), special.betainc(b, a, w))
    return lower, upper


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
    sigma = float(_sigma(where, t, nu, D, mass, dimension))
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
        v, w = z / (1.0 + z), 1.0 / (1.0 + z)
        return float(_beta_probabilities(half_d + 1.0, 1.0 / (q - 1.0) - half_d - 1.0, v, w)[1])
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
    sigma = float(_sigma(where, _checks.positive(where, "t", t), nu, D, mass, dimension))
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
    sigma = _sigma(where, _times(where, t), nu, D, mass, dimension)
    q = 2.0 - nu
    denominator = 2.0 - (q - 1.0) * (dimension + 2)
    if denominator <= 0:
        return np.full_like(sigma, np.inf)
    with np.errstate(over="ignore"):
        moment = 2.0 * dimension * sigma**2 / denominator
    if not np.all(np.isfinite(moment)):  # finite in theory: inf here would read "diverges"
        raise InputError(
            f"{where}: <r^2> is finite at nu = {nu:g} but exceeds float64 here (sigma up to "
            f"{float(np.max(sigma)):.3g}): take a smaller t, D or mass"
        )
    return moment


def front_position(t, nu: float, D: float = 1.0, mass: float = 1.0, dimension: int = 1):
    """Edge of the support for nu > 1 (porous medium): sigma sqrt(2/(nu - 1)); inf otherwise."""
    where = "front_position"
    nu, D, mass, dimension = _check(where, nu, D, mass, dimension)
    sigma = _sigma(where, _times(where, t), nu, D, mass, dimension)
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
