"""The report's q interval over runs: as wide as the profile interval when runs are alike,
wider when they are not (the runs, not the increments, are the independent units)."""

import math

import numpy as np
import pytest

from dem.analysis.report.statistics import _jackknife_q
from superstat import fit_qgaussian, qgaussian


def _runs(qs, size, rng):
    values = np.concatenate([qgaussian.rvs(q, size=size, random_state=rng) for q in qs])
    return values, np.repeat(np.arange(len(qs)), size)


def _widths(values, run):
    fit = fit_qgaussian(values, loc=0.0)
    (low, high), _ = _jackknife_q(values, run, np.unique(run), fit.q)
    assert low < fit.q < high
    return high - low, fit.q_interval[1] - fit.q_interval[0], (low, high)


def test_alike_runs_give_the_profile_width_and_cover_q():
    covered, ratios = 0, []
    for seed in range(8):
        values, run = _runs([1.5] * 6, 3000, np.random.default_rng(seed))
        jackknife, profile, (low, high) = _widths(values, run)
        ratios.append(jackknife / profile)
        covered += low < 1.5 < high
    # the jackknife's t_5 interval is a noisy width estimate around the profile's
    assert 0.6 < np.median(ratios) < 1.8
    assert covered >= 6  # 95 % nominal: 8 of 8 expected, 6 allows for the t interval's noise


def test_unlike_runs_widen_the_interval_beyond_the_profile():
    values, run = _runs([1.2, 1.35, 1.5, 1.65, 1.3, 1.55], 3000, np.random.default_rng(1))
    jackknife, profile, _ = _widths(values, run)
    assert jackknife > 3 * profile


def test_a_run_that_fits_no_q_gaussian_gives_no_interval():
    values = np.array([0.0] * 50 + [1.0] * 5 + list(np.linspace(-1, 1, 20)))
    run = np.array([0] * 55 + [1] * 20)
    # leaving out run 1 leaves values on two points: no q-Gaussian fits them
    interval, left = _jackknife_q(values, run, np.array([0, 1]), 1.5)
    assert np.all(np.isnan(interval)) and np.all(np.isnan(left))


@pytest.mark.parametrize("seed", [3])
def test_the_jackknife_matches_its_definition(seed):
    values, run = _runs([1.4, 1.5, 1.6], 2000, np.random.default_rng(seed))
    q = fit_qgaussian(values, loc=0.0).q
    left = np.array([fit_qgaussian(values[run != r], loc=0.0).q for r in range(3)])
    error = np.sqrt(2 / 3 * np.sum((left - left.mean()) ** 2))
    (low, high), replicates = _jackknife_q(values, run, np.arange(3), q)
    np.testing.assert_allclose(replicates, left, rtol=1e-12)
    assert high - q == pytest.approx(4.3026527297 * error, rel=1e-9)  # t_{0.975, 2}
    assert q - low == pytest.approx(high - q, rel=1e-12)


def test_becks_series_end_at_a_gap_and_at_a_dropped_increment():
    from dem.analysis import Tracks
    from dem.analysis.drift import frame_drift
    from dem.analysis.report import beck_series

    # track 0 is seen in frames 0-49, leaves the window and is seen again in 500-549; track 1
    # in 0-29 and 31-49 (a missed frame), track 2 in 500-549. Reading (b) drops the increments
    # of frames 29 and 30, where track 0's is the only one (no spread)
    rng = np.random.default_rng(3)
    frames = [np.r_[np.arange(50), np.arange(500, 550)], np.r_[np.arange(30), np.arange(31, 50)],
              np.arange(500, 550)]  # fmt: skip
    positions = [np.cumsum(rng.normal(size=(f.size, 2)), axis=0) for f in frames]
    # and a second run (9) of two tracks seen in frames 0-49
    frames += [np.arange(50)] * 2
    positions += [np.cumsum(rng.normal(size=(50, 2)), axis=0) for _ in range(2)]
    tracks = Tracks.from_arrays(positions, frames=frames, runs=[4, 4, 4, 9, 9])
    reading = frame_drift(tracks)
    series, runs = beck_series(tracks, reading)
    # tracks 0 and 1: increments from frames 0-28 and 31-48; track 0 and 2: 500-548
    by_run = sorted((int(r), len(p)) for p, r in zip(series, runs, strict=True))
    assert [length for run, length in by_run if run == 4] == [18, 18, 29, 29, 49, 49]
    assert [length for run, length in by_run if run == 9] == [49, 49]
    assert runs.size == len(series) and set(runs.tolist()) == {4, 9}
    assert sum(len(p) for p in series) == reading.displacement.shape[0]  # all >= 8 long
    # before, a series ended only where the track changed: track 0 was one of 96
    assert beck_series(tracks, reading, shortest=50)[0] == []


