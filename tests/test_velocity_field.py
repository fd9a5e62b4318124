"""Coarse-grained fields against known flows sampled by random particles."""

import math

import numpy as np
import pytest

from dem.measure import coarse_grained_fields, velocity_from
from dem.measure.velocity_field import KERNEL_MASS_INSIDE_CUT, KERNEL_VARIANCE_IN_WIDTHS_SQUARED


def _brute_force(positions, velocities, masses, x_centres, z_centres, width):
    """Independent reference: every grain against every cell, with numpy broadcasting."""
    gx, gz = np.meshgrid(x_centres, z_centres)
    r2 = (gx[..., None] - positions[:, 0]) ** 2 + (gz[..., None] - positions[:, 1]) ** 2
    phi = np.exp(-r2 / (2 * width**2)) / (2 * math.pi * width**2 * (1 - math.exp(-4.5)))
    phi[r2 > (3 * width) ** 2] = 0.0
    density = phi @ masses
    momentum = np.stack([phi @ (masses * velocities[:, k]) for k in range(2)], axis=-1)
    return density, momentum


def _uniform_particles(rng, count, x_range, z_range):
    positions = np.column_stack([rng.uniform(*x_range, count), rng.uniform(*z_range, count)])
    return positions, rng.uniform(0.5, 2.0, count)


def test_kernel_constants_closed_form():
    # Truncated 2D Gaussian: s = r^2/(2 w^2) ~ Exp(1) cut at s <= 9/2.
    a = 4.5
    assert KERNEL_MASS_INSIDE_CUT == pytest.approx(1 - math.exp(-a), rel=1e-15)
    conditional_mean_s = (1 - (1 + a) * math.exp(-a)) / (1 - math.exp(-a))
    # E[r^2] = 2 w^2 E[s] and the per-axis variance is half of it.
    assert conditional_mean_s == pytest.approx(KERNEL_VARIANCE_IN_WIDTHS_SQUARED, rel=1e-14)


