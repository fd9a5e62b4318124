"""``dem reproduce``: the paper end to end (ensembles of both outlets, the analysis, the theory
checks, the report) and, at quick scale, small sensitivity tables beyond the paper.

Everything lands under one folder: ``runs/`` (run files, one settled packing per seed shared
by both outlets), ``report.md`` with its figures, ``sensitivity.md``. A second call reuses
every finished run file, so an interrupted reproduction continues where it stopped.
"""

import math
import multiprocessing
import os
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .checks import InputError, output_folder
from .ensemble import run_ensemble, run_path
from .scenes.silo import PRESETS, SiloScene

if TYPE_CHECKING:  # the analysis loads scipy and matplotlib: imported where it runs
    from .analysis.report import OutletData

SCALES = {"quick": 10, "paper": 20}  # default runs per outlet
# the report's animations: a few MB at most (a quick-scale frame of 1500 grains at 60 dpi
# is about 70 kB of GIF)
ANIMATION_FRAMES = 40
ANIMATION_DPI = 60


def sensitivity_variants(base: SiloScene) -> dict[str, list[SiloScene]]:
    """The quick-scale variants of one preset: each differs from ``base`` in one field."""

    def variant(label: str, **changes) -> SiloScene:
        return base.replace(name=f"{base.name}-{label}", **changes)

    return {
        "clip_attractive": [variant("noclip", clip_attractive=False)],
        "kernel_width": [variant("kernel0.5", kernel_width=0.5),
                         variant("kernel1.0", kernel_width=1.0)],
        "resolution": [variant("res0.005", resolution=0.005),
                       variant("res0.02", resolution=0.02)],
        "dt": [variant("dt0.5", dt=0.5 * base.integration.dt)],
    }  # fmt: skip


def _paths(out: Path, scene: SiloScene, runs: int, first: int = 0) -> list[Path]:
    return [run_path(out, scene, seed) for seed in range(first, first + runs)]


def reproduce(
    *, scale: str = "quick", runs: int | None = None, workers: int | None = None,
    scheduler: str | None = None, threads: int | None = None, out: str | Path = "reproduction",
    sensitivity: bool = True, progress: bool = True,
) -> tuple[Path, int]:  # fmt: skip
    """Run, analyse and report; returns the path of ``report.md`` and how many runs failed.
    ``threads``: numba threads per run (:func:`dem.ensemble.run_ensemble`); ``workers``
    also bounds the processes of the analysis (the statistics, one outlet a process, and the
    animations beside them)."""
    from .analyze import analyze

    if scale not in SCALES:
        raise InputError(f"reproduce: scale must be one of {', '.join(SCALES)}, got {scale!r}")
    runs = SCALES[scale] if runs is None else runs
    # the report goes into out after the ensemble: a folder that cannot hold it fails now
    out = output_folder("reproduce", "out", out)
    runs_dir = out / "runs"
    # the paper's outlets and the presets that reproduce them, keyed by the paper's case
    cases = {"3.8 d": PRESETS[f"{scale}-3.8d"], "11 d": PRESETS[f"{scale}-11d"]}
    scenes = list(cases.values())
    sensitive = sensitivity and scale == "quick"
    # the sensitivity's runs join the ensemble: one pool of tasks, longest first, keeps both
    # workers busy to the end (its variants of the preset's fill share the preset's tasks)
    variants = ([s for group in sensitivity_variants(cases["11 d"]).values() for s in group]
                if sensitive else [])  # fmt: skip
    started = time.perf_counter()
    _say(progress, f"[1/3] {runs} runs of each outlet at {scale} scale"
         + (f", {min(runs, 2)} of each sensitivity variant" if sensitive else "")
         + f" -> {runs_dir}")  # fmt: skip
    counts = [runs] * len(scenes) + [min(runs, 2)] * len(variants)
    results = run_ensemble(scenes + variants, counts, out=runs_dir, workers=workers,
                           scheduler=scheduler, threads=threads, reuse_packing=True,
                           progress=progress)  # fmt: skip
    ensemble_time = time.perf_counter() - started
    main = {s.name for s in scenes}
    failed = [r for r in results if r.status in ("error", "failed") and r.scene in main]
    # analyze reads each file once and lists the unfinished ones it leaves out
    paths = [p for s in scenes for p in _paths(runs_dir, s, runs) if p.is_file()]
    _say(progress, f"[2/3] analysis of {len(paths)} run files ({len(failed)} failed)")
    title = (f"Silo discharge reproduced at {scale} scale ({runs} runs per outlet)"
             + (" — QUICK SCALE: qualitative only" if scale == "quick" else ""))  # fmt: skip
    animated = {s.silo.outlet_width: _paths(runs_dir, s, runs) for s in scenes}
    if (workers or os.cpu_count() or 1) > 1:
        # the animations need only the run files: drawn in a process of their own, which
        # yields to the statistics' processes and takes the core they leave when the report's
        # figures are drawn in this one
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(1, mp_context=context, initializer=_yield_cpu) as pool:
            animations = pool.submit(write_animations, out, animated)
            analyze(paths, out, title=title, paper_cases=_paper_cases(cases),
                    progress=progress, workers=workers)  # fmt: skip
            animation_lines = animations.result()
    else:
        analyze(paths, out, title=title, paper_cases=_paper_cases(cases), progress=progress,
                workers=workers)  # fmt: skip
        animation_lines = write_animations(out, animated)
    report = out / "report.md"
    lines = ["", "## Run", "",
             f"- ensemble wall time {ensemble_time:.0f} s"
             + (" with the sensitivity's runs" if sensitive else "")
             + " (finished runs are reused), "
             f"total so far {time.perf_counter() - started:.0f} s"]  # fmt: skip
    lines += run_lines(results, main)
    lines += animation_lines
    with report.open("a") as f:
        f.write("\n".join(lines) + "\n")
    if sensitive:
        _say(progress, "[3/3] sensitivity at quick scale (11 d outlet)")
        write_sensitivity(out, runs_dir, cases["11 d"], min(runs, 2), runs)
        with report.open("a") as f:
            f.write("\nSensitivity beyond the paper: [sensitivity.md](sensitivity.md)\n")
    _say(progress, f"done in {time.perf_counter() - started:.0f} s: {report}")
    return report, len(failed)


