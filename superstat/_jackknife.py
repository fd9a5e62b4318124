"""The delete-one-unit jackknife's interval half-width, shared by Beck's method (over groups of
series) and the DEM analysis (over runs, seeds or tracks; ``dem.analysis.intervals``)."""

import numpy as np
from scipy import stats


def jackknife_half_width(left_out, confidence: float = 0.95):
    """t_{n-1} times the jackknife standard error sqrt((n - 1)/n sum (x_i - mean)^2) of the
    n leave-one-out replicates ``left_out`` (along the first axis: one per column)."""
    left_out = np.asarray(left_out, dtype=float)
    count = left_out.shape[0]
    error = np.sqrt((count - 1) / count * np.sum((left_out - left_out.mean(axis=0)) ** 2, axis=0))
    return stats.t.ppf(0.5 + confidence / 2, count - 1) * error
