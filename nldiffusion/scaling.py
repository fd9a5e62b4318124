"""The scaling check ``<x^2> ~ t^(2/(3 - q))`` and its inverse use on measured exponents."""

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pde import FixedInterrupts, ScalarField
from pde.solvers.scipy import ScipySolverError
from scipy import optimize

from superstat import _checks
from superstat._checks import InputError
from superstat.maps import FINITE_VARIANCE_LIMIT

from . import exact
from .equation import NonlinearDiffusionPDE
from .grids import SinhStretch, line_grid, radial_grid
from .trackers import MomentTracker, UnstableRunError

# Grid-design targets: exact share of <x^2> (or of the mass, if <x^2> is infinite) beyond the
# domain at t1, and the cell width in the stretched coordinate.
_TRUNCATION_TARGET = 1e-7
_MASS_TRUNCATION_TARGET = 1e-8
_CELL_WIDTH_S = 0.03
_MAX_DOMAIN = 1e30  # in widths sigma(t1); beyond, tails fall below 1e-100 anyway
# Shortest ln(t1/t0) of an exponent fit: the recorded <x^2> carries ~1e-6 relative error,
# which over this span is ~1e-4 on the fitted exponent.
_SHORTEST_LOG_SPAN = 0.01
# Largest share of a relaxation start's mass that may lie beyond the domain designed for t1.
_START_OUTSIDE = 1e-8


def _time_span(where: str, t0, t1) -> tuple[float, float]:
    t0 = _checks.positive(where, "t0", t0)
    t1 = _checks.positive(where, "t1", t1)
    if not t0 < t1:
        raise InputError(f"{where}: need 0 < t0 < t1, got t0={t0}, t1={t1}")
    return t0, t1


@dataclass(frozen=True)
class Domain:
    """A grid designed for one nu and time span (see :func:`design_grid`)."""

    grid: object
    stretch: SinhStretch
    half_width: float  # half-width of the line, or radius of the disk / ball
    capped: bool = False  # stopped at 1e30 sigma(t1) short of its tail-share target


def design_grid(
    nu: float, t0: float, t1: float, D: float = 1.0, mass: float = 1.0, dimension: int = 1
) -> Domain:
    """A sinh-stretched grid (line, disk or ball) that resolves sigma(t0) and holds the
    solution until t1.

    * core scale ``length = sigma(t0)``;
    * half-width: 1.1 front(t1) where the porous-medium front lies within 12 sigma(t1);
      otherwise the distance beyond which the exact solution at t1 holds less than 1e-7 of
      <x^2> (1e-8 of the mass where <x^2> is infinite), found from the closed-form tail
      shares, at least 12 sigma(t1), at most 1e30 sigma(t1) and the front;
    * cells: ``ds = 0.03`` in the stretched coordinate, 400 to 6000 (600 on a front).

    ``capped`` says that the half-width stopped at 1e30 sigma(t1) short of its target (near
    nu = (d - 2)/d, where the tails hold mass beyond any float64 grid).
    """
    where = "design_grid"
    nu, D, mass, dimension = exact._check(where, nu, D, mass, dimension)
    t0, t1 = _time_span(where, t0, t1)
    sigma0 = float(exact.barenblatt_scale(t0, nu, D, mass, dimension))
    sigma1 = float(exact.barenblatt_scale(t1, nu, D, mass, dimension))
    front = 1.1 * float(exact.front_position(t1, nu, D, mass, dimension))  # inf for nu <= 1
    capped = False
    if front < 12.0 * sigma1:
        half_width, cells = front, 600  # porous medium: the support, on a fixed grid
    else:
        finite = np.isfinite(float(exact.second_moment(t1, nu, D, mass, dimension)))
        order, target = (2, _TRUNCATION_TARGET) if finite else (0, _MASS_TRUNCATION_TARGET)

        def excess(log_width):
            width = sigma1 * math.exp(log_width)
            share = exact.share_beyond(width, t1, nu, D, mass, dimension, order=order)
            return math.log(max(share, 1e-300)) - math.log(target)

        low, high = math.log(12.0), math.log(_MAX_DOMAIN)
        if excess(low) <= 0:
            log_width = low
        elif excess(high) >= 0:
            log_width, capped = high, sigma1 * _MAX_DOMAIN < front
        else:
            log_width = optimize.brentq(excess, low, high, xtol=1e-3)
        half_width = min(sigma1 * math.exp(log_width), front)
        edge = math.asinh(half_width / sigma0)
        span = 2 * edge if dimension == 1 else edge
        cells = int(min(max(span / _CELL_WIDTH_S, 400), 6000))
    if dimension == 1:
        grid, stretch = line_grid(half_width, cells, stretch_length=sigma0)
    else:
        grid, stretch = radial_grid(half_width, cells, dimension, stretch_length=sigma0)
    return Domain(grid, stretch, half_width, capped)


