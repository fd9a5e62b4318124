"""The report's figures, drawn from :class:`OutletResult` objects (matplotlib, Agg)."""

import math
from pathlib import Path

import numpy as np

from .statistics import LATE_FALL, PRIMARY_READING, READINGS, OutletResult
from .table import PAPER


def _plots():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_velocity(result: OutletResult, path: Path) -> None:
    """Fig. 1: the ensemble vertical velocity at the stored stages, one one-sided colour scale
    (the grains fall: v_z <= 0), the tracking window outlined, each stage's mean time."""
    plt = _plots()
    from matplotlib.patches import Rectangle

    stages, vz = result.stages, result.velocity[..., 1]
    count = vz.shape[0]
    columns = min(count, 4)
    rows = math.ceil(count / columns)
    # the outlet's jet would wash out the rest: the scale ends at the 99th percentile
    limit = float(np.nanpercentile(np.abs(vz), 99)) if np.any(np.isfinite(vz)) else 1.0
    rising = bool(np.nanmax(vz) > 0) if np.any(np.isfinite(vz)) else False
    fig, axes = plt.subplots(rows, columns, figsize=(2.3 * columns, 3.7 * rows), squeeze=False)
    extent = (0, stages.x[-1] + stages.x[0], 0, stages.z[-1] + stages.z[0])
    times = np.mean(stages.stage_time, axis=0)
    window = result.data.window
    for k, ax in enumerate(axes.flat):
        if k >= count:
            ax.axis("off")
            continue
        image = ax.imshow(vz[k], origin="lower", extent=extent, cmap="viridis",
                          vmin=-limit, vmax=0.0)  # fmt: skip
        if window is not None:
            x0, x1, z0, z1 = window
            ax.add_patch(Rectangle((x0, z0), x1 - x0, z1 - z0, fill=False, ec="w", lw=0.8))
        ax.set_ylim(0, min(extent[3], float(result.packing_height) + 3.0))
        ax.set_title(f"drop {stages.stage_drop[k]:.2f} d, t = {times[k]:.1f} tau", fontsize=7)
        ax.set_xlabel("x (d)", fontsize=7)
        ax.set_ylabel("z (d)", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.colorbar(image, ax=axes, shrink=0.6, label="v_z (sqrt(g d))",
                 extend="max" if rising else "neither")  # fmt: skip
    runs, total = stages.density.shape[0], len(result.runs)
    left_out = (
        ""
        if runs == total
        else (f" ({total - runs} of {total} left out: they stopped before the last stage)")
    )
    fig.suptitle(f"Fig. 1: mean vertical velocity, {result.label}, {runs} runs{left_out}",
                 fontsize=9)  # fmt: skip
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _pdf_panel(ax, reading, component: int, label: str, marker: str) -> None:
    binned = reading.pdf[component].binned
    ax.errorbar(binned.centres, binned.density, binned.error, fmt=marker, ms=3,
                label=f"{label} (p = {reading.pvalue[component]:.2g})")  # fmt: skip


def _pdf_references(ax) -> None:
    u = np.linspace(0, 8, 200)
    ax.plot(u, np.exp(-(u**2) / 2) / math.sqrt(2 * math.pi), "k:", lw=1, label="Gaussian")
    ax.plot(u, (2 / math.pi) / (1 + u**2) ** 2, "r-", lw=1, label="Eq. 3.1")
    ax.set_yscale("log")
    ax.set_ylim(1e-5, 1)
    ax.set_xlim(0, 8)
    ax.set_xlabel("|displacement| / std", fontsize=7)
    ax.set_ylabel("PDF", fontsize=7)


def figure_pdfs(results: list[OutletResult], path: Path) -> None:
    """Fig. 2 in the paper's layout: (a) horizontal and (b) vertical displacements, every
    outlet overlaid, the primary reading, against the Gaussian and Eq. 3.1."""
    plt = _plots()
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.6), sharey=True)
    markers = "v^os<>"
    for component, (ax, name) in enumerate(zip(axes, ("(a) horizontal x", "(b) vertical z"),
                                                strict=True)):  # fmt: skip
        for result, marker in zip(results, markers, strict=False):
            _pdf_panel(ax, result.readings[PRIMARY_READING], component, result.label, marker)
        _pdf_references(ax)
        ax.set_title(f"Fig. 2{name[:3]} {name[4:]}, reading {PRIMARY_READING}", fontsize=8)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_pdfs_readings(results: list[OutletResult], path: Path) -> None:
    """Supplementary to Fig. 2: every outlet (rows) under every drift reading (columns)."""
    plt = _plots()
    fig, axes = plt.subplots(len(results), len(READINGS), figsize=(3.2 * len(READINGS),
                             3.0 * len(results)), squeeze=False, sharey=True)  # fmt: skip
    for row, result in enumerate(results):
        for column, key in enumerate(READINGS):
            ax, reading = axes[row, column], result.readings.get(key)
            if reading is None:  # too little data for this reading (the report's notes)
                ax.set_axis_off()
                ax.set_title(f"{result.label}, reading {key}: not made", fontsize=7)
                continue
            for component, (label, marker) in enumerate((("x", "o"), ("z", "s"))):
                _pdf_panel(ax, reading, component, label, marker)
            _pdf_references(ax)
            ax.set_title(f"{result.label}, {reading.name}", fontsize=7)
            ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_msd(results: list[OutletResult], path: Path, resolution: float | None,
               clock: str = "time") -> None:  # fmt: skip
    """Fig. 3 in the paper's layout: <x^2>, <z^2> of each outlet against the time lag (in the
    tracks' time unit, tau for our runs; ``clock="time"``, the paper's) or the frame lag
    (``"distance"``: frames of ``resolution`` d of mean fall, top axis the distance fallen;
    ``"frame"``: frames at a fixed rate, a camera's), each fit over its range with a band
    for its 95 % interval, and the paper's slope as a dotted line."""
    plt = _plots()
    fig, axes = plt.subplots(1, len(results), figsize=(4.6 * len(results), 4.0), squeeze=False)
    late = f"{LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen"
    if clock == "time":
        fits_of = (("msd_fit_time", "default stretch"), ("msd_fit_time_late", late))
    else:
        fits_of = (("msd_fit", "default lags"), ("msd_fit_late", late))
    for ax, result, letter in zip(axes[0], results, "abcdef", strict=False):
        msd_of = result.msd_time if clock == "time" else result.msd
        reached = msd_of.pairs > 0
        lags, msd = np.asarray(msd_of.lags)[reached], msd_of.msd[reached]
        for component, (label, colour) in enumerate((("<x^2>", "C0"), ("<z^2>", "C1"))):
            ax.loglog(lags, msd[:, component], ".", ms=3, color=colour, label=label)
            for (attribute, range_name), style in zip(fits_of, ("-", "--"), strict=True):
                fit = getattr(result, attribute)
                if fit is None or not np.all(np.isfinite(fit.interval[component])):
                    continue
                k = np.asarray(fit.lags, float)
                slope, (low, high) = fit.exponent[component], fit.interval[component]
                pivot = math.sqrt(k[0] * k[-1])  # the band turns about the range's middle
                centre = fit.prefactor[component] * pivot**slope
                ax.fill_between(k, centre * (k / pivot) ** low, centre * (k / pivot) ** high,
                                color=colour, alpha=0.2, lw=0)  # fmt: skip
                ax.loglog(k, centre * (k / pivot) ** slope, style, color="k", lw=0.8,
                          label=f"{label[1]}, {range_name}: {slope:.3f} "
                                f"[{low:.3f}, {high:.3f}]")  # fmt: skip
            paper = _paper_slope(result, "xz"[component])
            if paper is not None:
                ends = np.asarray([lags[0], lags[-1]], float)
                middle = len(lags) // 2
                anchor = msd[middle, component] / lags[middle] ** paper
                ax.loglog(ends, anchor * ends**paper, ":", color=colour, lw=1.2,
                          label=f"paper: {label[1]} ~ t^{paper:g}")  # fmt: skip
        if clock == "time":
            ax.set_xlabel(f"time lag t ({result.data.time_unit})", fontsize=8)
        elif clock == "frame":
            ax.set_xlabel("lag (frames)", fontsize=8)
        else:
            ax.set_xlabel(f"lag (frames of {resolution:g} d mean fall)", fontsize=8)
            top = ax.secondary_xaxis("top", functions=(lambda k: k * resolution,
                                                       lambda s: s / resolution))  # fmt: skip
            top.set_xlabel("distance fallen (d)", fontsize=7)
        ax.set_ylabel("MSD (d^2)", fontsize=8)
        name = "Fig. 3" if clock == "time" else f"Fig. 3 on the {clock} clock"
        ax.set_title(f"{name} ({letter}): {result.label}", fontsize=9)
        ax.legend(fontsize=5.5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _paper_slope(result: OutletResult, axis: str) -> float | None:
    case = result.data.paper_case
    return None if case is None else PAPER[case][f"alpha_{axis}"]
