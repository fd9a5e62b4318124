"""``dem fidelity``: what moves the exponents and the tails away from the paper's.

Each factor's levels run side by side with the same seeds as the preset (paired runs), both
outlets, on the ensemble machinery (finished run files are reused, so a second call only
analyses). Per level and outlet: the MSD exponents on both clocks, the q of the one-frame
displacements (readings a and b), the standard deviation per frame, neighbours, packing
fraction, psi_6, fill height and flow rate, each with its interval. The noise row (the preset
on fresh seeds) is what every other row is read against, and with the preset's own runs it
calibrates the stars: how often the paired test stars a key number between two halves of
one scene's runs, over every halving (:func:`placebo_rates`), where there is no effect at all.

Factors (docs/fidelity.md): the clock and lag range (no new runs), the tracking window,
packing order (polydispersity), the time step, the contact law's clip, and the seed alone.
"""

import itertools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checks import InputError, integer
from .ensemble import run_ensemble, run_path
from .scenes.silo import PRESETS, SiloScene

SCALES = {"quick": 6, "paper": 20}  # runs per level and outlet
CASES = ("3.8d", "11d")  # the paper's outlets, as preset suffixes


@dataclass(frozen=True)
class Level:
    """One level of a factor: the changes from the preset and the first seed."""

    label: str
    changes: dict = field(default_factory=dict)
    slug: str = ""  # the scene-name suffix of its runs ("" = the preset's own runs)
    seed0: int = 0


def factors(base: SiloScene, runs: int) -> dict[str, list[Level]]:
    """The simulated factors, each a list of levels whose first is the reference."""
    preset = Level("preset")
    dt = base.integration.dt
    return {
        "seed only": [preset, Level("fresh seeds", seed0=runs)],
        "window": [
            preset,
            Level("10 d", {"window_size": 10.0}, "win10"),
            Level("20 d", {"window_size": 20.0}, "win20"),
            Level("centre at 0.5 H", {"window_height": 0.5}, "winlow"),
            Level("centre at 0.85 H", {"window_height": 0.85}, "winhigh"),
        ],
        "polydispersity": [preset]
        + [Level(f"+-{p:.0%}", {"polydispersity": p}, f"poly{p:g}") for p in (0.05, 0.1, 0.2)],
        "time step": [preset, Level(f"dt/2 = {dt / 2:g}", {"dt": dt / 2}, "dthalf")],
        "contact law": [preset, Level("no clip", {"clip_attractive": False}, "noclip")],
    }


FACTOR_NAMES = ("seed only", "window", "polydispersity", "time step", "contact law")


def level_scene(base: SiloScene, level: Level) -> SiloScene:
    if not level.slug:
        return base
    return base.replace(name=f"{base.name}-{level.slug}", **level.changes)


@dataclass
class Estimate:
    """A value with its 95 % interval (NaN where it could not be made)."""

    value: float
    low: float = math.nan
    high: float = math.nan

    def text(self, digits: int = 3) -> str:
        if not math.isfinite(self.value):
            return "-"
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            return f"{self.value:.{digits}f}"
        return f"{self.value:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"

    def separated_from(self, other: "Estimate") -> bool:
        """The two intervals do not overlap (a conservative reading of a difference)."""
        return self.low > other.high or self.high < other.low


@dataclass(frozen=True)
class PerSeed:
    """A number's values by seed, for paired comparisons of levels that ran the same seeds:
    ``kind`` "runs": each seed's own value (the number is their mean); "jackknife": the
    number refitted without each seed (``value`` the fit on all)."""

    kind: str
    value: float
    by_seed: dict  # seed -> float


@dataclass
class LevelResult:
    factor: str
    level: str
    outlet: str
    runs: int
    finished: int
    numbers: dict  # name -> Estimate
    wall_time: tuple[float, float]  # s of one core: median per run after the fill, and fill
    per_seed: dict = field(default_factory=dict)  # name -> PerSeed
    notes: list = field(default_factory=list)  # what could not be measured, and why


def paired_shift(mine: PerSeed, theirs: PerSeed, confidence: float = 0.95):
    """(shift, half-width of its interval) of ``mine`` from ``theirs`` over the seeds both
    ran, or None with fewer than 3 in common (or a replicate missing).

    "runs": the Student t interval of the per-seed differences (the paired t test's).
    "jackknife": each seed left out of both levels in turn (a seed one level lacks leaves
    its fit whole), the difference refitted, t on seeds - 1 degrees of freedom. Pairing
    removes what the seeds share (the packing, the flow's history), which two separate
    intervals count twice."""
    from .analysis.intervals import jackknife_half_width, mean_over_runs

    if mine.kind == "runs":
        common = set(mine.by_seed) & set(theirs.by_seed)
        shifts = mean_over_runs([mine.by_seed[s] - theirs.by_seed[s] for s in common], confidence)
        if shifts.runs < 3:
            return None
        return shifts.mean, shifts.interval[1] - shifts.mean
    seeds = sorted(set(mine.by_seed) | set(theirs.by_seed))
    if len(set(mine.by_seed) & set(theirs.by_seed)) < 3:  # as the runs' paired t needs
        return None
    left_out = [mine.by_seed.get(s, mine.value) - theirs.by_seed.get(s, theirs.value)
                for s in seeds]  # fmt: skip
    if not np.all(np.isfinite(left_out)):
        return None
    return mine.value - theirs.value, float(jackknife_half_width(left_out, confidence))


