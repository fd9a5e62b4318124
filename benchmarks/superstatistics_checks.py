"""The checks of ``superstatistics_from_series`` against series with known answers.

Three tables for docs/analysis.md, each row from ``repeats`` independent seeded series:

* ``level``: constant-precision Gaussian series (white; AR(1) with phi = 0.9): how often the
  fluctuation test says "resolved" (nominal 5 %) and the separation "holds" (should be never).
* ``separation``: Gamma precision (c = 1.5) redrawn every ``block`` samples: how often the
  separation holds, and the median tau_beta / tau_u (the true ratio is the block: tau_u = 1 and
  ln beta's autocorrelation is the triangle 1 - k/block).
* ``coverage``: Gamma precision (c = 1.5, b = 2) redrawn in blocks of 50-200, window from the
  kurtosis: coverage of the c interval, with its binomial standard error, against the
  Wald interval of the independent-window Fisher information (what the function gave before).

    python benchmarks/superstatistics_checks.py level --repeats 200
"""

import argparse
import math
import time

import numpy as np
from scipy import special, stats
from scipy.signal import lfilter

from dem.analysis.synthetic import gamma_precision_series
from superstat import superstatistics_from_series

TRUE_C = 1.5


def _wald_covers(beta: np.ndarray, c: float, b: float, confidence: float) -> bool:
    information = beta.size * np.array([[special.polygamma(1, c), 1 / b], [1 / b, c / b**2]])
    se = math.sqrt(np.linalg.inv(information)[0, 0])
    z = stats.norm.ppf(0.5 + 0.5 * confidence)
    return c - z * se < TRUE_C < c + z * se


def _rate(hits: int, repeats: int) -> str:
    p = hits / repeats
    return f"{100 * p:.1f} +- {100 * math.sqrt(p * (1 - p) / repeats):.1f} %"


def level(repeats: int, length: int) -> None:
    print("| series | length | window | repeats | resolved | separated | median T | time (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, phi in (("white Gaussian", 0.0), ("AR(1), phi = 0.9", 0.9)):
        for window in (None, 10):
            resolved = separated = 0
            windows, start = [], time.perf_counter()
            for i in range(repeats):
                noise = np.random.default_rng([1, i]).standard_normal(length)
                u = lfilter([1.0], [1.0, -phi], noise)
                result = superstatistics_from_series(u, window=window, seed=i)
                resolved += result.fluctuation_resolved
                separated += result.separation_holds
                windows.append(result.window)
            seconds = (time.perf_counter() - start) / repeats
            print(
                f"| {name} | {length} | {window or 'kurtosis'} | {repeats} | "
                f"{_rate(resolved, repeats)} | {_rate(separated, repeats)} | "
                f"{np.median(windows):.0f} | {seconds:.2f} |",
                flush=True,
            )


def separation(repeats: int, length: int) -> None:
    print("| block | length | repeats | separated | median ratio | median interval | resolved |")
    print("|---|---|---|---|---|---|---|")
    for block in (1, 2, 3, 150, 400):
        held = resolved = 0
        ratios, lows, highs = [], [], []
        for i in range(repeats):
            u, _ = gamma_precision_series(
                length, block, TRUE_C, 2.0, np.random.default_rng([2, block, i])
            )
            result = superstatistics_from_series(u, seed=i)
            held += result.separation_holds
            resolved += result.fluctuation_resolved
            ratios.append(result.separation_ratio)
            lows.append(result.separation_interval[0])
            highs.append(result.separation_interval[1])
        print(
            f"| {block} | {length} | {repeats} | {_rate(held, repeats)} | {np.median(ratios):.3g} "
            f"| [{np.median(lows):.3g}, {np.median(highs):.3g}] | {_rate(resolved, repeats)} |",
            flush=True,
        )


def coverage(repeats: int, lengths: list[int]) -> None:
    print(
        "| block | length | repeats | median T | mean c | c interval covers 1.5 | median interval "
        "| Wald (before) covers | time (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for block in (50, 100, 200):
        for length in lengths:
            covered = wald = 0
            windows, estimates, lows, highs = [], [], [], []
            start = time.perf_counter()
            for i in range(repeats):
                rng = np.random.default_rng([3, block, length, i])
                u, _ = gamma_precision_series(length, block, TRUE_C, 2.0, rng)
                result = superstatistics_from_series(u, seed=i)
                covered += result.c_interval[0] < TRUE_C < result.c_interval[1]
                wald += _wald_covers(result.beta, result.c, result.b, result.confidence)
                windows.append(result.window)
                estimates.append(result.c)
                lows.append(result.c_interval[0])
                highs.append(result.c_interval[1])
            seconds = (time.perf_counter() - start) / repeats
            print(
                f"| {block} | {length} | {repeats} | {np.median(windows):.0f} | "
                f"{np.mean(estimates):.3f} | {_rate(covered, repeats)} | "
                f"[{np.median(lows):.3f}, {np.median(highs):.3f}] | {_rate(wald, repeats)} "
                f"| {seconds:.1f} |",
                flush=True,
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("table", choices=("level", "separation", "coverage"))
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--length", type=int, default=20_000, help="level and separation")
    parser.add_argument(
        "--lengths", type=int, nargs="*", default=[20_000, 100_000, 400_000], help="coverage"
    )
    args = parser.parse_args()
    if args.table == "level":
        level(args.repeats, args.length)
    elif args.table == "separation":
        separation(args.repeats, args.length)
    else:
        coverage(args.repeats, args.lengths)


if __name__ == "__main__":
    main()
