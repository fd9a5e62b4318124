"""The paper's figures and numbers from run files: ``dem analyze`` (PAPER.md sections 3-4).

:func:`analyze` groups run files by outlet, computes every statistic with the functions of
:mod:`dem.analysis` and :mod:`superstat`, draws Figs. 1-3 and writes ``report.md`` with one
table: each quantity of the paper, the paper's value, ours with its uncertainty, a verdict.

Sample sizes: the parameter-free test against Eq. 3.1 uses a seeded random subsample of at
most ``SUBSAMPLE`` increments per component (the calibrated bootstrap costs ``draws x n``
draws; at the paper's scale n is ~1e6), the maximum-likelihood q (with profile-likelihood
intervals, hundreds of likelihood evaluations) at most ``FIT_SUBSAMPLE`` of those.
Increments of one grain and of neighbouring grains are correlated, so every p-value here
treats correlated increments as independent: read it as a distance, not as an exact
probability.
"""

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from superstat import maps, superstatistics_from_series
from superstat.fit import compare_to_equation_3_1, compare_with_gaussian

from ..checks import InputError
from ..io import open_run
from ..protocol import FINISHED, run_summary
from . import (
    displacement_pdf,
    fit_msd_exponent,
    frame_drift,
    frame_standardised,
    global_drift,
    increments,
    local_drift,
    mean_squared_displacement,
    read_tracks,
    read_velocity_stages,
    stage_average_velocity,
)

SUBSAMPLE = 20_000  # increments per component for the Eq. 3.1 test
FIT_SUBSAMPLE = 5_000  # ... and for the q-Gaussian likelihood fit (profile intervals)
LOCAL_DRIFT_WIDTH = 1.0  # d: kernel of reading (d), the other grains' mean in the same frame
MIN_DENSITY = 0.2  # mass per d^2 below which a coarse-grained cell counts as empty
EARLY = 0.25  # "early in the discharge": the first quarter of each run's duration
# The MSD's local exponent falls with the lag, from near 2 (ballistic, lags of ~0.1 d of fall)
# to the paper's range; lags of 1-2 d of mean fall are the late range (Choi et al.: the
# superdiffusive regime holds until a grain has fallen about one diameter and beyond).
LATE_FALL = (1.0, 2.0)

#: the paper's MSD exponents (PAPER.md section 3), by outlet width
PAPER_ALPHA = {3.8: {"x": 1.33, "z": 1.37}, 11.0: {"x": 1.5, "z": 1.51}}


def _paper_alpha(outlet: float, axis: str) -> float | None:
    """The paper's exponent for this outlet; None for an outlet the paper did not run."""
    for width, alphas in PAPER_ALPHA.items():
        if abs(outlet - width) < 1e-6:
            return alphas[axis]
    return None


READINGS = {
    "a": ("a: one drift, one std", global_drift),
    "b": ("b: drift per frame, one std", frame_drift),
    "c": ("c: each frame standardised", frame_standardised),
    "d": ("d: local drift (other grains, 1 d kernel)", None),
}


@dataclass
class ReadingResult:
    """One drift reading of one outlet: x and z statistics."""

    name: str
    increments: int
    std: list  # (x, z) in d, before rescaling
    pvalue: list  # calibrated Eq. 3.1 p-values (subsample)
    statistic: list  # KS distances to Eq. 3.1
    q: list
    q_interval: list
    delta_aic: list  # Gaussian AIC - q-Gaussian AIC (> 0 favours the q-Gaussian)
    pdf: list = field(repr=False)  # DisplacementPDF of x, z


@dataclass
class OutletResult:
    outlet: float
    runs: list  # run summaries
    readings: dict
    msd: object = field(repr=False)
    msd_fit: object = None
    superstatistics: object = None
    msd_fit_local: object = None  # the exponents with the local drift removed (reading d)
    msd_fit_late: object = None  # reading b over lags of 1-2 d of mean fall
    neighbours_early: float = math.nan
    contacts_early: float = math.nan
    neighbours_spread: float = math.nan
    packing_fraction: float = math.nan
    packing_fraction_start: float = math.nan
    packing_fraction_end: float = math.nan
    packing_height: float = math.nan
    velocity: object = field(default=None, repr=False)
    stages: object = field(default=None, repr=False)


