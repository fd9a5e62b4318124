"""The py-pde NLDE solver against the exact solution: targets, extremes, stability."""

import numpy as np
import pytest
import sympy
from deadline import run_with_deadline
from pde import FixedInterrupts, MemoryStorage, ScalarField
from pde.solvers.base import SolverBase
from scipy import optimize

from nldiffusion import (
    MomentTracker,
    NonlinearDiffusionPDE,
    UnstableRunError,
    WallReachedError,
    design_grid,
    exact,
    interpret_msd_exponent,
    line_grid,
    radial_grid,
    relaxation_check,
    scaling_check,
)


@pytest.mark.parametrize("nu", [0.4, 0.5, 0.6, 1.0, 1.5, 2.0, 3.0])
def test_scaling_check_meets_its_targets(nu):
    result = scaling_check(nu)
    assert abs(result.alpha_relative_error) <= 1e-4
    assert result.l1_error <= 1e-4
    assert result.mass_error <= 1e-10
    assert result.q_from_alpha == pytest.approx(2 - nu, abs=3e-4)
    assert result.truncation <= 1e-6 and result.note == ""


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_scaling_check_is_silent():
    # scipy's BDF subtracts a row of np.empty memory in its first steps: where that garbage
    # held a NaN, numpy warned "invalid value encountered in subtract" on the user's screen
    # (dem reproduce, at nu = 1), the result the same to the last bit. Memory's garbage is
    # not ours to set: with the report's modules imported first (their allocations leave
    # the memory), this test failed 1 run in 3 on the code before the fix, and never
    # without them in 6
    import dem.analysis.report.table  # noqa: F401

    reference = scaling_check(1.0)
    assert reference.l1_error <= 1e-4 and abs(reference.alpha_relative_error) <= 1e-4


@pytest.mark.parametrize(("nu", "dimension"), [(0.6, 2), (1.5, 2), (0.8, 3), (2.0, 3)])
def test_radial_scaling(nu, dimension):
    result = scaling_check(nu, dimension=dimension)
    assert result.alpha_exact == pytest.approx(2 / (dimension * (nu - 1) + 2))
    assert abs(result.alpha_relative_error) <= 1e-4
    assert result.l1_error <= 2e-4
    assert result.mass_error <= 1e-10


def test_radial_fast_diffusion_whose_tails_span_hundreds_of_decades_is_solved():
    # 3D, nu = 0.4: densities from 1e-7 to 1e-104 on 2278 cells out to 7e30. The default
    # LSODA with its finite-difference Jacobian crawled for minutes after a tracker's restart
    # (48000 right-hand sides in 10 s of one interval); at 0.39 and 0.41 it failed
    outcome, result = run_with_deadline(lambda: scaling_check(0.4, dimension=3), 60.0)
    assert outcome == "returned", (outcome, result)
    assert not result.second_moment_finite  # nu <= d/(d + 2) = 3/5
    assert result.l1_error <= 3e-4  # the 2278-cell grid's spatial error, as at nu = 0.5
    assert result.mass_error <= 1e-12
    assert result.truncation <= 1e-8  # the mass beyond the domain, as designed
    for nu in (0.39, 0.41):
        assert scaling_check(nu, dimension=3, samples=4).mass_error <= 1e-12


