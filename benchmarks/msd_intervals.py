"""Coverage of the MSD-exponent interval on exact fBm, over runs and over tracks.

Each repeat draws independent exact fBm tracks (circulant embedding) with a known exponent,
fits with ``fit_msd_exponent`` (default lag range, 95 %) and counts whether the interval holds
the true exponent. The library's interval is the delete-one-unit jackknife t, over runs (the
report's mode, several runs of ``--per-run`` tracks) or over tracks (one run). The other
method is recomputed here from the same data for comparison: the percentile bootstrap of the
same units (what the library used before). Prints a Markdown table for docs/analysis.md.

    python benchmarks/msd_intervals.py --repeats 1000
"""

import argparse
import math
import time

import numpy as np

from dem.analysis import Tracks, fit_msd_exponent
from dem.analysis.msd import default_fit_range, displacement_sums
from dem.analysis.synthetic import fractional_brownian_tracks


def alternative(tracks: Tracks, over_runs: bool, rng) -> tuple[float, float]:
    """The other interval on the same data, x component: the percentile bootstrap of whole
    runs or of single tracks, 1000 draws (what the library used before)."""
    low, high = default_fit_range(tracks)
    lags = np.unique(np.round(np.geomspace(low, high, 20)).astype(np.int64))
    sums, pairs = displacement_sums(tracks, lags)
    label = tracks.run if over_runs else np.arange(tracks.count)
    units = int(label.max()) + 1
    unit_sums, unit_pairs = np.zeros((units, lags.size)), np.zeros((units, lags.size))
    np.add.at(unit_sums, label, sums[:, :, 0])
    np.add.at(unit_pairs, label, pairs)
    log_lag = np.log(lags)
    centred = log_lag - log_lag.mean()

    def slopes(weights):
        msd = (weights @ unit_sums) / (weights @ unit_pairs)
        return np.log(msd) @ centred / (centred**2).sum()

    weights = rng.multinomial(units, np.full(units, 1.0 / units), size=1000).astype(float)
    boot = slopes(weights)
    return tuple(np.percentile(boot[np.isfinite(boot)], [2.5, 97.5]))


def coverage(runs, per_run, alpha, repeats, rng, over_runs):
    covered, other, widths, seconds = 0, 0, [], 0.0
    for _ in range(repeats):
        lengths = rng.integers(100, 600, runs * per_run)
        sample = fractional_brownian_tracks(lengths, alpha, rng)
        labels = np.repeat(np.arange(runs), per_run) if over_runs else np.zeros(runs, int)
        tracks = Tracks.from_arrays(sample, runs=labels)
        start = time.perf_counter()
        fit = fit_msd_exponent(tracks)
        seconds += time.perf_counter() - start
        low, high = fit.interval[0]
        covered += low < alpha < high
        widths.append(high - low)
        low, high = alternative(tracks, over_runs, rng)
        other += low < alpha < high
    return fit, covered / repeats, other / repeats, np.median(widths), seconds / repeats


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=1000)
    parser.add_argument("--per-run", type=int, default=20)
    parser.add_argument("--seed", type=int, default=2025)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    print(
        "| case | repeats | coverage | standard error | median width | time per fit (s) | "
        "other method | its coverage |"
    )
    print("|---|---|---|---|---|---|---|---|")
    cases = [(runs, args.per_run, True) for runs in (5, 10, 20)]
    cases += [(tracks, 1, False) for tracks in (5, 10, 30, 100)]
    for alpha in (1.33, 1.5):
        for runs, per_run, over_runs in cases:
            fit, rate, other, width, seconds = coverage(
                runs, per_run, alpha, args.repeats, rng, over_runs
            )
            if over_runs:
                case = f"alpha {alpha}, {runs} runs x {per_run} tracks, {fit.method}"
            else:
                case = f"alpha {alpha}, 1 run, {runs} tracks, {fit.method}"
            method = "percentile bootstrap"
            error = math.sqrt(rate * (1 - rate) / args.repeats)
            print(
                f"| {case} | {args.repeats} | {rate:.3f} | {error:.3f} | {width:.3f} | "
                f"{seconds:.3f} | {method} | {other:.3f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
