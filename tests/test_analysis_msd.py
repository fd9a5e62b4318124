"""MSD and its exponent against direct sums, trackpy, and exact synthetic tracks."""

import dataclasses
import warnings

import numpy as np
import pytest
from scipy import stats

from dem.analysis import Tracks, fit_msd_exponent, mean_squared_displacement
from dem.analysis.msd import displacement_sums
from dem.analysis.synthetic import fractional_brownian_tracks


def _direct(tracks, max_lag):
    sums, pairs = np.zeros((max_lag, 2)), np.zeros(max_lag)
    for track in tracks:
        for lag in range(1, min(max_lag, len(track) - 1) + 1):
            step = track[lag:] - track[:-lag]
            sums[lag - 1] += (step**2).sum(axis=0)
            pairs[lag - 1] += len(step)
    return sums / pairs[:, None], pairs


def _gapped_walks(rng, count, offset=(30.0, 80.0)):
    """Random walks of 2-90 samples with 0-3 missed frames each, far from the origin."""
    positions, frames = [], []
    for n in rng.integers(2, 90, count):
        gaps = int(rng.integers(0, 4))
        frames.append(np.sort(rng.choice(n + gaps, n, replace=False)) + int(rng.integers(0, 5)))
        positions.append(rng.normal(size=(n, 2)).cumsum(0) + np.array(offset))
    return positions, frames


def _pairs_of(positions, frames, times=None):
    """Every pair i < j of every track: (squared displacement (P, 2), frame lag, time lag)."""
    squares, frame_lags, time_lags = [], [], []
    for p, f in zip(positions, frames, strict=True):
        i, j = np.triu_indices(len(f), 1)
        squares.append((p[j] - p[i]) ** 2)
        frame_lags.append(f[j] - f[i])
        if times is not None:
            time_lags.append(times[f[j]] - times[f[i]])
    time_lags = np.concatenate(time_lags) if times is not None else None
    return np.concatenate(squares), np.concatenate(frame_lags), time_lags


def test_matches_the_direct_sum_over_all_pairs():
    rng = np.random.default_rng(10)
    # Offset tracks (far from the origin) check the centring against cancellation.
    tracks = [
        rng.normal(size=(n, 2)).cumsum(0) + np.array([30.0, 80.0]) for n in rng.integers(2, 90, 40)
    ]
    result = mean_squared_displacement(tracks, max_lag=60)
    msd, pairs = _direct(tracks, 60)
    np.testing.assert_array_equal(result.lags, np.arange(1, 61))
    np.testing.assert_array_equal(result.pairs, pairs)
    np.testing.assert_allclose(result.msd, msd, rtol=1e-10)


def test_gapped_tracks_pair_samples_by_frame_difference():
    rng = np.random.default_rng(20)
    positions, frames = _gapped_walks(rng, 60)
    tracks = Tracks.from_arrays(positions, frames=frames)
    assert np.any(tracks.spans > tracks.lengths) and np.any(tracks.spans == tracks.lengths)
    result = mean_squared_displacement(tracks)
    squares, lag, _ = _pairs_of(positions, frames)
    np.testing.assert_array_equal(result.lags, np.arange(1, tracks.spans.max()))
    np.testing.assert_array_equal(
        result.pairs, np.bincount(lag, minlength=result.lags.size + 1)[1:]
    )
    for component in range(2):
        sums = np.bincount(lag, squares[:, component], minlength=result.lags.size + 1)[1:]
        reached = result.pairs > 0
        np.testing.assert_allclose(
            result.msd[reached, component], sums[reached] / result.pairs[reached], rtol=1e-10
        )
        assert np.all(np.isnan(result.msd[~reached, component]))


