"""A py-pde tracker that records mass and second moment and stops unstable runs loudly."""

import math

import numpy as np
from pde.trackers.base import TrackerBase
from pde.trackers.interrupts import InterruptsBase

from superstat import _checks
from superstat._checks import InputError, InputTypeError

from .grids import Geometry


class UnstableRunError(RuntimeError):
    """The solution left the range where the method is trustworthy (NaN, negative mass...)."""


class WallReachedError(UnstableRunError):
    """Mass reached a zero-flux wall of the grid: the wall reflects what should flow on."""


class MomentTracker(TrackerBase):
    """Records ``t``, mass, ``<x^2>`` (or ``<r^2>``) and the smallest density.

    Stops the run with :class:`UnstableRunError` when the density holds NaN or inf, when
    the mass drifts by more than ``mass_tolerance`` (relative) from its first recorded value,
    or when a density below ``-negative_tolerance * max(p)`` appears; and with
    :class:`WallReachedError` when a cell next to a zero-flux wall holds more than
    ``wall_tolerance`` of the mass. The walls of the grid stand for an unbounded domain (the
    Barenblatt solution of Eq. 4.9 has none); mass that reaches one is reflected, so the
    solution, its <x^2> and the exponent are wrong from then on although the mass stays
    exact. On the grids of :func:`nldiffusion.design_grid` the wall cells hold < 1e-9 of the
    mass (measured: 7e-10 at nu = 1/3, 1e-23 at nu = 0.5).

    ``interrupts``: py-pde's: a time step > 0, a sequence of increasing times, a py-pde
    interrupt string or an interrupt object. A state that is zero everywhere (valid: it
    stays zero) is recorded with mass 0 and ``<x^2>`` nan, the second moment of no mass
    being undefined; it reaches no wall.
    """

    name = "nld-moments"

    def __init__(
        self,
        geometry: Geometry,
        interrupts=1,
        *,
        mass_tolerance: float = 1e-6,
        negative_tolerance: float = 1e-6,
        wall_tolerance: float = 1e-7,
    ):
        if not isinstance(geometry, Geometry):
            raise InputTypeError(
                "MomentTracker: geometry must be a Geometry (from nldiffusion.geometry_of or "
                f"NonlinearDiffusionPDE.geometry), got {type(geometry).__name__}"
            )
        where = "MomentTracker"
        super().__init__(interrupts=_interrupts(where, interrupts))
        self.geometry = geometry
        self.mass_tolerance = _checks.positive(where, "mass_tolerance", mass_tolerance)
        self.negative_tolerance = _checks.positive(where, "negative_tolerance", negative_tolerance)
        self.wall_tolerance = _checks.positive(where, "wall_tolerance", wall_tolerance)
        # every outer face is a zero-flux wall, except the axis r = 0 of a radial grid
        faces = geometry.faces
        self._walls = [(-1, faces[-1])]
        if geometry.dimension == 1 or faces[0] > 0:
            self._walls.insert(0, (0, faces[0]))
        self.times: list[float] = []
        self.masses: list[float] = []
        self.second_moments: list[float] = []
        self.minimum_density: list[float] = []

    def handle(self, field, t: float) -> None:
        density = np.asarray(field.data)
        if density.shape != self.geometry.volumes.shape:
            raise InputError(
                f"MomentTracker: the field has {density.shape} cells, the tracker's geometry "
                f"{self.geometry.volumes.shape}: track the grid the tracker was made for"
            )
        if not np.all(np.isfinite(density)):
            bad = int(np.flatnonzero(~np.isfinite(density))[0])
            raise UnstableRunError(f"non-finite density in cell {bad} at t = {t:.6g}")
        mass = self.geometry.mass(density)
        if self.masses and abs(mass - self.masses[0]) > self.mass_tolerance * abs(self.masses[0]):
            raise UnstableRunError(
                f"mass changed from {self.masses[0]:.12g} to {mass:.12g} at t = {t:.6g} "
                f"(tolerance {self.mass_tolerance:g} relative)"
            )
        smallest = float(density.min())
        if smallest < -self.negative_tolerance * float(density.max()):
            raise UnstableRunError(
                f"negative density {smallest:.3g} in cell {int(density.argmin())} at t = {t:.6g}"
            )
        for cell, position in self._walls if mass > 0 else ():
            share = density[cell] * self.geometry.volumes[cell] / mass
            if share > self.wall_tolerance:
                raise WallReachedError(
                    f"the density reached the zero-flux wall at {position:.6g} by t = {t:.6g}: "
                    f"p = {density[cell]:.3g} in the cell next to it, {share:.3g} of the mass "
                    f"(wall_tolerance {self.wall_tolerance:g}); the wall reflects the flow, so "
                    "the solution is not the free one from here on: widen the domain"
                )
        self.times.append(float(t))
        self.masses.append(mass)
        self.second_moments.append(self.geometry.second_moment(density) if mass else math.nan)
        self.minimum_density.append(smallest)

    @property
    def data(self) -> dict[str, np.ndarray]:
        return {
            "t": np.array(self.times),
            "mass": np.array(self.masses),
            "second_moment": np.array(self.second_moments),
            "minimum_density": np.array(self.minimum_density),
        }

    def fitted_exponent(self) -> float:
        """Least-squares slope of ln <x^2> against ln t: the exponent of a point source at
        t = 0 (NaN with fewer than 3 samples or a vanishing moment)."""
        t, moment = np.array(self.times), np.array(self.second_moments)
        if t.size < 3 or not np.all(moment > 0):
            return math.nan
        if np.any(t <= 0):
            raise InputError(
                f"MomentTracker.fitted_exponent: needs recorded times t > 0 (the power law "
                f"<x^2> ~ t^alpha is of a point source at t = 0), got t = {t.min():g}: record "
                "from a t_start > 0"
            )
        return float(np.polyfit(np.log(t), np.log(moment), 1)[0])


def _interrupts(where: str, interrupts):
    """py-pde interrupt data, refused here rather than at the first step of a run."""
    if isinstance(interrupts, InterruptsBase | str):
        return interrupts  # py-pde's own objects and strings ("geometric(1, 2)", "0:10")
    if _checks._is_real(interrupts):
        return _checks.positive(where, "interrupts", interrupts)
    wanted = (
        "a time step > 0, a sequence of increasing times, a py-pde interrupt string or an "
        "InterruptsBase"
    )
    if interrupts is None or isinstance(interrupts, bool | np.bool_ | bytes | complex):
        given = _checks._given(interrupts)
        raise InputTypeError(f"{where}: interrupts must be {wanted}, got {given}")
    times = _checks.real_array(where, "interrupts", interrupts, (-1,))
    if times.size == 0 or np.any(np.diff(times) <= 0):
        raise InputError(f"{where}: interrupts must be {wanted}, got {_checks._shown(interrupts)}")
    return times