def _subsample(values: np.ndarray, rng: np.random.Generator, size: int) -> np.ndarray:
    if values.size <= size:
        return values
    return values[rng.choice(values.size, size, replace=False)]


def _reading(name: str, reading, rng: np.random.Generator, draws: int) -> ReadingResult:
    """The x and z statistics of one drift reading (a ``DriftReading``)."""
    stats = {"pvalue": [], "statistic": [], "q": [], "q_interval": [], "delta_aic": []}
    pdfs, stds = [], []
    for component in range(2):
        values = reading.standardised[:, component]
        stds.append(float(np.std(reading.displacement[:, component], ddof=1)))
        pdfs.append(displacement_pdf(values))
        sample = _subsample(values, rng, SUBSAMPLE)
        test = compare_to_equation_3_1(sample, draws=draws, seed=0)
        fitted = _subsample(sample, rng, FIT_SUBSAMPLE)
        comparison = compare_with_gaussian(fitted / np.std(fitted), loc=0.0)
        stats["pvalue"].append(test.pvalue)
        stats["statistic"].append(test.statistic)
        stats["q"].append(comparison.qgaussian_fit.q)
        stats["q_interval"].append(list(comparison.qgaussian_fit.q_interval))
        stats["delta_aic"].append(comparison.delta_aic)
    return ReadingResult(name, int(reading.displacement.shape[0]), stds, pdf=pdfs, **stats)


def _early_mean(path: Path, name: str) -> float:
    with open_run(path) as f:
        time, values = f["observables/time"][()], f[f"observables/{name}"][()]
    early = time <= EARLY * time[-1]
    return float(np.nanmean(values[early])) if np.any(early) else math.nan


def analyze_outlet(paths: list[Path], *, rng: np.random.Generator, draws: int) -> OutletResult:
    """Every statistic of one outlet's runs (the figures are drawn by :func:`analyze`)."""
    summaries = [run_summary(p) for p in paths]
    outlet = round(float(summaries[0]["outlet_width"]), 6)
    tracks = read_tracks(paths)
    drifts = {key: (local_drift(tracks, width=LOCAL_DRIFT_WIDTH) if function is None
                    else function(tracks)) for key, (_, function) in READINGS.items()}  # fmt: skip
    readings = {key: _reading(READINGS[key][0], drifts[key], rng, draws) for key in READINGS}
    corrected = drifts["b"].corrected_tracks()
    msd = mean_squared_displacement(corrected)
    local = drifts["d"].corrected_tracks()
    try:
        msd_fit = fit_msd_exponent(corrected, rng=rng, resamples=1000)
        msd_fit_local = fit_msd_exponent(local, rng=rng, resamples=1000)
    except ValueError:  # tracks too short for the default range (tiny runs)
        msd_fit = msd_fit_local = None
    with open_run(paths[0]) as f:
        resolution = float(f["tracking"].attrs["resolution"])
    late = (round(LATE_FALL[0] / resolution), round(LATE_FALL[1] / resolution))
    late = (late[0], min(late[1], int(tracks.lengths.max()) - 1))
    msd_fit_late = (
        fit_msd_exponent(corrected, lag_range=late, rng=rng, resamples=1000)
        if late[1] > late[0] + 10 else None
    )  # fmt: skip
    # Beck's method on each track's vertical one-frame displacements (reading b)
    track = increments(tracks).track[drifts["b"].keep]
    order = np.argsort(track, kind="stable")
    values, track = drifts["b"].displacement[order, 1], track[order]
    series = [p for p in np.split(values, np.flatnonzero(np.diff(track)) + 1) if p.size >= 8]
    try:
        superstatistics = superstatistics_from_series(series)
    except ValueError:
        superstatistics = None
    # a clogged run never reaches the last stages: Fig. 1 averages the runs that reach all
    staged = _runs_with_all_stages(paths)
    stages = read_velocity_stages(staged) if staged else None
    velocity = (
        None
        if stages is None
        else stage_average_velocity(stages.density, stages.momentum, min_density=MIN_DENSITY)
    )
    neighbours = [_early_mean(p, "neighbours_window") for p in paths]
    result = OutletResult(
        outlet, summaries, readings, msd, msd_fit, superstatistics,
        neighbours_early=float(np.nanmean(neighbours)),
        contacts_early=float(np.nanmean([_early_mean(p, "contacts_window") for p in paths])),
        neighbours_spread=float(np.nanstd(neighbours)),
        velocity=velocity, stages=stages, msd_fit_local=msd_fit_local,
        msd_fit_late=msd_fit_late,
    )  # fmt: skip
    result.packing_fraction = float(
        np.mean([s["packing"].get("packing_fraction", math.nan) for s in summaries])
    )
    if stages is not None:
        result.packing_fraction_start = _bulk_fraction(stages, summaries, 0)
        result.packing_fraction_end = _bulk_fraction(stages, summaries, -1)
    result.packing_height = float(
        np.mean([s["packing"].get("fill_height", math.nan) for s in summaries])
    )
    return result


