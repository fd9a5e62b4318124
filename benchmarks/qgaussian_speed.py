"""Time superstat.qgaussian against numba-stats' qgaussian, method by method, on 1e6 points.

    python benchmarks/qgaussian_speed.py [--points N] [--q Q] [--repeat R]

Prints one row per method: best-of-R wall time of each library and their ratio
(numba-stats time / ours: above 1 means we are faster). numba-stats has no sf; its
``1 - cdf`` stands in, which is what a user of it would have to write. Both libraries are
compiled and warmed before timing.
"""

import argparse
import os
import platform
import time

import numba
import numpy as np
from numba_stats import qgaussian as peer

from superstat import qgaussian


def best_time(function, repeat):
    function()  # compile / warm caches
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--q", type=float, default=1.5)
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    q, loc, scale = args.q, 0.0, 1.0
    x = qgaussian.rvs(q, size=args.points, random_state=rng)
    probabilities = rng.random(args.points)
    cases = {
        "pdf": (lambda: qgaussian.pdf(x, q), lambda: peer.pdf(x, q, loc, scale)),
        "logpdf": (lambda: qgaussian.logpdf(x, q), lambda: peer.logpdf(x, q, loc, scale)),
        "cdf": (lambda: qgaussian.cdf(x, q), lambda: peer.cdf(x, q, loc, scale)),
        "sf": (lambda: qgaussian.sf(x, q), lambda: 1.0 - peer.cdf(x, q, loc, scale)),
        "ppf": (
            lambda: qgaussian.ppf(probabilities, q),
            lambda: peer.ppf(probabilities, q, loc, scale),
        ),
    }
    print(
        f"# {args.points:.0e} points, q = {q}, numba threads = {numba.get_num_threads()}, "
        f"{os.cpu_count()} cpus, {platform.processor() or platform.machine()}"
    )
    print(f"{'method':8s} {'superstat [ms]':>15s} {'numba-stats [ms]':>17s} {'ratio':>7s}")
    for name, (ours, theirs) in cases.items():
        t_ours = best_time(ours, args.repeat)
        t_theirs = best_time(theirs, args.repeat)
        print(f"{name:8s} {1e3 * t_ours:15.2f} {1e3 * t_theirs:17.2f} {t_theirs / t_ours:7.2f}")


if __name__ == "__main__":
    main()
