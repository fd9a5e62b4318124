"""sympy derivations of the paper's Section 4 (Eqs. 4.2-4.7) and of the MSD law.

Each function returns sympy expressions so that a user (or a test) can check, print or
lambdify them. The symbols are positive where the physics needs it.
"""

from dataclasses import dataclass

import sympy as sp

from ._checks import InputError, InputTypeError

u = sp.Symbol("u", real=True)
beta = sp.Symbol("beta", positive=True)
b, c = sp.symbols("b c", positive=True)
q, beta_prime = sp.symbols("q beta_prime", positive=True)
nu, alpha, a = sp.symbols("nu alpha a", positive=True)


def conditional_gaussian() -> sp.Expr:
    """f_B(u | beta) of Eq. 4.1."""
    return sp.sqrt(beta / (2 * sp.pi)) * sp.exp(-beta * u**2 / 2)


def chi_squared_density() -> sp.Expr:
    """g(beta) of Eq. 4.3: Gamma with shape c and scale b."""
    return (beta / b) ** (c - 1) * sp.exp(-beta / b) / (b * sp.gamma(c))


def marginal() -> sp.Expr:
    """Eq. 4.4, derived: the beta integral of Eq. 4.2 with the chi-squared g of Eq. 4.3."""
    # conds="none": the integral converges for every real u (sympy would ask |arg u| <= pi/4).
    integral = sp.integrate(
        chi_squared_density() * conditional_gaussian(), (beta, 0, sp.oo), conds="none"
    )
    return sp.simplify(integral)


def marginal_paper_form() -> sp.Expr:
    """Eq. 4.4 as printed: sqrt(b/(2 pi)) Gamma(c + 1/2)/Gamma(c) (1 + b u^2/2)^-(c + 1/2)."""
    half = sp.Rational(1, 2)
    return (
        sp.sqrt(b / (2 * sp.pi))
        * sp.gamma(c + half)
        / sp.gamma(c)
        * (1 + b * u**2 / 2) ** (-(c + half))
    )


def equation_4_5() -> sp.Expr:
    """Eq. 4.5 (= Eq. 3.1): the marginal at c = 3/2, b = 2, i.e. (2/pi)/(1 + u^2)^2."""
    return sp.simplify(marginal_paper_form().subs({c: sp.Rational(3, 2), b: 2}))


def variance(density: sp.Expr) -> sp.Expr:
    """int u^2 p(u) du over the real line; ``density`` is an expression in this module's
    ``u`` (a constant or another symbol would integrate to a meaningless oo)."""
    if not isinstance(density, sp.Expr):
        raise InputTypeError(
            f"variance: density must be a sympy expression in superstat.symbolic.u, got "
            f"{type(density).__name__} {density!r}"
        )
    if u not in density.free_symbols:
        raise InputError(
            f"variance: density must depend on superstat.symbolic.u (the real symbol 'u'), "
            f"got {density} with symbols {sorted(map(str, density.free_symbols))}"
        )
    return sp.simplify(sp.integrate(u**2 * density, (u, -sp.oo, sp.oo)))


@dataclass(frozen=True)
class TsallisForm:
    """Eq. 4.7 and the parameter relations that make it equal to Eq. 4.4."""

    shape_relation: sp.Eq  # c + 1/2 = 1/(q - 1)
    scale_relation: sp.Eq  # b = beta' (q - 1)
    unnormalised: sp.Expr  # (1 + (q - 1) beta' u^2/2)^(1/(1 - q))
    q_of_c: sp.Expr
    beta_prime_of_b: sp.Expr


def tsallis_form() -> TsallisForm:
    """Derive q(c) and beta'(b) by matching Eq. 4.4's u-dependence to Eq. 4.7."""
    tsallis = (1 + (q - 1) * beta_prime * u**2 / 2) ** (1 / (1 - q))
    shape_relation = sp.Eq(c + sp.Rational(1, 2), 1 / (q - 1))
    scale_relation = sp.Eq(b, beta_prime * (q - 1))
    q_of_c = sp.solve(shape_relation, q)[0]
    beta_prime_of_b = sp.solve(scale_relation, beta_prime)[0]
    return TsallisForm(shape_relation, scale_relation, tsallis, q_of_c, beta_prime_of_b)


@dataclass(frozen=True)
class MSDLaw:
    """The self-similar scaling of Eq. 4.9 and its inversion."""

    similarity_exponent: sp.Expr  # a in p = t^-a F(x t^-a): 1/(nu + 1)
    msd_exponent: sp.Expr  # alpha = 2a, written in q = 2 - nu: 2/(3 - q)
    q_of_alpha: sp.Expr  # 3 - 2/alpha


def msd_law() -> MSDLaw:
    """<x^2> ~ t^(2/(3 - q)) from the similarity ansatz for dp/dt = D d^2(p^nu)/dx^2.

    With p = t^-a F(x t^-a), dp/dt scales as t^(-a - 1) and d^2(p^nu)/dx^2 as
    t^(-a nu - 2a); equating the powers fixes a. Then <x^2> ~ t^(2a) and nu = 2 - q.
    """
    power_balance = sp.Eq(-a - 1, -a * nu - 2 * a)
    similarity = sp.solve(power_balance, a)[0]
    msd_exponent = sp.simplify((2 * similarity).subs(nu, 2 - q))
    q_of_alpha = sp.solve(sp.Eq(alpha, msd_exponent), q)[0]
    return MSDLaw(similarity, msd_exponent, q_of_alpha)
