"""The fidelity study: its levels, its reading of differences, and a small study end to end."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from dem.analysis.drift import frame_drift
from dem.analysis.msd import default_fit_range, fit_msd_exponent
from dem.analysis.synthetic import brownian_tracks_with_drift, fractional_brownian_tracks
from dem.analysis.tracks import Tracks, build_tracks
from dem.analyze import outlet_data
from dem.checks import InputError
from dem.ensemble import run_path
from dem.fidelity import (
    FACTOR_NAMES,
    Estimate,
    LevelResult,
    PerSeed,
    _clock_table,
    _preset_stretch,
    _time_clock_fit,
    conclusion,
    factors,
    fidelity,
    level_numbers,
    level_scene,
    paired_shift,
    placebo_rates,
    study,
    write_fidelity,
)
from dem.runfile import read_run, read_summary
from dem.scenes.silo import PRESETS, load_scene

TINY = Path(__file__).parent / "data" / "tiny_silo.toml"


def test_levels_change_one_field_and_pair_their_seeds():
    base = PRESETS["quick-11d"]
    plan = factors(base, 6)
    assert tuple(plan) == FACTOR_NAMES
    for name, levels in plan.items():
        assert levels[0].label == "preset" and level_scene(base, levels[0]) is base
        for level in levels[1:]:
            scene = level_scene(base, level)
            changed = {f for f in level.changes if scene.value(f) != base.value(f)}
            assert changed == set(level.changes), name  # each change really applied
            # the other fields are the preset's
            assert scene.replace(**{f: base.value(f) for f in changed}, name=base.name) == base
            assert level.seed0 == (6 if name == "seed only" else 0)
    assert level_scene(base, plan["time step"][1]).integration.dt == base.integration.dt / 2


def test_a_shift_is_starred_only_when_the_intervals_part():
    a, b = Estimate(1.0, 0.9, 1.1), Estimate(1.3, 1.15, 1.45)
    assert a.separated_from(b) and b.separated_from(a)
    assert not a.separated_from(Estimate(1.2, 1.05, 1.35))
    assert not a.separated_from(Estimate(1.3))  # no interval: never a difference
    rows = [
        LevelResult("f", "preset", "11 d", 6, 6, {"phi": a}, (1.0, 1.0)),
        LevelResult("f", "other", "11 d", 6, 6, {"phi": b}, (1.0, 1.0)),
    ]
    unmeasured = "not measured: alpha_x time, alpha_z time, q_z (b)"
    assert conclusion(rows) == f"other (11 d): phi +0.300*, {unmeasured}"
    rows[1].numbers["phi"] = Estimate(1.2, 1.05, 1.35)
    assert conclusion(rows) == f"other (11 d): phi +0.200, {unmeasured}"
    # a missing interval is not judged, and says so (it read as a judged null)
    rows[1].numbers["phi"] = Estimate(1.9)
    assert conclusion(rows) == f"other (11 d): phi +0.900 (no interval), {unmeasured}"


def test_paired_shifts_are_the_paired_t_test_s():
    rng = np.random.default_rng(11)
    seeds = list(range(6))
    shared = rng.normal(1.3, 0.25, 6)  # what a seed's runs share (packing, flow history)
    level = shared + 0.15 + rng.normal(0.0, 0.03, 6)
    preset = shared + rng.normal(0.0, 0.03, 6)
    mine = PerSeed("runs", float(level.mean()), dict(zip(seeds, level, strict=True)))
    theirs = PerSeed("runs", float(preset.mean()), dict(zip(seeds, preset, strict=True)))
    shift, half = paired_shift(mine, theirs)
    reference = stats.ttest_rel(level, preset).confidence_interval(0.95)
    assert shift == pytest.approx(0.5 * (reference.low + reference.high), rel=1e-12)
    assert half == pytest.approx(0.5 * (reference.high - reference.low), rel=1e-12)

    # a seed's jackknife of the mean is the mean of the others: the same interval
    def left_out(values):
        return {s: float(np.delete(values, s).mean()) for s in seeds}

    jackknifed = [PerSeed("jackknife", float(v.mean()), left_out(v)) for v in (level, preset)]
    shift_j, half_j = paired_shift(*jackknifed)
    assert (shift_j, half_j) == pytest.approx((shift, half), rel=1e-12)
    # the review's case: a real shift of 0.15 under a run-to-run spread of 0.25; separate
    # intervals overlap, the paired interval excludes 0, and the conclusion stars it
    a = Estimate(*_t_interval(level))
    b = Estimate(*_t_interval(preset))
    assert not a.separated_from(b) and abs(shift) > half
    rows = [
        LevelResult("f", "preset", "11 d", 6, 6, {"phi": b}, (1.0, 1.0), {"phi": theirs}),
        LevelResult("f", "other", "11 d", 6, 6, {"phi": a}, (1.0, 1.0), {"phi": mine}),
    ]
    assert conclusion(rows).startswith(f"other (11 d): phi {a.value - b.value:+.3f}*")
    # fresh seeds pair with nothing: the overlap rule, no star
    fresh = PerSeed("runs", mine.value, {s + 6: v for s, v in mine.by_seed.items()})
    assert paired_shift(fresh, theirs) is None
    rows[1].per_seed["phi"] = fresh
    assert conclusion(rows).startswith(f"other (11 d): phi {a.value - b.value:+.3f},")


def test_the_time_clock_over_the_preset_s_stretch_is_paired_as_well():
    # a window of another size has its frames at another interval, so its default lags span
    # another stretch; the fits over the preset's stretch are compared too, where both exist
    seeds = range(6)

    def per_seed(values):
        return PerSeed("jackknife", float(np.mean(values)),
                       {s: float(np.delete(values, s).mean()) for s in seeds})  # fmt: skip

    preset, level = np.linspace(1.70, 1.80, 6), np.linspace(1.70, 1.80, 6) + 0.2
    numbers = {"alpha_x_time": per_seed(preset), "alpha_x_time_preset": per_seed(preset)}
    theirs = {k: Estimate(v.value, v.value - 0.01, v.value + 0.01) for k, v in numbers.items()}
    mine = {"alpha_x_time": Estimate(1.75), "alpha_x_time_preset": Estimate(1.95)}
    rows = [
        LevelResult("window", "preset", "11 d", 6, 6, theirs, (1.0, 1.0), numbers),
        LevelResult("window", "10 d", "11 d", 6, 6, mine, (1.0, 1.0),
                    {"alpha_x_time": per_seed(preset), "alpha_x_time_preset": per_seed(level)}),
    ]  # fmt: skip
    line = conclusion(rows)
    shift, half = paired_shift(per_seed(level), per_seed(preset))
    assert shift == pytest.approx(0.2) and half < 0.01  # the same spread: a sure shift
    assert f"alpha_x time, preset's stretch {shift:+.3f}*" in line
    assert "alpha_x time +0.000," in line
    # a level without the stretch's fits is not short of a key number
    # a fit asked for that failed (nan) is not measured; one not asked for is not missing
    rows[1].numbers["alpha_x_time_preset"] = Estimate(math.nan)
    line = conclusion(rows)
    assert "not measured: alpha_z time, q_z (b), phi, alpha_x time, preset's stretch" in line
    del rows[1].numbers["alpha_x_time_preset"], rows[1].per_seed["alpha_x_time_preset"]
    line = conclusion(rows)
    assert "preset's stretch" not in line
    assert "not measured: alpha_z time, q_z (b), phi" in line  # the key numbers only


def test_why_a_number_is_not_measured_is_written_under_its_factor(tmp_path):
    # a level's failed fit showed as "not measured" in the conclusion, its reason dropped
    estimate = Estimate(0.9, 0.88, 0.92)
    why = "MSD fit (time clock, preset's stretch) not made: fewer than 2 lags"
    rows = [
        LevelResult("f", "preset", "11 d", 6, 6, {"phi": estimate}, (1.0, 1.0)),
        LevelResult("f", "other", "11 d", 6, 6, {"phi": estimate}, (1.0, 1.0), notes=[why]),
        LevelResult("g", "preset", "11 d", 6, 6, {"phi": estimate}, (1.0, 1.0)),
    ]
    text = write_fidelity(tmp_path, rows, {}, scale="tiny", runs=6, ensemble_time=1.0,
                          failed=[]).read_text()  # fmt: skip
    factor_f, factor_g = text.split("## f\n")[1].split("## g\n")
    assert f"Not measured, and why:\n\n- other (11 d): {why}\n" in factor_f
    assert "Not measured" not in factor_g  # a factor whose fits were all made


def test_the_preset_s_stretch_is_its_time_clock_fit_s_range():
    base = PRESETS["quick-11d"]
    levels = factors(base, 6)["window"]

    class Fit:
        time_range = (0.15, 0.87)

    cache = {(base.name, 0): (6, [], {}, {}, {"default lags": (None, Fit())})}
    assert _preset_stretch(cache, base, levels[1]) == (0.15, 0.87)
    assert _preset_stretch(cache, base, levels[0]) is None  # the preset: its own
    assert _preset_stretch({}, base, levels[1]) is None  # no preset's numbers
    cache[(base.name, 0)] = (6, [], {}, {}, {"default lags": (None, None)})
    assert _preset_stretch(cache, base, levels[1]) is None  # its fit not made


def test_a_missing_per_run_value_moves_the_printed_shift_with_the_tested_one():
    # the star tests the mean of the per-seed differences over the seeds both measured; the
    # line printed the difference of the two levels' means over their own seeds (a review:
    # "-0.002*" for a tested +0.054 where the reference's seed 5 had no q)
    seeds = list(range(6))
    preset = np.array([1.40, 1.45, 1.38, 1.42, 1.47, 1.10])
    level = preset[:5] + 0.05 + np.array([0.002, -0.003, 0.001, 0.004, -0.002])
    mine = PerSeed("runs", float(level.mean()), dict(zip(seeds[:5], level, strict=True)))
    values = dict(zip(seeds, preset, strict=True))
    theirs = PerSeed("runs", float(preset.mean()), values)
    shift, half = paired_shift(mine, theirs)
    assert shift == pytest.approx(float(np.mean(level - preset[:5])), rel=1e-12) and half < shift
    rows = [
        LevelResult("f", "preset", "11 d", 6, 6, {"phi": Estimate(theirs.value, 1.0, 1.5)},
                    (1.0, 1.0), {"phi": theirs}),
        LevelResult("f", "other", "11 d", 6, 5, {"phi": Estimate(mine.value, 1.4, 1.5)},
                    (1.0, 1.0), {"phi": mine}),
    ]  # fmt: skip
    assert conclusion(rows).startswith(f"other (11 d): phi {shift:+.3f}*")
    assert abs(mine.value - theirs.value - shift) > 0.04  # the two differ here
    # a jackknife needs 3 seeds in common too, not 3 in all
    one = PerSeed("jackknife", 1.0, {0: 1.0, 1: 1.1})
    other = PerSeed("jackknife", 1.2, {1: 1.3, 2: 1.25, 3: 1.2})
    assert paired_shift(one, other) is None


def test_the_clock_table_pairs_each_fit_with_the_reference_over_the_same_runs():
    # steps with a drift: the MSD 0.01 k + 0.0025 k^2 steepens from ~1 to ~2 with the lag,
    # so short and long lags fitted over the same 5 runs differ by far more than the runs
    # scatter; the reference shift is refitted from scratch without each run
    rng = np.random.default_rng(12)
    runs = np.repeat(np.arange(5), 8)
    tracks = brownian_tracks_with_drift(np.full(runs.size, 120), (0.05, 0.05), 0.1, rng)
    stretches = {"default lags": (1, 6), "late": (20, 60)}

    def fits(keep):
        chosen = Tracks.from_arrays([t for t, k in zip(tracks, keep, strict=True) if k],
                                    runs=runs[keep])  # fmt: skip
        return {name: fit_msd_exponent(chosen, lag_range=lags) for name, lags in stretches.items()}

    every = fits(np.ones(runs.size, bool))
    clocks = {"11 d": {"default lags": (every["late"], every["default lags"]),
                       "late": (None, every["late"])}}  # fmt: skip
    lines = _clock_table(clocks)
    start = next(k for k, line in enumerate(lines) if "paired over the same runs" in line)
    shifts = [line for line in lines[start:] if line.startswith("| 11 d |")]
    left = [fits(runs != r) for r in range(5)]
    cells = []
    for c in range(2):  # the distance column of "default lags" holds the late fit
        difference = [f["late"].exponent[c] - f["default lags"].exponent[c] for f in left]
        d = np.asarray(difference)
        half = stats.t.ppf(0.975, 4) * math.sqrt(4 / 5 * np.sum((d - d.mean()) ** 2))
        shift = every["late"].exponent[c] - every["default lags"].exponent[c]
        assert abs(shift) > 5 * half  # the test's premise: a real difference
        cells.append(f"{shift:+.3f} +- {half:.3f}*")
    assert (
        shifts[0]
        == f"| 11 d | default lags | {cells[0]} | {cells[1]} | (reference) | (reference) |"
    )
    # no fit is no shift; the late fit on the time column pairs as well
    assert shifts[1] == f"| 11 d | late | - | - | {cells[0]} | {cells[1]} |"


def test_placebo_rates_count_the_paired_tests_stars_over_every_halving():
    # the reference decisions, halving by halving: scipy's paired t test for a per-run
    # number, and for an exponent each half's fit and its refits without each run from
    # scratch, the pair left out together (the half's drift-corrected tracks, fit range and
    # frame interval kept); every halving of 8 runs (35), then 5 drawn from a seed
    # (two runs of a far lower exponent and spread, as the slow, intermittent runs at 3.8 d:
    # the halves' fits differ and stars are many; irregular frame times, as in the silo)
    rng = np.random.default_rng(13)
    runs = np.repeat(np.arange(8), 5)
    alphas, scales = np.r_[np.full(6, 1.6), np.full(2, 0.6)], np.r_[np.ones(6), np.full(2, 3.0)]
    times = np.cumsum(rng.uniform(0.04, 0.08, 150))
    paths = [t for alpha, scale in zip(alphas, scales, strict=True)
             for t in fractional_brownian_tracks([150] * 5, alpha, rng, scale=scale)]  # fmt: skip
    tracks = Tracks.from_arrays(paths, runs=runs, frame_times=times)
    phi = rng.normal(0.89, 0.004, 8)
    every = [(np.array((0, *rest)), np.setdiff1d(np.arange(8), (0, *rest)))
             for rest in itertools.combinations(range(1, 8), 3)]  # fmt: skip
    draws = np.random.default_rng(3)
    drawn = [(np.sort(o[:4]), np.sort(o[4:])) for o in (draws.permutation(8) for _ in range(5))]
    for halvings, options in ((every, {}), (drawn, {"splits": 5, "seed": 3})):
        stars = {"phi": 0, "alpha_x_time": 0, "alpha_z_time": 0}
        for halves in halvings:
            stars["phi"] += stats.ttest_rel(phi[halves[0]], phi[halves[1]]).pvalue < 0.05
            whole, left = [], []
            for half in halves:
                keep = np.isin(runs, half)
                chosen = Tracks.from_arrays([p for p, k in zip(paths, keep, strict=True) if k],
                                            runs=runs[keep], frame_times=times)  # fmt: skip
                corrected = frame_drift(chosen).corrected_tracks()
                low, high = default_fit_range(corrected)
                steps = [np.diff(t) for t in np.split(corrected.time, corrected.offsets[1:-1])]
                interval = float(np.median(np.concatenate(steps)))
                span = (low * interval, high * interval)
                whole.append(fit_msd_exponent(corrected, time_range=span).exponent)
                left.append([fit_msd_exponent(_without(corrected, r), time_range=span).exponent
                             for r in half])  # fmt: skip
            d = np.asarray(left[0]) - np.asarray(left[1])
            width = stats.t.ppf(0.975, 3) * np.sqrt(3 / 4 * np.sum((d - d.mean(0)) ** 2, 0))
            for c, axis in enumerate("xz"):
                stars[f"alpha_{axis}_time"] += abs(whole[0][c] - whole[1][c]) > width[c]
        rates = placebo_rates(tracks, {"phi": phi}, **options)
        n = len(halvings)
        assert rates == {"alpha_x_time": (stars["alpha_x_time"], n),
                         "alpha_z_time": (stars["alpha_z_time"], n), "q_z_b": (0, 0),
                         "phi": (stars["phi"], n)}  # fmt: skip
        if halvings is every:  # the premise: some stars to count
            assert stars["alpha_z_time"] and stars["alpha_x_time"] and stars["phi"]
    with pytest.raises(InputError, match=r"labelled 0\.\.R-1"):
        placebo_rates(Tracks.from_arrays(paths, runs=runs + 1), {})
    with pytest.raises(InputError, match="holds 7 values for 8 runs"):
        placebo_rates(tracks, {"phi": phi[:7]})


def test_a_run_without_tracks_leaves_the_placebo_the_others_relabelled(monkeypatch):
    # a finished run that left no track has no label in the outlet's tracks: the placebo
    # refused the gap ("labelled 0..R-1") and aborted the study after its whole analysis
    from types import SimpleNamespace

    import dem.analyze
    import dem.fidelity as fidelity_module

    rng = np.random.default_rng(14)
    seeds = [0, 1, 2, 6, 7, 8]
    runs = [SimpleNamespace(summary=SimpleNamespace(seed=s)) for s in seeds]
    labels = np.repeat([0, 2, 3, 4, 5], 3)  # run 1 (seed 1) left no track
    tracks = Tracks.from_arrays(fractional_brownian_tracks([60] * labels.size, 1.5, rng),
                                runs=labels)  # fmt: skip
    monkeypatch.setattr(dem.analyze, "outlet_data", lambda done, *_: SimpleNamespace(tracks=tracks))
    seen = {}
    monkeypatch.setattr(fidelity_module, "placebo_rates",
                        lambda t, per_run: seen.update(tracks=t, per_run=per_run))  # fmt: skip
    phi = {s: 0.88 + 0.001 * s for s in seeds}

    def entry(chosen):
        values = {s: phi[s] for s in chosen}
        return (
            3,
            [r for r in runs if r.summary.seed in chosen],
            {},
            {"phi": PerSeed("runs", float(np.mean(list(values.values()))), values)},
            {},
        )

    fidelity_module._placebo_of(entry([0, 1, 2]), entry([6, 7, 8]))
    assert np.array_equal(np.unique(seen["tracks"].run), np.arange(5))
    assert np.array_equal(seen["tracks"].positions, tracks.positions)
    # the per-run values follow the runs that kept a label, seed 1's left out
    assert seen["per_run"] == {"phi": [phi[s] for s in (0, 2, 6, 7, 8)]}


def _arrays(tracks):
    return np.split(tracks.positions, tracks.offsets[1:-1])


def _without(tracks, run):
    """The tracks of every other run, each sample's frame and time kept."""
    keep = tracks.run != run
    pieces = [np.split(a, tracks.offsets[1:-1]) for a in (tracks.positions, tracks.frame,
                                                          tracks.time)]  # fmt: skip
    kept = [[p for p, k in zip(column, keep, strict=True) if k] for column in pieces]
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in kept[0]])])
    return build_tracks(np.concatenate(kept[0]), offsets, np.concatenate(kept[1]),
                        np.concatenate(kept[2]), tracks.run[keep])  # fmt: skip