NUMBERS = {  # name -> (heading, digits)
    "alpha_x_distance": ("alpha_x dist", 3), "alpha_z_distance": ("alpha_z dist", 3),
    "alpha_x_time": ("alpha_x time", 3), "alpha_z_time": ("alpha_z time", 3),
    "alpha_x_time_preset": ("alpha_x time, preset's stretch", 3),
    "alpha_z_time_preset": ("alpha_z time, preset's stretch", 3),
    "q_x_a": ("q_x (a)", 3), "q_z_a": ("q_z (a)", 3),
    "q_x_b": ("q_x (b)", 3), "q_z_b": ("q_z (b)", 3),
    "std_z": ("std z per frame (d)", 5), "neighbours": ("neighbours", 2),
    "phi": ("phi", 3), "psi6_local": ("psi6 local", 3), "psi6_global": ("psi6 global", 3),
    "fill_height": ("fill height (d)", 1), "flow_rate": ("flow rate (1/tau)", 2),
}  # fmt: skip
EXPONENTS = [k for k in NUMBERS if k.startswith(("alpha", "q_", "std"))]
PACKING = [k for k in NUMBERS if k not in EXPONENTS]


def _replicates(fit, component: int, seeds=None) -> PerSeed | None:
    """An MSD fit's jackknife replicates over runs, by seed (run k is ``seeds[k]``, a list or
    a dict; by run label without ``seeds``); None where the fit's unit is not the run."""
    if fit is None or fit.unit != "runs":
        return None
    return PerSeed("jackknife", float(fit.exponent[component]), {
        int(label) if seeds is None else seeds[int(label)]: float(fit.replicates[k, component])
        for k, label in enumerate(fit.unit_labels)
    })  # fmt: skip


def _fit_per_seed(fit, seeds: list, prefix: str, suffix: str) -> dict:
    """The jackknife replicates of an MSD fit over runs, by seed, for x and z."""
    if fit is None or fit.unit != "runs":
        return {}
    return {f"{prefix}_{axis}_{suffix}": _replicates(fit, c, seeds) for c, axis in enumerate("xz")}


def _runs_per_seed(values, seeds: list) -> PerSeed:
    values = [math.nan if v is None else float(v) for v in values]
    finite = [v for v in values if math.isfinite(v)]
    mean = float(np.mean(finite)) if finite else math.nan
    return PerSeed("runs", mean, dict(zip(seeds, values, strict=True)))


def _fit_estimates(fit, prefix: str, suffix: str) -> dict:
    out = {}
    for c, axis in enumerate("xz"):
        if fit is None:
            out[f"{prefix}_{axis}_{suffix}"] = Estimate(math.nan)
        else:
            out[f"{prefix}_{axis}_{suffix}"] = Estimate(
                float(fit.exponent[c]), float(fit.interval[c][0]), float(fit.interval[c][1])
            )
    return out


def _mean(values) -> Estimate:
    from .analysis.intervals import mean_over_runs

    m = mean_over_runs([float(v) if v is not None else math.nan for v in values])
    return Estimate(m.mean, *m.interval)