@pytest.mark.parametrize(("nu", "dimension"), [(0.4, 3), (0.7, 1), (1.0, 2), (2.5, 1)])
def test_exact_jacobian_matches_central_differences(nu, dimension):
    if dimension == 1:
        grid, stretch = line_grid(50.0, 40, stretch_length=1.0)
    else:
        grid, stretch = radial_grid(50.0, 40, dimension, stretch_length=1.0)
    equation = NonlinearDiffusionPDE(nu, 0.7, stretch=stretch)
    rng = np.random.default_rng(3)
    density = np.exp(rng.uniform(-3.0, 0.0, grid.shape[0]))  # differences lose no digits
    density[[5, 17]] = 0.0  # empty cells: max(p, 0)^nu is flat for p < 0, slope 0 taken
    state = ScalarField(grid, density)
    bands = equation.jacobian_bands(state)
    full = np.zeros((density.size, density.size))
    for j in range(density.size):
        if density[j] == 0.0:
            continue
        step = 1e-4 * density[j]  # truncation error ~1e-9 relative, rounding below it
        plus, minus = density.copy(), density.copy()
        plus[j] += step
        minus[j] -= step
        difference = equation.evolution_rate(ScalarField(grid, plus)).data
        difference -= equation.evolution_rate(ScalarField(grid, minus)).data
        full[:, j] = difference / (2.0 * step)
    occupied = density > 0  # the central differences of empty cells are checked below
    for offset, row in ((1, 0), (0, 1), (-1, 2)):  # LAPACK's layout: bands[1 + i - j, j]
        columns = slice(max(offset, 0), density.size + min(offset, 0))
        keep = occupied[columns]
        np.testing.assert_allclose(
            bands[row, columns][keep],
            np.diagonal(full, offset)[keep],
            rtol=1e-6,
            atol=1e-9 * np.abs(full).max(),
        )
    # an empty cell's column: the slope of max(p, 0)^nu for p -> 0+ (1 at nu = 1, else 0)
    empty_slope = 1.0 if nu == 1.0 else 0.0
    for j in (5, 17):
        assert np.all((bands[:, j] == 0.0) == (empty_slope == 0.0)), j
    if nu == 1.0:  # one-sided: the right derivative, (rate(+h) - rate(0)) / h
        step = 1e-6
        plus = density.copy()
        plus[5] = step
        column = (
            equation.evolution_rate(ScalarField(grid, plus)).data
            - equation.evolution_rate(state).data
        ) / step
        np.testing.assert_allclose(bands[1, 5], column[5], rtol=1e-6)
        np.testing.assert_allclose([bands[0, 5], bands[2, 5]], column[[4, 6]], rtol=1e-6)
    assert bands[0, 0] == 0.0 and bands[2, -1] == 0.0  # outside the matrix
    # BDF's sparse matrix against the central differences (occupied columns), zero off the band
    matrix = equation._jacobian_function(state, "banded-bdf")(0.0, density).toarray()
    np.testing.assert_allclose(
        matrix[:, occupied], full[:, occupied], rtol=1e-6, atol=1e-9 * np.abs(full).max()
    )
    assert np.all(np.triu(matrix, 2) == 0) and np.all(np.tril(matrix, -2) == 0)


def test_continuity_through_nu_equal_one():
    at_one = scaling_check(1.0)
    for nu in (1 - 1e-9, 1 + 1e-9):
        near = scaling_check(nu)
        assert near.alpha == pytest.approx(at_one.alpha, rel=1e-7)
        assert near.l1_error == pytest.approx(at_one.l1_error, rel=1e-2)


def test_second_moment_edge_is_reported_not_fitted():
    edge = scaling_check(1 / 3)
    assert not edge.second_moment_finite and np.isnan(edge.alpha)
    assert "infinite" in edge.note and "logarithmically" in edge.note
    assert edge.l1_error <= 1e-4  # the profile itself is still right
    below = scaling_check(0.2)
    assert np.isnan(below.alpha) and "no MSD exponent" in below.note


def test_just_above_one_third_the_truncation_is_reported():
    result = scaling_check(0.34)
    assert result.second_moment_finite
    # the exact share of <x^2> beyond a 1e30-wide domain is ~10 %: said, not hidden
    assert result.truncation > 1e-2 and "converges too slowly" in result.note


@pytest.mark.parametrize("nu", [3.0, 5.0])
def test_sharp_fronts_move_like_the_exact_front(nu):
    t0, t1 = 1.0, 10.0
    domain = design_grid(nu, t0, t1)
    equation = NonlinearDiffusionPDE(nu, stretch=domain.stretch)
    geometry = equation.geometry(domain.grid)
    state = ScalarField(domain.grid, exact.cell_masses(geometry.faces, t0, nu) / geometry.volumes)
    final = equation.solve(state, t_range=(t0, t1), tracker=None)
    support = geometry.centres[final.data > 1e-8 * final.data.max()]
    front = float(exact.front_position(t1, nu))
    spacing = np.max(np.diff(geometry.faces))
    assert abs(support.max() - front) <= 2 * spacing
    assert np.all(final.data >= -1e-12)


def test_long_times():
    for nu in (0.5, 2.0):
        result = scaling_check(nu, t0=1.0, t1=1e4)
        assert abs(result.alpha_relative_error) <= 1e-4
        assert result.l1_error <= 2e-4
        assert result.mass_error <= 1e-10


