"""The maps between the entropic index q and the paper's other parameters (Section 4).

Each map is its own function, named ``<to>_from_<from>``, citing the equation it comes from,
and refusing input outside its domain with a message that names the parameter and the range:

* chi-squared shape ``c`` (Eq. 4.7: ``c + 1/2 = 1/(q - 1)``), 1 < q < 3 <-> c > 0;
* number of squared Gaussians ``n = 2c`` summed in beta (Eq. 4.3);
* Student-t degrees of freedom ``nu_t = (3 - q)/(q - 1)``;
* the NLDE exponent ``nu`` of ``dp/dt = D d^2(p^nu)/dx^2`` (Eq. 4.9): ``q = 2 - nu``;
* the MSD exponent ``alpha`` of ``<x^2> ~ t^alpha``: ``alpha = 2/(3 - q)``;
* the Eq. 4.7 inverse temperature ``beta'`` and Eq. 4.3 scale ``b``: ``b = beta' (q - 1)``;
* the moment conditions: ``E|x|^k`` is finite iff ``q < 1 + 2/(k + 1)``.
"""

import math
from numbers import Real

FINITE_VARIANCE_LIMIT = 5.0 / 3.0


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


def _real(value, name: str, where: str) -> None:
    """TypeError naming the parameter unless ``value`` is a real number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(
            f"{where}: {name} must be a real number, got {type(value).__name__} {value!r:.40}"
        )


def _check_q(q: float, where: str) -> None:
    _real(q, "q", where)
    _require(
        math.isfinite(q) and q < 3.0,
        f"{where}: q must be finite and < 3 (a normalisable q-Gaussian), got q={q}",
    )


def _check_q_superstatistical(q: float, name: str) -> None:
    _real(q, "q", name)
    _require(
        math.isfinite(q) and 1.0 < q < 3.0,
        f"{name}: q must lie in (1, 3) for a chi-squared superstatistics, got q={q}",
    )


def c_from_q(q: float) -> float:
    """Chi-squared shape c of Eq. 4.3 from q: c = 1/(q - 1) - 1/2 (Eq. 4.7)."""
    _check_q_superstatistical(q, "c_from_q")
    return 1.0 / (q - 1.0) - 0.5


def q_from_c(c: float) -> float:
    """q from the chi-squared shape: q = 1 + 1/(c + 1/2) (Eq. 4.7)."""
    _real(c, "c", "q_from_c")
    _require(math.isfinite(c) and c > 0.0, f"q_from_c: c must be finite and > 0, got c={c}")
    q = 1.0 + 1.0 / (c + 0.5)
    # c below ~1e-16 gives c + 1/2 = 1/2 in float: q would round to 3, outside q < 3.
    _require(q < 3.0, f"q_from_c: c={c} is too small to resolve q < 3 in float64")
    return q


def squared_gaussians_from_q(q: float) -> float:
    """Number n = 2c of squared Gaussians whose sum is beta (Eq. 4.3): n = 2/(q - 1) - 1."""
    return 2.0 * c_from_q(q)


def q_from_squared_gaussians(n: float) -> float:
    """q from the number n = 2c of squared Gaussians: q = 1 + 2/(n + 1)."""
    _real(n, "n", "q_from_squared_gaussians")
    _require(math.isfinite(n) and n > 0.0, f"q_from_squared_gaussians: n must be > 0, got n={n}")
    return q_from_c(0.5 * n)


def student_dof_from_q(q: float) -> float:
    """Degrees of freedom of the Student t equal to qgaussian(q): (3 - q)/(q - 1)."""
    _check_q_superstatistical(q, "student_dof_from_q")
    return (3.0 - q) / (q - 1.0)


def q_from_student_dof(dof: float) -> float:
    """q from Student-t degrees of freedom: q = (dof + 3)/(dof + 1)."""
    _real(dof, "dof", "q_from_student_dof")
    _require(
        math.isfinite(dof) and dof > 0.0, f"q_from_student_dof: dof must be > 0, got dof={dof}"
    )
    return (dof + 3.0) / (dof + 1.0)


def q_from_nlde_exponent(nu: float) -> float:
    """q of the Barenblatt/Tsallis solution of the NLDE (Eq. 4.9): q = 2 - nu, nu > 0."""
    _real(nu, "nu", "q_from_nlde_exponent")
    _require(
        math.isfinite(nu) and nu > 0.0,
        f"q_from_nlde_exponent: nu must be > 0 (forward diffusion), got nu={nu}",
    )
    return 2.0 - nu


def nlde_exponent_from_q(q: float) -> float:
    """NLDE exponent nu = 2 - q (Eq. 4.9), for q < 2."""
    _real(q, "q", "nlde_exponent_from_q")
    _require(math.isfinite(q) and q < 2.0, f"nlde_exponent_from_q: q must be < 2, got q={q}")
    return 2.0 - q


def msd_exponent_from_q(q: float) -> float:
    """MSD exponent alpha of <x^2> ~ t^alpha for the NLDE solution: 2/(3 - q), for q < 5/3.

    For q >= 5/3 the second moment is infinite and there is no MSD law to speak of.
    """
    _real(q, "q", "msd_exponent_from_q")
    _require(
        math.isfinite(q) and q < FINITE_VARIANCE_LIMIT,
        f"msd_exponent_from_q: <x^2> is finite only for q < 5/3, got q={q}",
    )
    return 2.0 / (3.0 - q)


def q_from_msd_exponent(alpha: float) -> float:
    """q from the MSD exponent: q = 3 - 2/alpha, for alpha > 0 (then q < 3).

    This is the plain inverse of ``alpha = 2/(3 - q)``. Only ``alpha < 3/2`` gives a q with a
    finite variance (q < 5/3), which the law ``<x^2> ~ t^alpha`` presupposes; check it with
    :func:`has_finite_variance`. The paper's 11 d exponent 1.5 gives q = 5/3 exactly.
    """
    _real(alpha, "alpha", "q_from_msd_exponent")
    _require(
        math.isfinite(alpha) and alpha > 0.0,
        f"q_from_msd_exponent: alpha must be finite and > 0, got alpha={alpha}",
    )
    return 3.0 - 2.0 / alpha


def b_from_beta_prime(beta_prime: float, q: float) -> float:
    """Eq. 4.3 scale b from the Eq. 4.7 inverse temperature: b = beta' (q - 1)."""
    _check_q_superstatistical(q, "b_from_beta_prime")
    _real(beta_prime, "beta_prime", "b_from_beta_prime")
    _require(
        math.isfinite(beta_prime) and beta_prime > 0.0,
        f"b_from_beta_prime: beta_prime must be finite and > 0, got beta_prime={beta_prime}",
    )
    return beta_prime * (q - 1.0)


