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
import sys

from . import _checks
from ._checks import InputError

FINITE_VARIANCE_LIMIT = 5.0 / 3.0
_LARGEST = sys.float_info.max


# The largest arguments whose q is above 1 in float64: beyond them q rounds to 1, outside the
# superstatistical range 1 < q < 3 (and c_from_q would refuse it). tests/test_maps.py checks
# that each is the last float64 with q > 1.
LARGEST_C = 9007199254740990.0  # q = 1 + 1/(c + 1/2): c + 1/2 below 2^53
LARGEST_SQUARED_GAUSSIANS = 1.801439850948198e16  # q = 1 + 2/(n + 1): n + 1 below 2^54
LARGEST_STUDENT_DOF = 3.6028797018963964e16  # q = (dof + 3)/(dof + 1)


def _check_above_one(q: float, where: str, name: str, value: float, largest: float) -> None:
    """Refuse an argument so large that its q rounds to 1 in float64."""
    if not q > 1.0:
        raise InputError(
            f"{where}: {name} must be at most {largest!r} (beyond, q rounds to 1 in float64, "
            f"outside 1 < q < 3), got {value!r}"
        )


def _check_q(q: float, where: str) -> float:
    return _checks.in_range(where, "q", q, -math.inf, 3.0, note="for a normalisable q-Gaussian")


def _check_q_superstatistical(q: float, where: str) -> float:
    return _checks.in_range(where, "q", q, 1.0, 3.0, note="for a chi-squared superstatistics")


def c_from_q(q: float) -> float:
    """Chi-squared shape c of Eq. 4.3 from q: c = 1/(q - 1) - 1/2 (Eq. 4.7).

    Written (3 - q)/(2 (q - 1)): both differences are exact in float64 for 1 < q < 3, so c is
    correctly rounded; ``1/(q - 1) - 1/2`` cancels near q = 3 (5e-9 relative at 3 - 1e-8).
    """
    q = _check_q_superstatistical(q, "c_from_q")
    return (3.0 - q) / (2.0 * (q - 1.0))


def q_from_c(c: float) -> float:
    """q from the chi-squared shape: q = 1 + 1/(c + 1/2) (Eq. 4.7), for 0 < c <= LARGEST_C."""
    c = _checks.positive("q_from_c", "c", c)
    q = 1.0 + 1.0 / (c + 0.5)
    # c below ~1e-16 gives c + 1/2 = 1/2 in float: q would round to 3, outside q < 3.
    if not q < 3.0:
        raise InputError(f"q_from_c: c = {c!r} is too small to resolve q < 3 in float64")
    _check_above_one(q, "q_from_c", "c", c, LARGEST_C)
    return q


def squared_gaussians_from_q(q: float) -> float:
    """Number n = 2c of squared Gaussians whose sum is beta (Eq. 4.3): n = 2/(q - 1) - 1."""
    return 2.0 * c_from_q(q)


def q_from_squared_gaussians(n: float) -> float:
    """q from the number n = 2c of squared Gaussians: q = 1 + 2/(n + 1), for
    0 < n <= LARGEST_SQUARED_GAUSSIANS."""
    n = _checks.positive("q_from_squared_gaussians", "n", n)
    q = 1.0 + 2.0 / (n + 1.0)
    if not q < 3.0:  # n below ~2e-16: q rounds to 3, outside q < 3
        raise InputError(
            f"q_from_squared_gaussians: n = {n!r} is too small to resolve q < 3 in float64"
        )
    _check_above_one(q, "q_from_squared_gaussians", "n", n, LARGEST_SQUARED_GAUSSIANS)
    return q


def student_dof_from_q(q: float) -> float:
    """Degrees of freedom of the Student t equal to qgaussian(q): (3 - q)/(q - 1)."""
    q = _check_q_superstatistical(q, "student_dof_from_q")
    return (3.0 - q) / (q - 1.0)


def q_from_student_dof(dof: float) -> float:
    """q from Student-t degrees of freedom: q = (dof + 3)/(dof + 1), for
    0 < dof <= LARGEST_STUDENT_DOF."""
    dof = _checks.positive("q_from_student_dof", "dof", dof)
    q = (dof + 3.0) / (dof + 1.0)
    if not q < 3.0:  # dof below ~1e-16: q rounds to 3, outside q < 3
        raise InputError(
            f"q_from_student_dof: dof = {dof!r} is too small to resolve q < 3 in float64"
        )
    _check_above_one(q, "q_from_student_dof", "dof", dof, LARGEST_STUDENT_DOF)
    return q


def q_from_nlde_exponent(nu: float) -> float:
    """q of the Barenblatt/Tsallis solution of the NLDE (Eq. 4.9): q = 2 - nu, nu > 0."""
    nu = _checks.in_range("q_from_nlde_exponent", "nu", nu, 0.0, math.inf, note="forward diffusion")
    q = 2.0 - nu
    if not q < 2.0:  # nu below ~1e-16: q rounds to 2, which nlde_exponent_from_q refuses
        raise InputError(
            f"q_from_nlde_exponent: nu = {nu!r} is too small to resolve q < 2 in float64"
        )
    return q


