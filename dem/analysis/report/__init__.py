"""The paper's figures and table from the statistics of each outlet (section 3-4 of the
paper; ``docs/model.md``).

In parts: :mod:`.statistics` (every statistic of one outlet, arrays in), :mod:`.table` (the
rows and the one :func:`verdict`), :mod:`.figures` (Figs. 1-3) and :mod:`.writers`
(``report.md``, ``report.json``). :func:`write_report` joins them; reading run files and
grouping them by scene is the caller's (``dem.analyze``).
"""

from pathlib import Path

import numpy as np

from ...checks import InputError
from .figures import (
    figure_beverloo,
    figure_discharge,
    figure_msd,
    figure_packing,
    figure_pdfs,
    figure_pdfs_readings,
    figure_velocity,
)
from .statistics import OutletData, OutletResult, mean_over_runs, outlet_statistics
from .table import PAPER, Row, beverloo_rows, table_rows, theory_rows, verdict
from .writers import write_json, write_markdown

__all__ = [
    "PAPER",
    "OutletData",
    "OutletResult",
    "Row",
    "beverloo_rows",
    "mean_over_runs",
    "outlet_statistics",
    "table_rows",
    "theory_rows",
    "verdict",
    "write_report",
]


def write_report(outlets: list[OutletData], out: str | Path, *, seed: int = 0,
                 title: str = "", skipped=()) -> dict:  # fmt: skip
    """Statistics, figures, ``report.md`` and ``report.json`` in ``out``; returns the JSON.

    ``outlets``: one :class:`OutletData` per scene (in the order of the table); ``seed``:
    the bootstrap's and subsamples' generator; ``skipped``: names of inputs left out, listed.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    resolutions = {o.resolution for o in outlets}
    if len(resolutions) > 1:
        raise InputError(f"report: the outlets mix sampling resolutions {sorted(resolutions)}")
    rng = np.random.default_rng(seed)
    results = [outlet_statistics(o, rng=rng) for o in outlets]
    figures = []
    widths = [r.outlet for r in results]
    for r in results:
        if r.stages is None:  # every run clogged before the first stage
            continue
        unique = widths.count(r.outlet) == 1
        name = f"fig1_velocity_{f'D{r.outlet:g}' if unique else r.data.scene_name}.png"
        figure_velocity(r, out / name)
        figures.append(name)
    figure_pdfs(results, out / "fig2_pdfs.png")
    figure_pdfs_readings(results, out / "fig2s_pdfs_readings.png")
    resolution = resolutions.pop()
    figure_msd(results, out / "fig3_msd.png", resolution, clock="time")
    figure_msd(results, out / "fig3s_msd_distance.png", resolution, clock="distance")
    figures += ["fig2_pdfs.png", "fig2s_pdfs_readings.png", "fig3_msd.png",
                "fig3s_msd_distance.png"]  # fmt: skip
    for name, draw in (("fig4_discharge.png", figure_discharge),
                       ("fig5_beverloo.png", figure_beverloo),
                       ("packing_psi6.png", figure_packing)):  # fmt: skip
        if draw(results, out / name):
            figures.append(name)
    rows = table_rows(results)
    write_markdown(out / "report.md", results, rows, figures, title, skipped)
    return write_json(out / "report.json", results, rows, figures, title, skipped)