def _t_interval(values):
    half = stats.t.ppf(0.975, len(values) - 1) * np.std(values, ddof=1) / math.sqrt(len(values))
    return float(np.mean(values)), float(np.mean(values) - half), float(np.mean(values) + half)


def test_bad_arguments_are_named(tmp_path):
    with pytest.raises(InputError, match="scale must be one of quick, paper"):
        fidelity(scale="huge", out=tmp_path)
    with pytest.raises(InputError, match="unknown factor"):
        study({"11 d": PRESETS["quick-11d"]}, 2, tmp_path, scale="quick", only=["gravity"])
    afile = tmp_path / "a.txt"
    afile.write_text("")
    with pytest.raises(InputError, match="not a folder"):
        study({"11 d": PRESETS["quick-11d"]}, 2, afile, scale="quick")


@pytest.mark.slow  # four tiny runs, a dask cluster twice and the analysis: about a minute
def test_a_small_study_end_to_end(tmp_path):
    base = load_scene(str(TINY)).replace(name="tiny-f")
    out = tmp_path / "study"
    report = study({"11 d": base}, 2, out, scale="tiny", only=["contact law"], workers=1,
                   progress=False)  # fmt: skip
    text = report.read_text()
    assert "## contact law" in text and (out / "fidelity_contact_law.png").is_file()
    noclip = base.replace(name="tiny-f-noclip", clip_attractive=False)
    summaries = {
        label: [read_summary(run_path(out / "runs", scene, seed)) for seed in (0, 1)]
        for label, scene in (("preset", base), ("no clip", noclip))
    }
    assert all(s.scene == noclip for s in summaries["no clip"])
    for label, group in summaries.items():
        # the table's packing fraction is the runs' mean, with the t interval over the two
        phi = [s.packing["packing_fraction"] for s in group]
        half = 12.706204736174707 * np.std(phi, ddof=1) / math.sqrt(2)  # t_{0.975, 1}
        cell = Estimate(np.mean(phi), np.mean(phi) - half, np.mean(phi) + half).text(3)
        row = next(line for line in text.splitlines()
                   if line.startswith(f"| {label} | 11 d | ") and "(1/tau)" not in line
                   and cell in line)  # fmt: skip
        assert row

    # the no-clip level's time-clock fit over the preset's stretch, refitted from scratch
    def tracks_of(scene):
        runs = [read_run(run_path(out / "runs", scene, seed)) for seed in (0, 1)]
        return outlet_data(runs, "", None).tracks

    # a stretch the runs never reach: the fit fails, and says why
    runs = [read_run(run_path(out / "runs", noclip, seed)) for seed in (0, 1)]
    numbers, _, _, notes = level_numbers(runs, np.random.default_rng(0), (1e3, 2e3))
    assert math.isnan(numbers["alpha_x_time_preset"].value)
    assert any(n.startswith("MSD fit (time clock, preset's stretch) not made: ") for n in notes)
    stretch = _time_clock_fit(tracks_of(base)).time_range  # the report's default lags
    assert _time_clock_fit(tracks_of(noclip)).time_range != stretch  # else it could not tell
    same = fit_msd_exponent(frame_drift(tracks_of(noclip)).corrected_tracks(), time_range=stretch)
    assert "alpha_x time, preset's stretch" in text
    row = next(line for line in text.splitlines() if line.startswith("| no clip | 11 d | 2 (2)"))
    for c in range(2):
        estimate = Estimate(float(same.exponent[c]), *map(float, same.interval[c]))
        assert f"| {estimate.text(3)} |" in row
    # a second call reuses every run file and writes the same tables
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("seed_*.h5")}
    again = study({"11 d": base}, 2, out, scale="tiny", only=["contact law"], workers=1,
                  progress=False)  # fmt: skip
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    strip = lambda t: [ln for ln in t.splitlines() if "wall time" not in ln]  # noqa: E731
    assert strip(again.read_text()) == strip(text)