def run_lines(results, main: set[str]) -> list[str]:
    """report.md's lines on the ensemble's runs: each failed run of the ``main`` scenes
    (the paper's), then each other run whose file of another library version was kept beside
    (:attr:`dem.ensemble.EnsembleResult.kept`), FAILED where its new run failed too."""

    def failed(r) -> bool:
        return r.status in ("error", "failed")

    lines = [f"- FAILED: {r.scene} seed {r.seed}: {r.message}"
             for r in results if failed(r) and r.scene in main]  # fmt: skip
    kept = [r for r in results if r.kept and not (failed(r) and r.scene in main)]
    return lines + [f"- {'FAILED: ' * failed(r)}{r.scene} seed {r.seed}: {r.message}"
                    for r in kept]  # fmt: skip


def _yield_cpu() -> None:
    if hasattr(os, "nice"):  # POSIX
        os.nice(10)


def _paper_cases(cases: dict[str, SiloScene]) -> dict[str, str]:
    return {scene.key(): case for case, scene in cases.items()}


def write_animations(out: Path, paths: dict[float, list[Path]]) -> list[str]:
    """One short GIF per outlet (its first finished run with snapshots, at most
    ``ANIMATION_FRAMES`` frames) in ``out``, ``paths`` by outlet width; the report's lines
    for them."""
    from .render import render
    from .runfile import read_summary

    lines = ["", "## Animations", ""]
    for width, candidates in paths.items():
        path = next((p for p in candidates if p.is_file() and read_summary(p).finished
                     and _has_snapshots(p)), None)  # fmt: skip
        name, case = f"discharge_D{width:g}.gif", f"{width:g} d"
        if path is None:
            lines.append(f"- D = {case}: no finished run with snapshots to animate")
            continue
        result = render(path, out / name, max_frames=ANIMATION_FRAMES, dpi=ANIMATION_DPI)
        lines += [f"![D = {case}]({name})", "",
                  f"D = {case}, {path.name}: {result.frames} frames, speed colour, "
                  f"{result.size / 1e6:.1f} MB, rendered in {result.cpu_seconds:.1f} s of CPU "
                  "(`dem render RUNFILE --out FILE.gif|.mp4` for any run)", ""]  # fmt: skip
    return lines


def _has_snapshots(path: Path) -> bool:
    from .runfile import open_run

    with open_run(path) as f:
        return "snapshots/time" in f and f["snapshots/time"].size > 0


