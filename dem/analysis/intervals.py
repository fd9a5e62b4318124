"""Confidence intervals over independent units (runs, seeds or tracks): the Student t
interval of a mean and the delete-one-unit jackknife. Grains of one run share its packing and
flow, so every interval here is taken over whole units, never over increments."""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

CONFIDENCE = 0.95


@dataclass(frozen=True)
class MeanOverRuns:
    """A per-run quantity: the mean over runs, its t interval and the runs' spread."""

    mean: float
    interval: tuple[float, float]
    spread: float  # standard deviation over runs
    runs: int


def jackknife_half_width(left_out, confidence: float = CONFIDENCE):
    """t_{n-1} times the jackknife standard error sqrt((n - 1)/n sum (x_i - mean)^2) of the
    n leave-one-out replicates ``left_out`` (along the first axis: one per column)."""
    left_out = np.asarray(left_out, dtype=float)
    count = left_out.shape[0]
    error = np.sqrt((count - 1) / count * np.sum((left_out - left_out.mean(axis=0)) ** 2, axis=0))
    return stats.t.ppf(0.5 + confidence / 2, count - 1) * error


def mean_over_runs(values: Sequence[float], confidence: float = CONFIDENCE) -> MeanOverRuns:
    """The mean of per-run values with a Student t interval (runs are independent); NaN
    values (runs that lack the quantity) are left out."""
    finite = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return MeanOverRuns(math.nan, (math.nan, math.nan), math.nan, 0)
    mean = float(np.mean(finite))
    if finite.size < 2:
        return MeanOverRuns(mean, (math.nan, math.nan), math.nan, 1)
    spread = float(np.std(finite, ddof=1))
    half = stats.t.ppf(0.5 + confidence / 2, finite.size - 1) * spread / math.sqrt(finite.size)
    return MeanOverRuns(mean, (mean - half, mean + half), spread, int(finite.size))
