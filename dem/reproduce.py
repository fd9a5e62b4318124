"""``dem reproduce``: the paper end to end (ensembles of both outlets, the analysis, the theory
checks, the report) and, at quick scale, small sensitivity tables beyond the paper.

Everything lands under one folder: ``runs/`` (run files, one settled packing per seed shared
by both outlets), ``report.md`` with its figures, ``sensitivity.md``. A second call reuses
every finished run file, so an interrupted reproduction continues where it stopped.
"""

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .checks import InputError, output_folder
from .ensemble import run_ensemble, run_path
from .scenes.silo import PRESETS, SiloScene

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


def _paths(out: Path, scene: SiloScene, runs: int) -> list[Path]:
    return [run_path(out, scene, seed) for seed in range(runs)]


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
    started = time.perf_counter()
    _say(progress, f"[1/3] {runs} runs of each outlet at {scale} scale -> {runs_dir}")
    results = run_ensemble(scenes, runs, out=runs_dir, workers=workers, scheduler=scheduler,
                           threads=threads, reuse_packing=True, progress=progress)  # fmt: skip
    ensemble_time = time.perf_counter() - started
    failed = [r for r in results if r.status in ("error", "failed")]
    # analyze reads each file once and lists the unfinished ones it leaves out
    paths = [p for s in scenes for p in _paths(runs_dir, s, runs) if p.is_file()]
    _say(progress, f"[2/3] analysis of {len(paths)} run files ({len(failed)} failed)")
    title = (f"Silo discharge reproduced at {scale} scale ({runs} runs per outlet)"
             + (" — QUICK SCALE: qualitative only" if scale == "quick" else ""))  # fmt: skip
    animated = {s.silo.outlet_width: _paths(runs_dir, s, runs) for s in scenes}
    if (workers or os.cpu_count() or 1) > 1:
        # the animations need only the run files: drawn in a process of their own while the
        # statistics are computed
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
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
             f"- ensemble wall time {ensemble_time:.0f} s (finished runs are reused), "
             f"total so far {time.perf_counter() - started:.0f} s"]  # fmt: skip
    lines += [f"- FAILED: {r.scene} seed {r.seed}: {r.message}" for r in failed]
    lines += animation_lines
    with report.open("a") as f:
        f.write("\n".join(lines) + "\n")
    if sensitivity and scale == "quick":
        _say(progress, "[3/3] sensitivity at quick scale (11 d outlet)")
        write_sensitivity(out, runs_dir, cases["11 d"], min(runs, 2), workers, scheduler,
                          threads, progress)  # fmt: skip
        with report.open("a") as f:
            f.write("\nSensitivity beyond the paper: [sensitivity.md](sensitivity.md)\n")
    _say(progress, f"done in {time.perf_counter() - started:.0f} s: {report}")
    return report, len(failed)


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
                  f"{result.size / 1e6:.1f} MB, rendered in {result.seconds:.0f} s "
                  "(`dem render RUNFILE --out FILE.gif|.mp4` for any run)", ""]  # fmt: skip
    return lines


def _has_snapshots(path: Path) -> bool:
    from .runfile import open_run

    with open_run(path) as f:
        return "snapshots/time" in f and f["snapshots/time"].size > 0


def write_sensitivity(out: Path, runs_dir: Path, base: SiloScene, runs: int, workers,
                      scheduler, threads, progress: bool) -> None:  # fmt: skip
    """One small table per varied field: the 11 d outlet's key numbers for each value. The
    statistics of the preset and of each variant draw from streams of one seed, one stream
    a scene (:func:`dem.analysis.report.statistics_of`), on ``workers`` processes."""
    from .analysis.report import statistics_of

    variants = sensitivity_variants(base)
    scenes = [s for group in variants.values() for s in group]
    run_ensemble(scenes, runs, out=runs_dir, workers=workers, scheduler=scheduler,
                 threads=threads, reuse_packing=True, progress=progress)  # fmt: skip
    data = {s.name: _outlet_data(_paths(runs_dir, s, runs)) for s in [base, *scenes]}
    present = [name for name, d in data.items() if d is not None]
    computed = statistics_of([data[name] for name in present], seed=0, workers=workers,
                             progress=progress, desc="sensitivity statistics")  # fmt: skip
    result_of = dict(zip(present, computed, strict=True))
    base_result = result_of[base.name]
    lines = [f"# Sensitivity at quick scale ({base.name}, {runs} runs each)", "",
             "Each table varies one field of the scene; the first row is the preset. "
             "std and q: vertical one-frame displacements, drift removed per frame (reading b); "
             "alpha: MSD exponent of z; field change: relative L2 difference of the mean "
             "vertical velocity at the last stage from the preset's.", ""]  # fmt: skip
    for field, group in variants.items():
        lines += [f"## {field}", "",
                  "| value | std z (d) | q z [95 %] | alpha z [95 %] | flow rate | field change |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        lines.append(_sensitivity_row(base.value(field), base_result, base_result))
        for scene in group:
            if scene.name in result_of:
                lines.append(_sensitivity_row(scene.value(field), result_of[scene.name],
                                              base_result))  # fmt: skip
        lines.append("")
    (out / "sensitivity.md").write_text("\n".join(lines))


def _outlet_data(paths: list[Path]):
    """The finished runs among ``paths`` as one outlet's data (None if there are none)."""
    from .analyze import outlet_data
    from .runfile import read_run

    runs = [run for run in (read_run(p) for p in paths if p.is_file()) if run.summary.finished]
    if not runs:
        return None
    return outlet_data(runs, f"D = {runs[0].summary.scene.silo.outlet_width:g} d", None)


def _sensitivity_row(value, result, base_result) -> str:
    b = result.readings["b"]
    fit = result.msd_fit
    alpha = (f"{fit.exponent[1]:.3f} [{fit.interval[1][0]:.3f}, {fit.interval[1][1]:.3f}]"
             if fit is not None else "-")  # fmt: skip
    rates = [s.flow_rate for s in result.runs if s.flow_rate is not None]
    ours, theirs = result.velocity[-1, ..., 1], base_result.velocity[-1, ..., 1]
    both = np.isfinite(ours) & np.isfinite(theirs)
    change = float(np.linalg.norm(ours[both] - theirs[both]) / np.linalg.norm(theirs[both]))
    q, (low, high) = b.q[1], b.q_interval[1]
    return (f"| {value} | {b.std[1]:.2e} | {q:.3f} [{low:.3f}, {high:.3f}] | {alpha} | "
            f"{np.mean(rates):.2f} | {change:.3f} |")  # fmt: skip


def _say(progress: bool, message: str) -> None:
    if progress:
        print(message, flush=True)
