"""The report's figures, drawn from :class:`OutletResult` objects (matplotlib, Agg)."""

import math
from pathlib import Path

import numpy as np

from .statistics import READINGS, OutletResult


def _plots():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_velocity(result: OutletResult, path: Path) -> None:
    """Fig. 1: the ensemble vertical velocity at the stored stages, one colour scale."""
    plt = _plots()
    stages, vz = result.stages, result.velocity[..., 1]
    count = vz.shape[0]
    columns = min(count, 4)
    rows = math.ceil(count / columns)
    # the outlet's jet would wash out the rest: the scale ends at the 99th percentile
    limit = float(np.nanpercentile(np.abs(vz), 99)) if np.any(np.isfinite(vz)) else 1.0
    fig, axes = plt.subplots(rows, columns, figsize=(2.2 * columns, 3.6 * rows), squeeze=False)
    extent = (0, stages.x[-1] + stages.x[0], 0, stages.z[-1] + stages.z[0])
    for k, ax in enumerate(axes.flat):
        if k >= count:
            ax.axis("off")
            continue
        image = ax.imshow(vz[k], origin="lower", extent=extent, cmap="RdBu_r",
                          vmin=-limit, vmax=limit)  # fmt: skip
        ax.set_ylim(0, min(extent[3], float(result.packing_height) + 3.0))
        ax.set_title(f"drop {stages.stage_drop[k]:.2f} d", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.colorbar(image, ax=axes, shrink=0.6, label="v_z (sqrt(g d))")
    fig.suptitle(f"Fig. 1: mean vertical velocity, {result.label}, "
                 f"{stages.density.shape[0]} runs", fontsize=9)  # fmt: skip
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_pdfs(results: list[OutletResult], path: Path) -> None:
    """Fig. 2: displacement PDFs rescaled by their std, every drift reading side by side."""
    plt = _plots()
    fig, axes = plt.subplots(len(results), len(READINGS), figsize=(3.2 * len(READINGS),
                             3.0 * len(results)), squeeze=False, sharey=True)  # fmt: skip
    u = np.linspace(0, 8, 200)
    for row, result in enumerate(results):
        for column, key in enumerate(READINGS):
            ax, reading = axes[row, column], result.readings[key]
            for component, (label, marker) in enumerate((("x", "o"), ("z", "s"))):
                binned = reading.pdf[component].binned
                ax.errorbar(binned.centres, binned.density, binned.error, fmt=marker, ms=3,
                            label=f"{label} (p = {reading.pvalue[component]:.2g})")  # fmt: skip
            ax.plot(u, np.exp(-(u**2) / 2) / math.sqrt(2 * math.pi), "k--", lw=1, label="Gauss")
            ax.plot(u, (2 / math.pi) / (1 + u**2) ** 2, "r-", lw=1, label="Eq. 3.1")
            ax.set_yscale("log")
            ax.set_ylim(1e-5, 1)
            ax.set_xlim(0, 8)
            ax.set_title(f"{result.label}, {reading.name}", fontsize=7)
            ax.legend(fontsize=6)
            ax.set_xlabel("|u| / std", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_msd(results: list[OutletResult], path: Path, resolution: float) -> None:
    """Fig. 3: <x^2>, <z^2> against lag (frames; top axis: mean distance fallen)."""
    plt = _plots()
    fig, axes = plt.subplots(1, len(results), figsize=(4.5 * len(results), 3.8), squeeze=False)
    for ax, result in zip(axes[0], results, strict=True):
        lags, msd = result.msd.lags, result.msd.msd
        for component, label in enumerate(("<x^2>", "<z^2>")):
            ax.loglog(lags, msd[:, component], ".", ms=3, label=label)
            for fit in (result.msd_fit, result.msd_fit_late):
                if fit is None:
                    continue
                k = np.asarray(fit.lags, float)
                low, high = fit.interval[component]
                ax.loglog(k, fit.prefactor[component] * k ** fit.exponent[component], "-",
                          label=f"slope {fit.exponent[component]:.3f} "
                                f"[{low:.3f}, {high:.3f}]")  # fmt: skip
        ax.set_xlabel(f"lag (frames of {resolution:g} d mean fall)")
        ax.set_ylabel("MSD (d^2)")
        ax.set_title(f"Fig. 3: {result.label}", fontsize=9)
        top = ax.secondary_xaxis("top", functions=(lambda k: k * resolution,
                                                   lambda s: s / resolution))  # fmt: skip
        top.set_xlabel("distance fallen (d)", fontsize=7)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
