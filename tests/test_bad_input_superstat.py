"""Bad input to superstat's public entry points: a named InputError, never a hang.

Every case runs under the deadline harness of tests/deadline.py, so a hang fails the test
instead of stalling CI. A case passes when the call raises InputError (a ValueError; its
subclass InputTypeError, for wrong types, is also a TypeError) and the message names the
offending parameter (as a word). The catalogue ``CASES`` is exhaustive over wrong types
(str, None, list, complex), non-finite values and out-of-range values of each parameter;
the hypothesis tests draw further values from the invalid ranges and wrong types.

The qgaussian methods follow scipy's contract for out-of-range *values* (nan, as scipy's t
does), so for them only wrong types and mismatched shapes are errors.
"""

import numpy as np
import pytest
from deadline import DEADLINE_S, verdict
from hypothesis import given, settings
from hypothesis import strategies as st

from superstat import (
    InputError,
    fit,
    maps,
    mixtures,
    qgaussian,
    tsallis_entropy,
    unit_variance_scale,
)

WRONG_TYPES = ("abc", None, [1.0, 2.0], 1j)
NON_FINITE = (np.nan, np.inf, -np.inf)
_rng = np.random.default_rng(0)
SAMPLE = _rng.standard_normal(50)
BETA_LAW = mixtures.chi_squared_beta(1.5, 2.0)
BAD_SAMPLES = ("abc", None, [1j] * 20, [1.0, np.nan] * 10, [1.0, 2.0], [[1.0], [1.0, 2.0]])

# (callable, valid keyword arguments, {parameter: out-of-range values}, parameters that
# must also refuse non-finite values)
ENTRY_POINTS = [
    (maps.c_from_q, {"q": 1.5}, {"q": (0.5, 1.0, 3.0)}),
    (maps.q_from_c, {"c": 1.5}, {"c": (-1.0, 0.0, 1e-17)}),
    (maps.squared_gaussians_from_q, {"q": 1.5}, {"q": (1.0, 3.5)}),
    (maps.q_from_squared_gaussians, {"n": 3.0}, {"n": (-1.0, 0.0)}),
    (maps.student_dof_from_q, {"q": 1.5}, {"q": (0.5, 3.0)}),
    (maps.q_from_student_dof, {"dof": 3.0}, {"dof": (-1.0, 0.0)}),
    (maps.q_from_nlde_exponent, {"nu": 0.5}, {"nu": (-1.0, 0.0)}),
    (maps.nlde_exponent_from_q, {"q": 1.5}, {"q": (2.0, 2.5)}),
    (maps.msd_exponent_from_q, {"q": 1.2}, {"q": (5.0 / 3.0, 2.5)}),
    (maps.q_from_msd_exponent, {"alpha": 1.2}, {"alpha": (-1.0, 0.0)}),
    (maps.b_from_beta_prime, {"beta_prime": 2.0, "q": 1.5}, {"beta_prime": (-1.0, 0.0)}),
    (maps.beta_prime_from_b, {"b": 2.0, "q": 1.5}, {"b": (-1.0, 0.0), "q": (0.5, 3.0)}),
    (maps.qgaussian_scale_from_chi_squared, {"c": 1.5, "b": 2.0}, {"c": (0.0,), "b": (-2.0,)}),
    (maps.moment_is_finite, {"q": 1.5, "order": 2.0}, {"order": (-1.0,), "q": (3.0,)}),
    (maps.has_finite_variance, {"q": 1.5}, {"q": (3.0, 4.0)}),
    (mixtures.chi_squared_beta, {"c": 1.5, "b": 2.0}, {"c": (0.0,), "b": (-1.0,)}),
    (mixtures.inverse_chi_squared_beta, {"n": 3.0, "beta_mean_inverse": 1.0}, {"n": (0.0,)}),
    (mixtures.log_normal_beta, {"beta_median": 1.0, "log_width": 0.5}, {"log_width": (0.0,)}),
    (mixtures.conditional_gaussian, {"beta": 2.0}, {"beta": (0.0, -1.0)}),
    (mixtures.chi_squared_marginal, {"c": 1.5, "b": 2.0}, {"c": (0.0,), "b": (0.0,)}),
    (
        mixtures.marginal_pdf,
        {"u": [0.0, 1.0], "beta_distribution": BETA_LAW, "rtol": 1e-8},
        {"rtol": (0.0, 1.5), "beta_distribution": ("abc", None, 2.0)},
    ),
    (
        mixtures.sample_superstatistics,
        {"beta_distribution": BETA_LAW, "size": 10, "rng": np.random.default_rng(1)},
        {"size": (0, -3, 2.5), "rng": (None, 1, "abc")},
    ),
    (tsallis_entropy, {"q": 1.5, "scale": 1.0}, {"q": (3.0, 3.5), "scale": (0.0, -1.0)}),
    (unit_variance_scale, {"q": 1.2}, {"q": (5.0 / 3.0, 2.5)}),
    (qgaussian, {"q": 1.5, "loc": 0.0, "scale": 1.0}, {"q": (3.0, 3.5)}),
    (
        fit.fit_qgaussian,
        {"values": SAMPLE, "loc": 0.0, "confidence": 0.9},
        {"confidence": (0.0, 1.0, 2.0)},
    ),
    (fit.compare_with_gaussian, {"values": SAMPLE, "loc": 0.0}, {}),
    (
        fit.compare_to_equation_3_1,
        {"values": SAMPLE, "draws": 9, "seed": 0},
        {"draws": (0, 2.5), "seed": (-1, 0.5)},
    ),
    (
        fit.log_binned_pdf,
        {"values": SAMPLE, "bins": 10, "smallest": 0.01},
        {"bins": (1, 2.5), "smallest": (0.0, -1.0, 1e9)},
    ),
]
# Parameters that take an array of values rather than one number.
ARRAY_PARAMETERS = {"values", "u"}
# Parameters where None is a documented value (fitted loc, default smallest).
NONE_ALLOWED = {"loc", "smallest"}