def level_numbers(
    runs: list, rng: np.random.Generator, stretch: tuple[float, float] | None = None
) -> tuple[dict, dict, dict, list]:
    """The study's numbers of one outlet's finished runs, the same by seed (:class:`PerSeed`,
    for paired comparisons), the clock/lag fits (for the analysis-only factor), and the
    notes of the fits that could not be made (why a number is not measured).
    ``stretch``: the reference level's time-clock lag range (tau); where given, the time-clock
    exponents are fitted over it as well (``alpha_*_time_preset``): a level whose frames come
    at another interval spans another stretch of the discharge over the default lags."""
    from .analysis.drift import frame_drift, global_drift
    from .analysis.report.statistics import _early_mean, _fit, outlet_statistics
    from .analyze import outlet_data
    from .runfile import tracks_from

    data = outlet_data(runs, "", None)
    result = outlet_statistics(data, rng=rng)
    seeds = [r.summary.seed for r in runs]
    numbers, per_seed, notes = {}, {}, list(result.notes)
    numbers |= _fit_estimates(result.msd_fit, "alpha", "distance")
    numbers |= _fit_estimates(result.msd_fit_time, "alpha", "time")
    per_seed |= _fit_per_seed(result.msd_fit, seeds, "alpha", "distance")
    per_seed |= _fit_per_seed(result.msd_fit_time, seeds, "alpha", "time")
    for reading, function in (("a", global_drift), ("b", frame_drift)):
        r = result.readings[reading]
        labels, per_run = _q_per_run(function(data.tracks), rng)
        for c, axis in enumerate("xz"):
            numbers[f"q_{axis}_{reading}"] = _mean(per_run[:, c])
            per_seed[f"q_{axis}_{reading}"] = _runs_per_seed(
                per_run[:, c], [seeds[int(k)] for k in labels]
            )
            numbers[f"q_{axis}_{reading}_pooled"] = Estimate(r.q[c], *r.q_interval[c])
            numbers[f"q_{axis}_{reading}_profile"] = Estimate(r.q[c], *r.q_profile_interval[c])
    stds = []
    for run in runs:  # the spread of the per-frame std over runs gives its interval
        reading = frame_drift(tracks_from([run.tracking]))
        stds.append(float(np.std(reading.displacement[:, 1], ddof=1)))
    per_run = {"std_z": stds,
               "neighbours": [_early_mean(o, "neighbours_window") for o in data.observables],
               "flow_rate": [r.summary.flow_rate for r in runs]}  # fmt: skip
    packings = [r.summary.packing for r in runs]
    for key, name in (("phi", "packing_fraction"), ("psi6_local", "psi6_local"),
                      ("psi6_global", "psi6_global"), ("fill_height", "fill_height")):  # fmt: skip
        per_run[key] = [p.get(name, math.nan) for p in packings]
    for key, values in per_run.items():
        numbers[key] = _mean(values)
        per_seed[key] = _runs_per_seed(values, seeds)
    # the clock and lag-range factor: fits over fixed stretches of mean fall
    corrected = frame_drift(data.tracks).corrected_tracks()
    if stretch is not None:
        same = _fit(corrected, notes, "time clock, preset's stretch", time_range=stretch)
        numbers |= _fit_estimates(same, "alpha", "time_preset")
        per_seed |= _fit_per_seed(same, seeds, "alpha", "time_preset")
    interval, per_frame = result.frame_interval, data.resolution
    clocks = {"default lags": (result.msd_fit, result.msd_fit_time)}
    for low, high in ((0.0, 1.0), (1.0, 2.0)):
        lags = (max(1, round(low / per_frame)), round(high / per_frame))
        fallen = f"{low:g}-{high:g} d fallen"
        distance = _fit(corrected, notes, f"distance clock, {fallen}", lag_range=lags)
        in_time = _fit(corrected, notes, f"time clock, {fallen}",
                       time_range=(lags[0] * interval, lags[1] * interval))  # fmt: skip
        clocks[fallen] = (distance, in_time)
    return numbers, per_seed, clocks, notes


Q_INCREMENTS = 20_000  # per run and component: the per-run fit's (random) share


