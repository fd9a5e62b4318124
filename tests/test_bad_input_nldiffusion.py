"""Bad input to every public entry point of nldiffusion: an InputError that names the
parameter, quickly; of type InputTypeError (a TypeError) for a wrong type.

Each call runs under the deadline harness of tests/deadline.py, so a hang fails the test
instead of stalling CI. ``CASES`` lists representative bad values for every parameter (the issue's
reproducers among them); the hypothesis test draws further bad values of the same kinds.
``python tests/test_bad_input_nldiffusion.py`` prints how many cases end in a clear error,
an obscure one, a hang or a silent answer.
"""

import inspect
import math

import numpy as np
import pytest
from deadline import verdict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pde import CartesianGrid, ScalarField

import nldiffusion
from nldiffusion import exact
from superstat._checks import InputTypeError

GRID, _ = nldiffusion.line_grid(10.0, 50)
EQUATION = nldiffusion.NonlinearDiffusionPDE(2.0)
GEOMETRY = EQUATION.geometry(GRID)
STATE = ScalarField(GRID, exact.cell_masses(GEOMETRY.faces, 1.0, 2.0) / GEOMETRY.volumes)
nan, inf = math.nan, math.inf

# kind -> representative (bad value, expected error type)
BAD = {
    "positive": [
        ("1.5", TypeError),
        (None, TypeError),
        ([1.0, 2.0], TypeError),
        (1 + 1j, TypeError),
        (nan, ValueError),
        (inf, ValueError),
        (-1.0, ValueError),
        (0.0, ValueError),
    ],
    "optional_positive": [  # None is valid here
        ("1.5", TypeError),
        ([1.0, 2.0], TypeError),
        (1j, TypeError),
        (nan, ValueError),
        (0.0, ValueError),
    ],
    "non_negative": [
        ("1.5", TypeError),
        (None, TypeError),
        ([1.0], TypeError),
        (1j, TypeError),
        (nan, ValueError),
        (-1.0, ValueError),
    ],
    "times": [
        ("1.5", TypeError),
        (None, TypeError),
        (1 + 1j, TypeError),
        (nan, ValueError),
        (-1.0, ValueError),
        ([1.0, -1.0], ValueError),
    ],
    "dimension": [
        ("1", TypeError),
        (None, TypeError),
        (1.5, TypeError),
        (1 + 0j, TypeError),
        (4, ValueError),
        (-2, ValueError),
        (0, ValueError),
    ],
    "radial_dimension": [("2", TypeError), (None, TypeError), (2.0, TypeError), (1, ValueError)],
    "cells": [("400", TypeError), (None, TypeError), (400.5, TypeError), (3, ValueError)],
    "array": [
        ("abc", TypeError),
        (None, TypeError),
        ([[0.0, 1.0], [2.0]], ValueError),
        (np.array([1j]), TypeError),
        ([0.0, nan], ValueError),
    ],
    "faces": [
        ("abc", TypeError),
        (None, TypeError),
        (np.array([0.0, 1j]), TypeError),
        ([0.0, nan], ValueError),
        ([1.0, 0.0, -1.0], ValueError),
        ([[0.0, 1.0], [2.0, 3.0]], ValueError),
        ([0.0], ValueError),
    ],
    "stretch": [("sinh", TypeError), (1.0, TypeError)],
    "grid": [
        ("grid", TypeError),
        (None, TypeError),
        (CartesianGrid([(0, 1), (0, 1)], 8), TypeError),
    ],
    "geometry": [("geometry", TypeError), (None, TypeError), (GRID, TypeError)],
    "state": [
        ("state", TypeError),
        (None, TypeError),
        (np.ones(50), TypeError),
        (ScalarField(GRID, np.where(np.arange(50) == 3, nan, 1.0)), ValueError),
    ],
    "t_range": [
        ("1", TypeError),
        (None, TypeError),
        (1j, TypeError),
        ((1.0, 0.0), ValueError),
        ((0.0, nan), ValueError),
        ((0.0, 1.0, 2.0), ValueError),
    ],
    "dt": [("0.1", TypeError), (1j, TypeError), (-1.0, ValueError), (nan, ValueError)],
    "order": [("2", TypeError), (2.0, TypeError), (1, ValueError)],
    "samples": [("40", TypeError), (40.0, TypeError), (2, ValueError)],
    "pairs_of_samples": [("12", TypeError), (12.0, TypeError), (1, ValueError)],
    "start": [(3, TypeError), (None, TypeError), ("triangle", ValueError)],
    "flag": [("yes", TypeError), (None, TypeError)],
    "alpha": [
        ("1.5", TypeError),
        (None, TypeError),
        (1j, TypeError),
        (nan, ValueError),
        (-1.0, ValueError),
        (0.0, ValueError),
        (5e-324, ValueError),
    ],
}
_POSITIONS = {
    "t": "positive",
    "nu": "positive",
    "D": "positive",
    "mass": "positive",
    "dimension": "dimension",
}

