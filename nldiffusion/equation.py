"""The nonlinear diffusion equation (paper Eq. 4.9) as a py-pde PDE class."""

import math

import numba
import numpy as np
from pde import PDEBase, ScalarField
from scipy import sparse

from .grids import Geometry, SinhStretch, geometry_of


class NonlinearDiffusionPDE(PDEBase):
    r"""Nonlinear diffusion of a density p (Eq. 4.9 of the paper).

    .. math::
        \partial_t p = D \nabla^2 \left(p^\nu\right)

    ``nu > 1`` is the porous-medium equation (compact support, moving fronts), ``nu = 1``
    ordinary diffusion, ``0 < nu < 1`` fast diffusion (fat tails; the effective diffusivity
    ``nu p^(nu - 1)`` grows without bound where p is small, which makes it stiff).

    Discretisation: conservative finite volumes in physical space on a 1D CartesianGrid,
    PolarSymGrid or SphericalSymGrid (optionally sinh-stretched, see
    :mod:`nldiffusion.grids`). The state holds cell averages of p; the flux through an
    interior face is ``-D A (u_right - u_left)/h`` with ``u = max(p, 0)^nu`` (so a slightly
    negative value never becomes NaN) and ``h`` the distance between the cell centres.

    Boundary condition: **zero flux** through both outer faces (and, for radial grids, the
    axis r = 0 has zero area). The boundary is on the flux, not on p; py-pde's ``bc``
    machinery is not used. Total mass ``sum(p V)`` is conserved to rounding.

    The right-hand side is compiled once per grid by numba (``make_evolution_rate``) and works
    with every py-pde solver, tracker and storage. :meth:`solve` also accepts
    ``solver="banded-lsoda"`` (its default) and ``"banded-bdf"``: scipy's LSODA or BDF through
    py-pde's ``scipy`` solver, told that the Jacobian is tridiagonal; the default was chosen
    from the work-precision measurements in ``docs/nldiffusion.md``.
    """

    explicit_time_dependence = False
    check_implementation = False  # the flux form has no py-pde expression to compare with

    def __init__(self, nu: float, diffusivity: float = 1.0, *, stretch: SinhStretch | None = None):
        super().__init__()
        if not (math.isfinite(nu) and nu > 0):
            raise ValueError(
                f"NonlinearDiffusionPDE: nu must be finite and > 0 (forward diffusion), got {nu}"
            )
        if not (math.isfinite(diffusivity) and diffusivity > 0):
            raise ValueError(
                f"NonlinearDiffusionPDE: diffusivity must be finite and > 0, got {diffusivity}"
            )
        if stretch is not None and not isinstance(stretch, SinhStretch):
            raise TypeError("NonlinearDiffusionPDE: stretch must be a SinhStretch or None")
        self.nu = float(nu)
        self.diffusivity = float(diffusivity)
        self.stretch = stretch

    @property
    def expression(self) -> str:
        return f"{self.diffusivity:g} * laplace(p**{self.nu:g})"

    def geometry(self, grid) -> Geometry:
        return geometry_of(grid, self.stretch)

    def _coefficients(self, grid):
        geometry = self.geometry(grid)
        # D A / h at interior faces; the two outer faces carry no flux.
        conductance = self.diffusivity * geometry.face_areas[1:-1] / geometry.centre_spacing
        return conductance, 1.0 / geometry.volumes

    def evolution_rate(self, state: ScalarField, t: float = 0) -> ScalarField:
        conductance, inverse_volume = self._coefficients(state.grid)
        rate = np.empty_like(state.data)
        _flux_divergence(state.data, self.nu, conductance, inverse_volume, rate)
        return ScalarField(state.grid, rate, label="evolution rate")

    def make_evolution_rate(self, state: ScalarField, backend):
        conductance, inverse_volume = self._coefficients(state.grid)
        nu = self.nu

        def pde_rhs(state_data, t=0):
            rate = np.empty_like(state_data)
            _flux_divergence(state_data, nu, conductance, inverse_volume, rate)
            return rate

        return pde_rhs

    def jacobian_sparsity(self, state: ScalarField) -> sparse.csr_matrix:
        """The tridiagonal pattern of d(rate)/dp, for scipy's implicit solvers."""
        n = state.data.size
        return sparse.diags_array([1.0, 1.0, 1.0], offsets=[-1, 0, 1], shape=(n, n), format="csr")

    def solve(self, state, t_range, dt=None, tracker="auto", *, solver="banded-lsoda", **kwargs):
        """py-pde's solve, plus two banded implicit solvers through py-pde's ``scipy`` solver.

        ``"banded-lsoda"`` (the default): scipy's LSODA told the Jacobian is tridiagonal
        (``lband = uband = 1``); ``"banded-bdf"``: scipy's BDF with the tridiagonal
        ``jac_sparsity``. Both get ``rtol`` (default 1e-8) and ``atol``.
        The default ``atol`` is 1e-12 times the initial maximum of p for nu >= 1 and, for
        fast diffusion (nu < 1), per cell: 1e-10 times the initial density there. A single
        absolute tolerance would let the solver ignore the far tails (densities of 1e-40 at
        x ~ 1e12), which carry much of <x^2>; per-cell tolerances at a porous-medium front,
        where cells go from 0 to positive, collapse the step size instead.
        Other solvers take py-pde's arguments unchanged.
        """
        if solver in ("banded-lsoda", "banded-bdf"):
            if solver == "banded-lsoda":
                kwargs.update(method="LSODA", lband=1, uband=1)
            else:
                kwargs.update(method="BDF", jac_sparsity=self.jacobian_sparsity(state))
            solver = "scipy"
            kwargs.setdefault("rtol", 1e-8)
            if "atol" not in kwargs:
                scale = np.abs(np.asarray(state.data, dtype=float)).ravel()
                floor = 1e-12 * float(scale.max())
                # below 1e-100 of the peak a cell cannot matter, even weighted by x^2 ~ 1e60
                tail_floor = 1e-100 * float(scale.max())
                kwargs["atol"] = 1e-10 * np.maximum(scale, tail_floor) if self.nu < 1 else floor
        return super().solve(state, t_range, dt, tracker, solver=solver, **kwargs)


@numba.njit(cache=True)
def _flux_divergence(density, nu, conductance, inverse_volume, rate):
    """rate_i = -(F_{i+1/2} - F_{i-1/2}) / V_i with F = -D A (u_{i+1} - u_i)/h, u = p_+^nu."""
    n = density.size
    u_left = max(density[0], 0.0) ** nu
    flux_left = 0.0
    for i in range(n - 1):
        u_right = max(density[i + 1], 0.0) ** nu
        flux_right = -conductance[i] * (u_right - u_left)
        rate[i] = (flux_left - flux_right) * inverse_volume[i]
        flux_left = flux_right
        u_left = u_right
    rate[n - 1] = flux_left * inverse_volume[n - 1]
