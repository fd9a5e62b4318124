"""The nonlinear diffusion equation (paper Eq. 4.9) as a py-pde PDE class."""

import math
from contextlib import nullcontext

import numba
import numpy as np
from pde import PDEBase, ScalarField
from pde.solvers.scipy import ScipySolverError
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
    ``solver="banded-bdf"`` (its default) and ``"banded-lsoda"``: scipy's BDF or LSODA through
    py-pde's ``scipy`` solver, given the exact tridiagonal Jacobian; the default was chosen
    from the measurements in ``docs/nldiffusion.md``.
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
        # D A / h at interior faces; the two outer faces carry no flux. A/h first: D A alone
        # overflowed where D A/h did not (D = 1e200 on a disk 4e147 wide)
        with np.errstate(over="ignore"):  # refused below
            conductance = self.diffusivity * (geometry.face_areas[1:-1] / geometry.centre_spacing)
        if not np.all(np.isfinite(conductance)):
            raise InputError(
                f"NonlinearDiffusionPDE: the faces' conductance D A/h must be finite in "
                f"float64, got inf with D = {self.diffusivity:g} on a grid of extent "
                f"{float(np.max(np.abs(geometry.faces))):g} in {geometry.dimension}D: rescale "
                "the coordinate (x -> x/L, D -> D/L^2) or time (t -> t/T, D -> D T)"
            )
        inverse_volume = 1.0 / geometry.volumes
        coupling = np.zeros(inverse_volume.size)  # (G_left + G_right)/V: D/h^2, a rate
        coupling[:-1] += conductance
        coupling[1:] += conductance
        with np.errstate(over="ignore"):
            coupling *= inverse_volume
        if not np.all(np.isfinite(coupling)):
            cell = int(np.flatnonzero(~np.isfinite(coupling))[0])
            raise InputError(
                f"NonlinearDiffusionPDE: the rate D A/(h V) of cell {cell} must be finite in "
                f"float64, got inf with D = {self.diffusivity:g} and cells "
                f"{geometry.volumes[cell]:.3g} wide: rescale the coordinate (x -> x/L, "
                "D -> D/L^2) or time (t -> t/T, D -> D T)"
            )
        return conductance, inverse_volume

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

    def jacobian_bands(self, state: ScalarField) -> np.ndarray:
        """d(rate)/dp in LAPACK's banded layout: row 0 the superdiagonal, 1 the diagonal, 2 the
        subdiagonal (``bands[1 + i - j, j] = d rate_i / d p_j``).

        Exact: ``G u'_j / V_i`` off the diagonal and ``-(G_left + G_right) u'_j / V_j`` on it,
        with ``u' = nu p^(nu - 1)`` where p > 0 and 0 where p < 0 (the flux uses
        max(p, 0)^nu); at p = 0 it is the slope for p -> 0+: 1 for nu = 1, 0 for nu > 1, and,
        for nu < 1, where it is infinite, 0 (the solvers' error control then takes the
        steps). Given to the banded solvers because their finite-difference
        Jacobian fails where fast-diffusion tails span hundreds of decades: on radial grids
        at nu = 0.37-0.41 in 3D, LSODA stopped with repeated convergence failures, and BDF
        took 2-3 s or more than 12 s instead of 1-2 s (docs/nldiffusion.md).
        """
        jacobian = self._jacobian_function(state, "banded-lsoda")
        return jacobian(0.0, np.ascontiguousarray(state.data, dtype=float).ravel())

    def _check_jacobian(self, where: str, state: ScalarField) -> None:
        """Refuse a start whose exact Jacobian overflows: nu p^(nu - 1) (G/V) at a density near
        float64's smallest for nu near 0 (5e-324 at nu < 0.047 with G/V ~ 1), which left the
        solvers to fail with scipy's own messages ("Factor is exactly singular", a NaN)."""
        if self.nu >= 1 or np.all(np.isfinite(self.jacobian_bands(state))):
            return
        data = np.asarray(state.data)
        smallest = float(np.min(data[data > 0]))
        conductance, inverse_volume = self._coefficients(state.grid)
        # in logs: the product of the largest G and 1/V may itself leave float64
        log_coefficient = (
            math.log(2.0) + math.log(np.max(conductance)) + math.log(np.max(inverse_volume))
        )
        # nu p^(nu - 1) times the largest G/V <= float64's largest needs p above this (the
        # Jacobian does not change under p = a p', D -> D a^(nu - 1): no rescaling helps)
        floor = math.exp((_LOG_LARGEST - math.log(self.nu) - log_coefficient) / (self.nu - 1.0))
        raise InputError(
            f"{where}: the Jacobian nu p^(nu - 1) D A/(h V) overflows at the smallest density "
            f"{smallest:.3g} (nu = {self.nu:g}): set densities below about {floor:.3g} to 0 "
            "(their slope at 0 is taken as 0)"
        )

    def _jacobian_function(self, state: ScalarField, solver: str):
        """jac(t, y) for scipy: packed bands for LSODA, a sparse matrix for BDF."""
        conductance, inverse_volume = self._coefficients(state.grid)
        nu, n = self.nu, state.data.size

        def bands(y):
            out = np.empty((3, n))
            _flux_jacobian_bands(y, nu, conductance, inverse_volume, out)
            return out

        if solver == "banded-lsoda":
            return lambda t, y: bands(y)

        def matrix(t, y):
            upper, diagonal, lower = bands(y)
            return sparse.diags_array(
                [lower[:-1], diagonal, upper[1:]], offsets=[-1, 0, 1], shape=(n, n), format="csc"
            )

        return matrix

    def solve(
        self,
        state: ScalarField,
        t_range,
        dt: float | None = None,
        tracker="auto",
        *,
        solver="banded-bdf",
        **kwargs,
    ) -> ScalarField:
        """py-pde's solve, plus two banded implicit solvers through py-pde's ``scipy`` solver.

        ``"banded-bdf"`` (the default): scipy's BDF with the exact tridiagonal Jacobian as a
        sparse matrix;
        ``"banded-lsoda"``: scipy's LSODA told the Jacobian is tridiagonal (``lband = uband
        = 1``), often faster, but it restarts in its non-stiff mode at every tracker
        interrupt and can crawl there (measured: 3D fast diffusion at nu = 0.4 stalled for
        minutes; BDF took 1 s). Both get ``rtol`` (default 1e-8), ``atol`` and the exact
        Jacobian (:meth:`jacobian_bands`) unless ``jac`` is given.
        The default ``atol`` is 1e-12 times the initial maximum of p for nu >= 1 and, for
        fast diffusion (nu < 1), per cell: 1e-10 times the initial density there. A single
        absolute tolerance would let the solver ignore the far tails (densities of 1e-40 at
        x ~ 1e12), which carry much of <x^2>; per-cell tolerances at a porous-medium front,
        where cells go from 0 to positive, collapse the step size instead. A state that is
        zero everywhere (nothing to diffuse) stays zero, the exact solution.

        Explicit solvers at a fixed step (``"euler"``, ``"explicit"``, ``"runge-kutta"`` with
        a ``dt``, which py-pde otherwise steps adaptively; ``"adams-bashforth"`` always) are
        refused with ``ValueError`` when ``dt`` exceeds their stability limit for the initial
        state (see :meth:`explicit_step_limit`; for nu < 1 a state with empty cells has none).
        Other solvers take py-pde's arguments unchanged. Whatever the solver, a result
        holding non-finite densities or densities below -1e-6 of its largest one raises
        :class:`~nldiffusion.UnstableRunError` (naming dt for a fixed step); a fixed ``dt``
        longer than the span, and a run that ends farther than half the span from ``t_end``
        (py-pde's default step over a shorter span), raise ``ValueError``;
        trackers keep what they recorded. A span below 1e-4 gets ``dt`` = 1e-6 of it for
        py-pde's ``scipy`` solvers: py-pde's absolute time tolerances (1e-12 to end a run,
        1e-8 for trackers) are otherwise not small against it; beyond t ~ 300 they are below
        float resolution, and ``dt`` is 1e6 resolutions (at most half the span), so that a
        tracker's sample at ``t_end`` is kept. A state whose p^nu leaves float64 is refused.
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
        # the peak never grows (a maximum principle), so p^nu stays finite if it starts so
        if peak > 0 and not _LOG_SMALLEST <= self.nu * math.log(peak) <= _LOG_LARGEST:
            # below the smallest normal float even at the peak, p^nu keeps no digits of the
            # flux (a box of 1e-110 at nu = 3 stood still, where its rescaled twin moved)
            raise InputError(
                f"{where}: p^nu leaves float64's normal range: the largest density "
                f"{peak:.3g} to the power nu = {self.nu:g} is e^{self.nu * math.log(peak):.4g}; "
                "rescale the density (p = a p' turns D into D a^(nu - 1))"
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
        adaptive = kwargs.get("adaptive", dt is None and solver in _ADAPTIVE_WITHOUT_DT)
        fixed_step = step_factor is not None and not adaptive
        if fixed_step:
            step = 1e-3 if dt is None else dt  # py-pde's default step for fixed-step solvers
            limit = self.explicit_step_limit(state) * step_factor
            if limit == 0:
                raise InputError(
                    f"{where}: no step of the explicit {solver!r} solver is stable for fast "
                    f"diffusion (nu = {self.nu:g} < 1) into empty cells (the diffusivity "
                    "nu p^(nu - 1) D is unbounded as p -> 0): take the default implicit "
                    "solver, or adaptive=True"
                )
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
                kwargs.update(method="BDF")
            if "jac" not in kwargs:  # the exact Jacobian: it must be finite at the start
                self._check_jacobian(where, state)
                kwargs["jac"] = self._jacobian_function(state, solver)
            if kwargs["jac"] is None and kwargs["method"] == "BDF":
                # scipy's finite differences, told the band (it ignores it beside a jac)
                kwargs["jac_sparsity"] = self.jacobian_sparsity(state)
            solver = "scipy"
            kwargs.setdefault("rtol", 1e-8)
            if "atol" not in kwargs and peak == 0:
                # nothing to diffuse: scipy needs a positive tolerance; p = 0 is exact
                kwargs["atol"] = np.finfo(float).tiny
            elif "atol" not in kwargs:
                # below 1e-100 of the peak a cell cannot matter, even weighted by x^2 ~ 1e60
                per_cell = 1e-10 * np.maximum(np.abs(data).ravel(), 1e-100 * peak)
                kwargs["atol"] = per_cell if self.nu < 1 else 1e-12 * peak
        span = t_end - t_start
        if dt is not None and dt > span and solver != "scipy" and not adaptive:
            # py-pde takes max(1, round(span/dt)) fixed steps: one step of dt, past t_end
            raise InputError(
                f"{where}: dt = {dt:g} is longer than the span {span:g} of t_range for the "
                f"fixed-step {solver!r} solver: take dt <= {span:g}"
            )
        if fixed_step and span / step > 1e9:
            raise InputError(
                f"{where}: the explicit {solver!r} solver would need "
                f"{span / step:.3g} steps of dt = {step:g} (at most 1e9): take "
                "the default implicit solver"
            )
        if solver == "scipy" and dt is None:
            # Unless dt is given, py-pde ends a run within an absolute 1e-12 of t_end, fires
            # trackers when t > t_next - 1e-8 (strictly) and, at t_end, when t > t_next -
            # 1e-12. Beyond t ~ 300 the last is below float resolution: t_end - 1e-12 rounds
            # to t_end, and a tracker's sample at t_end was lost (from t_end ~ 1.6e4); beyond
            # t ~ 1e7 the second is too (scipy is then called on an empty interval:
            # AttributeError); over a span below 1e-12 the run ends before its first step.
            # dt sets the three tolerances (1e-6 dt, dt/2, 1e-6 dt); for scipy it is only
            # the first step of each interval, which the adaptive integrator corrects.
            resolution = 16 * np.finfo(float).eps * max(abs(t_start), abs(t_end))
            if resolution > 1e-12:
                dt = min(1e6 * resolution, 0.5 * span)
            elif span < 1e-4:
                dt = max(1e-6 * span, resolution)
        try:
            # scipy's BDF keeps its differences in np.empty rows and, at its first step,
            # subtracts a row not yet written ("D[order + 2] = d - D[order + 1]"): garbage
            # that is sometimes a signalling NaN made numpy warn "invalid value encountered
            # in subtract" on the user's screen (dem reproduce), though the row is
            # overwritten before use and the result is the same to the last bit; the
            # result is checked below
            with np.errstate(invalid="ignore") if solver == "scipy" else nullcontext():
                result = super().solve(state, (t_start, t_end), dt, tracker, solver=solver,
                                       **kwargs)  # fmt: skip
        except ScipySolverError as error:
            if kwargs.get("method") != "BDF":
                raise
            thin = self.nu < 1 and bool(np.any(data < 1e-20 * peak))
            raise UnstableRunError(
                f"{where}: scipy's BDF stopped: {error}"
                + (
                    " (fast diffusion, nu < 1, into cells below 1e-20 of the peak, where the "
                    "slope nu p^(nu - 1) is unbounded as p -> 0); solver='banded-lsoda' "
                    "(scipy's LSODA, which starts non-stiff) solves such starts"
                    if thin
                    else "; solver='banded-lsoda' may get through"
                )
            ) from error
        except UnstableRunError as error:
            if fixed_step:
                raise type(error)(
                    f"{error} (explicit {solver!r} solver at fixed dt = {step:g}: the step "
                    "may be beyond stability; take a smaller dt or the default solver)"
                ) from error
            raise
        # py-pde returns (state, info) with ret_info=True, and None on MPI worker nodes
        final = result[0] if isinstance(result, tuple) else result
        if final is not None:
            self._check_result(where, final, solver, step if fixed_step else None, t_end, span)
        return result

    def _check_result(self, where, final, solver, step, t_end, span) -> None:
        """Refuse what no solver may return silently: NaN, negative densities, a p^nu below
        float64's normal range, a short run."""
        data = final.data
        how = f"the {solver!r} solver" + ("" if step is None else f" at fixed dt = {step:g}")
        remedy = "take a smaller dt or the default implicit solver"
        if not np.all(np.isfinite(data)):
            raise UnstableRunError(f"{how} went unstable (non-finite densities): {remedy}")
        lowest, peak = float(data.min()), float(data.max())
        if lowest < -1e-6 * peak:
            raise UnstableRunError(
                f"{how} went unstable: a density of {lowest:.3g} against a largest one of "
                f"{peak:.3g} (below -1e-6 of it): {remedy}"
            )
        # the peak falls as the solution spreads: a start whose p^nu was just normal can end
        # where the flux keeps no digits, which no solver notices
        if peak > 0 and self.nu * math.log(peak) < _LOG_SMALLEST:
            raise UnstableRunError(
                f"{where}: p^nu left float64's normal range during the run: the largest "
                f"density fell to {peak:.3g}, p^nu = e^{self.nu * math.log(peak):.4g}; rescale "
                "the density (p = a p' turns D into D a^(nu - 1))"
            )
        controller = self.diagnostics.get("controller", {})
        reached = controller.get("t_final", t_end)
        # py-pde ends a run once t is within 1e-6 dt of t_end (with its default dt, 1e-12),
        # so a step longer than the span ends it before it starts, or far beyond t_end
        if controller.get("stop_reason") == "Reached final time" and not (
            abs(reached - t_end) <= 0.5 * span
        ):
            raise InputError(
                f"{where}: {how} ended at t = {reached:g}, not at t_end = {t_end:g} (a "
                f"span of {span:g}): give a dt well below the span"
            )

    def explicit_step_limit(self, state: ScalarField) -> float:
        """2 / |lambda|_max of the right-hand side linearised about ``state`` (Euler's limit).

        |lambda|_max is bounded by Gershgorin's discs of the tridiagonal Jacobian
        ``G (u'_{i-1}, -2 u'_i, u'_{i+1}) / V_i`` with ``u' = nu p^(nu - 1)`` (0 in empty
        cells for nu > 1; for nu < 1 an empty cell makes the limit 0) and G the face
        conductances; for the heat equation this is the familiar ``dt <= h^2 / (2 D)``.
        """
        conductance, inverse_volume = self._coefficients(state.grid)
        density = np.maximum(np.asarray(state.data, dtype=float), 0.0)
        if not np.any(density > 0):
            return math.inf  # nothing to diffuse: every step keeps p = 0
        # u'(0) is 0 for nu > 1 but unbounded for nu < 1: then no step is stable (returns 0)
        empty = 0.0 if self.nu > 1 else math.inf
        with np.errstate(divide="ignore"):
            slope = np.where(density > 0, self.nu * density ** (self.nu - 1.0), empty)
        if self.nu == 1.0:
            slope = np.ones_like(density)
        left = np.concatenate([[0.0], conductance * (slope[:-1] + slope[1:])])
        right = np.concatenate([conductance * (slope[:-1] + slope[1:]), [0.0]])
        largest = float(np.max((left + right) * inverse_volume))
        return math.inf if largest == 0 else 2.0 / largest  # 2 / inf = 0