def _q_per_run(reading, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The runs' labels and q of each run's standardised increments, (runs, 2): their spread
    over runs is the interval (the pooled fit's profile interval treats every increment as
    independent and misses the run-to-run variation, see the noise row)."""
    from superstat import fit_qgaussian

    from .analysis.tracks import increments

    tracks = reading.tracks
    run = tracks.run[increments(tracks).track[reading.keep]]
    out = []
    for label in np.unique(run):
        values = reading.standardised[run == label]
        if len(values) > Q_INCREMENTS:
            values = values[rng.choice(len(values), Q_INCREMENTS, replace=False)]
        row = []
        for c in range(2):
            try:
                row.append(fit_qgaussian(values[:, c], loc=0.0).q)
            except InputError:  # too few or constant increments in this run
                row.append(math.nan)
        out.append(row)
    return np.unique(run), np.asarray(out, dtype=float).reshape(-1, 2)


def _wall_times(runs: list) -> tuple[float, float]:
    """Median wall time per run of the phases after the fill, and of the fills this level's
    runs made themselves (NaN when every fill was shared from another scene), s of one core."""
    after, fills = [], []
    for run in runs:
        phases = dict(run.summary.wall_time_phases)
        fill = phases.pop("fill", 0.0)
        after.append(sum(phases.values()))
        if not run.summary.packing_reused:
            fills.append(fill)
    median = lambda values: float(np.median(values)) if values else math.nan  # noqa: E731
    return median(after), median(fills)


# Every halving of the reference scene's runs when there are at most this many (462 for 2 x 6
# runs: the placebo's rates are then exact, and draw nothing), else this many at random.
PLACEBO_SPLITS = 500


def placebo_rates(tracks, per_run: dict, *, splits: int = PLACEBO_SPLITS, seed: int = 0) -> dict:
    """How often the paired test stars each key number where there is no effect at all:
    the runs of one scene (the preset's seeds and the noise row's; ``tracks`` labelled by
    run 0..R-1, ``per_run``: name -> each run's value, for the per-run numbers) split into
    two halves of R // 2, paired in order, each half analysed as a level is
    (:func:`paired_shift`; the exponents refitted on each half's tracks, frame drift and fit
    range included). Every halving when R is even and there are at most ``splits`` (the
    test is the same with the halves swapped: C(R, R/2)/2 of them), else ``splits`` random
    ones drawn from ``seed``. Returns name -> (stars, splits tested); a name either half
    could not measure in a split is not tested in it."""
    labels = np.unique(tracks.run)
    if not np.array_equal(labels, np.arange(labels.size)):
        raise InputError("placebo_rates: the tracks' runs must be labelled 0..R-1")
    for name, values in per_run.items():
        if len(values) != labels.size:
            raise InputError(
                f"placebo_rates: per_run[{name!r}] holds {len(values)} values for {labels.size} "
                "runs"
            )
    counts = {name: [0, 0] for name in KEY_NUMBERS}
    fits: dict = {}  # a half's time-clock fit, by its sorted runs
    for a, b in _halvings(labels.size, splits, seed):
        pair_of = {int(run): k for runs in (a, b) for k, run in enumerate(runs)}
        shifts = {}
        for name in KEY_NUMBERS:
            if name in per_run:
                values = np.asarray(per_run[name], dtype=float)
                mine, theirs = (PerSeed("runs", float(np.mean(values[h])),
                                        {pair_of[int(r)]: float(values[r]) for r in h})
                                for h in (a, b))  # fmt: skip
            elif name.startswith("alpha"):
                c = "xz".index(name.split("_")[1])
                for h in (a, b):
                    if tuple(h) not in fits:
                        fits[tuple(h)] = _time_clock_fit(_subset(tracks, h))
                mine, theirs = (_replicates(fits[tuple(h)], c, pair_of) for h in (a, b))
                if mine is None or theirs is None:
                    continue
            else:  # a per-run number this scene has no values of
                continue
            shifts[name] = paired_shift(mine, theirs)
        for name, shift in shifts.items():
            if shift is not None and math.isfinite(shift[1]):
                counts[name][0] += int(abs(shift[0]) > shift[1])
                counts[name][1] += 1
    return {name: tuple(count) for name, count in counts.items()}


def _halvings(runs: int, splits: int, seed: int):
    """Pairs of sorted halves of runs // 2 labels: every halving (those holding label 0, so
    each once) when runs is even and there are at most ``splits``, else ``splits`` random
    ones."""
    half = runs // 2
    if runs % 2 == 0 and math.comb(runs, half) // 2 <= splits:
        for first in itertools.combinations(range(1, runs), half - 1):
            a = np.array((0, *first))
            yield a, np.setdiff1d(np.arange(runs), a)
        return
    rng = np.random.default_rng(seed)
    for _ in range(splits):
        order = rng.permutation(runs)
        yield np.sort(order[:half]), np.sort(order[half : 2 * half])


def _placebo_of(reference: tuple, fresh: tuple) -> dict:
    """:func:`placebo_rates` of the preset's finished runs and the noise row's (``cache``
    entries of :func:`study`)."""
    from .analysis.tracks import build_tracks
    from .analyze import outlet_data

    done = [*reference[1], *fresh[1]]
    tracks = outlet_data(done, "", None).tracks
    # a run that left no track has no label: the others are labelled 0..R-1 again
    present = np.unique(tracks.run)
    tracks = build_tracks(tracks.positions, tracks.offsets, tracks.frame, tracks.time,
                          np.searchsorted(present, tracks.run))  # fmt: skip
    done = [done[k] for k in present]
    per_seed = reference[3], fresh[3]
    per_run = {}
    for name in KEY_NUMBERS:
        if all(name in p and p[name].kind == "runs" for p in per_seed):
            by_seed = per_seed[0][name].by_seed | per_seed[1][name].by_seed
            per_run[name] = [by_seed.get(run.summary.seed, math.nan) for run in done]
    return placebo_rates(tracks, per_run)


def _time_clock_fit(tracks):
    """The report's time-clock MSD fit of reading (b) over the default lags (None where it
    cannot be made), as :func:`level_numbers` reads it from the outlet's statistics."""
    from .analysis.drift import frame_drift
    from .analysis.msd import default_fit_range
    from .analysis.report.statistics import _fit, _frame_interval

    corrected = frame_drift(tracks).corrected_tracks()
    interval, (low, high) = _frame_interval(corrected), default_fit_range(corrected)
    return _fit(corrected, [], "", time_range=(low * interval, high * interval))


def _subset(tracks, runs):
    """The tracks of the given runs."""
    from .analysis.tracks import build_tracks

    keep = np.isin(tracks.run, runs)
    lengths = np.diff(tracks.offsets)
    samples = np.repeat(keep, lengths)
    offsets = np.concatenate([[0], np.cumsum(lengths[keep])])
    return build_tracks(tracks.positions[samples], offsets, tracks.frame[samples],
                        tracks.time[samples], tracks.run[keep])  # fmt: skip