def test_tiny_densities_in_the_far_tail_keep_relative_accuracy():
    nu = 0.5
    domain = design_grid(nu, 1.0, 10.0)
    equation = NonlinearDiffusionPDE(nu, stretch=domain.stretch)
    geometry = equation.geometry(domain.grid)
    state = ScalarField(domain.grid, exact.cell_masses(geometry.faces, 1.0, nu) / geometry.volumes)
    final = equation.solve(state, t_range=(1.0, 10.0), tracker=None)
    reference = exact.cell_masses(geometry.faces, 10.0, nu) / geometry.volumes
    # Densities down to 1e-22 (x = 1e6) keep a relative error of 5e-4 (measured: the tail
    # amplitude's own discretisation error). The last two decades before the zero-flux wall
    # at 1.4e8 are distorted by it; they hold < 1e-7 of <x^2> by the grid's design.
    far = (geometry.centres > 1e2) & (geometry.centres < 1e-2 * domain.half_width)
    assert reference[far].min() < 1e-21
    np.testing.assert_allclose(final.data[far], reference[far], rtol=1e-3)


def test_a_start_with_an_emptied_tail_names_the_solver_that_solves_it():
    # the same Barenblatt with the cells below 1e-20 of its peak (4e-16 of the mass) set to
    # 0: the default BDF stops at once ("Required step size is less than spacing between
    # numbers"), and says that LSODA solves it; LSODA gives the untouched start's answer
    nu = 0.5
    domain = design_grid(nu, 1.0, 10.0)
    equation = NonlinearDiffusionPDE(nu, stretch=domain.stretch)
    geometry = equation.geometry(domain.grid)
    density = exact.cell_masses(geometry.faces, 1.0, nu) / geometry.volumes
    density[density < 1e-20 * density.max()] = 0.0
    state = ScalarField(domain.grid, density)
    with pytest.raises(UnstableRunError, match=r"scipy's BDF stopped: .*fast diffusion, nu < 1, "
                                               r"into cells below 1e-20 of the peak.*"
                                               r"solver='banded-lsoda'"):  # fmt: skip
        equation.solve(state, t_range=(1.0, 10.0), tracker=None)
    final = equation.solve(state, t_range=(1.0, 10.0), tracker=None, solver="banded-lsoda")
    reference = exact.cell_masses(geometry.faces, 10.0, nu) / geometry.volumes
    l1 = np.dot(np.abs(final.data - reference), geometry.volumes)
    assert l1 < 1e-4  # the untouched start's 5.7e-5 (its discretisation error)


@pytest.mark.parametrize(("nu", "mass"), [(2.0, 1e-200), (3.0, 1e-200), (0.5, 1e-150)])
def test_the_exponent_does_not_depend_on_the_mass(nu, mass):
    # p = a p' leaves the exponent alone; at mass 1e-200 and nu = 2 the solution spans 1e-66
    # and its r^2 p dV (1e-332) underflowed: <x^2> read 0 and alpha nan, with no note
    tiny, unit = scaling_check(nu, mass=mass), scaling_check(nu)
    assert tiny.alpha == pytest.approx(unit.alpha, rel=1e-9)
    assert tiny.l1_error == pytest.approx(unit.l1_error, rel=1e-3)


def test_a_mass_whose_start_leaves_float64_is_refused():
    # at nu = 0.5 a mass of 1e-250 spreads to densities below 5e-324: the start was all 0,
    # and the check returned l1_error 0 and mass_error nan without a word
    with pytest.raises(ValueError, match=r"scaling_check: the start leaves float64 at mass = "
                                         r"1e-250, D = 1 \(nu = 0.5, d = 1\): the grid of "
                                         r"half-width .* holds 0 of the mass"):  # fmt: skip
        scaling_check(0.5, mass=1e-250)
    with pytest.raises(ValueError, match=r"p\^nu leaves float64's normal range"):
        scaling_check(2.0, mass=1e-250)  # the peak 7.8e-168 squared


@pytest.mark.parametrize(
    ("nu", "D", "dimension"), [(0.7, 1e100, 3), (0.7, 1e200, 2), (0.7, 1e-200, 2)]
)
def test_the_exponent_does_not_depend_on_D(nu, D, dimension):
    # x = L x' with D = L^2 D' leaves the exponent alone. D = 1e100 in 3D (a ball 1e91 wide)
    # was refused as not integrable: the quadrature's r^2 dr weights times r overflowed; D =
    # 1e200 on a disk 4e147 wide was refused for a Jacobian overflow at "about inf": D A
    # overflowed before the division by h
    scaled, unit = (
        scaling_check(nu, D=D, dimension=dimension),
        scaling_check(nu, dimension=dimension),
    )
    assert scaled.alpha == pytest.approx(unit.alpha, rel=1e-9)
    assert scaled.l1_error == pytest.approx(unit.l1_error, rel=1e-3)