def test_gapped_tracks_match_trackpy_imsd():
    trackpy = pytest.importorskip("trackpy")
    pandas = pytest.importorskip("pandas")
    rng = np.random.default_rng(21)
    positions, frames = _gapped_walks(rng, 25)
    stacked = np.concatenate(positions)
    table = pandas.DataFrame(
        {
            "x": stacked[:, 0],
            "y": stacked[:, 1],
            "frame": np.concatenate(frames),
            "particle": np.repeat(np.arange(25), [len(p) for p in positions]),
        }
    )
    lags = np.arange(1, 41)
    sums, pairs = displacement_sums(Tracks.from_arrays(positions, frames=frames), lags)
    with np.errstate(invalid="ignore"):
        ours = sums / pairs[..., None]
    for component, column in enumerate(("<x^2>", "<y^2>")):
        with warnings.catch_warnings():  # trackpy's nanmean where no pair; pandas deprecations
            warnings.simplefilter("ignore")
            theirs = trackpy.imsd(table, 1.0, 1.0, max_lagtime=40, statistic=column).to_numpy().T
        # trackpy's gapped path differences positions directly (no FFT): agreement to rounding.
        np.testing.assert_array_equal(np.isnan(theirs), pairs == 0)
        np.testing.assert_allclose(ours[..., component], theirs, rtol=1e-11)


def test_equal_gap_free_tracks_match_trackpy_emsd():
    trackpy = pytest.importorskip("trackpy")
    pandas = pytest.importorskip("pandas")
    rng = np.random.default_rng(22)
    # Near the origin: trackpy's FFT path does not centre tracks (on these tracks 2e-12
    # relative 80 d away, against 2e-14 here).
    # emsd weights each track by an effective number of measurements that depends only on
    # the length and lag, so for equal gap-free tracks it equals the pair-weighted MSD.
    positions = [rng.normal(size=(100, 2)).cumsum(0) for _ in range(20)]
    stacked = np.concatenate(positions)
    table = pandas.DataFrame(
        {
            "x": stacked[:, 0],
            "y": stacked[:, 1],
            "frame": np.tile(np.arange(100), 20),
            "particle": np.repeat(np.arange(20), 100),
        }
    )
    with warnings.catch_warnings():  # trackpy's use of APIs pandas deprecates
        warnings.simplefilter("ignore")
        theirs = trackpy.emsd(table, 1.0, 1.0, max_lagtime=40, detail=True)
    ours = mean_squared_displacement(positions, max_lag=40)
    np.testing.assert_allclose(ours.msd[:, 0], theirs["<x^2>"].to_numpy(), rtol=1e-12)
    np.testing.assert_allclose(ours.msd[:, 1], theirs["<y^2>"].to_numpy(), rtol=1e-12)


def test_default_max_lag_is_the_longest_track():
    tracks = [np.zeros((5, 2)), np.arange(14.0).reshape(7, 2)]
    result = mean_squared_displacement(tracks)
    assert result.lags[-1] == 6
    # Only the second track has a pair at lag 6: (x, z) moves by (12, 12).
    np.testing.assert_allclose(result.msd[-1], [144.0, 144.0])


def test_time_clock_matches_the_direct_binned_sum():
    rng = np.random.default_rng(30)
    positions, frames = _gapped_walks(rng, 50)
    frame_times = np.cumsum(rng.uniform(0.05, 2.0, 100))
    edges = np.array([0.0, 0.3, 1.0, 2.5, 6.0, 15.0, 40.0, 100.0])
    result = mean_squared_displacement(
        Tracks.from_arrays(positions, frames=frames), frame_times=frame_times, lag_edges=edges
    )
    squares, _, lag = _pairs_of(positions, frames, frame_times)
    bin_of = np.digitize(lag, edges) - 1
    inside = (bin_of >= 0) & (bin_of < edges.size - 1)
    bins = edges.size - 1
    pairs = np.bincount(bin_of[inside], minlength=bins)
    np.testing.assert_array_equal(result.pairs, pairs)
    mean_lag = np.bincount(bin_of[inside], lag[inside], minlength=bins) / pairs
    np.testing.assert_allclose(result.lags, mean_lag, rtol=1e-12)
    for component in range(2):
        sums = np.bincount(bin_of[inside], squares[inside, component], minlength=bins)
        np.testing.assert_allclose(result.msd[:, component], sums / pairs, rtol=1e-10)


def _irregular_times(rng, frames):
    return np.cumsum(rng.exponential(1.0, frames)) + 3.0


