"""From tracks and fields to the paper's statistics (Sections 3-4; docs/model.md): MSDs and
their exponents, four drift readings, displacement PDFs, velocity-field stages, and the report
built on them. Plain arrays in (experimental tracks work too: :meth:`Tracks.from_dataframe`
reads trackpy's tables): the run files are read by :mod:`dem.runfile`, which this package
never imports."""

from .drift import (
    DriftReading,
    GriddedVelocity,
    frame_drift,
    frame_standardised,
    global_drift,
    local_drift,
)
from .msd import (
    MeanSquaredDisplacement,
    MSDExponentFit,
    default_fit_range,
    fit_msd_exponent,
    mean_squared_displacement,
)
from .pdfs import DisplacementPDF, displacement_pdf
from .tracks import Increments, Tracks, increments
from .velocity import stage_average_velocity

__all__ = [
    "DisplacementPDF",
    "DriftReading",
    "GriddedVelocity",
    "Increments",
    "MSDExponentFit",
    "MeanSquaredDisplacement",
    "Tracks",
    "default_fit_range",
    "displacement_pdf",
    "fit_msd_exponent",
    "frame_drift",
    "frame_standardised",
    "global_drift",
    "increments",
    "local_drift",
    "mean_squared_displacement",
    "stage_average_velocity",
]
