"""The sympy derivations of Section 4, checked symbolically and against qgaussian."""

import numpy as np
import pytest
import sympy as sp

from superstat import qgaussian, symbolic
from superstat.maps import q_from_c, qgaussian_scale_from_chi_squared


def test_marginal_integral_gives_equation_4_4():
    derived = symbolic.marginal()
    assert sp.simplify(derived - symbolic.marginal_paper_form()) == 0


def test_equation_4_5_and_its_unit_variance():
    eq45 = symbolic.equation_4_5()
    assert sp.simplify(eq45 - 2 / (sp.pi * (1 + symbolic.u**2) ** 2)) == 0
    assert symbolic.variance(eq45) == 1
    assert sp.integrate(eq45, (symbolic.u, -sp.oo, sp.oo)) == 1


def test_tsallis_form_relations_reproduce_equation_4_4():
    form = symbolic.tsallis_form()
    assert sp.simplify(form.q_of_c.subs(symbolic.c, sp.Rational(3, 2))) == sp.Rational(3, 2)
    # Substituting q(c) and beta'(b) into Eq. 4.7 gives Eq. 4.4's u-dependence exactly.
    tsallis = form.unnormalised.subs(symbolic.beta_prime, form.beta_prime_of_b)
    tsallis = tsallis.subs(symbolic.q, form.q_of_c)
    paper = (1 + symbolic.b * symbolic.u**2 / 2) ** (-(symbolic.c + sp.Rational(1, 2)))
    for values in ({symbolic.c: 1.5, symbolic.b: 2}, {symbolic.c: 0.7, symbolic.b: 3.1}):
        for u_value in (0.0, 0.4, 3.0):
            point = {**values, symbolic.u: u_value}
            assert float(tsallis.subs(point)) == pytest.approx(float(paper.subs(point)), rel=1e-14)


@pytest.mark.parametrize(("c", "b"), [(1.5, 2.0), (0.4, 0.7), (9.0, 3.0)])
def test_lambdified_marginal_is_the_qgaussian(c, b):
    density = sp.lambdify(
        symbolic.u, symbolic.marginal().subs({symbolic.c: c, symbolic.b: b}), "numpy"
    )
    u = np.linspace(-5, 5, 21)
    expected = qgaussian.pdf(u, q_from_c(c), scale=qgaussian_scale_from_chi_squared(c, b))
    np.testing.assert_allclose(density(u), expected, rtol=1e-13)


def test_msd_law_and_its_inverse():
    law = symbolic.msd_law()
    assert sp.simplify(law.similarity_exponent - 1 / (symbolic.nu + 1)) == 0
    assert sp.simplify(law.msd_exponent - 2 / (3 - symbolic.q)) == 0
    assert law.q_of_alpha.subs(symbolic.alpha, sp.Rational(4, 3)) == sp.Rational(3, 2)
    assert law.q_of_alpha.subs(symbolic.alpha, sp.Rational(3, 2)) == sp.Rational(5, 3)


@pytest.mark.parametrize(
    ("density", "words"),
    [
        ("x", "density must be a sympy expression in superstat.symbolic.u, got str"),
        (1.5, "density must be a sympy expression in superstat.symbolic.u, got float"),
        # a constant is no density: its "variance" integrated to oo, silently
        (sp.Integer(2), "density must depend on superstat.symbolic.u"),
        (sp.exp(-(sp.Symbol("x") ** 2)), "density must depend on superstat.symbolic.u"),
    ],
)
def test_variance_of_something_that_is_no_density_in_u_is_refused(density, words):
    with pytest.raises(ValueError, match=words):
        symbolic.variance(density)
