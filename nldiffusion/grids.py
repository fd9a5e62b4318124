"""Finite-volume geometry of py-pde grids, with an optional sinh-stretched coordinate.

Fast diffusion (nu < 1) has power-law tails ``|x|^(-2/(1 - nu))`` whose second moment
converges slowly, so a domain must reach 1e6-1e15 widths while the core stays resolved. On a
uniform py-pde grid in ``s`` the physical coordinate is ``x = length * sinh(s)``: cells of
width ``length * ds`` in the core and of constant *relative* width ``ds`` in the tails.

For every grid the finite volumes are built from the face positions in physical space, so
the same code serves the line (CartesianGrid, 1D), the disk (PolarSymGrid) and the ball
(SphericalSymGrid), stretched or not.
"""

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pde import CartesianGrid, PolarSymGrid, SphericalSymGrid

from superstat import _checks
from superstat._checks import InputError, InputTypeError

_SMALLEST_NORMAL = float(np.finfo(np.float64).tiny)


@dataclass(frozen=True)
class SinhStretch:
    """The map x = length * sinh(s) from the grid coordinate s to physical space."""

    length: float

    def __post_init__(self):
        object.__setattr__(self, "length", _checks.positive("SinhStretch", "length", self.length))

    def to_physical(self, s):
        return self.length * np.sinh(s)

    def to_grid(self, x):
        return np.arcsinh(np.asarray(x) / self.length)


@dataclass(frozen=True)
class Geometry:
    """Finite volumes in physical space: what the conservative flux form needs.

    ``faces`` has one more entry than ``centres``; ``volumes`` and ``face_areas`` carry the
    measure of the dimension (2 pi r, 4 pi r^2), so ``sum(p * volumes)`` is the mass.
    """

    dimension: int
    centres: np.ndarray
    faces: np.ndarray
    volumes: np.ndarray
    face_areas: np.ndarray

    @property
    def centre_spacing(self) -> np.ndarray:
        """Distance between neighbouring centres: the gradient stencil at interior faces."""
        return np.diff(self.centres)

    def mass(self, density: np.ndarray) -> float:
        return float(np.dot(density, self.volumes))

    def second_moment(self, density: np.ndarray) -> float:
        """<x^2> (1D) or <r^2> (radial) of a density given as cell averages, to second order.

        Within each cell the density is reconstructed as a line through the cell average at
        the cell's centroid (so the cell keeps its mass), with the slope from the neighbours
        (``np.gradient``, second order on non-uniform cells); ``int r^2 (line) dV`` is then
        exact by 3-point Gauss-Legendre in d = 1, 2, 3. A piecewise-constant density would
        carry an O(h^2) bias instead: 5e-4 of <x^2> at nu = 0.5 on the stretched grid of
        ``scaling_check``, 7e-4 radially (the reconstruction's own error is measured in
        ``docs/nldiffusion.md``).
        """
        nodes, weights, centroids, scale = self._cell_quadrature
        largest = float(np.max(np.abs(density)))
        if largest == 0.0:
            return math.nan  # no mass: no mean
        # each cell in units of its own scale s (its farthest face from 0) and the density
        # in units of its largest value, summed in logs: r^2 p dV spans r^(d+2), beyond
        # float64 on grids whose volumes are not (a Barenblatt of mass 1e-200 at nu = 2
        # spans 1e-66: r^2 p dV ~ 1e-332, and <x^2> read 0; a 3D grid 1e70 wide, stretched
        # round a core of 1, read 0)
        unit = density / largest
        slopes = _slopes_in_own_scale(unit, centroids, scale)
        line = unit[:, None] + slopes[:, None] * (nodes - (centroids / scale)[:, None])
        # the line keeps each cell's mass, so the same sum without r^2 is the mass
        d = self.dimension
        log_scale = np.log(scale)
        log_moment = _log_sum(np.sum(weights * nodes**2 * line, axis=1), d + 2, log_scale)
        log_mass = _log_sum(np.sum(weights * line, axis=1), d, log_scale)
        with np.errstate(over="ignore", under="ignore"):
            moment = log_moment[1] / log_mass[1] * math.exp(log_moment[0] - log_mass[0])
        if log_moment[1] != 0.0 and not _SMALLEST_NORMAL <= abs(moment) < math.inf:
            extent = float(np.max(np.abs(self.faces)))
            raise InputError(
                f"second_moment: <r^2> = e^{log_moment[0] - log_mass[0]:.6g} is outside "
                f"float64's normal range (a grid of extent {extent:g}): rescale the "
                "coordinate (and D with it)"
            )
        return float(moment)

    @cached_property
    def _cell_quadrature(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """3-point Gauss-Legendre nodes and weights (times the measure r^(d-1)) per cell, each
        cell in units of its own scale s (its farthest face from 0: nodes / s, weights / s^d,
        all of order 1 on any grid), the cells' centroids, and s."""
        low, high = self.faces[:-1, None], self.faces[1:, None]
        scale = np.maximum(np.abs(low), np.abs(high))
        nodes, node_weights = np.polynomial.legendre.leggauss(3)
        low, high = low / scale, high / scale
        points = 0.5 * (low + high) + 0.5 * (high - low) * nodes
        weights = 0.5 * (high - low) * node_weights
        if self.dimension > 1:
            weights = weights * _sphere_area(self.dimension) * points ** (self.dimension - 1)
        centroids = np.sum(weights * points, axis=1) / np.sum(weights, axis=1) * scale[:, 0]
        return points, weights, centroids, scale[:, 0]


def _slopes_in_own_scale(values, centres, scale) -> np.ndarray:
    """np.gradient(values, centres) * scale (second order inside, first at the ends) as
    weighted one-sided differences, each times scale / spacing: np.gradient's own products
    of two spacings fell below float64 on cells of 1e-160 (a divide by zero)."""
    slopes = np.zeros(values.size)
    if values.size < 2:
        return slopes
    step, change = np.diff(centres), np.diff(values)
    left, right = step[:-1], step[1:]
    share = left / (left + right)  # the weight of the right difference
    inner = scale[1:-1]
    slopes[1:-1] = (share * change[1:] * (inner / right)
                    + (1.0 - share) * change[:-1] * (inner / left))  # fmt: skip
    slopes[0] = change[0] * (scale[0] / step[0])
    slopes[-1] = change[-1] * (scale[-1] / step[-1])
    return slopes


def _log_sum(values: np.ndarray, power: int, log_scale: np.ndarray) -> tuple[float, float]:
    """sum_i values_i s_i^power as (L, m) with the sum = m e^L, |m| of order 1 or less: the
    terms rescaled by the largest's e^L, so that no term leaves float64 on the way."""
    present = values != 0.0
    if not np.any(present):
        return 0.0, 0.0
    logs = power * log_scale[present] + np.log(np.abs(values[present]))
    top = float(np.max(logs))
    with np.errstate(under="ignore"):  # terms below e^-745 of the largest do not count
        return top, float(np.sum(np.sign(values[present]) * np.exp(logs - top)))


def _sphere_area(dimension: int) -> float:
    """Area of the unit sphere in `dimension` dimensions (2 for the line's two ends)."""
    return 2.0 * math.pi ** (dimension / 2) / math.gamma(dimension / 2)


def geometry_of(grid, stretch: SinhStretch | None = None) -> Geometry:
    """Finite-volume geometry of a 1D CartesianGrid, PolarSymGrid or SphericalSymGrid."""
    if isinstance(grid, CartesianGrid) and grid.dim == 1:
        dimension = 1
    elif isinstance(grid, PolarSymGrid):
        dimension = 2
    elif isinstance(grid, SphericalSymGrid):
        dimension = 3
    else:
        raise InputTypeError(
            "geometry_of: grid must be a 1D CartesianGrid, a PolarSymGrid or a "
            f"SphericalSymGrid, got {type(grid).__name__}"
        )
    if stretch is not None and not isinstance(stretch, SinhStretch):
        raise InputTypeError(
            f"geometry_of: stretch must be a SinhStretch or None, got {type(stretch).__name__}"
        )
    if grid.periodic[0]:
        raise InputError("geometry_of: the grid must not be periodic (the walls carry no flux)")
    low, high = grid.axes_bounds[0]
    faces_s = np.linspace(low, high, grid.shape[0] + 1)
    centres_s = grid.axes_coords[0]
    to_x = (lambda s: np.asarray(s, dtype=float)) if stretch is None else stretch.to_physical
    faces, centres = to_x(faces_s), to_x(centres_s)
    if dimension == 1:
        volumes = np.diff(faces)
        face_areas = np.ones_like(faces)
    else:
        if faces[0] < 0:
            raise InputError("geometry_of: a radial grid must start at r >= 0")
        area = _sphere_area(dimension)
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):  # refused below
            volumes = area * np.diff(faces**dimension) / dimension
            face_areas = area * faces ** (dimension - 1)
    # the volumes r^(d-1) dr and the interior faces' areas r^(d-1) carry the mass and its
    # flux (the outer faces carry none): all must be normal floats
    measures = np.concatenate([volumes, face_areas[1:-1]])
    normal = (measures >= _SMALLEST_NORMAL) & (measures < math.inf)
    if not np.all(normal):
        raise InputError(
            f"geometry_of: the cells' volumes and face areas must be normal float64 numbers, "
            f"got {measures[~normal][0]:.3g} on a grid of extent {float(np.max(np.abs(faces))):g}"
            f" in {dimension}D: rescale the coordinate (and D with it)"
        )
    return Geometry(dimension, centres, faces, volumes, face_areas)


