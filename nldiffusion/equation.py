"""The nonlinear diffusion equation (paper Eq. 4.9) as a py-pde PDE class."""

import math

import numba
import numpy as np
from pde import PDEBase, ScalarField
from scipy import sparse

from superstat import _checks
from superstat._checks import InputError, InputTypeError

from .grids import Geometry, SinhStretch, geometry_of
from .trackers import UnstableRunError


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
        where = "NonlinearDiffusionPDE"
        nu = _checks.in_range(where, "nu", nu, 0.0, math.inf, note="forward diffusion")
        diffusivity = _checks.positive(where, "diffusivity", diffusivity)
        if stretch is not None and not isinstance(stretch, SinhStretch):
            raise InputTypeError(
                f"{where}: stretch must be a SinhStretch or None, got {type(stretch).__name__}"
            )
        self.nu = nu
        self.diffusivity = diffusivity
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

    def solve(
        self,
        state: ScalarField,
        t_range,
        dt: float | None = None,
        tracker="auto",
        *,
        solver="banded-lsoda",
        **kwargs,
    ) -> ScalarField:
        """py-pde's solve, plus two banded implicit solvers through py-pde's ``scipy`` solver.

        ``"banded-lsoda"`` (the default): scipy's LSODA told the Jacobian is tridiagonal
        (``lband = uband = 1``); ``"banded-bdf"``: scipy's BDF with the tridiagonal
        ``jac_sparsity``. Both get ``rtol`` (default 1e-8) and ``atol``.
        The default ``atol`` is 1e-12 times the initial maximum of p for nu >= 1 and, for
        fast diffusion (nu < 1), per cell: 1e-10 times the initial density there. A single
        absolute tolerance would let the solver ignore the far tails (densities of 1e-40 at
        x ~ 1e12), which carry much of <x^2>; per-cell tolerances at a porous-medium front,
        where cells go from 0 to positive, collapse the step size instead. A state that is
        zero everywhere (nothing to diffuse) stays zero, the exact solution.

        Fixed-step explicit solvers (``"euler"``, ``"explicit"``, ``"runge-kutta"``,
        ``"adams-bashforth"``, without ``adaptive=True``) are refused with ``ValueError``
        when ``dt`` exceeds their stability limit for the initial state (see
        :meth:`explicit_step_limit`), and a run that still goes unstable is stopped with
        :class:`~nldiffusion.UnstableRunError` naming dt. Other solvers take py-pde's
        arguments unchanged.
        """
        where = "NonlinearDiffusionPDE.solve"
        if not isinstance(state, ScalarField):
            raise InputTypeError(
                f"{where}: state must be a py-pde ScalarField, got {type(state).__name__}"
            )
        data = np.asarray(state.data)
        if data.dtype.kind != "f" or not np.all(np.isfinite(data)):
            raise InputError(
                f"{where}: state must hold finite real densities (float, no NaN or inf)"
            )
        peak = float(np.max(np.abs(data)))
        if np.any(data < -1e-6 * peak):
            raise InputError(
                f"{where}: state must be a density >= 0, got min {float(data.min()):.3g}"
            )
        self.geometry(state.grid)  # validates the grid
        t_start, t_end = _time_range(where, t_range)
        if dt is not None:
            dt = _checks.positive(where, "dt", dt)
        if not isinstance(solver, str):
            raise InputTypeError(
                f"{where}: solver must be a solver name (str), got {type(solver).__name__}"
            )
        scheme = kwargs.get("scheme", "euler") if solver == "explicit" else solver
        step_factor = _EXPLICIT_STABILITY.get(scheme)
        fixed_step = step_factor is not None and not kwargs.get("adaptive", False)
        if fixed_step:
            step = 1e-3 if dt is None else dt  # py-pde's default step for fixed-step solvers
            limit = self.explicit_step_limit(state) * step_factor
            if step > limit:
                raise InputError(
                    f"{where}: dt = {step:g} is beyond the stability limit {limit:.3g} of the "
                    f"explicit {solver!r} solver for this state and grid (the diffusivity "
                    f"nu p^(nu - 1) D over the cell size squared): take dt <= {limit:.3g}, "
                    "adaptive=True, or the default implicit solver"
                )
        if solver in ("banded-lsoda", "banded-bdf"):
            if solver == "banded-lsoda":
                kwargs.update(method="LSODA", lband=1, uband=1)
            else:
                kwargs.update(method="BDF", jac_sparsity=self.jacobian_sparsity(state))
            solver = "scipy"
            kwargs.setdefault("rtol", 1e-8)
            if "atol" not in kwargs and peak == 0:
                # nothing to diffuse: scipy needs a positive tolerance; p = 0 is exact
                kwargs["atol"] = np.finfo(float).tiny
            elif "atol" not in kwargs:
                # below 1e-100 of the peak a cell cannot matter, even weighted by x^2 ~ 1e60
                per_cell = 1e-10 * np.maximum(np.abs(data).ravel(), 1e-100 * peak)
                kwargs["atol"] = per_cell if self.nu < 1 else 1e-12 * peak
        if solver == "scipy" and dt is None and 1e-8 < 16 * np.finfo(float).eps * abs(t_end):
            # py-pde fires trackers within an absolute 1e-8 of their times unless dt is
            # given: beyond t ~ 1e7 that is below float resolution and it calls scipy with an
            # empty interval (AttributeError). dt sets the tolerance; for scipy it is only the
            # first step of each interval, which the adaptive integrator corrects.
            dt = 16 * np.finfo(float).eps * abs(t_end)
        try:
            final = super().solve(state, (t_start, t_end), dt, tracker, solver=solver, **kwargs)
        except UnstableRunError as error:
            if fixed_step:
                raise type(error)(
                    f"{error} (explicit {solver!r} solver at fixed dt = {step:g}: the step "
                    "may be beyond stability; take a smaller dt or the default solver)"
                ) from error
            raise
        if fixed_step and not np.all(np.isfinite(final.data)):
            raise UnstableRunError(
                f"the explicit {solver!r} solver at fixed dt = {step:g} went unstable "
                "(non-finite densities): take a smaller dt or the default implicit solver"
            )
        return final

    def explicit_step_limit(self, state: ScalarField) -> float:
        """2 / |lambda|_max of the right-hand side linearised about ``state`` (Euler's limit).

        |lambda|_max is bounded by Gershgorin's discs of the tridiagonal Jacobian
        ``G (u'_{i-1}, -2 u'_i, u'_{i+1}) / V_i`` with ``u' = nu p^(nu - 1)`` (0 in empty
        cells) and G the face conductances; for the heat equation this is the familiar
        ``dt <= h^2 / (2 D)``.
        """
        conductance, inverse_volume = self._coefficients(state.grid)
        density = np.maximum(np.asarray(state.data, dtype=float), 0.0)
        with np.errstate(divide="ignore"):
            slope = np.where(density > 0, self.nu * density ** (self.nu - 1.0), 0.0)
        if self.nu == 1.0:
            slope = np.ones_like(density)
        left = np.concatenate([[0.0], conductance * (slope[:-1] + slope[1:])])
        right = np.concatenate([conductance * (slope[:-1] + slope[1:]), [0.0]])
        largest = float(np.max((left + right) * inverse_volume))
        return math.inf if largest == 0 else 2.0 / largest


# Length of each fixed-step explicit scheme's stability interval on the negative real axis,
# in units of Euler's (2 / |lambda|): classical RK4 2.785, two-step Adams-Bashforth 1.
_EXPLICIT_STABILITY = {
    "euler": 1.0,
    "explicit_mpi": 1.0,
    "runge-kutta": 2.785 / 2.0,
    "rk": 2.785 / 2.0,
    "adams-bashforth": 0.5,
}


def _time_range(where: str, t_range) -> tuple[float, float]:
    """(t_start, t_end) from a number (t_end, start 0) or a pair, validated."""
    if isinstance(t_range, tuple | list) and len(t_range) == 2:
        t_start = _checks.finite(where, "t_range[0]", t_range[0])
        t_end = _checks.finite(where, "t_range[1]", t_range[1])
    elif isinstance(t_range, tuple | list):
        raise InputError(
            f"{where}: t_range must be t_end or a pair (t_start, t_end), got {t_range!r}"
        )
    else:
        t_start, t_end = 0.0, _checks.finite(where, "t_range", t_range)
    if not t_end > t_start:
        raise InputError(f"{where}: t_range must have t_end > t_start, got ({t_start}, {t_end})")
    return t_start, t_end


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