def test_frame_times_of_one_run_are_refused_for_several():
    # run 1's frame labels are shifted by the frames per run: a shared frame_times gave its
    # pairs the times of frames it never had (mean lag 12 for two identical runs whose lag
    # is 7; issue 16 review). The tracks' own times are right for every run
    times = np.cumsum(np.arange(1, 101.0))
    track = np.column_stack([np.arange(5.0), np.zeros(5)])
    tracks = Tracks.from_arrays([track, track], frame_times=times, runs=[0, 1])
    one = Tracks.from_arrays([track], frame_times=times)
    lags = mean_squared_displacement(tracks, lag_edges=[0.5, 1000.0]).lags
    assert lags == pytest.approx([7.0]) and lags == pytest.approx(
        mean_squared_displacement(one, lag_edges=[0.5, 1000.0], frame_times=times).lags
    )
    with pytest.raises(ValueError, match=r"frame_times labels the frames of run 0; .* 2 runs"):
        mean_squared_displacement(tracks, lag_edges=[0.5, 1000.0], frame_times=times)
    with pytest.raises(ValueError, match=r"frame_times labels the frames of run 0"):
        fit_msd_exponent(tracks, time_range=(1.0, 10.0), frame_times=times)
    # one run labelled 1 alone has its labels shifted too: a time table long enough gave it
    # other frames' times in silence (mean lag 2.660 for 2.667; a review, 2026-12-25)
    lone = Tracks.from_arrays([track], frame_times=times, runs=[1])
    assert mean_squared_displacement(lone, lag_edges=[0.5, 1000.0]).lags == pytest.approx([7.0])
    with pytest.raises(ValueError, match=r"these tracks come from run 1 \(not run 0\)"):
        mean_squared_displacement(lone, lag_edges=[0.5, 1000.0], frame_times=times)


def test_time_clock_brownian_is_two_d_tau():
    rng = np.random.default_rng(31)
    diffusion, frame_times = 0.25, _irregular_times(rng, 400)
    positions, frames = [], []
    for n in rng.integers(50, 300, 200):
        f = np.sort(rng.choice(400, n, replace=False))  # irregular gaps, irregular times
        steps = np.sqrt(2 * diffusion * np.diff(frame_times[f]))[:, None] * rng.normal(
            size=(n - 1, 2)
        )
        positions.append(np.vstack([np.zeros((1, 2)), steps.cumsum(0)]))
        frames.append(f)
    edges = np.geomspace(0.5, 200.0, 16)
    result = mean_squared_displacement(
        Tracks.from_arrays(positions, frames=frames), frame_times=frame_times, lag_edges=edges
    )
    # E (x_j - x_i)^2 = 2 D (t_j - t_i) per pair: linear, so a bin's mean is 2 D times its
    # mean time lag exactly. Standard error from the scatter between independent tracks:
    per_track = [
        mean_squared_displacement([p], frame_times=frame_times[f], lag_edges=edges)
        for p, f in zip(positions, frames, strict=True)
    ]
    track_sums = np.array([np.nan_to_num(r.msd) * r.pairs[:, None] for r in per_track])
    track_pairs = np.array([r.pairs for r in per_track])
    residual = track_sums - result.msd[None] * track_pairs[..., None]
    error = np.sqrt((residual**2).sum(0)) / result.pairs[:, None]
    exact = 2 * diffusion * result.lags[:, None]
    assert np.all(np.abs(result.msd - exact) < 4 * error)
    np.testing.assert_array_equal(track_pairs.sum(0), result.pairs)


def test_time_clock_ballistic_is_sigma_squared_tau_squared():
    rng = np.random.default_rng(32)
    # Times on an irregular subset of a grid of step h: every time lag is a multiple m h, and
    # bins [(m - 1/2) h, (m + 1/2) h) hold one lag each. Speeds +-sigma: v^2 = sigma^2 exactly.
    h, sigma = 0.125, np.array([0.3, 1.7])
    frame_times = h * np.sort(rng.choice(400, 120, replace=False)).astype(float)
    positions = []
    for _ in range(30):
        velocity = sigma * rng.choice([-1.0, 1.0], size=2)
        positions.append(frame_times[:, None] * velocity + rng.normal(size=2) * 50)
    edges = h * (np.arange(1, 60) - 0.5)
    result = mean_squared_displacement(positions, frame_times=frame_times, lag_edges=edges)
    reached = result.pairs > 0
    tau = h * np.arange(1, 59)[reached]
    np.testing.assert_allclose(result.lags[reached], tau, rtol=1e-12)
    np.testing.assert_allclose(result.msd[reached], sigma**2 * tau[:, None] ** 2, rtol=1e-9)
    assert np.all(np.isnan(result.msd[~reached])) and np.all(np.isnan(result.lags[~reached]))


