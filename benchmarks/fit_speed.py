"""Time fit_qgaussian (MLE and 95 % profile intervals) and measure the intervals' coverage.

    python benchmarks/fit_speed.py [--n N] [--repeat R] [--samples S] [--coverage-n M ...]
                                   [--cpu-time]

Part 1, time: exact Eq. 3.1 samples (q = 3/2, scale 1/2) of ``--n`` values (default 1e5,
the increments of one outlet's analysis), fitted with loc held at 0 and with loc free;
best of R, against the budget of 3 s (issue 16: "fits on all the data") and against scipy's
generic ``qgaussian.fit`` (Nelder-Mead on the same likelihood, estimates only, no interval).
Part 2, coverage: the fraction of S exact samples of each size M whose 95 % intervals
contain the true q and scale, with its binomial 95 % range. Thread count: numba's.
``--cpu-time``: the process's CPU time instead of the wall clock (on a shared machine, what
the fit itself costs; see benchmarks/qgaussian_speed.py).
"""

import argparse
import math
import os
import platform
import time

import numba
import numpy as np
from scipy import stats

from superstat import qgaussian
from superstat.fit import fit_qgaussian

BUDGET_S = 3.0


def best_time(function, repeat, clock):
    function()
    best = math.inf
    for _ in range(repeat):
        start = clock()
        function()
        best = min(best, clock() - start)
    return best


def coverage(n, samples, rng):
    covered_q = covered_scale = 0
    for _ in range(samples):
        fit = fit_qgaussian(qgaussian.rvs(1.5, scale=0.5, size=n, random_state=rng))
        covered_q += fit.q_interval[0] < 1.5 < fit.q_interval[1]
        covered_scale += fit.scale_interval[0] < 0.5 < fit.scale_interval[1]
    return covered_q / samples, covered_scale / samples


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--samples", type=int, default=300)
    parser.add_argument("--coverage-n", type=int, nargs="*", default=[1000, 2000, 10_000])
    parser.add_argument("--cpu-time", action="store_true", help="CPU time, not wall clock")
    args = parser.parse_args()
    clock = time.process_time if args.cpu_time else time.perf_counter
    print(
        f"# numba threads = {numba.get_num_threads()}, {os.cpu_count()} cpus, "
        f"{platform.processor() or platform.machine()}, load average {os.getloadavg()[0]:.1f}, "
        f"{'CPU time' if args.cpu_time else 'wall clock'}"
    )
    rng = np.random.default_rng(16)
    sample = qgaussian.rvs(1.5, scale=0.5, size=args.n, random_state=rng)
    fixed = best_time(lambda: fit_qgaussian(sample), args.repeat, clock)
    free = best_time(lambda: fit_qgaussian(sample, loc=None), args.repeat, clock)
    generic = best_time(lambda: qgaussian.fit(sample, floc=0.0), 1, clock)
    fit = fit_qgaussian(sample)
    print(f"# n = {args.n}: q = {fit.q:.4f} {fit.q_interval}, best of {args.repeat}")
    print(f"{'fit':32s} {'time [s]':>9s} {'budget/time':>12s} {'scipy fit/time':>15s}")
    for name, seconds in (("loc = 0, q and scale intervals", fixed), ("loc free", free)):
        print(f"{name:32s} {seconds:9.3f} {BUDGET_S / seconds:12.1f} {generic / seconds:15.1f}")
    print(f"{'scipy qgaussian.fit (no CI)':32s} {generic:9.3f}")
    for n in args.coverage_n:
        low, high = stats.binom.interval(0.95, args.samples, 0.95)
        start = time.perf_counter()
        q_cover, scale_cover = coverage(n, args.samples, rng)
        print(
            f"coverage n = {n:6d}, {args.samples} samples: q {100 * q_cover:.1f} %, scale "
            f"{100 * scale_cover:.1f} % (exact 95 % intervals give "
            f"{100 * low / args.samples:.1f}-{100 * high / args.samples:.1f} %), "
            f"{time.perf_counter() - start:.0f} s"
        )


if __name__ == "__main__":
    main()