@pytest.mark.parametrize(("nu", "start"), [(2.0, "gaussian"), (2.0, "box"), (0.5, "gaussian")])
def test_relaxation_from_non_self_similar_starts(nu, start):
    relaxation = relaxation_check(nu, start=start, width=0.5, t1=100.0)
    distance = relaxation.l1_distance
    assert np.all(np.diff(distance) < 0)  # monotone approach to the Barenblatt profile
    assert distance[-1] < 1e-3 < distance[0]


def test_works_with_py_pde_solvers_trackers_and_storage():
    grid, stretch = line_grid(40.0, 200)
    equation = NonlinearDiffusionPDE(2.0, 0.5, stretch=stretch)
    geometry = equation.geometry(grid)
    state = ScalarField(grid, exact.cell_masses(geometry.faces, 1.0, 2.0, 0.5) / geometry.volumes)
    # the compiled right-hand side equals the numpy one
    compiled = equation.make_pde_rhs(state, backend="numba")(state.data, 0.0)
    np.testing.assert_allclose(compiled, equation.evolution_rate(state).data, rtol=1e-14)
    storage = MemoryStorage()
    moments = MomentTracker(geometry, FixedInterrupts([1.0, 1.5, 2.0]))
    final = equation.solve(
        state.copy(),
        t_range=(1.0, 2.0),
        dt=1e-3,
        solver="euler",
        tracker=[storage.tracker(0.5), moments],
    )
    assert len(storage) == 3
    np.testing.assert_allclose(moments.masses, moments.masses[0], rtol=1e-12)
    # Euler at dt = 1e-3 agrees with the default BDF on the same grid to O(dt).
    implicit = equation.solve(state.copy(), t_range=(1.0, 2.0), tracker=None)
    assert np.dot(np.abs(final.data - implicit.data), geometry.volumes) < 1e-3


def test_explicit_step_beyond_stability_is_refused_naming_dt():
    grid, stretch = line_grid(10.0, 200)
    equation = NonlinearDiffusionPDE(2.0, stretch=stretch)
    geometry = equation.geometry(grid)
    state = ScalarField(grid, exact.cell_masses(geometry.faces, 1.0, 2.0) / geometry.volumes)
    # independent limit: Euler needs dt <= h^2 / (2 max D_eff), D_eff = nu p^(nu - 1) = 2 p
    h = 20.0 / 200
    limit = h**2 / (2 * 2.0 * state.data.max())
    assert equation.explicit_step_limit(state) == pytest.approx(limit, rel=0.02)
    with pytest.raises(ValueError, match=r"dt = 0\.05 is beyond the stability limit"):
        equation.solve(state, t_range=(1.0, 2.0), dt=0.05, solver="euler", tracker=None)
    # within the limit the run is stable and conserves the mass
    tracker = MomentTracker(geometry, 0.1)
    final = equation.solve(
        state, t_range=(1.0, 2.0), dt=0.9 * limit, solver="euler", tracker=[tracker]
    )
    assert np.all(np.isfinite(final.data))
    np.testing.assert_allclose(tracker.masses, tracker.masses[0], rtol=1e-12)


def test_tracker_stops_non_finite_density():
    grid, _ = line_grid(10.0, 50)
    geometry = NonlinearDiffusionPDE(2.0).geometry(grid)
    tracker = MomentTracker(geometry)
    with pytest.raises(UnstableRunError, match="non-finite density in cell 7"):
        tracker.handle(ScalarField(grid, np.where(np.arange(50) == 7, np.nan, 1.0)), 0.0)


def test_negative_values_never_become_nan():
    grid, _ = line_grid(5.0, 50)
    equation = NonlinearDiffusionPDE(0.5)
    state = ScalarField(grid, np.where(np.arange(50) % 7 == 0, -1e-12, 1.0))
    assert np.all(np.isfinite(equation.evolution_rate(state).data))


def test_interpret_measured_exponents():
    paper_small = interpret_msd_exponent(4 / 3)
    assert paper_small.q == pytest.approx(1.5) and paper_small.nu == pytest.approx(0.5)
    assert paper_small.finite_variance
    paper_large = interpret_msd_exponent(1.5)
    assert paper_large.q == pytest.approx(5 / 3) and not paper_large.finite_variance
    assert "edge of finite variance" in paper_large.note
    assert not interpret_msd_exponent(1.6).finite_variance
    with pytest.raises(ValueError, match="alpha must be finite and > 0"):
        interpret_msd_exponent(0.0)