def fidelity(
    *, scale: str = "quick", runs: int | None = None, workers: int | None = None,
    scheduler: str | None = None, threads: int | None = None, out: str | Path = "fidelity",
    only: list[str] | None = None, progress: bool = True,
) -> Path:  # fmt: skip
    """Run every factor's levels (reusing finished runs), analyse them and write
    ``fidelity.md`` with one figure per factor into ``out``; returns the markdown's path.
    ``only``: the factors to study (names of :data:`FACTOR_NAMES`; default all);
    ``threads``: numba threads per run (:func:`dem.ensemble.run_ensemble`)."""
    if scale not in SCALES:
        raise InputError(f"fidelity: scale must be one of {', '.join(SCALES)}, got {scale!r}")
    runs = SCALES[scale] if runs is None else integer("fidelity", "runs", runs, 2)
    bases = {case.replace("d", " d"): PRESETS[f"{scale}-{case}"] for case in CASES}
    return study(bases, runs, out, scale=scale, only=only, workers=workers,
                 scheduler=scheduler, threads=threads, progress=progress)  # fmt: skip


def study(
    bases: dict[str, SiloScene], runs: int, out: str | Path, *, scale: str,
    only: list[str] | None = None, workers: int | None = None, scheduler: str | None = None,
    threads: int | None = None, progress: bool = True,
) -> Path:  # fmt: skip
    """The study of :func:`fidelity` on any scenes: ``bases`` maps an outlet's label
    ("3.8 d", "11 d": the paper's, for its reference lines) to the scene the levels change."""
    from tqdm.auto import tqdm

    from .runfile import read_run

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"fidelity: --out {out} exists and is not a folder")
    unknown = sorted(set(only or ()) - set(FACTOR_NAMES))
    if unknown:
        raise InputError(f"fidelity: unknown factor(s) {unknown}; allowed: {FACTOR_NAMES}")
    runs_dir = out / "runs"
    plan = {
        case: {k: v for k, v in factors(base, runs).items() if not only or k in only}
        for case, base in bases.items()
    }
    started = time.perf_counter()
    scenes, fresh = [], []
    for case, base in bases.items():
        for levels in plan[case].values():
            for level in levels:
                scene = level_scene(base, level)
                target = fresh if level.seed0 else scenes
                if scene not in target:
                    target.append(scene)
    _say(progress, f"[1/3] {len(scenes)} scenes x {runs} seeds at {scale} scale -> {runs_dir}")
    results = run_ensemble(scenes, runs, out=runs_dir, workers=workers, scheduler=scheduler,
                           threads=threads, reuse_packing=True, progress=progress)  # fmt: skip
    if fresh:
        _say(progress, f"[2/3] the noise row: {len(fresh)} scenes x {runs} fresh seeds")
        results += run_ensemble(fresh, runs, seed0=runs, out=runs_dir, workers=workers,
                                scheduler=scheduler, threads=threads, reuse_packing=True,
                                progress=progress)  # fmt: skip
    ensemble_time = time.perf_counter() - started
    failed = [r for r in results if r.status in ("error", "failed")]
    _say(progress, "[3/3] analysis")
    rng = np.random.default_rng(0)
    rows: list[LevelResult] = []
    clocks: dict[str, dict] = {}
    cache: dict = {}
    todo = [(case, name, level) for case in bases for name, levels in plan[case].items()
            for level in levels]  # fmt: skip
    for case, name, level in tqdm(todo, desc="analysis", disable=not progress):
        scene = level_scene(bases[case], level)
        key = (scene.name, level.seed0)
        if key not in cache:
            paths = [run_path(runs_dir, scene, s) for s in range(level.seed0, level.seed0 + runs)]
            done = [r for r in (read_run(p) for p in paths if p.is_file()) if r.summary.finished]
            numbers, per_seed, fits, notes = (
                level_numbers(done, rng, _preset_stretch(cache, bases[case], level))
                if done
                else ({}, {}, {}, ["no finished run"])
            )
            if not level.slug and not level.seed0:  # over its own stretch, by definition
                for axis in "xz":
                    for table in (numbers, per_seed):
                        if f"alpha_{axis}_time" in table:
                            table[f"alpha_{axis}_time_preset"] = table[f"alpha_{axis}_time"]
            cache[key] = (len(paths), done, numbers, per_seed, fits, notes)
        count, done, numbers, per_seed, fits, notes = cache[key]
        if not level.slug and not level.seed0:
            clocks[case] = fits
        rows.append(LevelResult(name, level.label, case, count, len(done), numbers,
                                _wall_times(done), per_seed, notes))  # fmt: skip
    placebo = {}
    for case, base in bases.items():
        reference, fresh_seeds = cache.get((base.name, 0)), cache.get((base.name, runs))
        if reference and fresh_seeds and reference[1] and fresh_seeds[1]:
            placebo[case] = _placebo_of(reference, fresh_seeds)
    report = write_fidelity(out, rows, clocks, scale=scale, runs=runs,
                            ensemble_time=ensemble_time, failed=failed,
                            placebo=placebo)  # fmt: skip
    _say(progress, f"done in {time.perf_counter() - started:.0f} s: {report}")
    return report


