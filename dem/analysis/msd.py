"""Mean squared displacements of tracks of unequal length, with gaps, and their exponents.

Two clocks. The paper (Fig. 3) reads <x^2> ~ t^alpha with alpha = 1.33 (x), 1.37 (z) for
D = 3.8 d and 1.5, 1.51 for D = 11 d; under nonlinear diffusion alpha = 2/(3 - q)
(``superstat.msd_exponent_from_q``).

* Frames (the default): the MSD at lag k averages (r_j - r_i)^2 over every pair of samples
  of one track whose frame labels differ by k (time and ensemble average, each pair weighted
  equally). A pair that spans a gap of the track counts at its frame difference.
* Time (``lag_edges``): every pair i < j of samples of one track is binned by its time
  difference t_j - t_i into [e_b, e_{b+1}); a bin's lag is the mean time difference of its
  pairs. In the silo runs a frame is a fixed mean drop (0.01 d), not a fixed time, so the
  frames come at irregular times and the paper's t is this clock.

Frame clock, per track, from FFTs (Wiener-Khinchin), all tracks of a chunk batched. Without
gaps: sum_t (x_{t+k} - x_t)^2 = sum_{t<n-k} x_t^2 + sum_{t>=k} x_t^2 - 2 sum_t x_t x_{t+k},
the last term an autocorrelation of the zero-padded track. With gaps, on the frame grid of
the track's span with w = 1 on the frames present: sum_f w_f w_{f+k} (x_{f+k} - x_f)^2 =
C(w, w x^2)_k + C(w x^2, w)_k - 2 C(w x, w x)_k, C(a, b)_k = sum_f a_f b_{f+k}, and the pair
count is C(w, w)_k. Each track is centred on its mean first, which keeps the cancellation in
these differences at the scale of the track's own excursion.

Time clock: the times increase along a track, so the partners j of a sample i whose time
difference falls in one bin are a contiguous run of the track; with prefix sums S1, S2 of x
and x^2 over the track the bin's sum is (S2 - 2 x_i S1 + c x_i^2) over that run (c pairs).
One numba pass, O(N (B + 1)) for N samples and B bins, whatever the lags.
"""

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy import fft

from dem import checks

from .intervals import jackknife_half_width
from .tracks import Tracks, as_tracks

# Samples per batched FFT: bounds the memory of one chunk (about 100 MB of complex values).
_CHUNK_SAMPLES = 1 << 22


class MeanSquaredDisplacement(NamedTuple):
    lags: np.ndarray  # (K,) frame lags from 1, or the mean time lag of each time bin
    msd: np.ndarray  # (K, 2) x and z mean squared displacements (NaN where no pair)
    pairs: np.ndarray  # (K,) number of pairs averaged at each lag (in each bin)