def _runs_with_all_stages(paths: list[Path]) -> list[Path]:
    """The runs that reached the most stages (none if no run reached one)."""
    counts = []
    for path in paths:
        with open_run(path) as f:
            counts.append(f["velocity_field/stage_drop"].size)
    return [p for p, n in zip(paths, counts, strict=True) if n == max(counts) > 0]


def _bulk_fraction(stages, summaries, stage: int) -> float:
    """Packing fraction of the bulk at one stage, from the coarse-grained density (area
    fraction = mass density x pi/4 for unit disks of mass 1), runs averaged."""
    width = float(stages.x[-1] + stages.x[0])
    height = float(np.mean([s["packing"].get("fill_height", math.nan) for s in summaries]))
    x, z = np.meshgrid(stages.x, stages.z)
    bulk = (x > 3) & (x < width - 3) & (z > 3) & (z < height - 6)
    return float(np.mean(stages.density[:, stage][:, bulk]) * math.pi / 4)


# -- figures ------------------------------------------------------------------------------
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
    fig.suptitle(f"Fig. 1: mean vertical velocity, D = {result.outlet:g} d, "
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
            ax.set_title(f"D = {result.outlet:g} d, {reading.name}", fontsize=7)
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
        ax.set_title(f"Fig. 3: D = {result.outlet:g} d", fontsize=9)
        top = ax.secondary_xaxis("top", functions=(lambda k: k * resolution,
                                                   lambda s: s / resolution))  # fmt: skip
        top.set_xlabel("distance fallen (d)", fontsize=7)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the table -------------------------------------------------------------------------------
def _verdict(paper: float | None, value: float, interval=None, *, relative: float = 0.1) -> str:
    """Agrees (the paper's value in our interval), close (within ``relative``), differs;
    inconclusive when the interval is too wide to tell (wider than 0.25 or than twice the
    distance to the paper's value)."""
    if paper is None:
        return "no paper value for this outlet"
    if not math.isfinite(value):
        return "not measured"
    if interval is not None:
        width = interval[1] - interval[0]
        if width > max(0.25, 2 * abs(value - paper)) and interval[0] <= paper <= interval[1]:
            return "inconclusive (interval too wide)"
        if interval[0] <= paper <= interval[1]:
            return "agrees (in the interval)"
    if abs(value - paper) <= relative * abs(paper):
        return f"close (within {relative:.0%})"
    return "differs"


def _fmt_interval(value, interval) -> str:
    return f"{value:.3f} [{interval[0]:.3f}, {interval[1]:.3f}]"


def theory_rows(result: OutletResult) -> list[tuple]:
    """q from each MSD exponent (the late range where there is one), the NLDE solved at that
    q (a check of the solver: q comes from alpha), c and n = 2c: (quantity, paper, ours,
    verdict)."""
    from nldiffusion import scaling_check

    rows = []
    fit = result.msd_fit_late or result.msd_fit
    if fit is None:
        return rows
    for component, axis in enumerate("xz"):
        alpha = float(fit.exponent[component])
        paper_alpha = _paper_alpha(result.outlet, axis)
        q_paper = None if paper_alpha is None else maps.q_from_msd_exponent(paper_alpha)
        paper_text = "-" if q_paper is None else f"{q_paper:.3f}"
        if not 0 < alpha < 3:
            rows.append((f"q from alpha_{axis}", paper_text, f"alpha = {alpha:.3f}: no q", "-"))
            continue
        q = maps.q_from_msd_exponent(alpha)
        low, high = (maps.q_from_msd_exponent(a) for a in fit.interval[component])
        verdict = _verdict(q_paper, q, (low, high))
        if q >= 5 / 3:
            verdict += "; q >= 5/3: infinite variance, the MSD law itself does not hold"
        elif high >= 5 / 3:
            verdict += "; the interval reaches q = 5/3, where the variance stops being finite"
        rows.append((f"q from alpha_{axis} = 2/(3-q)", paper_text,
                     _fmt_interval(q, (low, high)), verdict))  # fmt: skip
        if q >= 5 / 3:
            continue
        check = scaling_check(2.0 - q)
        error = abs(check.alpha_relative_error)
        verdict = (f"solver check: t^{check.alpha:.4f}, relative error {error:.1e}"
                   if error < 1e-3 else
                   f"solver exponent off by {error:.1e}: nu = {2 - q:.3f} is near 1/3, where "
                   "no float64 domain holds <x^2> (docs/nldiffusion.md)")  # fmt: skip
        rows.append((f"NLDE exponent at nu = 2 - q ({axis})", f"{alpha:.3f} (ours)",
                     f"{check.alpha:.5f} (exact {check.alpha_exact:.5f})", verdict))  # fmt: skip
        if q > 1:
            c = maps.c_from_q(q)
            rows.append((f"c = 1/(q-1) - 1/2, n = 2c ({axis})", "1.5, 3 (from q = 3/2)",
                         f"{c:.2f}, {2 * c:.2f}", _verdict(1.5, c)))  # fmt: skip
    return rows


def table_rows(results: list[OutletResult]) -> list[tuple]:
    rows = []
    for r in results:
        D = f"D = {r.outlet:g} d"
        b = r.readings["b"]
        for component, axis in enumerate("xz"):
            std = b.std[component]
            verdict = "same order" if 3e-4 < std < 3e-3 else "differs"
            rows.append((f"{D}: std of {axis} displacements per frame (d)", "~1e-3",
                         f"{std:.2e}", verdict))  # fmt: skip
        for key_reading, reading in r.readings.items():
            for component, axis in enumerate("xz"):
                q, interval = reading.q[component], reading.q_interval[component]
                rows.append((
                    f"{D}: q of {axis} PDF, reading {key_reading}", "1.5 (Eq. 3.1)",
                    f"{_fmt_interval(q, interval)}; Eq. 3.1 p = {reading.pvalue[component]:.3g}",
                    _verdict(1.5, q, interval),
                ))  # fmt: skip
        fits = (
            (r.msd_fit, "drift per frame b, default lags"),
            (r.msd_fit_local, "local drift d, default lags"),
            (r.msd_fit_late, f"drift per frame b, {LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen"),
        )
        for fit, label in fits:  # fmt: skip
            if fit is None:
                continue
            for component, axis in enumerate("xz"):
                value, interval = float(fit.exponent[component]), fit.interval[component]
                paper = _paper_alpha(r.outlet, axis)
                rows.append(
                    (
                        f"{D}: MSD exponent alpha_{axis} ({label})",
                        f"{paper}",
                        _fmt_interval(value, interval),
                        _verdict(paper, value, interval),
                    )
                )
        rows.extend((f"{D}: {a}", b_, c, d) for a, b_, c, d in theory_rows(r))
        s = r.superstatistics
        if s is not None:
            rows.append((
                f"{D}: Gamma shape c from Beck's method (z, reading b)", "1.5",
                f"{s.c:.2f} [{s.c_interval[0]:.2f}, {s.c_interval[1]:.2f}] (T = {s.window})",
                _verdict(1.5, s.c, s.c_interval) + ("" if s.separation_holds
                                                    else "; time scales NOT separated"),
            ))  # fmt: skip
        rows.append((f"{D}: neighbours per window grain early (gap < 0.1 d)", "~5.6",
                     f"{r.neighbours_early:.2f} +- {r.neighbours_spread:.2f}",
                     _verdict(5.6, r.neighbours_early)))  # fmt: skip
        rows.append((f"{D}: contacts per window grain early (overlap > 0)", "~5.6",
                     f"{r.contacts_early:.2f}", _verdict(5.6, r.contacts_early)))  # fmt: skip
        phi, dphi = r.packing_fraction_start, r.packing_fraction_start - r.packing_fraction_end
        omega = abs(dphi) / phi**2 if math.isfinite(dphi) else math.nan
        rows.append(
            (
                f"{D}: spot omega = dphi/phi^2 (bulk, first to last stage)",
                "~1e-3 as stated (its inputs phi 0.8, dphi/phi 1 % give 1.25e-2)",
                f"{omega:.2e} (phi {phi:.3f} -> {r.packing_fraction_end:.3f}; packing "
                f"{r.packing_fraction:.3f})",
                "same order as stated"
                if 3e-4 < omega < 3e-3
                else "same order as its inputs give"
                if 3e-3 <= omega < 4e-2
                else "differs",
            )
        )
        clogged = sum(s["clogged"] for s in r.runs)
        rows.append((f"{D}: runs clogged", "3.8 d: intermittent, tends to jam",
                     f"{clogged} of {len(r.runs)}", "-"))  # fmt: skip
    rows.extend(beverloo_rows(results))
    return rows


def beverloo_rows(results: list[OutletResult]) -> list[tuple]:
    """Flow rates and the 2D Beverloo form W = C rho sqrt(g) (D - k d)^(3/2)."""
    rows, points = [], []
    for r in results:
        rates = [s["flow_rate"] for s in r.runs if s["flow_rate"] is not None]
        if rates:
            mean, spread = float(np.mean(rates)), float(np.std(rates))
            rows.append((f"D = {r.outlet:g} d: flow rate W (grains/tau)", "-",
                         f"{mean:.2f} +- {spread:.2f} ({len(rates)} runs)", "-"))  # fmt: skip
            points.append((r.outlet, mean, r.packing_fraction / (math.pi / 4)))
    if len(points) == 2:
        (d1, w1, rho1), (d2, w2, rho2) = sorted(points)
        ratio = (w1 / rho1 / (w2 / rho2)) ** (2 / 3)  # (D1 - k)/(D2 - k)
        k = (d1 - ratio * d2) / (1 - ratio)
        if k < d1:
            c = w2 / (rho2 * (d2 - k) ** 1.5)
            rows.append(("Beverloo (2 outlets: solved, not fitted)", "k ~ 1-2, C ~ 1",
                         f"k = {k:.2f}, C = {c:.2f}", "-"))  # fmt: skip
    return rows


def analyze(paths: list[str | Path], out: str | Path, *, seed: int = 0, draws: int = 200,
            title: str = "") -> dict:  # fmt: skip
    """Figures and ``report.md`` in ``out`` from run files (any mix of outlets)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("analyze: give at least one run file")
    by_outlet: dict[float, list[Path]] = {}
    scenes: dict[float, str] = {}
    resolutions, skipped = set(), []
    for path in paths:
        with open_run(path) as f:
            if "tracking" not in f or f.attrs["status"] not in FINISHED:
                skipped.append(f"{path} ({f.attrs['status']})")
                continue
            outlet = round(float(f.attrs["outlet_width"]), 6)
            scene = _scene_without_name(f.attrs["scene"])
            resolutions.add(float(f["tracking"].attrs["resolution"]))
        if scenes.setdefault(outlet, scene) != scene:
            raise InputError(
                f"analyze: {path} is another scene than the other D = {outlet:g} d files "
                "(e.g. a sensitivity variant): analyse each scene on its own"
            )
        by_outlet.setdefault(outlet, []).append(path)
    if not by_outlet:
        raise InputError("analyze: none of the run files holds a finished discharge")
    if len(resolutions) > 1:
        raise InputError(f"analyze: the files mix sampling resolutions {sorted(resolutions)}")
    resolution = resolutions.pop()
    rng = np.random.default_rng(seed)
    results = [analyze_outlet(by_outlet[o], rng=rng, draws=draws) for o in sorted(by_outlet)]
    figures = []
    for r in results:
        if r.stages is None:  # every run clogged before the first stage
            continue
        name = f"fig1_velocity_D{r.outlet:g}.png"
        figure_velocity(r, out / name)
        figures.append(name)
    figure_pdfs(results, out / "fig2_pdfs.png")
    figure_msd(results, out / "fig3_msd.png", resolution)
    figures += ["fig2_pdfs.png", "fig3_msd.png"]
    rows = table_rows(results)
    write_report(out / "report.md", results, rows, figures, title, skipped)
    summary = {"rows": rows, "figures": figures, "outlets": [r.outlet for r in results]}
    (out / "report.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary


def _scene_without_name(toml_text: str) -> str:
    from ..scenes.silo import SiloScene

    scene = SiloScene.from_toml(toml_text)
    return SiloScene(**{**scene.__dict__, "name": "", "description": ""}).to_toml()


def write_report(path: Path, results, rows, figures, title: str, skipped=()) -> None:
    lines = [f"# {title or 'Silo discharge: the paper reproduced'}", ""]
    for r in results:
        statuses = [s["status"] for s in r.runs]
        wall = sum(s["wall_time"] for s in r.runs)
        lines.append(
            f"- D = {r.outlet:g} d: {len(r.runs)} runs ({', '.join(sorted(set(statuses)))}), "
            f"{sum(s['exits'] for s in r.runs)} exits, "
            f"{r.readings['b'].increments} window increments, run wall time {wall:.0f} s"
        )
    lines += [f"- not analysed (no finished discharge): {name}" for name in skipped]
    lines += ["", "| quantity | paper | ours | verdict |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    lines += ["", "## Figures", ""]
    lines += [f"![{name}]({name})" for name in figures]
    lines += ["", "## Superstatistics from the data (Beck's method)", ""]
    for r in results:
        s = r.superstatistics
        if s is not None:
            lines.append(f"- D = {r.outlet:g} d: {s.statement}")
    lines += ["", "## Notes", "",
              f"- p-values: calibrated Eq. 3.1 test on seeded subsamples of at most {SUBSAMPLE} "
              "increments; increments are correlated, so read them as distances. q: "
              f"maximum likelihood on at most {FIT_SUBSAMPLE} of them, 95 % profile intervals.",
              "- Drift readings: (a) one drift and one std; (b) each frame's drift removed, one"
              " std (the paper's most likely reading); (c) each frame standardised; (d) the "
              "local mean of the other window grains in the same frame removed.",
              "- MSD: drift removed per frame (reading b); lags in frames, one frame = a mean "
              "fall of the window grains of the sampling resolution, so lag is proportional "
              "to distance fallen (the experiments' clock). Two fit ranges: the default (lags "
              "10 to a quarter of the median track, skipping the ballistic start) and the late "
              f"range of {LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen; the local exponent falls "
              "with the lag from near 2, and the theory rows use the late range.", ""]  # fmt: skip
    path.write_text("\n".join(lines))
