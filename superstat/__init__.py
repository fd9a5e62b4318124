"""Superstatistics of granular displacements: the q-Gaussian, its maps, mixtures and fits.

``from superstat import qgaussian`` gives the q-Gaussian (Tsallis) distribution as a
scipy.stats distribution; see docs/superstat.md for the conventions and equations, and
docs/model.md for the paper's Section 4 that they come from.

Shared cores: importing superstat sets ``OMP_WAIT_POLICY=passive`` unless the environment
sets it: numba's OpenMP threads then sleep between parallel regions instead of spinning, so a
fit on two threads stays about as fast as on one when another process holds a core (spinning,
it ran 20x slower: docs/performance.md). The policy changes no result.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from . import maps, mixtures
from ._checks import InputError
from .fit import (
    compare_to_equation_3_1,
    compare_with_gaussian,
    fit_qgaussian,
    log_binned_pdf,
)
from .maps import (
    c_from_q,
    has_finite_variance,
    msd_exponent_from_q,
    nlde_exponent_from_q,
    q_from_c,
    q_from_msd_exponent,
    q_from_nlde_exponent,
)
from .qgaussian import qgaussian, tsallis_entropy, unit_variance_scale
from .superstatistics import SuperstatisticsEstimate, superstatistics_from_series

__all__ = [
    "InputError",
    "SuperstatisticsEstimate",
    "c_from_q",
    "compare_to_equation_3_1",
    "compare_with_gaussian",
    "fit_qgaussian",
    "has_finite_variance",
    "log_binned_pdf",
    "maps",
    "mixtures",
    "msd_exponent_from_q",
    "nlde_exponent_from_q",
    "q_from_c",
    "q_from_msd_exponent",
    "q_from_nlde_exponent",
    "qgaussian",
    "superstatistics_from_series",
    "tsallis_entropy",
    "unit_variance_scale",
]