@dataclass(frozen=True)
class ScalingCheck:
    """Outcome of :func:`scaling_check`; ``alpha`` is nan where <x^2> is infinite."""

    nu: float
    q: float
    alpha: float
    alpha_exact: float
    q_from_alpha: float
    l1_error: float
    mass_error: float
    wall_time: float
    truncation: float
    cells: int
    half_width: float
    second_moment_finite: bool
    note: str
    times: np.ndarray = field(repr=False)
    second_moments: np.ndarray = field(repr=False)
    centres: np.ndarray = field(repr=False)  # cell centres (x, or r) of the final state
    density: np.ndarray = field(repr=False)  # the numerical cell averages at t1

    @property
    def alpha_relative_error(self) -> float:
        return (self.alpha - self.alpha_exact) / self.alpha_exact


def scaling_check(
    nu: float,
    D: float = 1.0,
    t0: float = 1.0,
    t1: float = 10.0,
    *,
    mass: float = 1.0,
    dimension: int = 1,
    samples: int = 40,
    rtol: float = 1e-8,
    progress: bool = False,
) -> ScalingCheck:
    """Solve from the exact profile at t0 to t1 and check <x^2> ~ t^(2/(3 - q)), q = 2 - nu.

    In ``dimension`` 2 or 3 the radial problem checks ``<r^2> ~ t^(2/(d (nu - 1) + 2))``.
    The default method (scipy BDF with the exact tridiagonal Jacobian, on a sinh-stretched grid
    from :func:`design_grid`) tracks <x^2> at ``samples`` log-spaced times with a py-pde
    tracker and fits the exponent against absolute time (the source acts at t = 0). The L1
    error is against the exact cell averages at t1, relative to the mass. For nu <= 1/3
    (q >= 5/3), in d dimensions for nu <= d/(d + 2), the second moment is infinite
    (log-divergent at the edge): no exponent is fitted, ``alpha`` is nan and ``note`` says
    why; ``truncation`` is then the exact share of the mass beyond the domain; the L1 and
    mass checks still run. The recorded <x^2> is integrated to second order (see
    :meth:`~nldiffusion.grids.Geometry.second_moment`): its own error is ~1e-6 relative.
    ``InputError`` where even the widest domain leaves more than 1e-8 of the mass outside
    (radially, near nu = (d - 2)/d).
    """
    where = "scaling_check"
    nu, D, mass, dimension = exact._check(where, nu, D, mass, dimension)
    t0, t1 = _time_span(where, t0, t1)
    if not math.log(t1 / t0) >= _SHORTEST_LOG_SPAN:
        raise InputError(
            f"{where}: t1/t0 must be >= exp({_SHORTEST_LOG_SPAN:g}) = "
            f"{math.exp(_SHORTEST_LOG_SPAN):.4g} to fit the exponent of <x^2> ~ t^alpha "
            f"(over a shorter span the ~1e-6 error of <x^2> swamps it), got t0={t0!r}, t1={t1!r}"
        )
    samples = _checks.integer(where, "samples", samples, 3)
    rtol = _checks.positive(where, "rtol", rtol)
    progress = _checks.flag(where, "progress", progress)
    q = 2.0 - nu
    domain = design_grid(nu, t0, t1, D, mass, dimension)
    mass_outside = exact.share_beyond(domain.half_width, t1, nu, D, mass, dimension, order=0)
    if domain.capped and mass_outside > _MASS_TRUNCATION_TARGET:
        # elsewhere design_grid meets its target (by brentq, to rounding): near
        # nu = (d - 2)/d the tails carry mass beyond any float64 grid, and the walls would
        # reflect it
        raise InputError(
            f"{where}: at nu = {nu} in d = {dimension}, {mass_outside:.2g} of the mass lies "
            f"beyond the widest domain ({_MAX_DOMAIN:.0e} sigma(t1)) at t1 (at most "
            f"{_MASS_TRUNCATION_TARGET:g}): no grid holds this solution; take nu farther "
            f"from (d - 2)/d = {(dimension - 2) / dimension:.4g}"
        )
    equation = NonlinearDiffusionPDE(nu, D, stretch=domain.stretch)
    geometry = equation.geometry(domain.grid)
    initial_masses = exact.cell_masses(geometry.faces, t0, nu, D, mass, dimension)
    state = ScalarField(domain.grid, initial_masses / geometry.volumes)
    held = geometry.mass(state.data)
    if not abs(held - mass) <= (1e-6 + mass_outside) * mass:
        # densities below float64's range: a start of mass 1e-250 at nu = 0.5 was all 0
        raise InputError(
            f"{where}: the start leaves float64 at mass = {mass:g}, D = {D:g} (nu = {nu}, "
            f"d = {dimension}): the grid of half-width {domain.half_width:.3g} holds "
            f"{held:.3g} of the mass; take a mass and D nearer 1 (the exponent depends on "
            "neither)"
        )
    tracker = MomentTracker(geometry, FixedInterrupts(np.geomspace(t0, t1, samples)))
    trackers = [tracker, "progress"] if progress else [tracker]
    start = time.perf_counter()
    try:
        final = equation.solve(state, t_range=(t0, t1), tracker=trackers, rtol=rtol)
    except (ScipySolverError, RuntimeError) as error:
        if isinstance(error, UnstableRunError):
            raise
        raise UnstableRunError(
            f"nonlinear diffusion at nu = {nu} stopped: {error} (recorded up to "
            f"t = {tracker.times[-1] if tracker.times else t0:.6g})"
        ) from error
    wall = time.perf_counter() - start
    _check_recorded("scaling_check", len(tracker.times), samples)
    reference = exact.cell_masses(geometry.faces, t1, nu, D, mass, dimension) / geometry.volumes
    l1 = float(np.dot(np.abs(final.data - reference), geometry.volumes)) / mass
    masses = np.array(tracker.masses)
    mass_error = float(np.max(np.abs(masses - masses[0])) / masses[0])
    finite = bool(np.isfinite(float(exact.second_moment(t1, nu, D, mass, dimension))))
    if finite:
        # finite: second_moment refuses a <x^2> outside float64's normal range
        alpha = tracker.fitted_exponent()
        alpha_exact = exact.msd_exponent(nu, dimension)
        # invert 2/(d (nu - 1) + 2) for nu, then q = 2 - nu (d = 1: q = 3 - 2/alpha)
        q_from_alpha = 2.0 - (1.0 + (2.0 / alpha - 2.0) / dimension)
        truncation = exact.share_beyond(domain.half_width, t1, nu, D, mass, dimension, order=2)
        note = ""
        if truncation > 1e-5:
            note = (
                f"the domain holds all but {truncation:.1e} of the exact <x^2>: near "
                "nu = d/(d + 2) the second moment converges too slowly for any float64 domain"
            )
    else:
        alpha = alpha_exact = q_from_alpha = math.nan
        truncation = mass_outside
        edge = dimension / (dimension + 2)  # nu at which the r^2-weighted tail stops converging
        note = (
            f"<x^2> is infinite for nu <= d/(d + 2) = {edge:.6g} in d = {dimension} "
            f"(q = {q:.6g} >= {2 - edge:.6g})"
            + (
                ": at nu = d/(d + 2) it diverges logarithmically with the domain size"
                if math.isclose(nu, edge, rel_tol=1e-12)
                else ""
            )
            + "; no MSD exponent exists"
        )
    return ScalingCheck(
        nu=nu,
        q=q,
        alpha=alpha,
        alpha_exact=alpha_exact,
        q_from_alpha=q_from_alpha,
        l1_error=l1,
        mass_error=mass_error,
        wall_time=wall,
        truncation=truncation,
        cells=domain.grid.shape[0],
        half_width=domain.half_width,
        second_moment_finite=finite,
        note=note,
        times=np.array(tracker.times),
        second_moments=np.array(tracker.second_moments),
        centres=geometry.centres,
        density=np.array(final.data),
    )