@pytest.mark.parametrize("alpha", [1.0, 1.33, 1.5, 1.6])
def test_fbm_msd_and_exponent(alpha):
    rng = np.random.default_rng(int(alpha * 100))
    lengths = rng.integers(100, 600, 300)
    tracks = fractional_brownian_tracks(lengths, alpha, rng, scale=0.01)
    result = mean_squared_displacement(tracks, max_lag=50)
    # E[(B(t+k) - B(t))^2] = scale^2 k^alpha exactly: the estimator is unbiased at every lag.
    # Its standard error from the scatter between (independent) tracks, lag by lag:
    per_track = np.array([[((t[k:] - t[:-k]) ** 2).sum(0) for k in range(1, 51)] for t in tracks])
    pairs = np.clip(lengths[:, None] - np.arange(1, 51)[None, :], 0, None)
    residual = per_track - result.msd[None] * pairs[..., None]
    error = np.sqrt((residual**2).sum(0)) / pairs.sum(0)[:, None]
    exact = 1e-4 * result.lags[:, None] ** alpha
    assert np.all(np.abs(result.msd - exact) < 4 * error)
    fit = fit_msd_exponent(tracks)
    assert fit.unit == "tracks" and fit.units == 300 and fit.method == "jackknife t"
    assert fit.note == ""
    for component in range(2):
        low, high = fit.interval[component]
        # Within two half-widths of the 95 % interval (about 4 sigma): 8 such checks here.
        assert abs(fit.exponent[component] - alpha) < (high - low)
        assert low < fit.exponent[component] < high and high - low < 0.15
    np.testing.assert_allclose(fit.prefactor, 1e-4, rtol=0.2)


def test_time_clock_fit_of_fbm_at_irregular_times():
    rng = np.random.default_rng(33)
    alpha, scale = 1.5, 0.01
    # Exact fBm on a grid of 1200 frames of 0.1 time units, kept at 400 irregular frames.
    kept = np.sort(rng.choice(1200, 400, replace=False))
    fine = fractional_brownian_tracks(np.full(300, 1200), alpha, rng, scale=scale)
    frame_times = 0.1 * kept
    tracks = [t[kept] for t in fine]
    fit = fit_msd_exponent(tracks, time_range=(2.0, 20.0), frame_times=frame_times)
    assert fit.lag_range is None and fit.time_range == (2.0, 20.0)
    assert fit.lags.size == 20 and 2.0 < fit.lags[0] < fit.lags[-1] < 20.0
    for component in range(2):
        low, high = fit.interval[component]
        assert abs(fit.exponent[component] - alpha) < (high - low)
    # <r^2> = scale^2 (t / 0.1)^alpha: the prefactor at one time unit is scale^2 10^alpha.
    np.testing.assert_allclose(fit.prefactor, scale**2 * 10**alpha, rtol=0.2)


def _runs_of_fbm(rng, runs, per_run, alpha):
    lengths = rng.integers(100, 300, runs * per_run)
    tracks = fractional_brownian_tracks(lengths, alpha, rng)
    return tracks, np.repeat(np.arange(runs), per_run)


def test_interval_over_runs_is_the_delete_one_run_jackknife_t():
    rng = np.random.default_rng(11)
    tracks, runs = _runs_of_fbm(rng, 6, 10, 1.33)
    fit = fit_msd_exponent(Tracks.from_arrays(tracks, runs=runs))
    assert fit.unit == "runs" and fit.units == 6 and fit.method == "jackknife t"
    # Independent path: refit from scratch with each run left out.
    replicates = []
    for left_out in range(6):
        rest = [t for t, r in zip(tracks, runs, strict=True) if r != left_out]
        again = fit_msd_exponent(
            Tracks.from_arrays(rest, runs=runs[runs != left_out]),
            lag_range=fit.lag_range,
        )
        replicates.append(again.exponent)
    replicates = np.array(replicates)
    error = np.sqrt(5 / 6 * ((replicates - replicates.mean(0)) ** 2).sum(0))
    half = stats.t.ppf(0.975, 5) * error
    np.testing.assert_allclose(fit.interval[:, 0], fit.exponent - half, rtol=1e-12)
    np.testing.assert_allclose(fit.interval[:, 1], fit.exponent + half, rtol=1e-12)
    # the replicates themselves, by run label (paired comparisons use them)
    np.testing.assert_allclose(fit.replicates, replicates, rtol=1e-12)
    assert list(fit.unit_labels) == list(range(6))


