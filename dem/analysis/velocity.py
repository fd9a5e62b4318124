"""Velocity-field stages averaged over runs (Fig. 1): average momentum over average density.

Averaging the per-run velocities would weigh a run's nearly empty cell like a full one; the
ratio of the run-averaged momentum to the run-averaged density is the mass-weighted ensemble
mean velocity.
"""

import numpy as np

from dem.checks import InputError
from dem.measure.velocity_field import velocity_from


def stage_average_velocity(density, momentum, *, min_density: float) -> np.ndarray:
    """Ensemble velocity (K, nz, nx, 2) from per-run stages.

    ``density`` (R, K, nz, nx) and ``momentum`` (R, K, nz, nx, 2) for R runs and K stages;
    NaN (deliberately, as in ``velocity_from``) where the run-averaged density is below
    ``min_density``.
    """
    density = np.asarray(density, dtype=np.float64)
    momentum = np.asarray(momentum, dtype=np.float64)
    if density.ndim != 4 or momentum.shape != (*density.shape, 2):
        raise InputError(
            "stage_average_velocity: density must be (R, K, nz, nx) and momentum "
            f"(R, K, nz, nx, 2), got {density.shape} and {momentum.shape}"
        )
    mean_density = density.mean(axis=0)
    mean_momentum = momentum.mean(axis=0)
    stages = [
        velocity_from(mean_density[k], mean_momentum[k], min_density=min_density)
        for k in range(density.shape[1])
    ]
    return np.stack(stages)