def test_bad_equation_parameters():
    with pytest.raises(ValueError, match="nu must be finite and > 0"):
        NonlinearDiffusionPDE(0.0)
    with pytest.raises(ValueError, match="diffusivity must be"):
        NonlinearDiffusionPDE(1.0, diffusivity=0.0)
    with pytest.raises(ValueError, match="need 0 < t0 < t1"):
        scaling_check(0.5, t0=2.0, t1=1.0)


def _run_until_wall(equation, geometry, state, t_range, interval):
    tracker = MomentTracker(geometry, interval)
    with pytest.raises(WallReachedError, match="reached the zero-flux wall") as caught:
        equation.solve(state, t_range=t_range, tracker=[tracker])
    return tracker.times[-1] + interval, str(caught.value)  # it fired by this time


def test_wall_is_reported_when_the_exact_front_reaches_it():
    # nu = 2 from the exact profile at t = 1 on a line whose walls sit where the exact front
    # is at t = 2 (front ~ t^(1/3)): the free solution meets the wall at t = 2 exactly.
    nu, width = 2.0, float(exact.front_position(2.0, 2.0))
    grid, _ = line_grid(width, 400)
    equation = NonlinearDiffusionPDE(nu)
    geometry = equation.geometry(grid)
    state = ScalarField(grid, exact.cell_masses(geometry.faces, 1.0, nu) / geometry.volumes)
    fired, message = _run_until_wall(equation, geometry, state, (1.0, 3.0), 0.01)
    h = 2 * width / 400
    # not before the exact front is within two cells of the wall, not after it is there
    assert 2.0 * (1 - 2 * h / width) ** 3 <= fired <= 2.0 + 0.01
    assert f"{width:.6g}" in message


def test_two_boxes_reaching_the_wall_are_reported():
    # The reproducer: two boxes of half-width 0.3 at +-3, nu = 2, on the grid
    # designed for a point source (wall at 4.93). Independent bound: by the comparison
    # principle the solution lies above the Barenblatt profile of mass m = 0.33 that fits
    # under the right box at time tau (front 0.3, peak 0.825 < 0.833), centred at 3; its exact
    # front reaches the wall at t_star, so the free solution has mass beyond it by then.
    nu = 2.0
    domain = design_grid(nu, 0.09, 10.0)
    equation = NonlinearDiffusionPDE(nu, stretch=domain.stretch)
    geometry = equation.geometry(domain.grid)
    faces = geometry.faces
    masses = np.diff(np.clip(faces, -3.3, -2.7)) + np.diff(np.clip(faces, 2.7, 3.3))
    state = ScalarField(domain.grid, masses / 1.2 / geometry.volumes)
    m = 0.33
    tau = optimize.brentq(lambda t: float(exact.front_position(t, nu, mass=m)) - 0.3, 1e-6, 1)
    assert float(exact.barenblatt(0.0, tau, nu, mass=m)) < 0.5 / 0.6
    reach = optimize.brentq(
        lambda t: float(exact.front_position(t, nu, mass=m)) - (domain.half_width - 3), tau, 100
    )
    t_star = reach - tau
    assert t_star < 10.0
    fired, message = _run_until_wall(equation, geometry, state, (0.0, 10.0), 0.05)
    assert fired <= t_star
    assert "4.92955" in message and "of the mass" in message


def test_design_grids_keep_the_walls_clear():
    # the cells next to the walls of a designed grid hold < 1e-9 of the mass (the tracker's
    # default tolerance is 1e-7): at the slowest-decaying tails, the exact share itself
    for nu in (0.2, 1 / 3, 0.9):
        domain = design_grid(nu, 1.0, 10.0)
        geometry = NonlinearDiffusionPDE(nu, stretch=domain.stretch).geometry(domain.grid)
        assert exact.cell_masses(geometry.faces, 10.0, nu)[-1] < 1e-9