def line_grid(
    half_width: float, cells: int, *, stretch_length: float | None = None
) -> tuple[CartesianGrid, SinhStretch | None]:
    """A py-pde grid for the line [-half_width, half_width], uniform or sinh-stretched."""
    where = "line_grid"
    half_width = _checks.positive(where, "half_width", half_width)
    cells = _checks.integer(where, "cells", cells, 8)
    if stretch_length is None:
        return CartesianGrid([(-half_width, half_width)], cells), None
    stretch = SinhStretch(_checks.positive(where, "stretch_length", stretch_length))
    edge = float(stretch.to_grid(half_width))
    return CartesianGrid([(-edge, edge)], cells), stretch


def radial_grid(
    radius: float, cells: int, dimension: int, *, stretch_length: float | None = None
) -> tuple[PolarSymGrid | SphericalSymGrid, SinhStretch | None]:
    """A py-pde radial grid on [0, radius] in 2 or 3 dimensions, uniform or stretched."""
    where = "radial_grid"
    radius = _checks.positive(where, "radius", radius)
    cells = _checks.integer(where, "cells", cells, 8)
    kinds = {2: PolarSymGrid, 3: SphericalSymGrid}
    dimension = _checks.choice(where, "dimension", dimension, tuple(kinds))
    if stretch_length is None:
        return kinds[dimension](radius, cells), None
    stretch = SinhStretch(_checks.positive(where, "stretch_length", stretch_length))
    return kinds[dimension](float(stretch.to_grid(radius)), cells), stretch
