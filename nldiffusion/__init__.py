"""Nonlinear diffusion dp/dt = D lap(p^nu) (paper Eq. 4.9) on py-pde, its exact
Barenblatt/Tsallis solution and the check <x^2> ~ t^(2/(3 - q)), q = 2 - nu (the paper's
Section 4; docs/model.md).

(It is not called ``pde``: that is py-pde's own import name.)
"""

from superstat._checks import InputError

from .equation import NonlinearDiffusionPDE
from .exact import barenblatt, barenblatt_scale, front_position, msd_exponent, second_moment
from .grids import SinhStretch, geometry_of, line_grid, radial_grid
from .scaling import (
    design_grid,
    interpret_msd_exponent,
    relaxation_check,
    scaling_check,
)
from .trackers import MomentTracker, UnstableRunError, WallReachedError

__all__ = [
    "InputError",
    "MomentTracker",
    "NonlinearDiffusionPDE",
    "SinhStretch",
    "UnstableRunError",
    "WallReachedError",
    "barenblatt",
    "barenblatt_scale",
    "design_grid",
    "front_position",
    "geometry_of",
    "interpret_msd_exponent",
    "line_grid",
    "msd_exponent",
    "radial_grid",
    "relaxation_check",
    "scaling_check",
    "second_moment",
]