def _preset_stretch(cache: dict, base: SiloScene, level: Level) -> tuple[float, float] | None:
    """The time lags (tau) the preset's time-clock fit spans, for another level's fit over
    the same stretch; None for the preset itself or where its fit was not made. The preset
    is every factor's first level, so its numbers are in ``cache`` before any other's."""
    if not level.slug and not level.seed0:
        return None
    reference = cache.get((base.name, 0))
    fit = reference[4].get("default lags", (None, None))[1] if reference else None
    return None if fit is None else fit.time_range


def _say(progress: bool, message: str) -> None:
    if progress:
        print(message, flush=True)


# -- the report ------------------------------------------------------------------------------
KEY_NUMBERS = ("alpha_x_time", "alpha_z_time", "q_z_b", "phi")  # the conclusions' numbers
# and the time-clock exponents over the reference's stretch (a level's own default lags span
# another stretch where its frames come at another interval: a window of another size)
STRETCH_NUMBERS = ("alpha_x_time_preset", "alpha_z_time_preset")
# the clock table's shifts are read from the paper's clock over the default lags
CLOCK_REFERENCE = ("default lags", "time")


PAPER_PACKING_FRACTION = 0.8  # section 2: "phi = 0.8 what we typically find"


def _paper(outlet: str, name: str) -> float:
    """The paper's value of one of the study's numbers (NaN where it gives none)."""
    from .analysis.report.table import PAPER, PAPER_Q

    if name.startswith("alpha"):
        return PAPER.get(outlet, {}).get(name[:7], math.nan)
    if name.startswith("q_"):
        return PAPER_Q
    return PAPER_PACKING_FRACTION if name == "phi" else math.nan


def conclusion(rows: list[LevelResult]) -> str:
    """One line: each level's shift of the key numbers (and of the time-clock exponents over
    the reference's stretch, where both levels have them) from the factor's reference level,
    starred where its 95 % interval excludes 0, "(no interval)" where there is none (not
    judged), and the key numbers either level lacks listed as not measured.

    Levels that ran the reference's seeds are compared seed by seed (:func:`paired_shift`);
    others (the noise row's fresh seeds), or where fewer than 3 seeds pair, by whether the
    two levels' own intervals fail to overlap."""
    reference = {r.outlet: r for r in rows if r.level == rows[0].level}
    parts = []
    for row in rows:
        if row.level == rows[0].level:
            continue
        base = reference[row.outlet]
        shifts, missing = [], []
        for name in (*KEY_NUMBERS, *STRETCH_NUMBERS):
            mine, theirs = row.numbers.get(name), base.numbers.get(name)
            if mine is None or theirs is None or not math.isfinite(mine.value - theirs.value):
                # the stretch's fits are extra: not asked for is not missing, failed is
                if name in KEY_NUMBERS or (mine is not None and theirs is not None):
                    missing.append(NUMBERS[name][0])
                continue
            pair = None
            if name in row.per_seed and name in base.per_seed:
                pair = paired_shift(row.per_seed[name], base.per_seed[name])
            bounds = (mine.low, mine.high, theirs.low, theirs.high)
            shift = mine.value - theirs.value
            if pair is not None and math.isfinite(pair[1]):
                # the shift the star tests: over the seeds both levels measured
                shift, mark = pair[0], "*" if abs(pair[0]) > pair[1] else ""
            elif pair is None and all(math.isfinite(v) for v in bounds):
                mark = "*" if mine.separated_from(theirs) else ""
            else:
                mark = " (no interval)"
            shifts.append(f"{NUMBERS[name][0]} {shift:+.3f}{mark}")
        if missing:
            shifts.append("not measured: " + ", ".join(missing))
        parts.append(f"{row.level} ({row.outlet}): " + ", ".join(shifts))
    return "; ".join(parts)