@pytest.mark.parametrize(
    ("runs", "per_run", "datasets", "least", "seed"),
    [
        # 5 runs x 8 tracks. Measured on this case (400 repeats): 0.95 for the jackknife t,
        # 0.82 for the percentile bootstrap over runs it replaced. At least 134 of 150: a
        # method covering 0.95 fails that with probability 0.14 %, one covering 0.82 passes
        # with 0.95 %.
        (5, 8, 150, 134, 12),
        # one run of 5 tracks: 281 of 300 covered. benchmarks/msd_intervals.py (1000 repeats):
        # 0.91 for the jackknife t, 0.78 for the percentile bootstrap of tracks it replaced
        # (issue 16 review: and nothing warned). At least 255: a method covering 0.91 fails
        # that with probability 0.01 %, one covering 0.78 passes with 0.1 %.
        (1, 5, 300, 255, 15),
    ],
)
def test_interval_covers(runs, per_run, datasets, least, seed):
    rng = np.random.default_rng(seed)
    covered = 0
    for _ in range(datasets):
        tracks, labels = _runs_of_fbm(rng, runs, per_run, 1.33)
        fit = fit_msd_exponent(Tracks.from_arrays(tracks, runs=labels), lag_range=(5, 40))
        assert fit.unit == ("runs" if runs > 1 else "tracks")
        covered += fit.interval[0, 0] < 1.33 < fit.interval[0, 1]
    assert covered >= least


def test_interval_over_the_tracks_of_one_run_is_the_delete_one_track_jackknife_t():
    # one run (a camera table's default): the unit is the track
    rng = np.random.default_rng(16)
    tracks = fractional_brownian_tracks(rng.integers(100, 300, 7), 1.5, rng)
    fit = fit_msd_exponent(tracks, lag_range=(5, 40))
    assert fit.unit == "tracks" and fit.units == 7 and fit.method == "jackknife t"
    replicates = np.array([
        fit_msd_exponent(tracks[:i] + tracks[i + 1:], lag_range=(5, 40)).exponent
        for i in range(7)
    ])  # fmt: skip
    error = np.sqrt(6 / 7 * ((replicates - replicates.mean(0)) ** 2).sum(0))
    half = stats.t.ppf(0.975, 6) * error
    np.testing.assert_allclose(fit.interval[:, 0], fit.exponent - half, rtol=1e-12)
    np.testing.assert_allclose(fit.interval[:, 1], fit.exponent + half, rtol=1e-12)


def test_one_track_has_no_interval_and_says_why():
    rng = np.random.default_rng(13)
    fit = fit_msd_exponent(fractional_brownian_tracks([2000], 1.0, rng))
    assert np.all(np.isfinite(fit.exponent)) and np.all(np.isnan(fit.interval))
    assert "one track only" in fit.note


def test_a_component_that_moves_in_one_track_only_says_so():
    # z constant in every track but one: the replicate without it has no motion in z; the
    # note blamed the pairs ("a fitted lag has pairs from one track only") though every lag
    # has pairs from all 6 (a review, 2026-12-25)
    paths = fractional_brownian_tracks(np.full(6, 300), 1.0, np.random.default_rng(4))
    tracks = [np.column_stack([t[:, 0], t[:, 1] if i == 0 else np.full(len(t), 2.0)])
              for i, t in enumerate(paths)]  # fmt: skip
    fit = fit_msd_exponent(tracks)
    assert np.all(np.isfinite(fit.interval[0])) and np.all(np.isnan(fit.interval[1]))
    assert "z: a fitted lag moves in one track only: no interval" in fit.note
    assert "pairs from" not in fit.note