def _cases():
    for function, valid, out_of_range in ENTRY_POINTS:
        name = getattr(function, "__name__", "qgaussian")
        for parameter in valid:
            bad_values = []
            if parameter in ARRAY_PARAMETERS:
                bad_values += (
                    BAD_SAMPLES if parameter == "values" else ("abc", None, [1j], [np.nan])
                )
            elif parameter not in ("beta_distribution", "rng"):
                # qgaussian(q=[...]) is scipy's vectorised freeze: a list is valid there
                wrong = WRONG_TYPES if function is not qgaussian else ("abc", None, 1j)
                bad_values += [v for v in wrong if not (v is None and parameter in NONE_ALLOWED)]
                bad_values += NON_FINITE
            bad_values += out_of_range.get(parameter, ())
            for bad in bad_values:
                yield pytest.param(
                    function,
                    {**valid, parameter: bad},
                    parameter,
                    id=f"{name}-{parameter}={bad!r:.20}",
                )
    # qgaussian's methods: wrong types and mismatched shapes (values out of range give nan,
    # scipy's contract)
    for method in ("pdf", "logpdf", "cdf", "sf", "logcdf", "logsf", "ppf", "isf"):
        first = "probability" if method in ("ppf", "isf") else "x"
        call = getattr(qgaussian, method)
        for bad in ("abc", None, 1j, [[0.1], [0.1, 0.2]]):
            yield pytest.param(
                lambda x, q, call=call: call(x, q),
                {"x": bad, "q": 1.5},
                first,
                id=f"{method}-{first}={bad!r:.20}",
            )
        for bad in ("abc", None, 1j):
            yield pytest.param(
                lambda x, q, call=call: call(x, q),
                {"x": 0.3, "q": bad},
                "q",
                id=f"{method}-q={bad!r:.20}",
            )
        yield pytest.param(
            lambda x, q, call=call: call(x, q),
            {"x": np.ones(3) * 0.3, "q": np.array([1.2, 1.3])},
            first,
            id=f"{method}-mismatched-shapes",
        )


CASES = list(_cases())