# entry point -> (callable, valid keyword arguments, {parameter: kind})
ENTRY_POINTS = {
    "NonlinearDiffusionPDE": (
        nldiffusion.NonlinearDiffusionPDE,
        {"nu": 0.5},
        {"nu": "positive", "diffusivity": "positive", "stretch": "stretch"},
    ),
    "NonlinearDiffusionPDE.solve": (
        EQUATION.solve,
        {"state": STATE, "t_range": (1.0, 1.01), "tracker": None},
        {"state": "state", "t_range": "t_range", "dt": "dt"},
    ),
    "barenblatt": (
        exact.barenblatt,
        {"x": [0.0, 1.0], "t": 1.0, "nu": 0.5},
        {"x": "array", **_POSITIONS},
    ),
    "barenblatt_scale": (
        exact.barenblatt_scale,
        {"t": 1.0, "nu": 0.5},
        {**_POSITIONS, "t": "times", "diffusivity": "positive"} | {"D": None},
    ),
    "second_moment": (exact.second_moment, {"t": 1.0, "nu": 0.5}, {**_POSITIONS, "t": "times"}),
    "front_position": (exact.front_position, {"t": 1.0, "nu": 2.0}, {**_POSITIONS, "t": "times"}),
    "msd_exponent": (exact.msd_exponent, {"nu": 0.5}, {"nu": "positive", "dimension": "dimension"}),
    "share_beyond": (
        exact.share_beyond,
        {"radius": 1.0, "t": 1.0, "nu": 0.5},
        {"radius": "non_negative", **_POSITIONS, "order": "order"},
    ),
    "cell_masses": (
        exact.cell_masses,
        {"faces": [-1.0, 0.0, 1.0], "t": 1.0, "nu": 0.5},
        {"faces": "faces", **_POSITIONS},
    ),
    "SinhStretch": (nldiffusion.SinhStretch, {"length": 1.0}, {"length": "positive"}),
    "line_grid": (
        nldiffusion.line_grid,
        {"half_width": 1.0, "cells": 16},
        {"half_width": "positive", "cells": "cells", "stretch_length": "optional_positive"},
    ),
    "radial_grid": (
        nldiffusion.radial_grid,
        {"radius": 1.0, "cells": 16, "dimension": 2},
        {
            "radius": "positive",
            "cells": "cells",
            "dimension": "radial_dimension",
            "stretch_length": "optional_positive",
        },
    ),
    "geometry_of": (
        nldiffusion.geometry_of,
        {"grid": GRID},
        {"grid": "grid", "stretch": "stretch"},
    ),
    "design_grid": (
        nldiffusion.design_grid,
        {"nu": 0.5, "t0": 1.0, "t1": 2.0},
        {**_POSITIONS, "t0": "positive", "t1": "positive"} | {"t": None},
    ),
    "scaling_check": (
        nldiffusion.scaling_check,
        {"nu": 2.0, "t0": 1.0, "t1": 1.1, "samples": 3},
        {
            **_POSITIONS,
            "t0": "positive",
            "t1": "positive",
            "samples": "samples",
            "rtol": "positive",
            "progress": "flag",
        }
        | {"t": None},
    ),
    "relaxation_check": (
        nldiffusion.relaxation_check,
        {"nu": 2.0, "width": 0.5, "t1": 0.01, "samples": 2},
        {
            "nu": "positive",
            "D": "positive",
            "width": "positive",
            "t1": "positive",
            "samples": "pairs_of_samples",
            "start": "start",
        },
    ),
    "interpret_msd_exponent": (
        nldiffusion.interpret_msd_exponent,
        {"alpha": 1.2},
        {"alpha": "alpha"},
    ),
    "MomentTracker": (
        nldiffusion.MomentTracker,
        {"geometry": GEOMETRY},
        {
            "geometry": "geometry",
            "mass_tolerance": "positive",
            "negative_tolerance": "positive",
            "wall_tolerance": "positive",
        },
    ),
}
PARAMETERS = [
    (label, name, kind)
    for label, (_, _, kinds) in ENTRY_POINTS.items()
    for name, kind in kinds.items()
    if kind is not None
]
CASES = [
    (label, name, value, expected)
    for label, name, kind in PARAMETERS
    for value, expected in BAD[kind]
]


