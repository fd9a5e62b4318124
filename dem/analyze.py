"""``dem analyze``: run files in, the report out. The run layer's side of the report: each
file is read once (:func:`dem.runfile.read_run`), the runs are grouped by scene identity
(:meth:`SiloScene.key`), and each group becomes one outlet of
:func:`dem.analysis.report.write_report`.
"""

import sys
from pathlib import Path

from tqdm.auto import tqdm

from .analysis.report import PAPER, OutletData, write_report
from .checks import InputError, integer, report_folder, same_file
from .runfile import Run, read_run, stack_stages, tracks_from
from .scenes.silo import PRESETS, SiloScene

#: the paper's outlet each preset reproduces
PAPER_CASES = {"paper-3.8d": "3.8 d", "quick-3.8d": "3.8 d", "paper-11d": "11 d",
               "quick-11d": "11 d"}  # fmt: skip


def paper_case(scene: SiloScene) -> str | None:
    """The paper's outlet ("3.8 d", "11 d") if ``scene`` is one of the presets that reproduce
    it (same physics and measurements, whatever its name), else None."""
    for name, case in PAPER_CASES.items():
        if PRESETS[name].key() == scene.key():
            return case
    return None


def outlet_data(runs: list[Run], label: str, case: str | None) -> OutletData:
    """One scene's runs as the report's input."""
    scene = runs[0].summary.scene
    staged = [r for r in runs if r.stages is not None]
    most = max((r.stages.stage_drop.size for r in staged), default=0)
    # a clogged run never reaches the last stages: Fig. 1 averages the runs that reach all
    full = [r for r in staged if r.stages.stage_drop.size == most > 0]
    stages = (
        stack_stages([r.stages for r in full], [r.summary.path for r in full]) if full else None
    )
    return OutletData(
        label=label, outlet_width=scene.silo.outlet_width, scene_name=scene.name,
        scene_key=scene.key(), paper_case=case, summaries=[r.summary for r in runs],
        tracks=tracks_from([r.tracking for r in runs]), resolution=scene.measure.resolution,
        observables=[r.observables for r in runs], stages=stages,
        window=runs[0].tracking.window, exit_times=[r.exit_times for r in runs],
        settled=next((r.settled for r in runs if r.settled is not None), None),
        silo_width=scene.silo.silo_width,
    )  # fmt: skip


def analyze(paths: list[str | Path], out: str | Path, *, seed: int = 0, title: str = "",
            paper_cases: dict[str, str] | None = None, progress: bool = False,
            workers: int | None = None) -> dict:  # fmt: skip
    """Figures, ``report.md`` and ``report.json`` in ``out`` from run files (any mix of
    scenes); returns the JSON. ``paper_cases``: scene key -> the paper's outlet, for scenes
    that are not presets (default: :func:`paper_case`). ``progress``: bars on stderr for the
    reading and for each outlet's statistics (a minute or more an outlet). ``workers``:
    processes for the outlets' statistics (default: the cores, at most one per outlet)."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("analyze: give at least one run file")
    seed = integer("analyze", "seed", seed, 0)
    for key, case in (paper_cases or {}).items():  # before minutes of statistics
        if case not in PAPER:
            raise InputError(f"analyze: paper_cases[{key!r}] must be one of the paper's "
                             f"outlets {list(PAPER)}, got {case!r}")  # fmt: skip
    for i, path in enumerate(paths):
        if any(same_file(path, other) for other in paths[:i]):
            raise InputError(f"analyze: {path} is given twice: each run must count once")
    with report_folder("analyze", "out", out) as out:  # before minutes of reading and fitting
        groups: dict[str, list[Run]] = {}
        runs_of: dict[tuple[str, int], Path] = {}
        skipped = []
        # shown after a second only: a bad first file's error stays the one line on stderr
        reading = tqdm(
            paths, desc="reading run files", unit="file", delay=1.0, disable=not progress
        )
        for path in reading:
            run = read_run(path)
            identity = (run.summary.scene.key(), run.summary.seed)
            if identity in runs_of:  # a copy under another name: the same run twice
                raise InputError(
                    f"analyze: {path} and {runs_of[identity]} hold the same scene and seed "
                    f"({run.summary.scene.name}, seed {run.summary.seed}): each run must "
                    "count once"
                )
            runs_of[identity] = path
            if not run.summary.finished or run.tracking is None:
                skipped.append(f"{path} ({run.summary.status}: no finished discharge)")
                continue
            groups.setdefault(run.summary.scene.key(), []).append(run)
        if not groups:
            raise InputError("analyze: none of the run files holds a finished discharge")
        if skipped and progress:  # on the terminal too, not only in report.md
            for line in skipped:
                print(f"analyze: skipped {line}", file=sys.stderr)
        ordered = sorted(groups.values(), key=lambda g: (g[0].summary.scene.silo.outlet_width,
                                                         g[0].summary.scene.name))  # fmt: skip
        widths = [g[0].summary.scene.silo.outlet_width for g in ordered]
        outlets = []
        for runs in ordered:
            scene = runs[0].summary.scene
            label = f"D = {scene.silo.outlet_width:g} d"
            if widths.count(scene.silo.outlet_width) > 1:
                label += f" ({scene.name})"
            case = (paper_cases or {}).get(scene.key()) or paper_case(scene)
            outlets.append(outlet_data(runs, label, case))
        return write_report(outlets, out, seed=seed, title=title, skipped=skipped,
                            progress=progress, workers=workers)  # fmt: skip