def test_a_component_that_never_moves_has_no_exponent_and_says_why():
    rng = np.random.default_rng(14)
    tracks = fractional_brownian_tracks(np.full(40, 200), 1.0, rng)
    # 3.1 is not a binary fraction: centring leaves residues of ~1e-16, not exact zeros.
    flat = [np.column_stack([t[:, 0], np.full(len(t), 3.1)]) for t in tracks]
    fit = fit_msd_exponent(flat)
    assert np.isfinite(fit.exponent[0]) and np.all(np.isfinite(fit.interval[0]))
    assert np.isnan(fit.exponent[1]) and np.all(np.isnan(fit.interval[1]))
    assert "z does not move in any track" in fit.note


def test_fit_range_is_an_argument_and_checked():
    rng = np.random.default_rng(12)
    tracks = fractional_brownian_tracks(np.full(20, 100), 1.0, rng)
    fit = fit_msd_exponent(tracks, lag_range=(2, 30), points=5)
    assert fit.lag_range == (2, 30) and fit.lags[0] == 2 and fit.lags[-1] == 30
    # One rule: integer frame lags, both ends fitted.
    fit = fit_msd_exponent(tracks, lag_range=(2, 10), points=50)
    assert fit.lag_range == (2, 10)
    np.testing.assert_array_equal(fit.lags, np.arange(2, 11))
    with pytest.raises(TypeError, match=r"lag_range\[0\] must be an integer"):
        fit_msd_exponent(tracks, lag_range=(1.5, 9.5))
    with pytest.raises(ValueError, match="lag_range"):
        fit_msd_exponent(tracks, lag_range=(10, 100))
    with pytest.raises(ValueError, match="not both"):
        fit_msd_exponent(tracks, lag_range=(2, 10), time_range=(2.0, 10.0))
    with pytest.raises(ValueError, match=r"time_range\[0\] must be finite and > 0"):
        fit_msd_exponent(tracks, time_range=(0.0, 10.0))
    with pytest.raises(ValueError, match="0 < low < high"):
        fit_msd_exponent(tracks, time_range=(10.0, 2.0))
    with pytest.raises(ValueError, match="needs time_range"):
        fit_msd_exponent(tracks, frame_times=np.arange(100.0))


def test_bad_tracks_are_rejected():
    with pytest.raises(ValueError, match="track 1 must be"):
        mean_squared_displacement([np.zeros((3, 2)), np.zeros((1, 2))])
    with pytest.raises(ValueError, match="max_lag"):
        mean_squared_displacement([np.zeros((3, 2))], max_lag=3)
    with pytest.raises(ValueError, match="finite"):
        mean_squared_displacement([np.full((3, 2), np.nan)])


def test_bad_time_clock_input_is_rejected():
    tracks = [np.arange(10.0).reshape(5, 2), np.ones((3, 2))]
    times = np.arange(5.0)
    for edges in ([-1.0, 1.0, 2.0], [0.0, 2.0, 2.0], [3.0, 1.0], [1.0]):
        with pytest.raises(ValueError, match="lag_edges must be at least 2 time lags >= 0"):
            mean_squared_displacement(tracks, frame_times=times, lag_edges=edges)
    with pytest.raises(ValueError, match=r"frame_times must hold one time per frame label 0..4"):
        mean_squared_displacement(tracks, frame_times=times[:4], lag_edges=[0.0, 1.0])
    with pytest.raises(ValueError, match="frame_times must be strictly increasing"):
        mean_squared_displacement(tracks, frame_times=[0, 1, 1, 2, 3.0], lag_edges=[0.0, 1.0])
    with pytest.raises(ValueError, match="frame_times must be finite"):
        mean_squared_displacement(tracks, frame_times=[0, 1, np.nan, 2, 3], lag_edges=[0, 1])
    with pytest.raises(ValueError, match="needs lag_edges"):
        mean_squared_displacement(tracks, frame_times=times)
    with pytest.raises(ValueError, match="max_lag"):
        mean_squared_displacement(tracks, max_lag=2, lag_edges=[0.0, 1.0])
    # from_arrays refuses such frame_times itself; tracks built otherwise meet the MSD's check
    stalled = dataclasses.replace(
        Tracks.from_arrays(tracks), time=np.array([0.0, 1.0, 1.0, 2.0, 3.0, 0.0, 1.0, 1.0])
    )
    with pytest.raises(ValueError, match="sample times must increase strictly along each track"):
        mean_squared_displacement(stalled, lag_edges=[0.0, 1.0])