def outcome(label: str, name: str, value) -> tuple[str, BaseException | None]:
    """'clear', 'obscure', 'hang' or 'silent' for ``label(**valid, name=value)``."""
    function, valid, _ = ENTRY_POINTS[label]
    kind, error = verdict(lambda: function(**{**valid, name: value}), name)
    return kind, (error if kind in ("clear", "obscure") else None)


def assert_kind(error, expected, call: str) -> None:
    """A wrong type (expected TypeError) is an InputTypeError; a wrong value (expected
    ValueError) an InputError that is not one."""
    assert isinstance(error, expected), f"{call} raised {error!r}"
    assert isinstance(error, InputTypeError) == (expected is TypeError), f"{call} raised {error!r}"


def _ids(case):
    label, name, value, _ = case
    return f"{label}-{name}-{type(value).__name__}-{value!r:.20}"


@pytest.mark.parametrize("case", CASES, ids=[_ids(case) for case in CASES])
def test_every_representative_bad_value_gets_a_named_error(case):
    label, name, value, expected = case
    verdict, error = outcome(label, name, value)
    assert verdict == "clear", f"{label}({name}={value!r}): {verdict}: {error!r}"
    assert_kind(error, expected, f"{label}({name}={value!r})")


def _wrong_type():
    return st.one_of(
        st.text(max_size=4),
        st.none(),
        st.lists(st.floats(), min_size=1, max_size=3),
        st.complex_numbers(),
    ).map(lambda value: (value, TypeError))


def _not_finite_or_not_positive():
    return st.one_of(st.floats(max_value=0.0), st.sampled_from([nan, inf])).map(
        lambda value: (value, ValueError)
    )


def _bad_integer(low, allowed):
    return st.one_of(
        st.integers(max_value=low - 1).map(lambda n: (n, ValueError)),
        st.integers().filter(lambda n: n not in allowed and n >= low).map(lambda n: (n, ValueError))
        if allowed
        else st.nothing(),
        st.floats().map(lambda value: (value, TypeError)),
        st.text(max_size=3).map(lambda value: (value, TypeError)),
    )


def _not_finite_array():
    finite = st.floats(allow_nan=False, allow_infinity=False)
    return st.tuples(st.lists(finite, max_size=4), st.sampled_from([nan, inf, -inf])).map(
        lambda pair: (pair[0] + [pair[1]], ValueError)
    )


def _not_increasing():
    finite = st.floats(-1e6, 1e6)
    return (
        st.lists(finite, min_size=2, max_size=6)
        .filter(lambda faces: np.any(np.diff(faces) <= 0))
        .map(lambda faces: (faces, ValueError))
    )


