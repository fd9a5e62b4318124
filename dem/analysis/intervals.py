"""Confidence intervals over independent units (runs, seeds or tracks): the Student t
interval of a mean and the delete-one-unit jackknife. Grains of one run share its packing and
flow, so every interval here is taken over whole units, never over increments."""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from superstat._jackknife import jackknife_half_width  # noqa: F401 (the analysis's name)

CONFIDENCE = 0.95


@dataclass(frozen=True)
class MeanOverRuns:
    """A per-run quantity: the mean over runs, its t interval and the runs' spread."""

    mean: float
    interval: tuple[float, float]
    spread: float  # standard deviation over runs
    runs: int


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
