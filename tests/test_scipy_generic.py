"""scipy's own generic continuous-distribution checks, run on qgaussian as scipy runs them.

The ``check_*`` functions are imported from scipy's installed test modules and called the
way ``test_cont_basic``, ``test_moments`` and ``test_cont_basic_fit`` in
``scipy/stats/tests/test_continuous_basic.py`` call them for scipy's own distributions, over
q in the compact (0.5), Gaussian (1.0) and fat-tailed (1.5, 2.5) regimes.

Exempt, exactly as scipy exempts Student's t (``t`` is in scipy's ``fails_cmplx`` and
``xfail_fit_mm`` sets):

* ``check_cmplx_deriv``: it differentiates the pdf/cdf by a complex step, which needs an
  implementation that is complex-analytic in x; like scipy's t (Boost incomplete beta
  functions), ours runs real float64 kernels.
* method-of-moments fits (``method="MM"``): they match the first four moments, and for
  q >= 7/5 the kurtosis (q >= 5/3 the variance, q >= 2 the mean) is infinite, as for t.
"""

import warnings

import numpy as np
import pytest
from scipy import stats
from scipy.integrate import IntegrationWarning
from scipy.stats.tests.common_tests import (
    check_edge_support,
    check_entropy,
    check_entropy_vect_scale,
    check_freezing,
    check_kurt_expect,
    check_mean_expect,
    check_meth_dtype,
    check_moment,
    check_munp_expect,
    check_named_args,
    check_normalization,
    check_pickling,
    check_ppf_dtype,
    check_private_entropy,
    check_random_state_property,
    check_skew_expect,
    check_var_expect,
)
from scipy.stats.tests.test_continuous_basic import (
    check_cdf_logcdf,
    check_cdf_ppf,
    check_cdf_sf,
    check_distribution_rvs,
    check_fit_args,
    check_fit_args_fix,
    check_loc_scale,
    check_pdf,
    check_pdf_logpdf,
    check_pdf_logpdf_at_endpoints,
    check_ppf_broadcast,
    check_ppf_isf,
    check_ppf_private,
    check_retrieving_support,
    check_sample_meanvar_,
    check_sf_isf,
    check_sf_logsf,
)

from superstat.qgaussian import qgaussian_gen

REGIMES = [
    pytest.param((0.5,), id="compact"),
    pytest.param((1.0,), id="gaussian"),
    pytest.param((1.5,), id="fat-1.5"),
    pytest.param((2.5,), id="fat-2.5"),
]
# The generic entropy quadrature of the fattest tail takes ~14 s on a 2-core x86_64 machine.
REGIMES_QUICK_FAT = [*REGIMES[:3], pytest.param((2.5,), id="fat-2.5", marks=pytest.mark.slow)]


@pytest.fixture
def distfn():
    # A fresh instance: check_random_state_property sets the instance's random_state.
    return qgaussian_gen(name="qgaussian", shapes="q")


@pytest.mark.parametrize("arg", REGIMES_QUICK_FAT)
def test_cont_basic(distfn, arg):
    distname = "qgaussian"
    rng = np.random.default_rng(7654565)  # scipy's seed and sample size
    rvs = distfn.rvs(*arg, size=500, random_state=rng)
    m, v = distfn.stats(*arg)

    check_sample_meanvar_(m, v, rvs, rng)
    check_cdf_ppf(distfn, arg, distname)
    check_sf_isf(distfn, arg, distname)
    check_cdf_sf(distfn, arg, distname)
    check_ppf_isf(distfn, arg, distname)
    check_pdf(distfn, arg, distname)
    check_pdf_logpdf(distfn, arg, distname)
    check_pdf_logpdf_at_endpoints(distfn, arg, distname)
    check_cdf_logcdf(distfn, arg, distname)
    check_sf_logsf(distfn, arg, distname)
    check_ppf_broadcast(distfn, arg, distname)

    # scipy passes the name of its own distributions; for instances it passes the cdf
    check_distribution_rvs(distfn.cdf, arg, 0.01, rvs)

    meths = [distfn.pdf, distfn.logpdf, distfn.cdf, distfn.logcdf, distfn.logsf]
    check_named_args(distfn, 0.5, arg, (0, 1), meths)
    check_random_state_property(distfn, arg)
    check_pickling(distfn, arg)
    check_freezing(distfn, arg)

    check_entropy(distfn, arg, distname)
    check_private_entropy(distfn, arg, stats.rv_continuous)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "The occurrence of roundoff error", IntegrationWarning)
        warnings.filterwarnings("ignore", "Extremely bad integrand", IntegrationWarning)
        warnings.filterwarnings("ignore", "invalid value", RuntimeWarning)
        check_entropy_vect_scale(distfn, arg)

    check_retrieving_support(distfn, arg)
    check_edge_support(distfn, arg)
    check_meth_dtype(distfn, arg, meths)
    check_ppf_dtype(distfn, arg)
    check_ppf_private(distfn, arg, distname)


@pytest.mark.slow  # as scipy marks its own test_moments
@pytest.mark.parametrize("arg", REGIMES)
def test_moments(distfn, arg):
    distname = "qgaussian"
    with warnings.catch_warnings():
        for message in (
            "The integral is probably divergent, or slowly convergent.",
            "The maximum number of subdivisions.",
            "The algorithm does not converge.",
        ):
            warnings.filterwarnings("ignore", message, IntegrationWarning)
        m, v, s, k = distfn.stats(*arg, moments="mvsk")
        with np.errstate(all="ignore"):
            check_normalization(distfn, arg, distname)
            check_mean_expect(distfn, arg, m, distname)
            check_skew_expect(distfn, arg, m, v, s, distname)
            check_var_expect(distfn, arg, m, v, distname)
            check_kurt_expect(distfn, arg, m, v, k, distname)
            check_munp_expect(distfn, arg, distname)
        check_loc_scale(distfn, arg, m, v, distname)
        check_moment(distfn, arg, m, v, distname)


@pytest.mark.parametrize("fix_args", [True, False])
@pytest.mark.parametrize("arg", REGIMES)
def test_cont_basic_fit(distfn, arg, fix_args):
    rng = np.random.RandomState(765456)  # scipy's legacy seeded generator, as in scipy
    rvs = distfn.rvs(*arg, size=200, random_state=rng)
    if fix_args:
        check_fit_args_fix(distfn, arg, rvs, "MLE")
    else:
        check_fit_args(distfn, arg, rvs, "MLE")