STRATEGIES = {
    "positive": st.one_of(_wrong_type(), _not_finite_or_not_positive()),
    "non_negative": st.one_of(
        _wrong_type(),
        st.floats(max_value=-1e-300).map(lambda v: (v, ValueError)),
        st.just((nan, ValueError)),
    ),
    "times": st.one_of(
        _wrong_type().filter(lambda pair: not isinstance(pair[0], list)),
        _not_finite_or_not_positive(),
    ),
    "alpha": st.one_of(_wrong_type(), _not_finite_or_not_positive()),
    "dimension": _bad_integer(1, {1, 2, 3}),
    "radial_dimension": _bad_integer(2, {2, 3}),
    "cells": _bad_integer(8, set()),
    "samples": _bad_integer(3, set()),
    "pairs_of_samples": _bad_integer(2, set()),
    "array": st.one_of(_not_finite_array(), st.just(("x", TypeError))),
    "faces": st.one_of(_not_finite_array(), _not_increasing()),
    "dt": st.one_of(
        _wrong_type().filter(lambda pair: pair[0] is not None), _not_finite_or_not_positive()
    ),
}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_drawn_bad_values_get_a_named_error(data):
    label, name, kind = data.draw(
        st.sampled_from([entry for entry in PARAMETERS if entry[2] in STRATEGIES])
    )
    value, expected = data.draw(STRATEGIES[kind], label=f"{label}({name}=...)")
    verdict, error = outcome(label, name, value)
    assert verdict == "clear", f"{label}({name}={value!r}): {verdict}: {error!r}"
    assert_kind(error, expected, f"{label}({name}={value!r})")


# Issue 18, held-out campaign item 14: each reproducer gives a clear error or the right answer.


def test_a_zero_state_is_tracked_as_no_mass():
    # a zero state is valid and stays zero (the exact solution); its <x^2> is undefined
    tracker = nldiffusion.MomentTracker(GEOMETRY, 0.25)
    final = EQUATION.solve(ScalarField(GRID, 0.0), t_range=1.0, tracker=tracker)
    assert np.all(final.data == 0.0)
    np.testing.assert_allclose(tracker.data["t"], [0.0, 0.25, 0.5, 0.75, 1.0])
    assert np.all(tracker.data["mass"] == 0.0)
    assert np.all(np.isnan(tracker.data["second_moment"]))
    assert math.isnan(tracker.fitted_exponent())


@pytest.mark.parametrize(
    ("interrupts", "expected"),
    [
        (-1, ValueError),
        (0.0, ValueError),
        (nan, ValueError),
        (inf, ValueError),
        ([1.0, 0.5], ValueError),
        ([], ValueError),
        ([0.1, nan], ValueError),
        (None, TypeError),
        (True, TypeError),
        (1j, TypeError),
        (["a"], TypeError),
    ],
)
def test_moment_tracker_refuses_bad_interrupts_when_made(interrupts, expected):
    with pytest.raises(expected, match="MomentTracker: interrupts must") as caught:
        nldiffusion.MomentTracker(GEOMETRY, interrupts)
    assert_kind(caught.value, expected, f"MomentTracker(interrupts={interrupts!r})")


@pytest.mark.parametrize(
    ("interrupts", "times"),
    [
        (0.5, [1.0, 1.5, 2.0]),
        (np.float32(0.5), [1.0, 1.5, 2.0]),
        (np.int64(1), [1.0, 2.0]),
        ([1.2, 1.6], [1.2, 1.6]),
        ("geometric(0.5, 2)", [1.0, 2.0]),
    ],
)
def test_moment_tracker_records_at_valid_interrupts(interrupts, times):
    tracker = nldiffusion.MomentTracker(GEOMETRY, interrupts)
    EQUATION.solve(STATE.copy(), t_range=(1.0, 2.0), tracker=tracker)
    np.testing.assert_allclose(tracker.times, times, atol=1e-7)
    np.testing.assert_allclose(tracker.masses, 1.0, rtol=1e-6)  # the start's exact mass