def outcome(function, kwargs, parameter):
    """('clear' | 'obscure' | 'hang' | 'silent', detail) of one call, with a deadline."""
    kind, value = verdict(lambda: function(**kwargs), parameter)
    if kind == "hang":
        return kind, f"no answer within {DEADLINE_S} s"
    if kind == "silent":
        return kind, f"returned {value!r:.80}"
    return kind, f"{type(value).__name__}: {value!s:.120}"


@pytest.mark.parametrize(("function", "kwargs", "parameter"), CASES)
def test_bad_input_gives_a_named_error(function, kwargs, parameter):
    kind, detail = outcome(function, kwargs, parameter)
    assert kind == "clear", f"{kind}: {detail}"


def _real_bad_values(invalid_floats):
    return st.one_of(
        invalid_floats,
        st.text(max_size=3),
        st.none(),
        st.lists(st.floats(allow_nan=False), min_size=1, max_size=3),
        st.complex_numbers(allow_nan=False, allow_infinity=False).filter(lambda z: z.imag != 0),
    )


@settings(max_examples=25, deadline=None, derandomize=True)
@given(q=_real_bad_values(st.one_of(st.floats(max_value=1.0), st.floats(min_value=3.0))))
def test_superstatistical_q_outside_one_to_three(q):
    for function in (maps.c_from_q, maps.student_dof_from_q, maps.squared_gaussians_from_q):
        kind, detail = outcome(function, {"q": q}, "q")
        assert kind == "clear", f"{function.__name__}({q!r}): {kind}: {detail}"


@settings(max_examples=25, deadline=None, derandomize=True)
@given(value=_real_bad_values(st.floats(max_value=0.0)))
def test_positive_parameters_refuse_values_up_to_zero(value):
    for function, parameter, valid in (
        (mixtures.chi_squared_beta, "c", {"b": 2.0}),
        (mixtures.chi_squared_beta, "b", {"c": 1.5}),
        (maps.q_from_c, "c", {}),
        (maps.q_from_msd_exponent, "alpha", {}),
        (tsallis_entropy, "scale", {"q": 1.5}),
    ):
        kind, detail = outcome(function, {**valid, parameter: value}, parameter)
        assert kind == "clear", f"{function.__name__}({parameter}={value!r}): {kind}: {detail}"


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    values=st.one_of(
        st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=9),
        st.lists(st.sampled_from([np.nan, np.inf, -np.inf]), min_size=10, max_size=12),
        st.lists(st.just(2.5), min_size=10, max_size=30),
        st.text(max_size=5),
    )
)
def test_fit_refuses_degenerate_samples(values):
    kind, detail = outcome(fit.fit_qgaussian, {"values": values}, "values")
    assert kind == "clear", f"fit_qgaussian({values!r:.60}): {kind}: {detail}"


def test_an_integer_beyond_float64_and_a_law_of_several_parameters_are_named():
    # OverflowError ("int too large to convert to float") and TypeError ("only 0-dimensional
    # arrays can be converted") before (a read-only probe)
    from scipy import stats

    for value in (10**400, -(10**400)):
        with pytest.raises(InputError, match=r"c_from_q: q must lie in \(1, 3\) .*, got an "
                                             r"integer of 401 digits"):  # fmt: skip
            maps.c_from_q(value)
    for law in (stats.gamma([1.0, 2.0]), stats.gamma(1.0, scale=[1.0, 2.0])):
        with pytest.raises(InputError, match="beta_distribution must be one law, with scalar "):
            mixtures.marginal_pdf([0.0], law)


def test_an_nlde_exponent_too_small_to_resolve_q_below_2_is_named():
    # 2 - 1e-16 rounds to 2: q_from_nlde_exponent returned 2.0, which nlde_exponent_from_q
    # refuses (a read-only probe); the smallest nu that still gives q < 2 round-trips
    with pytest.raises(InputError, match=r"nu = 1e-16 is too small to resolve q < 2"):
        maps.q_from_nlde_exponent(1e-16)
    nu = 2.0**-52  # 2 - nu is the float below 2
    assert maps.nlde_exponent_from_q(maps.q_from_nlde_exponent(nu)) == nu
