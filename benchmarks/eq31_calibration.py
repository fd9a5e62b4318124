"""Calibration and cost of ``compare_to_equation_3_1`` with its default shared null.

For each n: the time of the first call (the null is drawn into an empty cache folder), the
median time of later calls, and the rejection rate at the 5 % level of ``repeats`` exact Eq. 3.1
samples (``qgaussian.rvs(1.5, scale=0.5)``, streams independent of the null's) with its
binomial standard error. Prints the Markdown table of docs/analysis.md.

    python benchmarks/eq31_calibration.py --repeats 2000
"""

import argparse
import math
import os
import tempfile
import time

import numpy as np

from superstat import qgaussian
from superstat.fit import EQUATION_3_1_DRAWS, compare_to_equation_3_1

SIZES = (50, 200, 2000, 20_000, 100_000)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--sizes", type=int, nargs="*", default=SIZES)
    args = parser.parse_args()
    # a fresh cache, removed at the end: the first call's time is the null's computation
    with tempfile.TemporaryDirectory(prefix="eq31-calibration-") as cache:
        os.environ["SUPERSTAT_CACHE_DIR"] = cache
        calibrate(args)


def calibrate(args) -> None:
    compare_to_equation_3_1(np.arange(10.0), draws=9)  # compile the kernel outside the timings
    print("| n | exact samples | rejected at 0.05 | its s.e. | first call (s) | later call (ms) |")
    print("|---|---|---|---|---|---|")
    for n in args.sizes:
        rng = np.random.default_rng([args.seed, n])
        sample = qgaussian.rvs(1.5, scale=0.5, size=n, random_state=rng)
        start = time.perf_counter()
        compare_to_equation_3_1(sample)
        first = time.perf_counter() - start
        rejected, later = 0, []
        for _ in range(args.repeats):
            sample = qgaussian.rvs(1.5, scale=0.5, size=n, random_state=rng)
            start = time.perf_counter()
            result = compare_to_equation_3_1(sample)
            later.append(time.perf_counter() - start)
            rejected += result.pvalue <= 0.05
        rate = rejected / args.repeats
        error = math.sqrt(rate * (1 - rate) / args.repeats)
        print(
            f"| {n:g} | {args.repeats} | {100 * rate:.2f} % | {100 * error:.2f} % | {first:.2f} "
            f"| {1000 * np.median(later):.2f} |",
            flush=True,
        )
    print(f"\n(null: {EQUATION_3_1_DRAWS} draws, seed 0)")


if __name__ == "__main__":
    main()