def test_matches_brute_force_on_a_nonuniform_grid():
    rng = np.random.default_rng(1)
    positions, masses = _uniform_particles(rng, 300, (-1, 11), (-2, 7))
    velocities = rng.normal(size=(300, 2))
    x_centres = np.sort(rng.uniform(0, 10, 23))
    z_centres = np.linspace(0, 5, 17)
    density, momentum = coarse_grained_fields(
        positions, velocities, masses, x_centres, z_centres, 0.8
    )
    ref_density, ref_momentum = _brute_force(
        positions, velocities, masses, x_centres, z_centres, 0.8
    )
    assert density.shape == (17, 23) and momentum.shape == (17, 23, 2)
    np.testing.assert_allclose(density, ref_density, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(momentum, ref_momentum, rtol=1e-12, atol=1e-14)


def test_mass_conservation_away_from_edges():
    rng = np.random.default_rng(2)
    width, spacing = 1.0, 0.1
    centres = np.arange(0.0, 20.0 + spacing / 2, spacing)
    # Grains at least 3 w + one spacing inside the grid: their whole kernel lies on it.
    positions, masses = _uniform_particles(rng, 2000, (3.2, 16.8), (3.2, 16.8))
    density, _ = coarse_grained_fields(
        positions, np.zeros_like(positions), masses, centres, centres, width
    )
    integral = density.sum() * spacing**2
    # Riemann-sum error of the cut's step, worst case per grain: the step height
    # e^{-9/2}/(2 pi w^2 (1 - e^{-9/2})) over a ring of circumference 6 pi w, one spacing wide.
    bound = 3 * (spacing / width) * math.exp(-4.5) / (1 - math.exp(-4.5))
    assert bound < 1 - KERNEL_MASS_INSIDE_CUT  # the test resolves the renormalisation
    assert abs(integral / masses.sum() - 1) < bound


def test_uniform_flow_is_reproduced_exactly():
    rng = np.random.default_rng(3)
    positions, masses = _uniform_particles(rng, 4000, (0, 10), (0, 10))
    velocities = np.tile([0.3, -1.2], (4000, 1))
    grid = np.linspace(0, 10, 21)
    density, momentum = coarse_grained_fields(positions, velocities, masses, grid, grid, 0.7)
    velocity = velocity_from(density, momentum, min_density=1e-3)
    assert np.all(np.isfinite(velocity))
    np.testing.assert_allclose(velocity[..., 0], 0.3, rtol=1e-12)
    np.testing.assert_allclose(velocity[..., 1], -1.2, rtol=1e-12)


def test_rigid_rotation_within_sampling_noise():
    rng = np.random.default_rng(4)
    count, side, omega, width = 60_000, 20.0, 0.5, 1.0
    positions, masses = _uniform_particles(rng, count, (0, side), (0, side))
    masses[:] = 1.0  # equal masses keep the noise formula below simple
    centre = np.array([side / 2, side / 2])
    relative = positions - centre
    velocities = omega * np.column_stack([-relative[:, 1], relative[:, 0]])
    grid = np.linspace(4.0, 16.0, 13)  # interior: > 3 w from the sampled region's edge
    density, momentum = coarse_grained_fields(positions, velocities, masses, grid, grid, width)
    velocity = velocity_from(density, momentum, min_density=1.0)
    gx, gz = np.meshgrid(grid, grid)
    exact = omega * np.stack([-(gz - centre[1]), gx - centre[0]], axis=-1)
    error = velocity - exact
    # A linear field averages to its value at the kernel-weighted centroid of the grains; for
    # Poisson grains of number density n that centroid scatters by 1/sqrt(8 pi n) per axis.
    number_density = count / side**2
    sigma = omega / math.sqrt(8 * math.pi * number_density)
    rms = math.sqrt(np.mean(error**2))
    assert 0.7 * sigma < rms < 1.3 * sigma
    assert np.max(np.abs(error)) < 6 * sigma


def test_poiseuille_profile_shows_the_kernel_smoothing():
    rng = np.random.default_rng(5)
    half_width, peak, width = 10.0, 1.0, 1.5
    count, height = 160_000, 40.0
    positions, masses = _uniform_particles(rng, count, (0, 2 * half_width), (0, height))
    offset = (positions[:, 0] - half_width) / half_width
    velocities = np.column_stack([np.zeros(count), peak * (1 - offset**2)])
    x_grid = np.linspace(5.0, 15.0, 21)
    z_grid = np.linspace(5.0, 35.0, 61)
    density, momentum = coarse_grained_fields(positions, velocities, masses, x_grid, z_grid, width)
    velocity = velocity_from(density, momentum, min_density=1.0)
    profile = velocity[..., 1].mean(axis=0)  # along the channel the flow is uniform
    # A quadratic field is raised by v''/2 times the kernel's per-axis variance.
    smoothing = KERNEL_VARIANCE_IN_WIDTHS_SQUARED * width**2 / half_width**2
    expected = peak * (1 - ((x_grid - half_width) / half_width) ** 2 - smoothing)
    np.testing.assert_allclose(velocity[..., 0], 0.0, atol=1e-12)
    # Noise of the z-average: slope/sqrt(8 pi n) per cell, ~ (height / 3 w) independent rows.
    number_density = count / (2 * half_width * height)
    slope = 2 * peak / half_width
    noise = slope / math.sqrt(8 * math.pi * number_density) / math.sqrt(30 / (3 * width))
    assert smoothing * peak > 5 * noise  # the test resolves the smoothing
    np.testing.assert_allclose(profile, expected, atol=4 * noise)


def test_velocity_is_nan_where_there_is_no_material():
    rng = np.random.default_rng(6)
    positions, masses = _uniform_particles(rng, 2000, (0, 5), (0, 10))
    velocities = np.tile([1.0, 0.0], (2000, 1))
    x_grid = np.linspace(0, 15, 31)
    z_grid = np.linspace(0, 10, 11)
    density, momentum = coarse_grained_fields(positions, velocities, masses, x_grid, z_grid, 0.5)
    velocity = velocity_from(density, momentum, min_density=1.0)
    empty = x_grid > 5 + 3 * 0.5  # beyond the kernel's reach of any grain
    assert np.all(density[:, empty] == 0.0)
    assert np.all(np.isnan(velocity[:, empty]))
    np.testing.assert_allclose(velocity[:, x_grid < 4.0, 0], 1.0, rtol=1e-12)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"positions": np.zeros((3, 3))}, "positions must be"),
        ({"velocities": np.zeros((2, 2))}, "velocities must have"),
        ({"masses": np.ones(2)}, "masses must be"),
        ({"masses": -np.ones(3)}, "masses must be finite and > 0"),
        ({"positions": np.full((3, 2), np.nan)}, "positions must be finite"),
        ({"x_centres": np.array([1.0, 0.0])}, "x_centres must be strictly increasing"),
        ({"z_centres": np.zeros((2, 2))}, "z_centres must be a 1-D"),
        ({"width": 0.0}, "width must be finite and > 0"),
        ({"width": math.inf}, "width must be finite and > 0"),
    ],
)
def test_bad_input_is_rejected(change, message):
    arguments = {
        "positions": np.zeros((3, 2)),
        "velocities": np.zeros((3, 2)),
        "masses": np.ones(3),
        "x_centres": np.linspace(0, 1, 4),
        "z_centres": np.linspace(0, 1, 5),
        "width": 0.3,
    }
    arguments.update(change)
    with pytest.raises(ValueError, match=message):
        coarse_grained_fields(**arguments)


def test_width_must_be_a_number():
    with pytest.raises(TypeError, match="width must be a real number"):
        coarse_grained_fields(
            np.zeros((3, 2)), np.zeros((3, 2)), np.ones(3), [0.0, 1.0], [0.0, 1.0], "wide"
        )


def test_velocity_from_rejects_bad_input():
    density, momentum = np.ones((2, 3)), np.zeros((2, 3, 2))
    with pytest.raises(ValueError, match="min_density must be finite and > 0"):
        velocity_from(density, momentum, min_density=0.0)
    with pytest.raises(ValueError, match="momentum must be"):
        velocity_from(density, np.zeros((2, 3)), min_density=1.0)
    with pytest.raises(TypeError, match="min_density must be a real number"):
        velocity_from(density, momentum, min_density=None)
