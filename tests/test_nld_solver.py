"""The py-pde NLDE solver against the exact solution: targets, extremes, stability."""

import numpy as np
import pytest
from pde import FixedInterrupts, MemoryStorage, ScalarField

from nldiffusion import (
    MomentTracker,
    NonlinearDiffusionPDE,
    UnstableRunError,
    design_grid,
    exact,
    interpret_msd_exponent,
    line_grid,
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


@pytest.mark.parametrize(("nu", "dimension"), [(0.6, 2), (1.5, 2), (0.8, 3), (2.0, 3)])
def test_radial_scaling(nu, dimension):
    result = scaling_check(nu, dimension=dimension)
    assert result.alpha_exact == pytest.approx(2 / (dimension * (nu - 1) + 2))
    assert abs(result.alpha_relative_error) <= 1e-4
    assert result.l1_error <= 2e-4
    assert result.mass_error <= 1e-10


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
