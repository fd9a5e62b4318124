"""The report's figures, drawn from :class:`OutletResult` objects (matplotlib, Agg)."""

import math
import warnings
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


# -- disks at true size: the report's packing figure and ``dem render`` --------------------
def disk_axes(plt, width: float, top: float, window=None, *, bottom: float = -1.5,
              inches: float = 4.5):  # fmt: skip
    """A figure for a silo ``width`` d wide shown from ``bottom`` to ``top`` (d) at equal
    scale, the tracking ``window`` (x0, x1, z0, z1) outlined; returns (fig, ax, colour-bar
    axes)."""
    from matplotlib.patches import Rectangle

    height = inches * (top - bottom) / (width + 3.0)
    fig, (ax, bar) = plt.subplots(1, 2, figsize=(inches + 1.0, height + 0.8),
                                  gridspec_kw={"width_ratios": [24, 1]})  # fmt: skip
    ax.set_xlim(-1.5, width + 1.5)
    ax.set_ylim(bottom, top)
    ax.set_aspect("equal")
    ax.set_xlabel("x (d)", fontsize=7)
    ax.set_ylabel("z (d)", fontsize=7)
    ax.tick_params(labelsize=6)
    if window:
        x0, x1, z0, z1 = window
        ax.add_patch(Rectangle((x0, z0), x1 - x0, z1 - z0, fill=False, ec="r", lw=0.8,
                               zorder=3, label="tracking window"))  # fmt: skip
    fig.subplots_adjust(left=0.12, right=0.88, bottom=0.08, top=0.93, wspace=0.08)
    return fig, ax, bar


def draw_disks(ax, positions, diameters, fixed, values, cmap, norm) -> None:
    """Disks at their true size (an ``EllipseCollection`` in data units): fixed ones grey,
    the others coloured by ``values`` through ``cmap`` and ``norm``."""
    from matplotlib.collections import EllipseCollection

    fixed = np.asarray(fixed, dtype=bool)
    for part, style in ((fixed, {"facecolors": "0.6"}), (~fixed, {"cmap": cmap, "norm": norm})):
        collection = EllipseCollection(
            diameters[part], diameters[part], np.zeros(np.count_nonzero(part)), units="xy",
            offsets=positions[part], offset_transform=ax.transData, linewidths=0, **style,
        )  # fmt: skip
        if "cmap" in style:
            collection.set_array(np.asarray(values)[part])
        ax.add_collection(collection)


def figure_packing(results: list[OutletResult], path: Path) -> bool:
    """The settled packing of each outlet's first run (its first snapshot, at the opening),
    grains coloured by their local bond order |psi_6| (1: a triangular lattice); False (and
    no file) if no run has snapshots."""
    from matplotlib.colors import Normalize

    from ...measure.structure import local_psi6

    drawn = [r for r in results if r.data.settled is not None]
    if not drawn:
        return False
    plt = _plots()
    panels = []
    for r in drawn:
        settled = r.data.settled
        mobile = ~settled["fixed"]
        psi6 = np.zeros(settled["fixed"].size)
        psi6[mobile] = np.abs(local_psi6(settled["position"][mobile], settled["diameter"][mobile]))
        panels.append((r, settled, psi6))
    width = max(r.data.silo_width for r in drawn)
    top = max(float(s["position"][~s["fixed"], 1].max()) + 2.0 for _, s, _ in panels)
    fig, axes = plt.subplots(1, len(drawn), figsize=(4.0 * len(drawn) + 1.0,
                             4.0 * (top + 1.5) / (width + 3.0) + 1.0), squeeze=False)  # fmt: skip
    norm = Normalize(0.0, 1.0)
    for ax, (r, settled, psi6) in zip(axes[0], panels, strict=True):
        draw_disks(ax, settled["position"], settled["diameter"], settled["fixed"], psi6,
                   "viridis", norm)  # fmt: skip
        ax.set_xlim(-1.5, width + 1.5)
        ax.set_ylim(-1.5, top)
        ax.set_aspect("equal")
        ax.set_xlabel("x (d)", fontsize=7)
        ax.set_ylabel("z (d)", fontsize=7)
        ax.tick_params(labelsize=6)
        bulk = psi6[~settled["fixed"]]
        ax.set_title(f"{r.label}: settled packing, |psi6| {np.mean(bulk):.2f} (all grains)",
                     fontsize=8)  # fmt: skip
    from matplotlib.cm import ScalarMappable

    fig.colorbar(ScalarMappable(norm=norm, cmap="viridis"), ax=axes, shrink=0.7,
                 label="local |psi6| (bond order)")  # fmt: skip
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return True