def test_relaxation_check_blames_the_width():
    with pytest.raises(ValueError, match=r"relaxation_check: width must be >= 1.49e-154") as caught:
        nldiffusion.relaxation_check(2.0, width=1e-300)
    assert "t0" not in str(caught.value)
    # a start wider than the domain designed for t1 would lose mass through its edges
    with pytest.raises(ValueError, match=r"relaxation_check: width must be small .* 0.29 of"):
        nldiffusion.relaxation_check(2.0, width=10.0)
    with pytest.raises(ValueError, match=r"relaxation_check: D t1 must be finite and >="):
        nldiffusion.relaxation_check(2.0, t1=1e-310)
    with pytest.raises(ValueError, match=r"relaxation_check: D t1 must be finite and >="):
        nldiffusion.relaxation_check(2.0, t1=1e200, D=1e200)


def test_relaxation_check_names_the_width_when_the_solver_fails():
    with pytest.raises(nldiffusion.UnstableRunError, match=r"gaussian of width 1e-08 at nu"):
        nldiffusion.relaxation_check(2.0, width=1e-8, samples=2)


def test_scaling_check_needs_a_time_span_to_fit_an_exponent():
    with pytest.raises(ValueError, match=r"scaling_check: t1/t0 must be >= exp\(0.01\)"):
        nldiffusion.scaling_check(2.0, t1=1 + 1e-15)
    # just above the shortest span the exponent is still fitted to the documented accuracy
    check = nldiffusion.scaling_check(2.0, t1=math.exp(0.0101), samples=5)
    assert check.alpha == pytest.approx(exact.msd_exponent(2.0), rel=1e-4)


def test_scaling_check_refuses_mass_beyond_any_float64_grid():
    # near nu = (d - 2)/d the tails hold mass beyond 1e30 sigma(t1): the exact share there
    # (an incomplete beta function) is the reference
    domain = nldiffusion.design_grid(0.34, 1.0, 10.0, dimension=3)
    outside = exact.share_beyond(domain.half_width, 10.0, 0.34, dimension=3, order=0)
    assert domain.capped and outside > 0.1
    with pytest.raises(ValueError, match=r"scaling_check: at nu = 0.34 in d = 3, 0.13 of the "
                       r"mass lies beyond the widest domain \(1e\+30 sigma\(t1\)\)"):  # fmt: skip
        nldiffusion.scaling_check(0.34, dimension=3)
    # farther from (d - 2)/d the domain meets its target and is not capped
    assert not nldiffusion.design_grid(0.5, 1.0, 10.0, dimension=3).capped


if __name__ == "__main__":
    # one line per case from index argv[1] on, so that a driver can restart after a crash
    import sys

    for index in range(int(sys.argv[1]) if len(sys.argv) > 1 else 0, len(CASES)):
        label, name, value, _ = CASES[index]
        if name not in inspect.signature(ENTRY_POINTS[label][0]).parameters:
            continue  # a parameter the version under test does not have
        verdict, error = outcome(label, name, value)
        print(f"{index} {verdict} {label}({name}={value!r:.30}): {error!r:.150}", flush=True)


def test_a_moment_fit_from_t_0_is_named_not_a_linear_algebra_error():
    tracker = nldiffusion.MomentTracker(GEOMETRY, 1.0)
    EQUATION.solve(STATE.copy(), t_range=(0.0, 3.0), tracker=tracker)
    assert tracker.times[0] == 0.0
    with pytest.raises(ValueError, match=r"MomentTracker.fitted_exponent: needs recorded "
                                         r"times t > 0 .* got t = 0"):  # fmt: skip
        tracker.fitted_exponent()


def test_a_finite_second_moment_beyond_float64_is_named_not_inf():
    # inf means "diverges" (nu <= d/(d + 2)); at nu = 0.5 <x^2> is finite, only too large
    assert exact.second_moment(1.0, 0.3) == math.inf
    with pytest.raises(ValueError, match=r"second_moment: <r\^2> is finite at nu = 0.5 but "
                                         r"exceeds float64"):  # fmt: skip
        exact.second_moment(1e300, 0.5)