# Length of each fixed-step explicit scheme's stability interval on the negative real axis,
# in units of Euler's (2 / |lambda|): classical RK4 2.785, two-step Adams-Bashforth 1.
_LOG_LARGEST = math.log(np.finfo(float).max)
_LOG_SMALLEST = math.log(np.finfo(float).tiny)  # the smallest normal float64
_EXPLICIT_STABILITY = {
    "euler": 1.0,
    "explicit_mpi": 1.0,
    "runge-kutta": 2.785 / 2.0,
    "rk": 2.785 / 2.0,
    "rk45": 2.785 / 2.0,  # the explicit solver's scheme name for the same fixed-step RK4
    "adams-bashforth": 0.5,
}
# py-pde (0.59, PDEBase.solve) steps these adaptively when no dt is given (an older py-pde
# that fixed their step would skip the stability check; the result check still holds)
_ADAPTIVE_WITHOUT_DT = {"euler", "explicit", "explicit_mpi", "runge-kutta"}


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
    latest = max(abs(t_start), abs(t_end))
    if t_end - t_start < 1e-9 * latest:
        # the solvers' times step in units of eps |t|: measured, a span of 1e-10 |t| put
        # 1e-6 of the peak into the result, 1e-8 |t| 1e-8
        raise InputError(
            f"{where}: t_range spans {t_end - t_start:.3g}, below 1e-9 of |t| = {latest:.3g}: "
            "float64 times cannot resolve it (the equation does not depend on t itself: "
            "start at t = 0)"
        )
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


@numba.njit(cache=True)
def _flux_jacobian_bands(density, nu, conductance, inverse_volume, bands):
    """The exact tridiagonal d rate_i / d p_j of ``_flux_divergence``, column by column."""
    n = density.size
    for j in range(n):
        p = density[j]
        if nu == 1.0:
            slope = 1.0 if p >= 0.0 else 0.0  # max(p, 0): diffusion into an empty cell
        elif p <= 0.0:
            slope = 0.0  # exact for nu > 1; for nu < 1 the slope at 0 is infinite
        else:
            slope = nu * p ** (nu - 1.0)
        left = conductance[j - 1] if j > 0 else 0.0
        right = conductance[j] if j < n - 1 else 0.0
        # (G / V) before the slope: for nu near 0 the slope alone reaches ~1e300
        bands[1, j] = -((left + right) * inverse_volume[j]) * slope
        bands[0, j] = (conductance[j - 1] * inverse_volume[j - 1]) * slope if j > 0 else 0.0
        bands[2, j] = (conductance[j] * inverse_volume[j + 1]) * slope if j < n - 1 else 0.0