def test_a_readings_std_counts_the_degrees_of_freedom_its_drift_took():
    # 6 tracers a frame with unit-variance steps: reading b removes one mean a frame, so the
    # residuals' plain std is sqrt(5/6) of the step's (0.913); the reading's spread is 1
    from dem.analysis import Tracks
    from dem.analysis.drift import frame_drift
    from dem.analysis.report.statistics import _reading

    rng = np.random.default_rng(1)
    positions = np.cumsum(rng.standard_normal((6, 4001, 2)), axis=1)
    reading = frame_drift(Tracks.from_arrays(list(positions)))
    result = _reading("b", reading, np.random.default_rng(0))
    error = 1 / math.sqrt(2 * (24000 - 4000))  # the std's standard error
    assert result.std == pytest.approx([1.0, 1.0], abs=4 * error)
    assert np.std(reading.displacement, axis=0, ddof=1) == pytest.approx(
        [math.sqrt(5 / 6)] * 2, abs=4 * error
    )


def test_a_q_rows_n_is_every_increment_q_was_fitted_on(monkeypatch):
    # the Eq. 3.1 test takes a subsample (its own size beside), q every increment
    from dem.analysis import Tracks
    from dem.analysis.report import OutletData, outlet_statistics, statistics, table_rows

    monkeypatch.setattr(statistics, "SUBSAMPLE", 1000)
    rng = np.random.default_rng(5)
    positions = np.cumsum(rng.standard_t(3, size=(40, 101, 2)), axis=1)
    data = OutletData(label="tracks", outlet_width=None, scene_name=None, scene_key=None,
                      paper_case=None, summaries=None, tracks=Tracks.from_arrays(list(positions)),
                      resolution=None, time_unit=None)  # fmt: skip
    result = outlet_statistics(data, rng=np.random.default_rng(0))
    rows = [r for r in table_rows([result]) if " PDF, reading a" in r.quantity]
    assert [(r.n, r.pvalue_n) for r in rows] == [(4000, 1000)] * 2
    assert result.readings["a"].increments == 4000


def test_a_q_that_no_q_gaussian_fits_says_why_and_sparse_frames_and_a_changing_rate_are_noted():
    # three tracks: reading c divides each frame's 3 increments by their own std, which
    # bounds them: no q-Gaussian fits (the row read "nan [nan, nan]", "inconclusive")
    from dem.analysis.report import OutletData, outlet_statistics, table_rows
    from dem.analysis.tracks import Tracks

    rng = np.random.default_rng(0)
    positions = list(np.cumsum(rng.standard_t(3, size=(3, 200, 2)), axis=1))
    times = np.cumsum(1.02 ** np.arange(200))  # each frame interval 2 % longer than the last
    data = OutletData(label="tracks", outlet_width=None, scene_name=None, scene_key=None,
                      paper_case=None, summaries=None, resolution=None, time_unit="s",
                      tracks=Tracks.from_arrays(positions, frame_times=times))  # fmt: skip
    result = outlet_statistics(data, rng=np.random.default_rng(0))
    row = next(r for r in table_rows([result]) if r.quantity == "q of x PDF, reading c")
    assert row.label.startswith("- (no q: fit_qgaussian: the maximum-likelihood q lies on ")
    assert row.text.startswith("no q fitted; Eq. 3.1 p ") and "nan" not in row.text
    assert row.verdict is None
    assert any(n.startswith("reading (b) removes each frame's mean from a median of 3 ")
               for n in result.notes)  # fmt: skip
    # a table's time column may put another interval between each pair of frames: the frame
    # clock's lag is then no time lag, which the report's MSD note had said it was
    steps = np.diff(times)
    expected = (f"the frames do not come at a fixed rate: the tracks' times put "
                f"{steps.min():.3g} to {steps.max():.3g} s between consecutive frames, and "
                "depart by up to ")  # fmt: skip
    assert any(n.startswith(expected) for n in result.notes)