def test_a_state_whose_p_to_the_nu_leaves_float64_is_named():
    # nu = 200 at p ~ 100: p^nu = 1e400, where py-pde stopped at a bare "NaN in evolution"
    equation = nldiffusion.NonlinearDiffusionPDE(200.0)
    state = ScalarField(GRID, 100.0 * STATE.data / STATE.data.max())
    message = r"p\^nu leaves float64's normal range: the largest density 100 to the power nu = 200"
    with pytest.raises(ValueError, match=message + r" is e\^921"):
        equation.solve(state, t_range=(0.0, 1.0), tracker=None)


def test_a_state_whose_p_to_the_nu_underflows_is_named():
    # a box of 1e-110 at nu = 3: p^nu = 1e-330 is no normal float, the flux kept no digit and
    # the state stood still, where its rescaled twin (height 1, D a^(nu - 1) = 1) moved
    a, nu = 1e-110, 3.0
    box = np.where(np.abs(GRID.axes_coords[0]) < 2.0, 1.0, 0.0)
    equation = nldiffusion.NonlinearDiffusionPDE(nu, a ** (1 - nu))
    with pytest.raises(ValueError, match=r"p\^nu leaves float64's normal range: the largest "
                                         r"density 1e-110 to the power nu = 3 is e\^-759.9; "
                                         r"rescale the density"):  # fmt: skip
        equation.solve(ScalarField(GRID, a * box), t_range=(0.0, 0.05), tracker=None)
    # at a = 1e-100 (p^nu = 1e-300) it runs, and is the rescaled twin to rounding
    a = 1e-100
    twin = nldiffusion.NonlinearDiffusionPDE(nu).solve(ScalarField(GRID, box), (0.0, 0.05),
                                                       tracker=None).data  # fmt: skip
    small = nldiffusion.NonlinearDiffusionPDE(nu, a ** (1 - nu)).solve(
        ScalarField(GRID, a * box), (0.0, 0.05), tracker=None
    )
    np.testing.assert_allclose(small.data / a, twin, rtol=1e-6, atol=1e-9)


def test_a_p_to_the_nu_that_underflows_during_the_run_is_named():
    # the Barenblatt's peak falls as t^(-1/4) at nu = 3: a start whose peak^3 is 5e-308
    # (normal) ends at 9e-309 (subnormal) by t = 10, where the flux keeps no digits
    nu = 3.0
    equation = nldiffusion.NonlinearDiffusionPDE(nu)
    geometry = equation.geometry(GRID)
    start = exact.cell_masses(geometry.faces, 1.0, nu) / geometry.volumes
    a = (5e-308) ** (1 / nu) / start.max()
    tiny = nldiffusion.NonlinearDiffusionPDE(nu, a ** (1 - nu))
    with pytest.raises(RuntimeError, match=r"p\^nu left float64's normal range during the "
                                           r"run: the largest density fell to"):  # fmt: skip
        tiny.solve(ScalarField(GRID, a * start), (1.0, 10.0), tracker=None)


@pytest.mark.parametrize("dimension", [1, 2, 3])
@pytest.mark.parametrize("extent", [1e-100, 1e100])
def test_the_second_moment_is_scale_free(dimension, extent):
    # in units of the grid's extent: r^(d+1) of the centroids' weights overflowed (2D at
    # 1e150, 3D at 1e100) or underflowed to 0/0 (2D at 1e-150, 3D at 1e-100)
    def moment(scale):
        grid = CartesianGrid([(-scale, scale)], 64) if dimension == 1 else (
            nldiffusion.radial_grid(scale, 64, dimension)[0])  # fmt: skip
        r = grid.axes_coords[0] / scale
        return nldiffusion.geometry_of(grid).second_moment(np.exp(-16 * r**2)) / scale**2

    assert moment(extent) == pytest.approx(moment(1.0), rel=1e-12)


