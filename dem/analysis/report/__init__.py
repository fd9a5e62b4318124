"""The paper's figures and table from the statistics of each outlet (section 3-4 of the
paper; ``docs/model.md``).

In parts: :mod:`.statistics` (every statistic of one outlet, arrays in), :mod:`.table` (the
rows and the one :func:`verdict`), :mod:`.figures` (Figs. 1-3) and :mod:`.writers`
(``report.md``, ``report.json``). :func:`write_report` joins them; reading run files and
grouping them by scene is the caller's (``dem.analyze``).
"""

import fnmatch
import os
import shutil
import sys
import tempfile
from pathlib import Path

from ...checks import InputError, integer
from .figures import (
    figure_beverloo,
    figure_discharge,
    figure_msd,
    figure_packing,
    figure_pdfs,
    figure_pdfs_readings,
    figure_velocity,
)
from .statistics import (
    OutletData,
    OutletResult,
    beck_series,
    mean_over_runs,
    outlet_statistics,
    statistics_of,
)
from .table import PAPER, Row, beverloo_rows, table_rows, theory_rows, verdict
from .writers import write_json, write_markdown

__all__ = [
    "PAPER",
    "OutletData",
    "OutletResult",
    "Row",
    "beck_series",
    "beverloo_rows",
    "mean_over_runs",
    "outlet_statistics",
    "statistics_of",
    "table_rows",
    "theory_rows",
    "verdict",
    "write_report",
]


def write_report(outlets: list[OutletData], out: str | Path, *, seed: int = 0,
                 title: str = "", skipped=(), progress: bool = False,
                 workers: int | None = None) -> dict:  # fmt: skip
    """Statistics, figures, ``report.md`` and ``report.json`` in ``out``; returns the JSON.

    ``outlets``: one :class:`OutletData` per scene (in the order of the table); ``seed``:
    the generators of the Eq. 3.1 test's subsamples (one stream per outlet,
    :func:`statistics_of`);
    ``skipped``: names of inputs left out, listed; ``progress``: a bar over the outlets'
    statistics on stderr, then a line for the figures; ``workers``: processes for the
    statistics (default: the cores, at most one per outlet).
    The files are written into a temporary folder inside ``out`` and moved into place at the
    end, all or none: a report that fails midway leaves no partial files, and one whose move
    fails puts the earlier report's files back. Files of an earlier report in
    ``out`` that this one does not write are removed then (only a report's own names,
    :data:`REPORT_FILES` and Fig. 1's): no stale figure stays beside the new report.
    """
    out = Path(out)
    seed = integer("report", "seed", seed, 0)
    resolutions = {o.resolution for o in outlets}
    if None in resolutions and len(resolutions) > 1:
        raise InputError(
            "report: tracks whose frames come at a fixed rate (a table of "
            "tracks) and silo runs (frames at a fixed fall) cannot share a report"
        )
    if len(resolutions) > 1:
        raise InputError(f"report: the outlets mix sampling resolutions {sorted(resolutions)}")
    results = statistics_of(outlets, seed=seed, workers=workers, progress=progress)
    if progress:
        print(f"figures and report -> {out}", file=sys.stderr, flush=True)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".report-", dir=out))
    try:
        figures = _figures(results, staging, resolutions.pop())
        rows = table_rows(results)
        write_markdown(staging / "report.md", results, rows, figures, title, skipped)
        summary = write_json(staging / "report.json", results, rows, figures, title, skipped)
        written = [*figures, "report.md", "report.json"]
        stale = [p for p in _report_files(out) if p.name not in written]
        _move_into_place(staging, out, written)  # all or none
        for old in stale:  # an earlier report's, which this one does not list
            old.unlink()
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    shutil.rmtree(staging)  # empty but for the earlier report's replaced files
    return summary


def _move_into_place(staging: Path, out: Path, names: list[str]) -> None:
    """Move ``names`` from ``staging`` into ``out``, replacing an earlier report's files, all
    or none: a failure midway puts the earlier files back (set aside in ``staging`` first)
    and takes the new ones out."""
    for name in names:
        if (out / name).exists() and not (out / name).is_file():
            raise InputError(f"report: {out / name} is not a file: the report is not written")
    earlier = staging / ".earlier"
    earlier.mkdir()
    set_aside, placed = [], []
    try:
        for name in names:
            if (out / name).exists():
                os.replace(out / name, earlier / name)
                set_aside.append(name)
            os.replace(staging / name, out / name)
            placed.append(name)
    except BaseException:
        for name in placed:
            if name not in set_aside:
                (out / name).unlink(missing_ok=True)
        for name in set_aside:
            os.replace(earlier / name, out / name)
        raise


#: every file a report writes in its folder (the figures only where it has their data);
#: Fig. 1 is ``fig1_velocity_<outlet>.png``, one per outlet
REPORT_FILES = (
    "report.md", "report.json", "fig2_pdfs.png", "fig2s_pdfs_readings.png", "fig3_msd.png",
    "fig3s_msd_frame.png", "fig3s_msd_distance.png", "fig4_discharge.png",
    "fig5_beverloo.png", "packing_psi6.png",
)  # fmt: skip


def _report_files(out: Path) -> list[Path]:
    """The files in ``out`` that a report writes (:data:`REPORT_FILES`, Fig. 1's), nothing
    else."""
    names = [p for p in out.iterdir() if p.name in REPORT_FILES
             or fnmatch.fnmatchcase(p.name, "fig1_velocity_*.png")]  # fmt: skip
    return [p for p in names if p.is_file()]  # a folder of that name is not the report's


def _figures(results, out: Path, resolution: float | None) -> list[str]:
    """Figs. 1-3 (those the outlets have data for) in ``out``; their file names."""
    figures = []
    widths = [r.outlet for r in results]
    for r in results:
        if r.stages is None:  # every run clogged before the first stage, or no silo
            continue
        unique = widths.count(r.outlet) == 1
        name = f"fig1_velocity_{f'D{r.outlet:g}' if unique else r.data.scene_name}.png"
        figure_velocity(r, out / name)
        figures.append(name)
    figure_pdfs(results, out / "fig2_pdfs.png")
    figure_pdfs_readings(results, out / "fig2s_pdfs_readings.png")
    figures += ["fig2_pdfs.png", "fig2s_pdfs_readings.png"]
    if all(r.msd_time is not None for r in results):
        figure_msd(results, out / "fig3_msd.png", resolution, clock="time")
        figures.append("fig3_msd.png")
    # the frame lag: a distance fallen for our runs, a time for a camera's frames
    clock = "frame" if resolution is None else "distance"
    figure_msd(results, out / f"fig3s_msd_{clock}.png", resolution, clock=clock)
    figures.append(f"fig3s_msd_{clock}.png")
    for name, draw in (("fig4_discharge.png", figure_discharge),
                       ("fig5_beverloo.png", figure_beverloo),
                       ("packing_psi6.png", figure_packing)):  # fmt: skip
        if draw(results, out / name):
            figures.append(name)
    return figures
