"""Superstatistics of granular displacements: the q-Gaussian, its maps, mixtures and fits.

``from superstat import qgaussian`` gives the q-Gaussian (Tsallis) distribution as a
scipy.stats distribution; see docs/superstat.md for the conventions and equations, and
docs/model.md for the paper's Section 4 that they come from.

Shared cores: numba's OpenMP threads spin between parallel regions by default; when another
process holds a core, the spinning thread burns the time slices its partner waits for (a fit
on two threads ran 20x slower than on one, the DEM's two-chunk step 10-50x: docs/performance.md).
Sleeping instead (``OMP_WAIT_POLICY=passive``) avoids that, but on idle cores it makes the
DEM's short parallel regions 3x slower. So on import, unless the environment sets the policy,
superstat sets it to passive when the other processes leave less than one core idle (the
1-minute load average, capped by the tasks running at that instant where the system says, so
that a load which has just ended does not count), and otherwise leaves OpenMP's default.
OpenMP reads it once, at the process's first parallel call; every dem module imports
superstat first. The policy changes no result.
"""

from . import _openmp, maps, mixtures  # noqa: F401 (_openmp: the wait policy, on import)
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