@pytest.mark.parametrize(("dimension", "exact"), [(1, 0.8), (2, 4 / 3), (3, 12 / 7)])
def test_the_second_moment_of_a_small_core_on_a_vast_stretched_grid(dimension, exact):
    # a bump 1 - (r/2)^2 on a grid stretched round a core of 0.1 out to 1e100: in units of
    # the extent the core's r^2 p dV fell below float64 and <x^2> read 0 (1D, 2D) or nan (3D)
    options = {"stretch_length": 0.1}
    grid, stretch = (nldiffusion.line_grid(1e100, 4000, **options) if dimension == 1
                     else nldiffusion.radial_grid(1e100, 4000, dimension, **options))  # fmt: skip
    geometry = nldiffusion.geometry_of(grid, stretch)
    bump = np.maximum(1 - (geometry.centres / 2) ** 2, 0.0)
    # the 64 cells across the bump, and its kink at r = 2, leave 0.06-0.5 % of discretisation
    assert geometry.second_moment(bump) == pytest.approx(exact, rel=1e-2)


def test_a_grid_or_moment_beyond_float64_is_named():
    with pytest.raises(ValueError, match=r"geometry_of: the cells' volumes and face areas must "
                                         r"be normal float64 numbers, got inf on a grid of "
                                         r"extent 1e\+150 in 3D: rescale"):  # fmt: skip
        nldiffusion.geometry_of(nldiffusion.radial_grid(1e150, 64, 3)[0])
    with pytest.raises(ValueError, match=r"geometry_of: .* got 0 on a grid of extent 1e-150"):
        nldiffusion.geometry_of(nldiffusion.radial_grid(1e-150, 64, 3)[0])
    # <x^2> ~ 1e-401 on a line 1e-200 wide: it read 0
    tiny = CartesianGrid([(-1e-200, 1e-200)], 64)
    message = r"second_moment: <r\^2> = e\^-921.* outside float64's .* extent 1e-200"
    with pytest.raises(ValueError, match=message):
        nldiffusion.geometry_of(tiny).second_moment(np.ones(64))
    # a rate D/h^2 beyond float64: scipy's "Factor is exactly singular" before
    for D, width in ((1e300, 1e-3), (1.0, 1e-160)):
        grid = CartesianGrid([(-width, width)], 64)
        message = r"NonlinearDiffusionPDE: the rate D A/\(h V\) of cell 0 must be finite in float64"
        with pytest.raises(ValueError, match=message):
            nldiffusion.NonlinearDiffusionPDE(2.0, D).solve(ScalarField(grid, 1.0), 1e-3,
                                                             tracker=None)  # fmt: skip
    # a conductance D A/h beyond float64: a NaN in evolution before
    with pytest.raises(ValueError, match=r"the faces' conductance D A/h must be finite"):
        nldiffusion.NonlinearDiffusionPDE(2.0, 1e308).solve(ScalarField(GRID, 1.0), 1e-3,
                                                           tracker=None)  # fmt: skip


def test_a_jacobian_that_overflows_is_named():
    # nu p^(nu - 1) at p = 5e-324 and nu = 0.02 is inf: the solvers stopped with scipy's own
    # "Factor is exactly singular" (BDF) or a NaN in evolution (LSODA)
    equation = nldiffusion.NonlinearDiffusionPDE(0.02)
    data = np.maximum(STATE.data, 5e-324)
    message = (r"the Jacobian nu p\^\(nu - 1\) D A/\(h V\) overflows at the smallest density "
               r"4.94e-324 \(nu = 0.02\): set densities below about 6.92e-316 to 0")  # fmt: skip
    for solver in ("banded-bdf", "banded-lsoda"):
        with pytest.raises(ValueError, match=message):
            equation.solve(ScalarField(GRID, data), (1.0, 2.0), tracker=None, solver=solver)
    # the floor is nu p^(nu - 1) times the largest D A/(h V) at float64's largest
    conductance, inverse_volume = equation._coefficients(GRID)
    coefficient = 2 * conductance.max() * inverse_volume.max()
    log_entry = math.log(0.02) + (0.02 - 1) * math.log(6.92e-316) + math.log(coefficient)
    assert log_entry == pytest.approx(math.log(np.finfo(float).max), abs=0.01)
    # the refusal is the exact Jacobian's: with scipy's finite differences LSODA runs
    final = equation.solve(ScalarField(GRID, data), (1.0, 2.0), tracker=None, jac=None,
                           solver="banded-lsoda")  # fmt: skip
    assert np.all(np.isfinite(final.data))
