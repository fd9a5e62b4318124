"""Mean squared displacements of tracks of unequal length, and their power-law exponents.

The MSD at lag k (in samples) averages (r(t + k) - r(t))^2 over every available pair: all
start times t of all tracks (time and ensemble average, each pair weighted equally). The paper
(Fig. 3) reads <x^2> ~ t^alpha with alpha = 1.33 (x), 1.37 (z) for D = 3.8 d and 1.5, 1.51 for
D = 11 d; under nonlinear diffusion alpha = 2/(3 - q) (``superstat.msd_exponent_from_q``).

Per track the sum over start times comes from one FFT (Wiener-Khinchin):
sum_t (x_{t+k} - x_t)^2 = sum_{t<n-k} x_t^2 + sum_{t>=k} x_t^2 - 2 sum_t x_t x_{t+k}, the last
term an autocorrelation of the zero-padded track, all tracks of a chunk in one batched FFT.
Each track is centred on its mean first, which keeps the cancellation in that difference at the
scale of the track's own excursion.
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import fft

from .tracks import Tracks, as_tracks

# Samples per batched FFT: bounds the memory of one chunk (about 100 MB of complex values).
_CHUNK_SAMPLES = 1 << 22


class MeanSquaredDisplacement(NamedTuple):
    lags: np.ndarray  # (K,) lags in samples, from 1
    msd: np.ndarray  # (K, 2) x and z mean squared displacements
    pairs: np.ndarray  # (K,) number of (t, t + k) pairs averaged at each lag


def _check_lags(lags, longest: int) -> np.ndarray:
    lags = np.asarray(lags, dtype=np.int64)
    if lags.ndim != 1 or lags.size == 0 or lags.min() < 1 or lags.max() >= longest:
        raise ValueError(
            f"lags must be a 1-D array of integers in [1, {longest - 1}] (the longest track "
            f"has {longest} samples), got {lags}"
        )
    return lags


def displacement_sums(tracks: Tracks, lags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per track, the sum of squared displacements (T, K, 2) and pair counts (T, K) at lags."""
    lengths = tracks.lengths
    order = np.argsort(lengths, kind="stable")
    sums = np.zeros((tracks.count, lags.size, 2))
    start = 0
    while start < order.size:
        # Tracks sorted by length: a chunk pads only to its own longest track.
        rows = max(1, _CHUNK_SAMPLES // (2 * int(lengths[order[min(order.size - 1, start)]])))
        chunk = order[start : start + rows]
        longest = int(lengths[chunk[-1]])
        while chunk.size > 1 and chunk.size * 2 * longest > _CHUNK_SAMPLES:
            chunk = chunk[: chunk.size // 2]
            longest = int(lengths[chunk[-1]])
        sums[chunk] = _chunk_sums(tracks, chunk, longest, lags)
        start += chunk.size
    pairs = np.clip(lengths[:, None] - lags[None, :], 0, None)
    return sums, pairs


def _chunk_sums(tracks: Tracks, chunk: np.ndarray, longest: int, lags: np.ndarray) -> np.ndarray:
    n = tracks.lengths[chunk]
    columns = np.arange(longest)
    inside = columns[None, :] < n[:, None]
    index = np.where(inside, tracks.offsets[chunk][:, None] + columns[None, :], 0)
    padded_length = fft.next_fast_len(2 * longest, real=True)
    result = np.empty((chunk.size, lags.size, 2))
    rows = np.arange(chunk.size)[:, None]
    for component in range(2):  # x and z
        values = np.where(inside, tracks.positions[index, component], 0.0)
        values -= (values.sum(axis=1) / n)[:, None]
        values[~inside] = 0.0
        spectrum = fft.rfft(values, n=padded_length, axis=1)
        autocorrelation = fft.irfft(spectrum * spectrum.conj(), n=padded_length, axis=1)
        squares = np.concatenate([np.zeros((chunk.size, 1)), np.cumsum(values**2, axis=1)], 1)
        head = squares[rows, np.clip(n[:, None] - lags[None, :], 0, None)]
        tail = squares[rows, n[:, None]] - squares[rows, np.minimum(lags[None, :], n[:, None])]
        total = head + tail - 2.0 * autocorrelation[:, lags]
        result[:, :, component] = np.where(lags[None, :] < n[:, None], total, 0.0)
    return result


def mean_squared_displacement(tracks, *, max_lag: int | None = None) -> MeanSquaredDisplacement:
    """x and z MSDs at lags 1..max_lag (samples), every available pair used.

    ``tracks`` is a ``Tracks`` or a sequence of (n_i, 2) arrays sampled at one interval, of
    unequal lengths. ``max_lag`` defaults to the longest track's length - 1.
    """
    tracks = as_tracks(tracks)
    longest = int(tracks.lengths.max())
    if max_lag is None:
        max_lag = longest - 1
    if not isinstance(max_lag, int | np.integer) or not 1 <= max_lag < longest:
        raise ValueError(
            f"mean_squared_displacement: max_lag must be an integer in [1, {longest - 1}]"
        )
    lags = np.arange(1, max_lag + 1)
    sums, pairs = displacement_sums(tracks, lags)
    total_pairs = pairs.sum(axis=0)
    return MeanSquaredDisplacement(lags, sums.sum(axis=0) / total_pairs[:, None], total_pairs)


@dataclass(frozen=True)
class MSDExponentFit:
    """<r^2> = A k^alpha fitted in log-log over a lag range, with bootstrap intervals."""

    exponent: np.ndarray  # (2,) alpha for x and z
    interval: np.ndarray  # (2, 2) [component, (low, high)]
    prefactor: np.ndarray  # (2,) A, in length^2 at lag 1 sample
    lag_range: tuple[int, int]
    lags: np.ndarray  # the lags fitted
    unit: str  # "runs" or "tracks": what the bootstrap resampled
    units: int
    resamples: int
    confidence: float


def default_fit_range(tracks: Tracks) -> tuple[int, int]:
    """Lags 10 .. a quarter of the median track length (at least 20).

    The start skips the first decade of lags: at 0.01 d per frame that is the first 0.1 d of
    drop, where grains still move ballistically between contacts (local exponent near 2) and
    the sampling's own noise weighs most. The end keeps lags that most tracks still cover.
    """
    return 10, max(20, int(np.median(tracks.lengths)) // 4)


def _slopes(log_lag: np.ndarray, log_msd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares slopes and intercepts along the last axis."""
    centred = log_lag - log_lag.mean()
    slope = (log_msd * centred).sum(axis=-1) / (centred**2).sum()
    return slope, log_msd.mean(axis=-1) - slope * log_lag.mean()


def fit_msd_exponent(
    tracks,
    *,
    lag_range: tuple[int, int] | None = None,
    points: int = 20,
    resamples: int = 1000,
    confidence: float = 0.95,
    rng: np.random.Generator,
) -> MSDExponentFit:
    """Exponent alpha of <x^2>, <z^2> ~ k^alpha by least squares in log-log, with a bootstrap.

    Fits ``points`` log-spaced integer lags in ``lag_range`` (inclusive; default
    ``default_fit_range``). The interval is the percentile bootstrap over the independent
    unit: whole runs when the tracks come from several runs, single tracks otherwise; each
    resample recomputes the pooled MSD (sums over the drawn units) and refits.
    """
    tracks = as_tracks(tracks)
    if not isinstance(rng, np.random.Generator):
        raise TypeError("fit_msd_exponent: rng must be a numpy.random.Generator")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"fit_msd_exponent: confidence must lie in (0, 1), got {confidence}")
    if resamples < 100:
        raise ValueError(f"fit_msd_exponent: resamples must be >= 100, got {resamples}")
    low, high = default_fit_range(tracks) if lag_range is None else lag_range
    longest = int(tracks.lengths.max())
    if not (1 <= low < high < longest):
        raise ValueError(
            f"fit_msd_exponent: lag_range must satisfy 1 <= low < high < {longest}, "
            f"got {(low, high)}"
        )
    if points < 2:
        raise ValueError(f"fit_msd_exponent: points must be >= 2, got {points}")
    lags = np.unique(np.round(np.geomspace(low, high, points)).astype(np.int64))
    sums, pairs = displacement_sums(tracks, _check_lags(lags, longest))
    runs = np.unique(tracks.run)
    if runs.size > 1:
        unit, label = "runs", np.searchsorted(runs, tracks.run)
    else:
        unit, label = "tracks", np.arange(tracks.count)
    units = int(label.max()) + 1
    unit_sums = np.zeros((units, lags.size, 2))
    np.add.at(unit_sums, label, sums)
    unit_pairs = np.zeros((units, lags.size))
    np.add.at(unit_pairs, label, pairs)
    log_lag = np.log(lags.astype(np.float64))
    weights = rng.multinomial(units, np.full(units, 1.0 / units), size=resamples).astype(float)
    exponent, prefactor, interval = np.empty(2), np.empty(2), np.empty((2, 2))
    tail = 50.0 * (1.0 - confidence)
    for component in range(2):  # x and z
        msd = unit_sums[:, :, component].sum(0) / unit_pairs.sum(0)
        slope, intercept = _slopes(log_lag, np.log(msd))
        exponent[component], prefactor[component] = slope, math.exp(intercept)
        with np.errstate(divide="ignore", invalid="ignore"):
            resampled = (weights @ unit_sums[:, :, component]) / (weights @ unit_pairs)
        usable = np.all(np.isfinite(resampled) & (resampled > 0), axis=1)
        boot, _ = _slopes(log_lag, np.log(resampled[usable]))
        interval[component] = np.percentile(boot, [tail, 100.0 - tail])
    return MSDExponentFit(
        exponent,
        interval,
        prefactor,
        (int(low), int(high)),
        lags,
        unit,
        units,
        resamples,
        confidence,
    )