@dataclass(frozen=True)
class Relaxation:
    """L1 distance to the Barenblatt solution along a run from a non-self-similar start."""

    times: np.ndarray
    l1_distance: np.ndarray


def relaxation_check(
    nu: float,
    *,
    start: str = "gaussian",
    width: float = 0.1,
    t1: float = 100.0,
    D: float = 1.0,
    samples: int = 12,
) -> Relaxation:
    """Intermediate asymptotics: a narrow Gaussian or box of unit mass at t = 0 approaches
    the point-source Barenblatt solution; returns its L1 distance at log-spaced times.
    """
    where = "relaxation_check"
    start = _checks.choice(where, "start", start, ("gaussian", "box"))
    nu, D, _, _ = exact._check(where, nu, D, 1.0, 1)
    width = _checks.positive(where, "width", width)
    t1 = _checks.positive(where, "t1", t1)
    samples = _checks.integer(where, "samples", samples, 2)
    # The equation holds t only as D t: it is solved on the clock tau = D t (with D = 1), so
    # that D and t trade exactly (before, LSODA failed at D = 1e-4 where it worked at 1).
    tau1 = D * t1
    tau_first = tau1 * 1e-3
    tiny = np.finfo(float).tiny
    if not width**2 >= tiny:  # the grid resolves the start at tau0 = width^2
        raise InputError(f"{where}: width must be >= {math.sqrt(tiny):.3g}, got {width!r}")
    if not tiny <= tau_first < math.inf:
        raise InputError(
            f"{where}: D t1 must be finite and >= {tiny / 1e-3:.3g}, got D = {D!r}, t1 = {t1!r}"
        )
    domain = design_grid(nu, min(tau_first, width**2), tau1, 1.0)
    equation = NonlinearDiffusionPDE(nu, 1.0, stretch=domain.stretch)
    geometry = equation.geometry(domain.grid)
    faces = geometry.faces
    if start == "gaussian":
        from scipy import special

        masses = 0.5 * np.diff(special.erf(faces / (width * math.sqrt(2.0))))
    else:
        masses = np.diff(np.clip(faces, -width, width)) / (2.0 * width)
    outside = 1.0 - float(masses.sum())
    if outside > _START_OUTSIDE:
        raise InputError(
            f"{where}: width must be small against the domain designed for t1 (half-width "
            f"{domain.half_width:.4g}): the {start} of width {width!r} has {outside:.2g} of its "
            f"mass beyond it (at most {_START_OUTSIDE:g} allowed)"
        )
    state = ScalarField(domain.grid, masses / geometry.volumes)
    taus = np.geomspace(tau_first, tau1, samples)
    recorded, distances = [], []

    def record(field_state, tau):
        reference = exact.cell_masses(faces, tau, nu, 1.0) / geometry.volumes
        distances.append(float(np.dot(np.abs(field_state.data - reference), geometry.volumes)))
        recorded.append(tau / D)

    from pde.trackers import CallbackTracker

    # The start has no fat tail to protect: an absolute tolerance suffices (L1 is measured).
    # With it LSODA is 2-6x faster than the default BDF here (measured: 1.0-1.5 s against
    # 2.7-6.8 s at nu = 0.5 and 2, docs/nldiffusion.md) and the distances agree to 1e-8.
    try:
        equation.solve(
            state,
            t_range=(0.0, tau1),
            tracker=[CallbackTracker(record, FixedInterrupts(taus))],
            solver="banded-lsoda",
            atol=1e-12 * float(state.data.max()),
        )
    except ScipySolverError as error:
        raise UnstableRunError(
            f"{where}: the solver failed on the {start} of width {width!r} at nu = {nu} "
            f"({error}); a start this narrow is too stiff for it: take a wider one"
        ) from error
    _check_recorded(where, len(recorded), samples)
    return Relaxation(np.array(recorded), np.array(distances))