def nlde_exponent_from_q(q: float) -> float:
    """NLDE exponent nu = 2 - q (Eq. 4.9), for q < 2."""
    q = _checks.in_range("nlde_exponent_from_q", "q", q, -math.inf, 2.0)
    return 2.0 - q


def msd_exponent_from_q(q: float) -> float:
    """MSD exponent alpha of <x^2> ~ t^alpha for the NLDE solution: 2/(3 - q), for q < 5/3.

    For q >= 5/3 the second moment is infinite and there is no MSD law to speak of.
    """
    q = _checks.in_range(
        "msd_exponent_from_q",
        "q",
        q,
        -math.inf,
        FINITE_VARIANCE_LIMIT,
        note="<x^2> is finite only for q < 5/3",
    )
    return 2.0 / (3.0 - q)


def q_from_msd_exponent(alpha: float) -> float:
    """q from the MSD exponent: q = 3 - 2/alpha, for alpha > 0 (then q < 3).

    This is the plain inverse of ``alpha = 2/(3 - q)``. Only ``alpha < 3/2`` gives a q with a
    finite variance (q < 5/3), which the law ``<x^2> ~ t^alpha`` presupposes; check it with
    :func:`has_finite_variance`. The paper's 11 d exponent 1.5 gives q = 5/3 exactly.
    """
    alpha = _checks.positive("q_from_msd_exponent", "alpha", alpha)
    q = 3.0 - 2.0 / alpha
    if not -math.inf < q < 3.0:
        raise InputError(
            f"q_from_msd_exponent: alpha must give a finite q < 3 in float64 (2/alpha "
            f"overflows below {2.0 / _LARGEST:.3g}, q rounds to 3 above ~9e15), got {alpha!r}"
        )
    return q


def b_from_beta_prime(beta_prime: float, q: float) -> float:
    """Eq. 4.3 scale b from the Eq. 4.7 inverse temperature: b = beta' (q - 1)."""
    q = _check_q_superstatistical(q, "b_from_beta_prime")
    beta_prime = _checks.positive("b_from_beta_prime", "beta_prime", beta_prime)
    return _scale_in_range("b_from_beta_prime", "b", beta_prime * (q - 1.0), beta_prime, q)


def beta_prime_from_b(b: float, q: float) -> float:
    """Eq. 4.7 inverse temperature from the Eq. 4.3 scale: beta' = b/(q - 1)."""
    q = _check_q_superstatistical(q, "beta_prime_from_b")
    b = _checks.positive("beta_prime_from_b", "b", b)
    return _scale_in_range("beta_prime_from_b", "beta_prime", b / (q - 1.0), b, q)


def _scale_in_range(where: str, name: str, value: float, given: float, q: float) -> float:
    """The mapped scale, refused where it leaves float64 (0 or inf is not a scale)."""
    if not 0.0 < value < math.inf:
        raise InputError(
            f"{where}: {name} = {value!r} from {given!r} at q = {q!r} is outside the "
            "positive float64 range"
        )
    return value


def qgaussian_scale_from_chi_squared(c: float, b: float) -> float:
    """``scale`` of the qgaussian equal to the Eq. 4.4 marginal: 1/sqrt(b (c + 1/2)).

    Eq. 4.4 is ``(1 + b u^2/2)^-(c + 1/2)``; ``qgaussian(q, scale=s)`` is
    ``(1 + (q - 1) u^2/(2 s^2))^(-1/(q - 1))``; matching gives ``s^2 = (q - 1)/b``.
    """
    c = _checks.positive("qgaussian_scale_from_chi_squared", "c", c)
    b = _checks.positive("qgaussian_scale_from_chi_squared", "b", b)
    product = b * (c + 0.5)
    if sys.float_info.min <= product < math.inf:
        return 1.0 / math.sqrt(product)
    return 1.0 / (math.sqrt(b) * math.sqrt(c + 0.5))  # the product under- or overflows


def moment_is_finite(q: float, order: float) -> bool:
    """Whether E|x|^order of qgaussian(q) is finite: q < 1 + 2/(order + 1) (any q <= 1 is)."""
    q = _check_q(q, "moment_is_finite")
    order = _checks.non_negative("moment_is_finite", "order", order)
    # (q - 1)(order + 1) < 2: 1 + 2/(order + 1) rounds to 1 for orders above ~1e16
    return q <= 1.0 or (q - 1.0) * (order + 1.0) < 2.0


def has_finite_variance(q: float) -> bool:
    """Whether qgaussian(q) has a finite variance: q < 5/3."""
    q = _check_q(q, "has_finite_variance")
    return q < FINITE_VARIANCE_LIMIT