# -- the discharge over time ------------------------------------------------------------------
def ensemble_series(series: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, standard deviation and count over runs of series sampled on one clock (the
    observations every ``observe_interval`` from the opening: sample k is at the same time in
    every run), padded with NaN where a run has ended."""
    length = max(len(s) for s in series)
    stack = np.full((len(series), length), np.nan)
    for row, s in zip(stack, series, strict=True):
        row[: len(s)] = s
    count = np.sum(np.isfinite(stack), axis=0)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a column without data: NaN
        return np.nanmean(stack, axis=0), np.nanstd(stack, axis=0), count


def _discharge_curves(result: OutletResult) -> dict[str, tuple]:
    """Per panel: (time, mean, std) over the runs, where at least half of them still run."""
    observables = result.data.observables
    if not observables or any("time" not in o or o["time"].size == 0 for o in observables):
        return {}
    clocks = [o["time"] - o["time"][0] for o in observables]
    longest = max(clocks, key=len)
    exits = [
        np.searchsorted(np.sort(e - o["time"][0]), c, side="right").astype(float)
        for e, o, c in zip(result.data.exit_times, observables, clocks, strict=True)
    ]
    curves = {}
    for name, per_run in (
        ("exits", exits), ("kinetic_energy", [o["kinetic_energy"] for o in observables]),
        ("top_drop", [o["top_drop"] for o in observables]),
        ("contacts_bulk", [o["contacts_bulk"] for o in observables]),
    ):  # fmt: skip
        mean, std, count = ensemble_series(per_run)
        kept = count >= max(1, len(per_run) / 2)
        curves[name] = (longest[kept], mean[kept], std[kept])
    return curves


def figure_discharge(results: list[OutletResult], path: Path) -> bool:
    """The discharge against time since the opening, each outlet's ensemble mean with a
    band of one standard deviation over its runs (drawn while at least half of them still
    run): (a) cumulative exits with the flow rate of the table (slope W, the mean over runs
    of the least-squares slope over each run's second half of exits), (b) kinetic energy per
    grain, (c) the top's drop, (d) coordination (contacts per bulk grain). False (and no
    file) if no outlet has exit times and observables to draw."""
    curves_of = [_discharge_curves(r) if r.data.exit_times else {} for r in results]
    if not any(curves_of):
        return False
    plt = _plots()
    fig, axes = plt.subplots(2, 2, figsize=(8.0, 6.0))
    panels = (
        ("exits", "(a) cumulative exits", "exits (grains)"),
        ("kinetic_energy", "(b) kinetic energy", "E_kin per grain (m g d)"),
        ("top_drop", "(c) drop of the top", "top drop (d)"),
        ("contacts_bulk", "(d) coordination", "contacts per bulk grain"),
    )  # fmt: skip
    for index, (result, curves) in enumerate(zip(results, curves_of, strict=True)):
        colour = f"C{index}"
        if not curves:
            continue
        runs = len(result.data.observables)
        for ax, (name, title, unit) in zip(axes.flat, panels, strict=True):
            t, mean, std = curves[name]
            ax.plot(t, mean, color=colour, lw=1, label=f"{result.label} ({runs} runs)")
            ax.fill_between(t, mean - std, mean + std, color=colour, alpha=0.25, lw=0)
            ax.set_title(title, fontsize=8)
            ax.set_xlabel("t since the opening (tau)", fontsize=7)
            ax.set_ylabel(unit, fontsize=7)
            ax.tick_params(labelsize=6)
        rates = [s.flow_rate for s in result.runs or () if s.flow_rate is not None]
        t, mean, _ = curves["exits"]
        late = mean >= 0.5 * mean[-1]
        if rates and np.count_nonzero(late) >= 2:
            rate = float(np.mean(rates))
            # the slope is the table's W; the intercept the mean curve's over its second half
            intercept = float(np.mean(mean[late] - rate * t[late]))
            ends = t[late][[0, -1]]
            axes[0, 0].plot(ends, intercept + rate * ends, "k--", lw=0.8,
                            label=f"W = {rate:.2f} grains/tau")  # fmt: skip
    axes[0, 1].set_yscale("log")
    for ax in axes.flat:
        ax.legend(fontsize=6)
    fig.suptitle("The discharge over time: ensemble mean +- 1 std over runs", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def beverloo_points(results: list[OutletResult]) -> list[tuple]:
    """(result, D, mean W, std W, rho) of each outlet with flow rates; rho = the number
    density of the settled packing, packing fraction / the mean grain area."""
    from .table import _flow_rates, _spread

    points = []
    for r in results:
        rates = list(_flow_rates(r).values())
        if rates:
            points.append((r, r.outlet, float(np.mean(rates)), _spread(rates),
                           r.number_density))  # fmt: skip
    return points


def figure_beverloo(results: list[OutletResult], path: Path) -> bool:
    """W(D) of the outlets run against the 2D Beverloo form W = C rho sqrt(g) (D - k d)^(3/2)
    solved through two outlets (the paper's two where both were run, else the narrowest and
    the widest); any other outlet is an out-of-sample point, labelled with its difference from
    the curve at its own rho. False (and no file) with fewer than two outlets."""
    from .table import beverloo_basis, beverloo_constants

    points = beverloo_points(results)
    if len(points) < 2:
        return False
    chosen = beverloo_basis(results)
    basis = [p for p in points if any(p[0] is r for r in chosen)]
    solved = beverloo_constants(*[(d, w, rho) for _, d, w, _, rho in basis])
    plt = _plots()
    fig, ax = plt.subplots(figsize=(4.6, 3.6))
    for p in points:
        r, d, w, spread, rho = p
        used = any(p is b for b in basis)
        label = f"{r.label}: {w:.2f} +- {spread:.2f}"
        if solved is not None and not used:
            k, c = solved
            predicted = c * rho * (d - k) ** 1.5 if d > k else math.nan
            label += f" (out of sample: {100 * (w / predicted - 1):+.1f} % from the curve)"
        ax.errorbar([d], [w], [spread], fmt="o" if used else "s", ms=4, capsize=2,
                    mfc=None if used else "none", label=label)  # fmt: skip
    if solved is not None:
        k, c = solved
        rho = float(np.mean([b[4] for b in basis]))
        widths = np.linspace(k + 1e-3, max(p[1] for p in points) * 1.1, 200)
        ax.plot(
            widths,
            c * rho * (widths - k) ** 1.5,
            "k-",
            lw=0.8,
            label=f"2D Beverloo through {len(basis)} outlets: k = {k:.2f} d, C = {c:.2f}",
        )
    ax.set_xlabel("outlet width D (d)", fontsize=8)
    ax.set_ylabel("flow rate W (grains/tau)", fontsize=8)
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=5.5)
    ax.set_title("Flow rate against outlet width (mean +- std over runs)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
