"""Displacement PDFs at the sampling resolution against the Gaussian and Eq. 3.1 (Fig. 2)."""

from dataclasses import dataclass

import numpy as np
from scipy import stats

from dem.checks import InputError
from superstat import qgaussian
from superstat.fit import BinnedPDF, log_binned_pdf


@dataclass(frozen=True)
class DisplacementPDF:
    """Log-binned PDF of displacements rescaled by their std, with both references."""

    binned: BinnedPDF  # centres, density, error (one-sigma Poisson), counts
    gaussian: np.ndarray  # unit Gaussian at binned.centres
    equation_3_1: np.ndarray  # (2/pi)/(1 + u^2)^2 = qgaussian(1.5, scale=0.5) at binned.centres
    std: float  # the standard deviation the values were divided by


def displacement_pdf(displacements, *, bins: int = 30) -> DisplacementPDF:
    """PDF of one component of the one-frame displacements, rescaled by its own std.

    ``displacements`` is 1-D: e.g. ``reading.displacement[:, 1]`` of a drift reading (the
    vertical component with the drift removed). The values are divided by their standard
    deviation (ddof = 1) so that, with no free parameter, Eq. 3.1 applies. The test of the
    whole sample against Eq. 3.1 is ``superstat.compare_to_equation_3_1`` (kept separate: its
    calibration costs a parametric bootstrap).
    """
    values = np.asarray(displacements, dtype=np.float64)
    if values.ndim != 1:
        raise InputError(f"displacement_pdf: displacements must be 1-D, got {values.shape}")
    if values.size < 10 or not np.all(np.isfinite(values)):
        raise InputError("displacement_pdf: need at least 10 finite displacements")
    std = float(values.std(ddof=1))
    if std == 0.0:
        raise InputError("displacement_pdf: the displacements have zero spread")
    rescaled = values / std
    binned = log_binned_pdf(rescaled, bins=bins)
    return DisplacementPDF(
        binned,
        stats.norm.pdf(binned.centres),
        qgaussian.pdf(binned.centres, 1.5, 0.0, 0.5),
        std,
    )