def write_fidelity(out: Path, rows: list[LevelResult], clocks: dict, *, scale: str, runs: int,
                   ensemble_time: float, failed: list,
                   placebo: dict | None = None) -> Path:  # fmt: skip
    """``fidelity.md`` and one figure per factor (``fidelity_<factor>.png``) in ``out``;
    ``placebo``: outlet -> :func:`placebo_rates`."""
    by_factor: dict[str, list[LevelResult]] = {}
    for row in rows:
        by_factor.setdefault(row.factor, []).append(row)
    lines = [
        f"# Fidelity study at {scale} scale ({runs} runs per level and outlet)", "",
        "Generated by `dem fidelity`. Every level of a factor runs the preset's seeds (paired "
        "runs; the noise row uses fresh seeds). Intervals are 95 %: exponents by the "
        "delete-one-run jackknife; q is the mean over runs of each run's maximum-likelihood "
        "q (at most 20000 increments a run) with a Student t interval over runs, as is every "
        "other number. "
        "alpha on the distance clock (frames of equal mean fall) and the time clock (the "
        "paper's), over the default lags, and on the time clock over the preset's stretch "
        "(the time lags its fit spans: a level whose frames come at another interval, a "
        "window of another size, spans another stretch of the discharge over the default "
        "lags; the placebo table below does not cover these two, whose chance rate would "
        "need every halving refitted over the other half's stretch: read them against the "
        "time clock's, and where a level's frames come at the preset's interval they repeat "
        "its time-clock shift); q of the one-frame displacements, readings (a) one "
        "drift and one std and (b) the drift of each frame removed. In the conclusions a * "
        "marks a shift whose 95 % interval excludes 0: paired seed by seed where a level "
        "ran the reference's seeds (a t interval of the per-seed differences; for "
        "exponents the delete-one-seed jackknife of the difference), else where the two "
        "levels' intervals do not overlap (the noise row).", "",
        f"Ensemble wall time of this call {ensemble_time:.0f} s (finished runs are reused); "
        f"failed runs: {len(failed)}.",
        *[f"- FAILED: {r.scene} seed {r.seed}: {r.message}" for r in failed], "",
    ]  # fmt: skip
    lines += _placebo_table(placebo or {}, runs)
    lines += _clock_table(clocks)
    if clocks:
        _clock_figure(clocks, out / "fidelity_clock_and_lag_range.png")
        lines += ["![clock and lag range](fidelity_clock_and_lag_range.png)", ""]
    for factor, group in by_factor.items():
        slug = factor.replace(" ", "_")
        figure = out / f"fidelity_{slug}.png"
        _figure(group, factor, figure)
        lines += [f"## {factor}", "", f"![{factor}](fidelity_{slug}.png)", ""]
        lines += _table(group, ["runs", *EXPONENTS])
        lines += _table(group, [*PACKING, "wall"])
        if factor == "seed only":
            lines += [
                "The same q pooled over every increment of the runs, as the report gives it: "
                "with its interval by the delete-one-run jackknife, and with the "
                "profile-likelihood interval, which treats increments as independent:", "",
            ]  # fmt: skip
            pooled = [q for q in EXPONENTS if q.startswith("q_")]
            lines += _table(group, [f"{q}_pooled" for q in pooled])
            lines += _table(group, [f"{q}_profile" for q in pooled])
        lines += [f"Shifts from {group[0].level}: {conclusion(group)}.", ""]
        noted = [f"- {row.level} ({row.outlet}): {note}" for row in group for note in row.notes]
        if noted:
            lines += ["Not measured, and why:", "", *noted, ""]
    path = out / "fidelity.md"
    path.write_text("\n".join(lines))
    return path