def write_sensitivity(out: Path, runs_dir: Path, base: SiloScene, runs: int,
                      preset_runs: int) -> None:  # fmt: skip
    """One small table per varied field: the 11 d outlet's key numbers for each value, from
    the first ``runs`` seeds of ``base`` and of its :func:`sensitivity_variants` in
    ``runs_dir``, beside the seed noise of such a row (:func:`seed_noise`, from the
    preset's ``preset_runs`` seeds in disjoint groups of ``runs`` finished runs)."""
    from .analysis.report.statistics import JACKKNIFE_RUNS
    from .analysis.report.writers import made_by_line

    variants = sensitivity_variants(base)
    scenes = [s for group in variants.values() for s in group]
    numbers, finished, versions = {}, {}, Counter()
    for scene in [base, *scenes]:
        data = _outlet_data(_paths(runs_dir, scene, runs))
        if data is not None:
            numbers[scene.name] = sensitivity_numbers(data)
            finished[scene.name] = len(data.summaries)
            versions.update(s.library_version for s in data.summaries)
    base_numbers = numbers[base.name]
    # the preset row's seeds, then its further seeds in groups of runs; a failed run drops
    # its group (a row of fewer runs has another noise)
    groups = [base_numbers] if finished[base.name] == runs else []
    for first in range(runs, preset_runs - runs + 1, runs) if groups else ():
        data = _outlet_data(_paths(runs_dir, base, runs, first))
        if data is not None and len(data.summaries) == runs:
            groups.append(sensitivity_numbers(data))
            versions.update(s.library_version for s in data.summaries)
    noise = seed_noise(groups) if len(groups) >= NOISE_GROUPS else None
    tables, judged = [], 0
    for field, group in variants.items():
        tables += [f"## {field}", "",
                   "| value | std z (d) | q z [95 %] | alpha z [95 %] | flow rate | "
                   "field change | against seed noise |",
                   "|---|---|---|---|---|---|---|"]  # fmt: skip
        tables.append(_sensitivity_row(base.value(field), base_numbers, base_numbers, None)[0])
        if noise is not None:
            tables.append(_noise_row(noise))
        for scene in group:
            if scene.name in numbers:
                row, count = _sensitivity_row(scene.value(field), numbers[scene.name],
                                              base_numbers, noise)  # fmt: skip
                tables.append(row)
                judged += count
        tables.append("")
    interval = ("its profile-likelihood interval: the sampling noise of the increments "
                "alone, far narrower than the spread between seeds" if runs < JACKKNIFE_RUNS
                else "its delete-one-run jackknife interval")  # fmt: skip
    lines = [f"# Sensitivity at quick scale ({base.name}, {runs} runs each)", "",
             "Each table varies one field of the scene; the first row is the preset. "
             "std and q: vertical one-frame displacements, drift removed per frame (reading b); "
             "alpha: MSD exponent of z; field change: relative L2 difference of the mean "
             f"vertical velocity at the last stage from the preset's. q's brackets are "
             f"{interval}.", "", made_by_line(versions)]  # fmt: skip
    if len(versions) > 1:
        lines.append("- the rows mix run files of several versions: a difference between "
                     "rows may come from the code, not from the field varied")  # fmt: skip
    lines.append("")
    if not groups:
        lines += [f"No seed-noise row: {finished[base.name]} of the preset row's {runs} runs "
                  "finished, and the noise of its other seeds would be that of a row of "
                  f"{runs}. Without it no difference below can be told from seed noise.",
                  ""]  # fmt: skip
    elif noise is None:
        lines += [f"No seed-noise row: it needs {NOISE_GROUPS} groups of {runs} finished runs "
                  f"of the preset's seeds, and its {preset_runs} seeds here give "
                  f"{len(groups)}. Without it no difference below can be told from seed "
                  "noise.", ""]  # fmt: skip
    else:
        k = noise.groups
        lines += [f"seed noise: the 95 % prediction interval of each number for {runs} other "
                  f"seeds of the preset, from k = {k} disjoint groups of {runs} of its seeds "
                  f"(the first the preset row's): mean +- t s sqrt(1 + 1/k), Student's t at "
                  f"97.5 % with k - 1 = {k - 1} degrees of freedom. The field change is "
                  f"measured from the first group, so its bound comes from the other k - 1: "
                  f"one-sided, t at 95 % with {k - 2} degrees of freedom and "
                  f"sqrt(1 + 1/(k - 1)). A variant's number outside is marked *beyond* in the "
                  f"last column; inside, it is not told apart from another draw of seeds. "
                  f"Each verdict is a 5 % test of one number: of the {judged} judged, at most "
                  f"{0.05 * judged:.1f} on average are *beyond* by chance alone (fewer: the "
                  "kernel-width and resolution variants share the preset's trajectories, and "
                  "with them most of its numbers).", ""]  # fmt: skip
    (out / "sensitivity.md").write_text("\n".join(lines + tables))


