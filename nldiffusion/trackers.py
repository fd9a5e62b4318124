"""A py-pde tracker that records mass and second moment and stops unstable runs loudly."""

import math

import numpy as np
from pde.trackers.base import TrackerBase

from .grids import Geometry


class UnstableRunError(RuntimeError):
    """The solution left the range where the method is trustworthy (NaN, negative mass...)."""


class MomentTracker(TrackerBase):
    """Records ``t``, mass, ``<x^2>`` (or ``<r^2>``) and the smallest density.

    Stops the run with :class:`UnstableRunError` when the density holds NaN or inf, when
    the mass drifts by more than ``mass_tolerance`` (relative) from its first recorded value,
    or when a density below ``-negative_tolerance * max(p)`` appears.
    """

    name = "nld-moments"

    def __init__(
        self,
        geometry: Geometry,
        interrupts=1,
        *,
        mass_tolerance: float = 1e-6,
        negative_tolerance: float = 1e-6,
    ):
        super().__init__(interrupts=interrupts)
        self.geometry = geometry
        self.mass_tolerance = mass_tolerance
        self.negative_tolerance = negative_tolerance
        self.times: list[float] = []
        self.masses: list[float] = []
        self.second_moments: list[float] = []
        self.minimum_density: list[float] = []

    def handle(self, field, t: float) -> None:
        density = np.asarray(field.data)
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
        self.times.append(float(t))
        self.masses.append(mass)
        self.second_moments.append(self.geometry.second_moment(density))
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
        """Least-squares slope of ln <x^2> against ln t."""
        t, moment = np.array(self.times), np.array(self.second_moments)
        if t.size < 3 or not np.all(moment > 0):
            return math.nan
        return float(np.polyfit(np.log(t), np.log(moment), 1)[0])