def _placebo_table(placebo: dict, runs: int) -> list[str]:
    lines = ["## How often chance stars a shift (placebo)", ""]
    if not placebo:
        return [*lines, "Not measured: it needs the noise row (the factor seed only).", ""]
    lines += [f"The preset's {runs} seeds and the noise row's {runs} fresh ones, up to "
              f"{2 * runs} runs of one scene (a run that left no track is left out), split "
              "into two halves in every way where the runs are even in number and the ways "
              f"at most {PLACEBO_SPLITS} (each counted below), else in {PLACEBO_SPLITS} ways "
              "drawn at random (seed 0), paired in order and compared as a level is with the "
              "preset: no effect at all, so every star is chance. A test that held its 5 % "
              "would star 5 % of the splits; read each factor's stars below against its "
              "number's rate here.", "",
              "| outlet | " + " | ".join(NUMBERS[n][0] for n in KEY_NUMBERS) + " |",
              "|---|" + "---|" * len(KEY_NUMBERS)]  # fmt: skip
    for case, rates in placebo.items():
        cells = []
        for name in KEY_NUMBERS:
            stars, tested = rates[name]
            cells.append(f"{100 * stars / tested:.0f} % ({stars} of {tested})" if tested else "-")
        lines.append(f"| {case} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _clock_table(clocks: dict) -> list[str]:
    lines = ["## clock and lag range (the preset's runs, no new runs)", "",
             "| outlet | stretch | alpha_x dist | alpha_z dist | alpha_x time | alpha_z time |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for case, fits in clocks.items():
        for stretch, (distance, in_time) in fits.items():
            cells = []
            for fit in (distance, in_time):
                for c in range(2):
                    cells.append(
                        "-"
                        if fit is None
                        else Estimate(float(fit.exponent[c]), *map(float, fit.interval[c])).text()
                    )
            lines.append(f"| {case} | {stretch} | " + " | ".join(cells) + " |")
    lines += ["", "The time clock's stretches are the frame lags times the median frame "
              "interval (the fall per frame is fixed, its duration is not).", ""]  # fmt: skip
    lines += ["Each fit's shift from the paper's clock (time) over the default lags, paired "
              "over the same runs: the difference refitted without each run (the delete-one-"
              "run jackknife, t on runs - 1), shift +- half-width, * where the 95 % interval "
              "excludes 0:", "",
              "| outlet | stretch | alpha_x dist | alpha_z dist | alpha_x time | alpha_z time |",
              "|---|---|---|---|---|---|"]  # fmt: skip
    for case, fits in clocks.items():
        reference = fits.get(CLOCK_REFERENCE[0], (None, None))[1]
        for stretch, pair in fits.items():
            cells = []
            for clock, fit in zip(("distance", "time"), pair, strict=True):
                for c in range(2):
                    if (stretch, clock) == CLOCK_REFERENCE:
                        cells.append("(reference)")
                        continue
                    mine, theirs = _replicates(fit, c), _replicates(reference, c)
                    shift = None if mine is None or theirs is None else paired_shift(mine, theirs)
                    cells.append("-" if shift is None else _shift_text(*shift))
            lines.append(f"| {case} | {stretch} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _shift_text(shift: float, half: float) -> str:
    return f"{shift:+.3f} +- {half:.3f}" + ("*" if abs(shift) > half else "")


def _table(group: list[LevelResult], columns: list[str]) -> list[str]:
    heads = []
    for c in columns:
        name = NUMBERS.get(c.removesuffix("_pooled").removesuffix("_profile"), (c,))[0]
        if c.endswith(("_pooled", "_profile")):
            name += " pooled, jackknife" if c.endswith("_pooled") else " pooled, profile"
        heads.append({"runs": "runs (finished)", "wall": "s/run after fill | s/fill"}.get(c, name))
    lines = ["| level | outlet | " + " | ".join(heads) + " |",
             "|---|---|" + "---|" * sum(h.count("|") + 1 for h in heads)]  # fmt: skip
    for row in group:
        cells = []
        for c in columns:
            if c == "runs":
                cells.append(f"{row.runs} ({row.finished})")
            elif c == "wall":
                cells.append(f"{row.wall_time[0]:.0f} | "
                             + ("shared" if math.isnan(row.wall_time[1])
                                else f"{row.wall_time[1]:.0f}"))  # fmt: skip
            else:
                digits = NUMBERS.get(c.removesuffix("_pooled").removesuffix("_profile"),
                                     ("", 3))[1]  # fmt: skip
                cells.append(row.numbers.get(c, Estimate(math.nan)).text(digits))
        lines.append(f"| {row.level} | {row.outlet} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _figure(group: list[LevelResult], factor: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = list(dict.fromkeys(r.level for r in group))
    fig, axes = plt.subplots(1, len(KEY_NUMBERS), figsize=(3.6 * len(KEY_NUMBERS), 3.4),
                             constrained_layout=True)  # fmt: skip
    for ax, name in zip(axes, KEY_NUMBERS, strict=True):
        for shift, (outlet, colour) in zip((-0.1, 0.1), (("3.8 d", "C0"), ("11 d", "C1")),
                                           strict=True):  # fmt: skip
            rows = {r.level: r for r in group if r.outlet == outlet}
            x = np.arange(len(levels)) + shift
            est = [rows[level].numbers.get(name, Estimate(math.nan)) if level in rows
                   else Estimate(math.nan) for level in levels]  # fmt: skip
            value = np.array([e.value for e in est])
            low = np.array([e.low for e in est])
            high = np.array([e.high for e in est])
            error = np.vstack([value - low, high - value])
            ax.errorbar(x, value, yerr=np.where(np.isfinite(error), error, 0), fmt="o",
                        color=colour, capsize=3, label=outlet)  # fmt: skip
            paper = _paper(outlet, name)
            if math.isfinite(paper):
                ax.axhline(paper, color=colour, ls="--", lw=1)
        ax.set_xticks(range(len(levels)), levels, rotation=30, ha="right", fontsize=8)
        ax.set_title(NUMBERS[name][0], fontsize=10)
        ax.set_xlabel(factor)
    axes[0].legend(title="outlet (dashed: paper)", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _clock_figure(clocks: dict, path: Path) -> None:
    """alpha_x and alpha_z against the stretch fitted, on both clocks, both outlets."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stretches = list(next(iter(clocks.values())))
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.4), constrained_layout=True, sharey=True)
    for c, (ax, axis) in enumerate(zip(axes, "xz", strict=True)):
        for k, (outlet, fits) in enumerate(clocks.items()):
            colour = f"C{k}"
            for j, (clock, marker) in enumerate((("distance", "o"), ("time", "s"))):
                x = np.arange(len(stretches)) + 0.2 * (2 * k + j) - 0.3
                value, low, high = (np.full(len(stretches), math.nan) for _ in range(3))
                for i, stretch in enumerate(stretches):
                    fit = fits[stretch][j]
                    if fit is not None:
                        value[i] = fit.exponent[c]
                        low[i], high[i] = fit.interval[c]
                error = np.vstack([value - low, high - value])
                ax.errorbar(x, value, yerr=np.where(np.isfinite(error), error, 0), fmt=marker,
                            color=colour, mfc="white" if clock == "time" else colour,
                            capsize=3, label=f"{outlet}, {clock} clock")  # fmt: skip
            paper = _paper(outlet, f"alpha_{axis}")
            if math.isfinite(paper):
                ax.axhline(paper, color=colour, ls="--", lw=1)
        ax.set_xticks(range(len(stretches)), stretches, fontsize=8)
        ax.set_title(f"alpha_{axis}", fontsize=10)
        ax.set_xlabel("lags fitted")
    axes[0].set_ylabel("MSD exponent")
    axes[0].legend(fontsize=7, title="dashed: paper", title_fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