@pytest.mark.parametrize(("nu", "dimension"), [(0.5, 1), (0.6, 2), (0.8, 3)])
def test_second_moment_is_integrated_to_second_order(nu, dimension):
    # <x^2> of the exact cell averages against the closed form (minus the exact share
    # beyond the domain): the piecewise-constant moment was off by 4.5e-4 / 6e-4 / 2.6e-4.
    domain = design_grid(nu, 1.0, 10.0, dimension=dimension)
    geometry = NonlinearDiffusionPDE(nu, stretch=domain.stretch).geometry(domain.grid)
    density = exact.cell_masses(geometry.faces, 10.0, nu, dimension=dimension) / geometry.volumes
    inside = 1 - exact.share_beyond(domain.half_width, 10.0, nu, dimension=dimension, order=2)
    expected = float(exact.second_moment(10.0, nu, dimension=dimension)) * inside
    assert geometry.second_moment(density) == pytest.approx(expected, rel=1e-5)


def test_solver_second_moment_matches_the_exact_moment():
    # measured: 2.2e-5 at worst (the solution's own error); the piecewise-constant moment
    # of the same solution was 4.8e-4 off
    result = scaling_check(0.5)
    expected = exact.second_moment(result.times, 0.5)
    np.testing.assert_allclose(result.second_moments, expected, rtol=5e-5)


def test_radial_infinite_second_moment_limit_and_truncation():
    # <r^2> = int r^2 r^(d-1) p dr with p ~ r^(-2/(1 - nu)): sympy finds where it stops
    # converging, nu = d/(d + 2) (0.5 in 2D), not the 1D 1/3.
    nu_symbol, d = sympy.symbols("nu d", positive=True)
    edge = sympy.solve(sympy.Eq(d + 1 - 2 / (1 - nu_symbol), -1), nu_symbol)[0]
    assert sympy.simplify(edge - d / (d + 2)) == 0
    result = scaling_check(0.45, dimension=2)
    assert not result.second_moment_finite and np.isnan(result.alpha)
    assert "d/(d + 2) = 0.5 in d = 2" in result.note
    # 2D survival function in closed form: (1 + (q - 1) r^2 / (2 sigma^2))^(1 - 1/(q - 1))
    q, sigma = 2 - 0.45, float(exact.barenblatt_scale(10.0, 0.45, dimension=2))
    z = (q - 1) * result.half_width**2 / (2 * sigma**2)
    assert result.truncation == pytest.approx((1 + z) ** (1 - 1 / (q - 1)), rel=1e-10)


def test_nothing_to_diffuse_stays_zero():
    grid, _ = line_grid(10.0, 50)
    for nu in (0.5, 2.0):
        final = NonlinearDiffusionPDE(nu).solve(
            ScalarField(grid, 0.0), t_range=(0, 1), tracker=None
        )
        assert np.all(final.data == 0.0)


def test_very_long_time_span():
    # t1/t0 = 1e12: py-pde's absolute tracker tolerance alone would fall below float resolution
    result = scaling_check(1.5, t0=1.0, t1=1e12)
    assert abs(result.alpha_relative_error) <= 1e-4
    assert result.l1_error <= 5e-4
    assert result.mass_error <= 1e-10


def _box(nu, cells=64):
    grid, _ = line_grid(1.0, cells)
    x = grid.axes_coords[0]
    return NonlinearDiffusionPDE(nu), ScalarField(grid, np.where(np.abs(x) < 0.2, 1.0, 0.0))


def test_fast_diffusion_into_empty_cells_has_no_stable_explicit_step():
    # nu p^(nu - 1) is unbounded as p -> 0: a fixed explicit step went negative silently
    # (min -0.81 for a peak of 0.47) when empty cells counted as slope 0
    equation, box = _box(0.5)
    assert equation.explicit_step_limit(box) == 0.0
    for solver in ("euler", "runge-kutta"):
        with pytest.raises(ValueError, match=r"no step of the explicit .* \(nu = 0.5 < 1\)"):
            equation.solve(box, 0.05, dt=1e-6, solver=solver, tracker=None)
    # py-pde's adaptive Euler (its default without a dt) stays a density near the implicit one
    adaptive = equation.solve(box, 0.05, solver="euler", tracker=None)
    implicit = equation.solve(box, 0.05, tracker=None)
    assert adaptive.data.min() >= 0
    geometry = equation.geometry(box.grid)
    assert np.dot(np.abs(adaptive.data - implicit.data), geometry.volumes) < 1e-2
    # porous medium: an empty cell has slope 0, and the limit is the heat equation's
    # h^2/(2 kappa) with kappa = nu p^(nu - 1) = 2 inside the box
    porous, box2 = _box(2.0)
    h = 2.0 / 64
    assert porous.explicit_step_limit(box2) == pytest.approx(h**2 / (2 * 2.0), rel=1e-12)


