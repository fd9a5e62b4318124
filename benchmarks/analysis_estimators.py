"""Bias and spread of the analysis estimators against sample size, and their run time.

Known answers: exact fBm tracks (MSD exponent alpha), exact Eq. 3.1 increments (the shift
of q that removing each frame's mean, reading b, makes) and Gamma-redrawn precision series
(c, q). Prints Markdown tables for docs/analysis.md and, with --plot, draws the figure.

    python benchmarks/analysis_estimators.py --repeats 20 [--plot docs/analysis_estimators.png]
"""

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from dem.analysis import (
    Tracks,
    fit_msd_exponent,
    frame_drift,
    global_drift,
    mean_squared_displacement,
)
from dem.analysis.synthetic import fractional_brownian_tracks, gamma_precision_series
from superstat import fit_qgaussian, qgaussian, superstatistics_from_series


def msd_exponent_table(repeats, rng):
    rows = []
    for alpha in (1.33, 1.5):
        for tracks in (30, 100, 300, 1000):
            estimates, covered, seconds = [], 0, 0.0
            for _ in range(repeats):
                lengths = rng.integers(100, 600, tracks)
                sample = fractional_brownian_tracks(lengths, alpha, rng)
                start = time.perf_counter()
                fit = fit_msd_exponent(sample)
                seconds += time.perf_counter() - start
                estimates.append(fit.exponent[0])
                covered += fit.interval[0, 0] < alpha < fit.interval[0, 1]
            e = np.array(estimates)
            rows.append(
                (
                    alpha,
                    tracks,
                    e.mean() - alpha,
                    e.std(ddof=1),
                    covered / repeats,
                    seconds / repeats,
                )
            )
    return rows


def frame_mean_table(repeats, rng, increments=60_000):
    """q of reading (b) against reading (a) on exact Eq. 3.1 increments, by tracks a frame:
    removing each frame's mean from n increments thins the tails (x - mean has weight
    1 - 1/n on x and mixes in the others' mean)."""
    rows = []
    for per_frame in (3, 10, 30, 100, 300):
        frames, shifts, seconds = increments // per_frame, [], 0.0
        for _ in range(repeats):
            steps = qgaussian.rvs(1.5, scale=0.5, size=(per_frame, frames, 2), random_state=rng)
            start = np.zeros((per_frame, 1, 2))
            tracks = Tracks.from_arrays(list(np.concatenate([start, steps.cumsum(axis=1)], 1)))
            began = time.perf_counter()
            b = fit_qgaussian(frame_drift(tracks).standardised[:, 0], loc=0.0, intervals=False)
            seconds += time.perf_counter() - began
            a = fit_qgaussian(global_drift(tracks).standardised[:, 0], loc=0.0, intervals=False)
            shifts.append(b.q - a.q)
        shifts = np.array(shifts)
        rows.append((per_frame, shifts.mean(), shifts.std(ddof=1), seconds / repeats))
    return rows


def superstatistics_table(repeats, rng):
    rows = []
    for block in (50, 200):
        for length in (20_000, 100_000, 400_000):
            c_hat, q_hat, windows, seconds = [], [], [], 0.0
            for _ in range(repeats):
                u, _ = gamma_precision_series(length, block, 1.5, 2.0, rng)
                start = time.perf_counter()
                result = superstatistics_from_series(u)
                seconds += time.perf_counter() - start
                c_hat.append(result.c)
                q_hat.append(result.q)
                windows.append(result.window)
            c, q = np.array(c_hat), np.array(q_hat)
            rows.append(
                (
                    block,
                    length,
                    np.median(windows),
                    c.mean() - 1.5,
                    c.std(ddof=1),
                    q.mean() - 1.5,
                    q.std(ddof=1),
                    seconds / repeats,
                )
            )
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--plot", type=Path, default=None)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    # compile and cache outside the timings (the first call of each took up to 2x longer)
    warm = np.random.default_rng(0)
    fit_msd_exponent(fractional_brownian_tracks(np.full(30, 200), 1.5, warm))
    superstatistics_from_series(gamma_precision_series(20_000, 50, 1.5, 2.0, warm)[0])
    mean_squared_displacement(fractional_brownian_tracks(np.full(10, 100), 1.5, warm))

    sample = fractional_brownian_tracks(np.full(10_000, 1000), 1.5, rng)
    start = time.perf_counter()
    mean_squared_displacement(sample)
    print(f"MSD of 1e4 tracks x 1e3 samples, all 999 lags: {time.perf_counter() - start:.2f} s\n")

    msd_rows = msd_exponent_table(args.repeats, rng)
    print("| alpha | tracks | bias | spread | 95 % CI coverage | time per fit (s) |")
    print("|---|---|---|---|---|---|")
    for row in msd_rows:
        print("| {} | {} | {:+.4f} | {:.4f} | {:.2f} | {:.3f} |".format(*row))
    print("\n| increments a frame | q(b) - q(a) | its spread | time per reading and fit (s) |")
    print("|---|---|---|---|")
    for row in frame_mean_table(args.repeats, rng):
        print("| {} | {:+.4f} | {:.4f} | {:.3f} |".format(*row))
    ss_rows = superstatistics_table(args.repeats, rng)
    print("\n| block | length | median T | bias c | spread c | bias q | spread q | time (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for row in ss_rows:
        print("| {} | {} | {:.0f} | {:+.3f} | {:.3f} | {:+.4f} | {:.4f} | {:.2f} |".format(*row))
    if args.plot:
        _plot(msd_rows, ss_rows, args.plot)


def _plot(msd_rows, ss_rows, path: Path) -> None:

    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.5))
    for alpha in (1.33, 1.5):
        rows = [r for r in msd_rows if r[0] == alpha]
        left.errorbar(
            [r[1] for r in rows],
            [r[2] for r in rows],
            [r[3] for r in rows],
            marker="o",
            capsize=3,
            label=f"alpha = {alpha}",
        )
    left.set(
        xscale="log",
        xlabel="tracks (100-600 samples each)",
        ylabel="alpha bias +- spread",
        title="MSD exponent (fBm)",
    )
    left.axhline(0, color="k", lw=0.5)
    left.legend()
    for block in (50, 200):
        rows = [r for r in ss_rows if r[0] == block]
        right.errorbar(
            [r[1] for r in rows],
            [r[5] for r in rows],
            [r[6] for r in rows],
            marker="o",
            capsize=3,
            label=f"block = {block}",
        )
    right.set(
        xscale="log",
        xlabel="series length",
        ylabel="q bias +- spread",
        title="superstatistics q (true 1.5)",
    )
    right.axhline(0, color="k", lw=0.5)
    right.legend()
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