def _outlet_data(paths: list[Path]):
    """The finished runs among ``paths`` as one outlet's data (None if there are none)."""
    from .analyze import outlet_data
    from .runfile import read_run

    runs = [run for run in (read_run(p) for p in paths if p.is_file()) if run.summary.finished]
    if not runs:
        return None
    return outlet_data(runs, f"D = {runs[0].summary.scene.silo.outlet_width:g} d", None)


@dataclass(frozen=True)
class SensitivityNumbers:
    """The numbers of one row of a sensitivity table: reading (b)'s vertical increments."""

    std: float  # d, before rescaling
    q: float
    q_interval: list  # 95 %: as in the report (jackknife over >= 3 runs, else the profile)
    msd_fit: object  # the MSD exponent fit of reading b, default lags (None: not made)
    flow_rate: float  # the runs' mean
    velocity: np.ndarray | None  # the mean vertical velocity at the last stage (None: no stage)


def sensitivity_numbers(data: "OutletData") -> SensitivityNumbers:
    """The report's numbers that a sensitivity row shows, computed as
    :func:`dem.analysis.report.outlet_statistics` computes them (the same numbers), and
    nothing else: the other readings, the Eq. 3.1 tests, Beck's method and the other MSD fits
    took three quarters of the time and are not in the table. Every interval here is a
    jackknife over runs (over tracks for the MSD fit of a single run), or a profile likelihood
    for q below 3 runs."""
    from superstat.fit import fit_qgaussian

    from .analysis import frame_drift, increments, stage_average_velocity
    from .analysis.report.statistics import (
        JACKKNIFE_RUNS,
        MIN_DENSITY,
        _fit,
        _jackknife_q,
        reading_std,
    )

    reading = frame_drift(data.tracks)
    values = reading.standardised[:, 1]
    run = reading.tracks.run[increments(reading.tracks).track[reading.keep]]
    runs = np.unique(run)
    try:
        fit = fit_qgaussian(values, loc=0.0)
        q, interval = fit.q, list(fit.q_interval)
    except InputError:  # no q-Gaussian fits: a nan row, as in the report
        q, interval = math.nan, [math.nan, math.nan]
    if runs.size >= JACKKNIFE_RUNS and math.isfinite(q):
        interval = _jackknife_q(values, run, runs, q)[0]
    msd_fit = _fit(reading.corrected_tracks(), [], "reading b, default lags")
    rates = [s.flow_rate for s in data.summaries if s.flow_rate is not None]
    stages = data.stages
    velocity = (None if stages is None else stage_average_velocity(
        stages.density, stages.momentum, min_density=MIN_DENSITY)[-1, ..., 1])  # fmt: skip
    return SensitivityNumbers(reading_std(reading, 1), q, interval,
                              msd_fit, float(np.mean(rates)), velocity)  # fmt: skip


#: the fewest disjoint groups of the preset's seeds a seed-noise row is made from (a spread
#: with at least 2 degrees of freedom; 1 for the field change, measured from the first)
NOISE_GROUPS = 3
#: the columns of a sensitivity row that seed noise is given for, in the table's order
NOISE_COLUMNS = ("std z", "q z", "alpha z", "flow rate", "field change")


@dataclass(frozen=True)
class SeedNoise:
    """What seed-to-seed noise alone does to a sensitivity row: for each of
    :data:`NOISE_COLUMNS`, the interval in which another group of the preset's seeds falls
    (95 %, :func:`seed_noise`); ``groups``: how many groups it comes from."""

    groups: int
    intervals: dict[str, tuple[float, float]]