def _check_recorded(where: str, recorded: int, samples: int) -> None:
    """A run that returned without a sample it was asked for is no result (py-pde fires a
    tracker only within float tolerances of its times; see NonlinearDiffusionPDE.solve)."""
    if recorded != samples:
        raise RuntimeError(f"{where}: the solver recorded {recorded} of the {samples} samples")


@dataclass(frozen=True)
class ExponentInterpretation:
    """What a measured MSD exponent implies for the NLDE: q, nu, and whether it is consistent."""

    alpha: float
    q: float
    nu: float
    finite_variance: bool
    note: str


def interpret_msd_exponent(alpha: float) -> ExponentInterpretation:
    """q = 3 - 2/alpha and nu = 2 - q from a measured exponent of <x^2> ~ t^alpha.

    The law presupposes a finite variance (q < 5/3, alpha < 3/2). At alpha = 3/2 (the paper's
    11 d outlet) q = 5/3 sits exactly on the edge, where <x^2> of the NLDE solution diverges
    logarithmically: the interpretation is reported as inconsistent, not silently accepted.
    """
    alpha = _checks.positive("interpret_msd_exponent", "alpha", alpha)
    # below ~1e-308, 2/alpha overflows and q = -inf would pass as "consistent"
    if not math.isfinite(2.0 / alpha):
        raise InputError(
            f"interpret_msd_exponent: alpha must be > {2.0 / np.finfo(float).max:.3g} "
            f"(q = 3 - 2/alpha finite), got {alpha}"
        )
    q = 3.0 - 2.0 / alpha
    nu = 2.0 - q
    finite = q < FINITE_VARIANCE_LIMIT
    if finite:
        note = f"consistent: the NLDE with nu = {nu:.6g} has <x^2> ~ t^{alpha:.6g}"
    elif math.isclose(q, FINITE_VARIANCE_LIMIT, rel_tol=1e-12):
        note = (
            "q = 5/3 is the edge of finite variance: the NLDE solution's <x^2> diverges "
            "(logarithmically), so no finite <x^2> ~ t^1.5 law follows from it"
        )
    else:
        note = f"inconsistent: q = {q:.6g} >= 5/3 has no finite <x^2> to scale"
    return ExponentInterpretation(alpha, q, nu, finite, note)