def test_positions_on_a_lattice_and_sparse_frames_are_noted():
    from dem.analysis import frame_drift
    from dem.analysis.report.statistics import _sampling_notes
    from dem.analysis.tracks import Tracks

    rng = np.random.default_rng(3)
    steps = qgaussian.rvs(1.5, scale=0.5, size=(40, 200, 2), random_state=rng)
    positions = np.cumsum(steps, axis=1)
    assert _sampling_notes(frame_drift(Tracks.from_arrays(list(positions)))) == []
    pixels = np.round(positions / 2.0)  # a pixel of 2: most one-frame steps round to 0
    notes = _sampling_notes(frame_drift(Tracks.from_arrays(list(pixels))))
    share = np.mean(np.diff(pixels, axis=1)[:, :, 0] == 0)
    expected = (f"x: {100 * share:.0f} % of the one-frame increments are exactly 0: positions "
                "on a lattice (whole pixels?), so q and the tails describe the rounding as "
                "much as the motion; sub-pixel positions are needed")  # fmt: skip
    assert notes[0] == expected
    assert notes[1].startswith("z: ") and len(notes) == 2
    sparse = _sampling_notes(frame_drift(Tracks.from_arrays(list(positions[:10]))))
    assert sparse == [sparse[0]] and "a median of 10 increments a frame" in sparse[0]


def test_a_fixed_rate_is_told_from_rounded_times_and_from_a_changing_rate():
    # the fixed-rate note's test (a note of the report, checked end to end above): 30 fps
    # written in whole ms (33 and 34 ms apart) is a fixed rate; 2 % longer each frame is not
    from dem.analysis.report.statistics import _rate_departure
    from dem.analysis.tracks import Tracks

    positions = list(np.zeros((3, 60, 2)))
    for times, fixed in ((np.arange(60) / 30, True), (np.round(np.arange(60) / 30, 3), True),
                         (np.cumsum(1.02 ** np.arange(60)), False)):  # fmt: skip
        departure = _rate_departure(Tracks.from_arrays(positions, frame_times=times))
        assert (departure < 0.5) == fixed


def test_an_msd_fit_s_own_note_reaches_the_report_s_notes():
    # a fit made, but without an interval: its note had stayed on the fit, and a level of the
    # fidelity study showed the exponent's interval as "not measured" with no reason
    from dem.analysis.report.statistics import _fit
    from dem.analysis.tracks import Tracks

    rng = np.random.default_rng(1)
    long = [np.cumsum(rng.standard_normal((60, 2)), axis=0) for _ in range(4)]
    short = [np.cumsum(rng.standard_normal((12, 2)), axis=0) for _ in range(4)]
    tracks = Tracks.from_arrays(long + short, runs=[0] * 4 + [1] * 4)
    notes = []
    fit = _fit(tracks, notes, "late", lag_range=(20, 40))  # lags run 1 never reaches
    assert np.all(np.isnan(fit.interval)) and fit.note
    assert notes == [f"MSD fit (late): {fit.note}"]