def _columns(numbers: SensitivityNumbers, base: SensitivityNumbers) -> dict[str, float]:
    fit = numbers.msd_fit
    return {"std z": numbers.std, "q z": numbers.q,
            "alpha z": float(fit.exponent[1]) if fit is not None else math.nan,
            "flow rate": numbers.flow_rate,
            "field change": _field_change(numbers.velocity, base.velocity)}  # fmt: skip


def seed_noise(groups: list[SensitivityNumbers], confidence: float = 0.95) -> SeedNoise:
    """The seed noise of a sensitivity row from the rows of k disjoint groups of the preset's
    seeds (``groups[0]``: the preset row's own). Each column's interval is the normal
    prediction interval of one more group, mean +- t s sqrt(1 + 1/k) with Student's t at
    (1 + ``confidence``)/2 and k - 1 degrees of freedom, from the groups whose value is
    finite (NaN where fewer than 2 are). The field change is measured from the first group,
    whose own is 0: its bound comes from the k - 1 others and is one-sided, t at
    ``confidence`` (a variant of the same trajectories changes the field less than any other
    seeds do)."""
    from scipy import stats

    base = groups[0]
    columns = [_columns(g, base) for g in groups]
    intervals = {}
    for name in NOISE_COLUMNS:
        values = np.array([c[name] for c in (columns[1:] if name == "field change" else columns)])
        values = values[np.isfinite(values)]
        k = values.size
        if k < 2:
            intervals[name] = (math.nan, math.nan)
            continue
        one_sided = name == "field change"
        level = confidence if one_sided else 0.5 * (1.0 + confidence)
        half = stats.t.ppf(level, k - 1) * np.std(values, ddof=1) * math.sqrt(1.0 + 1.0 / k)
        low = -math.inf if one_sided else float(values.mean() - half)
        intervals[name] = (low, float(values.mean() + half))
    return SeedNoise(len(groups), intervals)


def _field_change(ours, theirs) -> float:
    """The relative L2 difference of two fields where both are defined (NaN without one)."""
    if ours is None or theirs is None:  # every run clogged before the first stage
        return math.nan
    both = np.isfinite(ours) & np.isfinite(theirs)
    return float(np.linalg.norm(ours[both] - theirs[both]) / np.linalg.norm(theirs[both]))


def _sensitivity_row(value, numbers: SensitivityNumbers, base: SensitivityNumbers,
                     noise: SeedNoise | None) -> tuple[str, int]:  # fmt: skip
    """A table row, with its verdict against ``noise`` (none for None), and how many of its
    numbers were judged."""
    fit = numbers.msd_fit
    alpha = (f"{fit.exponent[1]:.3f} [{fit.interval[1][0]:.3f}, {fit.interval[1][1]:.3f}]"
             if fit is not None else "-")  # fmt: skip
    columns = _columns(numbers, base)
    low, high = numbers.q_interval
    judged = {}
    if noise is None:
        verdict = ""
    else:
        judged = {name: v for name, v in columns.items()
                  if math.isfinite(v) and math.isfinite(noise.intervals[name][1])}  # fmt: skip
        beyond = [name for name, v in judged.items()
                  if not noise.intervals[name][0] <= v <= noise.intervals[name][1]]  # fmt: skip
        unjudged = [name for name in columns if name not in judged]
        verdict = f"*beyond*: {', '.join(beyond)}" if beyond else "within"
        if unjudged:
            verdict += f" ({', '.join(unjudged)} not judged)"
    return (f"| {value} | {numbers.std:.2e} | {numbers.q:.3f} [{low:.3f}, {high:.3f}] | "
            f"{alpha} | {numbers.flow_rate:.2f} | {columns['field change']:.3f} | "
            f"{verdict} |"), len(judged)  # fmt: skip


def _noise_row(noise: SeedNoise) -> str:
    def shown(name: str, digits: str) -> str:
        low, high = noise.intervals[name]
        if not math.isfinite(high):
            return "-"
        if name == "field change":
            return f"<= {high:{digits}}"
        return f"[{low:{digits}}, {high:{digits}}]"

    return (
        f"| seed noise ({noise.groups} groups) | {shown('std z', '.2e')} | "
        f"{shown('q z', '.3f')} | {shown('alpha z', '.3f')} | {shown('flow rate', '.2f')} "
        f"| {shown('field change', '.3f')} | |"
    )


def _say(progress: bool, message: str) -> None:
    if progress:
        print(message, flush=True)