def test_the_explicit_solver_scheme_rk45_is_checked():
    # "rk45" is py-pde's name for its fixed-step RK4 under solver="explicit": it skipped
    # the stability check and returned NaN
    equation, box = _box(2.0)
    limit = equation.explicit_step_limit(box) * 2.785 / 2
    with pytest.raises(ValueError, match=r"dt = .* is beyond the stability limit"):
        equation.solve(box, 0.05, dt=1.5 * limit, solver="explicit", scheme="rk45", tracker=None)
    with pytest.warns(UserWarning, match="deprecated"):  # py-pde's, of ExplicitSolver
        final = equation.solve(
            box, 0.05, dt=0.5 * limit, solver="explicit", scheme="rk45", tracker=None
        )
    assert np.all(np.isfinite(final.data)) and final.data.min() >= 0


def test_explicit_solvers_without_dt_are_adaptive_as_in_py_pde():
    # py-pde steps euler and runge-kutta adaptively when no dt is given; they were refused
    # for py-pde's fixed default dt = 1e-3, which they never take
    equation, box = _box(2.0)
    assert equation.explicit_step_limit(box) < 1e-3
    implicit = equation.solve(box, 0.05, tracker=None)
    geometry = equation.geometry(box.grid)
    for solver in ("euler", "runge-kutta"):
        final = equation.solve(box, 0.05, solver=solver, tracker=None)
        assert np.dot(np.abs(final.data - implicit.data), geometry.volumes) < 1e-3
    with pytest.raises(ValueError, match=r"beyond the stability limit"):  # always fixed
        equation.solve(box, 0.05, solver="adams-bashforth", tracker=None)


def test_a_span_shorter_than_py_pde_time_tolerances_is_solved():
    # D t is what matters: D = 1e12 over 5e-14 is D = 1 over 0.05. py-pde ends a run within
    # 1e-12 of t_end without a dt, so the state came back unchanged
    grid, _ = line_grid(1.0, 64)
    state = ScalarField(grid, np.exp(-(grid.axes_coords[0] ** 2) / 0.01))
    reference = NonlinearDiffusionPDE(1.0).solve(state, 0.05, tracker=None)
    fast = NonlinearDiffusionPDE(1.0, 1e12)
    for solver in ("banded-lsoda", "banded-bdf"):
        final = fast.solve(state, 5e-14, solver=solver, tracker=None)
        np.testing.assert_allclose(final.data, reference.data, rtol=1e-6, atol=1e-9)
    # far from t = 0 the same span is below float64's resolution of the times: refused
    with pytest.raises(ValueError, match=r"t_range spans 5e-14, below 1e-9 of \|t\| = 1:"):
        fast.solve(state, (1.0, 1.0 + 5e-14), tracker=None)
    # solvers whose dt is a step: a step longer than the span is refused, not skipped
    with pytest.raises(ValueError, match=r"ended at t = 0, not at t_end = 5e-14"):
        fast.solve(state, 5e-14, solver="euler", tracker=None)
    coarse, _ = line_grid(4.0, 8)  # h = 1: dt = 0.2 is within Euler's limit h^2/2
    start = ScalarField(coarse, np.exp(-(coarse.axes_coords[0] ** 2)))
    for span in (0.05, 0.15):  # py-pde took one step of 0.2 for either and stopped at 0.2
        with pytest.raises(ValueError, match=rf"dt = 0.2 is longer than the span {span:g}"):
            NonlinearDiffusionPDE(1.0).solve(start, span, dt=0.2, solver="euler", tracker=None)


def test_solve_returns_py_pde_info_and_keeps_zero_states_for_every_solver():
    grid, _ = line_grid(4.0, 16)
    start = ScalarField(grid, np.exp(-(grid.axes_coords[0] ** 2)))
    final, info = NonlinearDiffusionPDE(2.0).solve(start, 0.01, tracker=None, ret_info=True)
    assert isinstance(final, ScalarField) and info["controller"]["t_final"] == 0.01
    # nothing to diffuse has no stability limit, even for nu < 1 (where empty cells have none)
    zero = ScalarField(grid, 0.0)
    assert NonlinearDiffusionPDE(0.5).explicit_step_limit(zero) == np.inf
    for solver in ("euler", "runge-kutta"):
        final = NonlinearDiffusionPDE(0.5).solve(zero, 1.0, dt=1e-3, solver=solver, tracker=None)
        assert np.all(final.data == 0.0)