def displacement_sums(tracks: Tracks, lags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per track, the sum of squared displacements (T, K, 2) and pair counts (T, K) at frame
    lags ``lags``."""
    spans = tracks.spans
    sums = np.zeros((tracks.count, lags.size, 2))
    pairs = np.zeros((tracks.count, lags.size), dtype=np.int64)
    gapped = spans != tracks.lengths
    for subset, function in ((~gapped, _chunk_sums), (gapped, _gapped_chunk_sums)):
        members = np.flatnonzero(subset)
        # Sorted by span: a chunk pads only to its own widest track.
        order = members[np.argsort(spans[members], kind="stable")]
        start = 0
        while start < order.size:
            rows = max(1, _CHUNK_SAMPLES // (2 * int(spans[order[start]])))
            chunk = order[start : start + rows]
            width = int(spans[chunk[-1]])
            while chunk.size > 1 and chunk.size * 2 * width > _CHUNK_SAMPLES:
                chunk = chunk[: chunk.size // 2]
                width = int(spans[chunk[-1]])
            # Lags beyond the chunk's widest span have no pair (and would index past the FFT).
            reach = lags < width
            sums[np.ix_(chunk, reach)], pairs[np.ix_(chunk, reach)] = function(
                tracks, chunk, width, lags[reach]
            )
            start += chunk.size
    return sums, pairs


def _chunk_sums(tracks: Tracks, chunk: np.ndarray, longest: int, lags: np.ndarray):
    """Tracks without gaps: one autocorrelation per component and prefix sums of squares."""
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
    return result, np.clip(n[:, None] - lags[None, :], 0, None)


def _gapped_chunk_sums(tracks: Tracks, chunk: np.ndarray, width: int, lags: np.ndarray):
    """Tracks with gaps, on the frame grid of their span (w = 1 where a sample is)."""
    n = tracks.lengths[chunk]
    row = np.repeat(np.arange(chunk.size), n)
    sample = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + tracks.offsets[chunk][row]
    column = tracks.frame[sample] - tracks.frame[tracks.offsets[chunk]][row]
    padded_length = fft.next_fast_len(2 * width, real=True)
    present = np.zeros((chunk.size, width))
    present[row, column] = 1.0
    w = fft.rfft(present, n=padded_length, axis=1)
    counts = fft.irfft(w * w.conj(), n=padded_length, axis=1)[:, lags]
    pairs = np.rint(counts).astype(np.int64)
    result = np.empty((chunk.size, lags.size, 2))
    for component in range(2):  # x and z
        value = tracks.positions[sample, component]
        value = value - (np.bincount(row, value, minlength=chunk.size) / n)[row]
        grid = np.zeros((chunk.size, width))
        grid[row, column] = value
        x = fft.rfft(grid, n=padded_length, axis=1)
        grid[row, column] = value**2
        x2 = fft.rfft(grid, n=padded_length, axis=1)
        spectrum = 2.0 * (w.conj() * x2).real - 2.0 * (x * x.conj()).real
        total = fft.irfft(spectrum, n=padded_length, axis=1)[:, lags]
        result[:, :, component] = np.where(pairs > 0, total, 0.0)
    return result, pairs


@njit(cache=True)
def _first_partners(times, start, n, edge, out):
    """out[i]: the first sample j > i of the track with t_j - t_i >= edge (n if none).

    As i grows, t_j - t_i falls for every j, so the partner only moves on: one sweep.
    """
    j = 0
    for i in range(n):
        j = max(j, i + 1)
        while j < n and times[start + j] - times[start + i] < edge:
            j += 1
        out[i] = j


@njit(cache=True)
def _time_sums(positions, offsets, times, edges, group, groups):
    """Per group: sums of squared displacements (G, B, 2), pairs (G, B) and sums of time
    lags (G, B) of the pairs of samples of one track binned by time difference."""
    bins = edges.size - 1
    sums = np.zeros((groups, bins, 2))
    pairs = np.zeros((groups, bins), dtype=np.int64)
    lag_sums = np.zeros((groups, bins))
    longest = 0
    for k in range(offsets.size - 1):
        longest = max(longest, offsets[k + 1] - offsets[k])
    centred = np.zeros((2, longest))
    first_power = np.zeros((2, longest + 1))  # prefix sums of the centred values
    second_power = np.zeros((2, longest + 1))  # and of their squares
    elapsed = np.zeros(longest)
    elapsed_sum = np.zeros(longest + 1)
    low = np.zeros(longest, dtype=np.int64)
    high = np.zeros(longest, dtype=np.int64)
    for k in range(offsets.size - 1):
        start, n, g = offsets[k], offsets[k + 1] - offsets[k], group[k]
        for c in range(2):
            mean = 0.0
            for i in range(n):
                mean += positions[start + i, c]
            mean /= n
            for i in range(n):
                value = positions[start + i, c] - mean
                centred[c, i] = value
                first_power[c, i + 1] = first_power[c, i] + value
                second_power[c, i + 1] = second_power[c, i] + value * value
        for i in range(n):
            elapsed[i] = times[start + i] - times[start]
            elapsed_sum[i + 1] = elapsed_sum[i] + elapsed[i]
        _first_partners(times, start, n, edges[0], low)
        for b in range(bins):
            if low[0] == n:  # the track is shorter than this bin's lags, and the next
                break
            _first_partners(times, start, n, edges[b + 1], high)
            # Bin b holds the partners low[i] <= j < high[i] of every sample i.
            count, lag, sum_x, sum_z = 0, 0.0, 0.0, 0.0
            for i in range(n):
                lo, hi = low[i], high[i]
                m = hi - lo
                count += m
                lag += elapsed_sum[hi] - elapsed_sum[lo] - m * elapsed[i]
                x, z = centred[0, i], centred[1, i]
                sum_x += (
                    second_power[0, hi]
                    - second_power[0, lo]
                    - 2.0 * x * (first_power[0, hi] - first_power[0, lo])
                    + m * x * x
                )
                sum_z += (
                    second_power[1, hi]
                    - second_power[1, lo]
                    - 2.0 * z * (first_power[1, hi] - first_power[1, lo])
                    + m * z * z
                )
            pairs[g, b] += count
            lag_sums[g, b] += lag
            sums[g, b, 0] += sum_x
            sums[g, b, 1] += sum_z
            low, high = high, low
    return sums, pairs, lag_sums


def _lag_edges(where: str, value) -> np.ndarray:
    edges = checks.real_array(where, "lag_edges", value, (-1,))
    if edges.size < 2 or edges[0] < 0 or np.any(np.diff(edges) <= 0):
        raise checks.InputError(
            f"{where}: lag_edges must be at least 2 time lags >= 0, strictly increasing, "
            f"got {edges}"
        )
    return edges


def _sample_times(where: str, tracks: Tracks, frame_times) -> np.ndarray:
    """Each sample's time: ``frame_times[frame label]``, or the tracks' own times."""
    if frame_times is None:
        times = tracks.time
        if not np.all(np.isfinite(times)):
            raise checks.InputError(f"{where}: the tracks' sample times must be finite")
    else:
        runs = np.unique(tracks.run)
        if runs.size > 1 or runs[0] != 0:
            # labels are made unique across runs (offset by the frames of the runs before):
            # one array of times per label would have to restart at each run, and a shared
            # one's entries beyond the first run's labels belong to no frame of those runs;
            # a lone run k's labels start past that offset, where frame_times[label] would
            # read another frame's time
            which = f"{runs.size} runs" if runs.size > 1 else f"run {runs[0]} (not run 0)"
            raise checks.InputError(
                f"{where}: frame_times labels the frames of run 0; these tracks come from "
                f"{which}: give each run's times with the tracks "
                "(Tracks.from_arrays(frame_times=...) per run, or a time column)"
            )
        times = checks.real_array(where, "frame_times", frame_times, (-1,))
        need = int(tracks.frame.max()) + 1
        if times.size < need:
            raise checks.InputError(
                f"{where}: frame_times must hold one time per frame label 0..{need - 1} "
                f"(at least {need} values), got {times.size}"
            )
        if np.any(np.diff(times) <= 0):
            raise checks.InputError(f"{where}: frame_times must be strictly increasing")
        times = times[tracks.frame]
    within = np.ones(times.size - 1, dtype=bool)
    within[tracks.offsets[1:-1] - 1] = False
    if np.any(np.diff(times)[within] <= 0):
        raise checks.InputError(
            f"{where}: the tracks' sample times must increase strictly along each track "
            "(pass frame_times to set them per frame)"
        )
    return times


def _time_clock(tracks: Tracks, times: np.ndarray, edges: np.ndarray, group, groups: int):
    return _time_sums(
        tracks.positions,
        tracks.offsets,
        np.ascontiguousarray(times),
        edges,
        np.ascontiguousarray(group, dtype=np.int64),
        groups,
    )


def mean_squared_displacement(
    tracks, *, max_lag: int | None = None, frame_times=None, lag_edges=None
) -> MeanSquaredDisplacement:
    """x and z MSDs against frame lag or, with ``lag_edges``, against time lag (Fig. 3).

    ``tracks`` is a ``Tracks`` (gaps allowed) or a sequence of (n_i, 2) arrays sampled in
    consecutive frames. Frame clock: lags 1..``max_lag`` frames (default: the longest
    track's span - 1), every pair of samples of a track at that frame difference; a lag no
    pair reaches has NaN MSD and 0 pairs. Time clock: ``lag_edges`` (B + 1,), time lags >= 0,
    strictly increasing; pairs binned by time difference into [e_b, e_{b+1}), ``lags`` the mean
    time lag of each bin's pairs (NaN, with NaN MSD, for an empty bin). The sample times are
    ``frame_times[tracks.frame]`` when ``frame_times`` (one time per frame label, strictly
    increasing) is given, else the tracks' own ``time``.
    """
    where = "mean_squared_displacement"
    tracks = as_tracks(tracks)
    if lag_edges is None:
        if frame_times is not None:
            raise checks.InputError(
                f"{where}: frame_times sets the time clock, which needs lag_edges (time-lag "
                "bin edges); without them the lags are frames"
            )
        longest = int(tracks.spans.max())
        if max_lag is None:
            max_lag = longest - 1
        if not isinstance(max_lag, int | np.integer) or not 1 <= max_lag < longest:
            raise checks.InputError(f"{where}: max_lag must be an integer in [1, {longest - 1}]")
        lags = np.arange(1, max_lag + 1)
        sums, pairs = displacement_sums(tracks, lags)
        sums, pairs = sums.sum(axis=0), pairs.sum(axis=0)
    else:
        if max_lag is not None:
            raise checks.InputError(
                f"{where}: max_lag is a frame lag; with lag_edges the bins set lags"
            )
        edges = _lag_edges(where, lag_edges)
        times = _sample_times(where, tracks, frame_times)
        sums, pairs, lag_sums = _time_clock(tracks, times, edges, np.zeros(tracks.count), 1)
        sums, pairs = sums[0], pairs[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            lags = lag_sums[0] / pairs
    with np.errstate(invalid="ignore", divide="ignore"):
        return MeanSquaredDisplacement(lags, sums / pairs[:, None], pairs)


@dataclass(frozen=True)
class MSDExponentFit:
    """<r^2> = A lag^alpha fitted in log-log over a lag range, with a confidence interval.

    ``interval`` is NaN where it cannot be estimated, and ``exponent`` and ``prefactor`` too
    for a component that does not move; ``note`` says why ("" when nothing is amiss).
    """

    exponent: np.ndarray  # (2,) alpha for x and z
    interval: np.ndarray  # (2, 2) [component, (low, high)]
    prefactor: np.ndarray  # (2,) A, in length^2 at a lag of 1 frame (frames) or 1 time unit
    lag_range: tuple[int, int] | None  # frame clock: the frame lags asked for (inclusive)
    time_range: tuple[float, float] | None  # time clock: the time lags asked for
    lags: np.ndarray  # the lags fitted: frames, or the mean time lag of each bin
    unit: str  # "runs" or "tracks": the independent unit of the interval
    units: int
    method: str  # "jackknife t": delete-one-unit jackknife, t quantile on units - 1 dof
    confidence: float
    note: str
    # (units, 2): the exponent refitted without each unit (NaN where no interval was made),
    # and that unit's run label (runs) or track index (tracks): for paired comparisons
    replicates: np.ndarray = field(repr=False, default_factory=lambda: np.empty((0, 2)))
    unit_labels: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0, int))


def default_fit_range(tracks: Tracks) -> tuple[int, int]:
    """Frame lags 10 .. a quarter of the median track span (at least 20).

    The start skips the first decade of lags: at 0.01 d per frame that is the first 0.1 d of
    drop, where grains still move ballistically between contacts (local exponent near 2) and
    the sampling's own noise weighs most. The end keeps lags that most tracks still cover.
    """
    return 10, max(20, int(np.median(tracks.spans)) // 4)


def _slopes(log_lag: np.ndarray, log_msd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares slopes and intercepts along the last axis (log_lag broadcasts)."""
    mean_lag = log_lag.mean(axis=-1, keepdims=True)
    centred = log_lag - mean_lag
    slope = (log_msd * centred).sum(axis=-1) / (centred**2).sum(axis=-1)
    return slope, log_msd.mean(axis=-1) - slope * mean_lag[..., 0]


def _estimates(sums, pairs, lag_sums, *, leave_one_out: bool = False):
    """Slope and intercept of the MSD pooled over all units (arrays (1,)), or (U,) with each
    unit left out in turn (the totals less that unit: O(U L), not a U x U weight matrix)."""
    totals = [a.sum(axis=0, keepdims=True) for a in (sums, pairs, lag_sums)]
    if leave_one_out:
        totals = [total - a for total, a in zip(totals, (sums, pairs, lag_sums), strict=True)]
    pooled_sums, pooled_pairs, pooled_lags = totals
    with np.errstate(divide="ignore", invalid="ignore"):
        return _slopes(np.log(pooled_lags / pooled_pairs), np.log(pooled_sums / pooled_pairs))


def _frame_range(where: str, tracks: Tracks, lag_range) -> tuple[int, int]:
    low, high = default_fit_range(tracks) if lag_range is None else lag_range
    low = checks.integer(where, "lag_range[0]", low, 1)
    high = checks.integer(where, "lag_range[1]", high, 1)
    longest = int(tracks.spans.max())
    if not low < high < longest:
        raise checks.InputError(
            f"{where}: lag_range (frames) must satisfy 1 <= low < high < {longest} (the "
            f"longest track's span), got {(low, high)}"
        )
    return low, high


def fit_msd_exponent(
    tracks,
    *,
    lag_range: tuple[int, int] | None = None,
    time_range: tuple[float, float] | None = None,
    frame_times=None,
    points: int = 20,
    confidence: float = 0.95,
) -> MSDExponentFit:
    """Exponent alpha of <x^2>, <z^2> ~ lag^alpha by least squares in log-log (Fig. 3).

    Frame clock (default): ``points`` log-spaced integer frame lags in ``lag_range`` (two
    integers, inclusive; default ``default_fit_range``). Time clock: ``time_range`` (low,
    high), 0 < low < high in the sample times' unit, cut into ``points`` log-spaced bins
    (``mean_squared_displacement`` with those ``lag_edges``; ``frame_times`` as there), each
    fitted at its pairs' mean time lag. Give at most one of the two ranges. Lags (bins) no
    pair reaches are left out of the fit.

    The interval is the delete-one-unit jackknife over the independent unit, whole runs when
    the tracks come from several and single tracks otherwise: each replicate re-pools the MSD
    sums of the other units and refits, and the interval is the exponent +- t_{U-1} times the
    jackknife standard error. Coverage on exact fBm is in docs/analysis.md: 0.94-0.96 over 5
    to 20 runs and 0.91-0.96 over 5 to 100 tracks of one run, where the percentile bootstrap
    of tracks used before covered 0.78 with 5 tracks.
    """
    where = "fit_msd_exponent"
    tracks = as_tracks(tracks)
    confidence = checks.real(where, "confidence", confidence)
    if not 0.0 < confidence < 1.0:
        raise checks.InputError(f"{where}: confidence must lie in (0, 1), got {confidence}")
    points = checks.integer(where, "points", points, 2)
    runs = np.unique(tracks.run)
    if runs.size > 1:
        unit, label, unit_labels = "runs", np.searchsorted(runs, tracks.run), runs
    else:
        unit, label = "tracks", np.arange(tracks.count)
        unit_labels = label
    units = int(label.max()) + 1
    if time_range is None:
        if frame_times is not None:
            raise checks.InputError(
                f"{where}: frame_times sets the time clock, which needs time_range"
            )
        low, high = _frame_range(where, tracks, lag_range)
        lags = np.unique(np.round(np.geomspace(low, high, points)).astype(np.int64))
        track_sums, track_pairs = displacement_sums(tracks, lags)
        sums = np.zeros((units, lags.size, 2))
        np.add.at(sums, label, track_sums)
        pairs = np.zeros((units, lags.size))
        np.add.at(pairs, label, track_pairs)
        lag_sums = pairs * lags
        fitted_lags = lags
        ranges = {"lag_range": (low, high), "time_range": None}
    else:
        if lag_range is not None:
            raise checks.InputError(
                f"{where}: give lag_range (frames) or time_range (time), not both"
            )
        low, high = (
            checks.positive(where, f"time_range[{i}]", v) for i, v in enumerate(time_range)
        )
        if not low < high:
            raise checks.InputError(
                f"{where}: time_range must satisfy 0 < low < high, got {time_range}"
            )
        times = _sample_times(where, tracks, frame_times)
        edges = np.geomspace(low, high, points + 1)
        sums, pairs, lag_sums = _time_clock(tracks, times, edges, label, units)
        pairs = pairs.astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            fitted_lags = lag_sums.sum(axis=0) / pairs.sum(axis=0)
        ranges = {"lag_range": None, "time_range": (low, high)}
    fitted = pairs.sum(axis=0) > 0
    sums, pairs, lag_sums = sums[:, fitted], pairs[:, fitted], lag_sums[:, fitted]
    fitted_lags = fitted_lags[fitted]
    if fitted.sum() < 2:
        raise checks.InputError(f"{where}: fewer than 2 of the fitted lags have a pair of samples")
    notes = []
    exponent, prefactor, interval = np.full(2, np.nan), np.full(2, np.nan), np.full((2, 2), np.nan)
    all_replicates = np.full((units, 2), np.nan)
    starts = tracks.offsets[:-1]
    for component, axis in enumerate("xz"):
        msd = sums[:, :, component]
        values = tracks.positions[:, component]
        # Exactly constant, not "tiny": centring leaves rounding residues of ~1e-16 relative.
        if np.all(np.maximum.reduceat(values, starts) == np.minimum.reduceat(values, starts)):
            notes.append(f"{axis} does not move in any track: no exponent")
            continue
        if np.any(msd.sum(axis=0) <= 0):
            notes.append(f"{axis}: the MSD is not positive at some fitted lag: no exponent")
            continue
        slope, intercept = _estimates(msd, pairs, lag_sums)
        exponent[component], prefactor[component] = slope[0], math.exp(intercept[0])
        if units < 2:
            notes.append(f"{axis}: one {unit[:-1]} only, no spread to estimate an interval from")
            continue
        replicates, _ = _estimates(msd, pairs, lag_sums, leave_one_out=True)
        if not np.all(np.isfinite(replicates)):
            # a unit left out leaves a fitted lag with no pair, or with no motion at all
            cause = "has pairs from" if np.any(pairs.sum(axis=0) - pairs <= 0) else "moves in"
            notes.append(f"{axis}: a fitted lag {cause} one {unit[:-1]} only: no interval")
            continue
        all_replicates[:, component] = replicates
        half = jackknife_half_width(replicates, confidence)
        interval[component] = slope[0] - half, slope[0] + half
    return MSDExponentFit(
        exponent,
        interval,
        prefactor,
        lags=fitted_lags,
        unit=unit,
        units=units,
        method="jackknife t",
        confidence=confidence,
        note="; ".join(notes),
        replicates=all_replicates,
        unit_labels=np.asarray(unit_labels),
        **ranges,
    )