def beta_prime_from_b(b: float, q: float) -> float:
    """Eq. 4.7 inverse temperature from the Eq. 4.3 scale: beta' = b/(q - 1)."""
    _check_q_superstatistical(q, "beta_prime_from_b")
    _real(b, "b", "beta_prime_from_b")
    _require(
        math.isfinite(b) and b > 0.0, f"beta_prime_from_b: b must be finite and > 0, got b={b}"
    )
    return b / (q - 1.0)


def qgaussian_scale_from_chi_squared(c: float, b: float) -> float:
    """``scale`` of the qgaussian equal to the Eq. 4.4 marginal: 1/sqrt(b (c + 1/2)).

    Eq. 4.4 is ``(1 + b u^2/2)^-(c + 1/2)``; ``qgaussian(q, scale=s)`` is
    ``(1 + (q - 1) u^2/(2 s^2))^(-1/(q - 1))``; matching gives ``s^2 = (q - 1)/b``.
    """
    _real(c, "c", "qgaussian_scale_from_chi_squared")
    _real(b, "b", "qgaussian_scale_from_chi_squared")
    _require(
        math.isfinite(c) and c > 0.0, f"qgaussian_scale_from_chi_squared: c must be > 0, got c={c}"
    )
    _require(
        math.isfinite(b) and b > 0.0, f"qgaussian_scale_from_chi_squared: b must be > 0, got b={b}"
    )
    return 1.0 / math.sqrt(b * (c + 0.5))


def moment_is_finite(q: float, order: float) -> bool:
    """Whether E|x|^order of qgaussian(q) is finite: q < 1 + 2/(order + 1) (any q < 1 is)."""
    _check_q(q, "moment_is_finite")
    _real(order, "order", "moment_is_finite")
    _require(
        math.isfinite(order) and order >= 0.0,
        f"moment_is_finite: order must be finite and >= 0, got order={order}",
    )
    return q < 1.0 + 2.0 / (order + 1.0)


def has_finite_variance(q: float) -> bool:
    """Whether qgaussian(q) has a finite variance: q < 5/3."""
    _check_q(q, "has_finite_variance")
    return q < FINITE_VARIANCE_LIMIT