def test_too_many_explicit_steps_are_refused():
    # a Gaussian start at nu = 0.5: its far cells (p ~ 1e-44) set a limit of ~1e-24
    grid, _ = line_grid(1.0, 64)
    state = ScalarField(grid, np.exp(-(grid.axes_coords[0] ** 2) / 0.01))
    equation = NonlinearDiffusionPDE(0.5)
    dt = 0.9 * equation.explicit_step_limit(state)
    with pytest.raises(ValueError, match=r"would need .* steps of dt = .* \(at most 1e9\)"):
        equation.solve(state, 0.05, dt=dt, solver="euler", tracker=None)


class _MisbehavingSolver(SolverBase):
    """A py-pde solver (registered by its name) whose stepper writes ``value`` into cell 0."""

    name = "misbehaving-test-solver"

    def __init__(self, pde, value=np.nan, **kwargs):
        super().__init__(pde, **kwargs)
        self.value = value

    def make_stepper(self, state, dt=None):
        self.info["dt"] = None

        def stepper(state, t_start, t_end):
            state.data[0] = self.value
            return t_end

        return stepper


@pytest.mark.parametrize(
    ("value", "message"),
    [(np.nan, r"non-finite densities"), (-0.5, r"a density of -0.5 against a largest one of 1")],
)
def test_a_result_no_solver_may_return_is_refused(value, message):
    grid, _ = line_grid(1.0, 16)
    state = ScalarField(grid, 1.0)
    with pytest.raises(UnstableRunError, match=message):
        NonlinearDiffusionPDE(2.0).solve(
            state, 0.1, solver="misbehaving-test-solver", value=value, tracker=None
        )


def test_scaling_check_refuses_only_a_domain_at_its_cap(monkeypatch):
    # design_grid meets its 1e-8 target by brentq, so the share outside can sit a rounding
    # above it (nu = 0.419..., 3D, half-width 2.9e18 sigma): that grid holds the solution
    reached = []

    def stop(self, *args, **kwargs):
        reached.append(self.nu)
        raise StopIteration

    monkeypatch.setattr(NonlinearDiffusionPDE, "solve", stop)
    with pytest.raises(StopIteration):
        scaling_check(0.4190516536534167, dimension=3)
    assert reached == [0.4190516536534167]


def test_scaling_check_refuses_tails_beyond_any_domain():
    # 3D, nu = 0.34: 13 % of the mass lies beyond 1e30 sigma(t1); the cell masses were wrong
    # there and the run stopped at the wall, which the advice to widen could not help
    with pytest.raises(ValueError, match=r"at nu = 0.34 in d = 3, 0.13 of the mass lies beyond"):
        scaling_check(0.34, dimension=3)


@pytest.mark.parametrize(("t0", "t1"), [(1e4, 1e5), (1e7, 1e8)])
def test_a_sample_at_a_late_t_end_is_recorded(t0, t1):
    # py-pde fires a tracker at t_end when t > t_end - atol (strictly): with its default
    # atol of 1e-12, below the float resolution at t_end > ~1.6e4, the last sample was lost
    check = scaling_check(2.0, t0=t0, t1=t1, samples=5)
    np.testing.assert_allclose(check.times, np.geomspace(t0, t1, 5), rtol=1e-12)
    # a user's own tracker, on the solver's default path
    domain = design_grid(2.0, 1.0, 2e4)
    equation = NonlinearDiffusionPDE(2.0, stretch=domain.stretch)
    geometry = equation.geometry(domain.grid)
    state = ScalarField(domain.grid, exact.cell_masses(geometry.faces, 1.0, 2.0) / geometry.volumes)
    tracker = MomentTracker(geometry, [1e4, 2e4])
    equation.solve(state, t_range=(1.0, 2e4), tracker=tracker)
    assert tracker.times == [1e4, 2e4]


def test_relaxation_depends_on_d_t_alone():
    # D and t trade exactly (the equation holds D t only): at D = 1e-4, LSODA failed before
    one = relaxation_check(0.5, start="box", width=0.1, t1=100.0, samples=4)
    slow = relaxation_check(0.5, start="box", width=0.1, t1=1e6, D=1e-4, samples=4)
    np.testing.assert_array_equal(slow.l1_distance, one.l1_distance)
    np.testing.assert_allclose(slow.times, 1e4 * one.times, rtol=1e-12)
