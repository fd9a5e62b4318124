"""Time superstat.qgaussian against scipy.special one-liners and numba-stats, on 1e6 points.

    python benchmarks/qgaussian_speed.py [--points N] [--q Q ...] [--repeat R] [--cpu-time]
    python benchmarks/qgaussian_speed.py --calls 100 [--busy-core 1]

For each q, one row per method: the best-of-R wall time of superstat, of the plainest
numpy/scipy.special expression of the same function, and of numba-stats' qgaussian, and the
ratios (anchor time / superstat time: above 1 means superstat is faster). The three are
timed in turn within each repeat, so a load that comes and goes on a shared machine hits
them alike. The one-liners: for q > 1 a rescaled Student t with nu = (3 - q)/(q - 1), so
``c (1 + k x^2)^-p``, ``-p log1p(k x^2) - ln Z``, ``stdtr(nu, s x)``, ``stdtr(nu, -s x)``,
``stdtrit(nu, P)/s``; for q < 1 the incomplete beta function ``betainc(1/2, m + 1, k x^2)``
and its inverse ``betaincinv``; for q = 1 ``ndtr`` and ``ndtri``. numba-stats (q >= 1 only)
has no sf: its ``1 - cdf`` stands in, which is what its users write. The column "agree"
is the largest relative difference between superstat and the one-liner (a check that the
anchor computes the same function). Thread count: numba's (``NUMBA_NUM_THREADS``).
``--cpu-time`` times the process's CPU time instead of the wall clock: on a machine shared
with other jobs, a call longer than the scheduler's slice waits for the others however often
it is repeated, so one-thread comparisons there are made on CPU time (with several threads
CPU time adds them up: use the wall clock).

``--calls N``: the density's thread choice instead. superstat runs the density on one thread
or numba's count, whichever its own calls measure faster (``superstat._threads``), so a
best-of-R hides what a user waits for: this times N successive calls each of pdf and logpdf
(q = 3/2) and prints the median and mean wall time per call. ``--busy-core C`` runs a busy
loop pinned to core C (``taskset``) meanwhile, the competing load of issue 16.
"""

import argparse
import math
import os
import platform
import subprocess
import sys
import time

import numba
import numpy as np
from numba_stats import qgaussian as peer
from scipy import special

from superstat import qgaussian


def log_normalisation(q):
    """ln Z_q from scipy's gammaln: the anchors' own constant."""
    if q == 1.0:
        return 0.5 * math.log(2 * math.pi)
    if q > 1.0:
        p = 1.0 / (q - 1.0)
        return 0.5 * math.log(2 * math.pi * p) + special.gammaln(p - 0.5) - special.gammaln(p)
    m = 1.0 / (1.0 - q)
    return 0.5 * math.log(2 * math.pi * m) + special.gammaln(m + 1) - special.gammaln(m + 1.5)


def one_liners(q, x, probabilities):
    log_z = log_normalisation(q)
    c = math.exp(-log_z)
    if q == 1.0:
        return {
            "pdf": lambda: c * np.exp(-0.5 * x * x),
            "logpdf": lambda: -0.5 * x * x - log_z,
            "cdf": lambda: special.ndtr(x),
            "sf": lambda: special.ndtr(-x),
            "ppf": lambda: special.ndtri(probabilities),
        }
    k = abs(q - 1.0) / 2.0
    if q > 1.0:
        p, nu, s = 1.0 / (q - 1.0), (3.0 - q) / (q - 1.0), math.sqrt((3.0 - q) / 2.0)
        return {
            "pdf": lambda: c * (1.0 + k * x * x) ** -p,
            "logpdf": lambda: -p * np.log1p(k * x * x) - log_z,
            "cdf": lambda: special.stdtr(nu, s * x),
            "sf": lambda: special.stdtr(nu, -s * x),
            "ppf": lambda: special.stdtrit(nu, probabilities) / s,
        }
    m = 1.0 / (1.0 - q)
    return {
        "pdf": lambda: c * np.maximum(1.0 - k * x * x, 0.0) ** m,
        "logpdf": lambda: m * np.log1p(-k * x * x) - log_z,
        "cdf": lambda: 0.5 + 0.5 * np.sign(x) * special.betainc(0.5, m + 1.0, k * x * x),
        "sf": lambda: 0.5 - 0.5 * np.sign(x) * special.betainc(0.5, m + 1.0, k * x * x),
        "ppf": lambda: (
            np.sign(probabilities - 0.5)
            * np.sqrt(special.betaincinv(0.5, m + 1.0, np.abs(2.0 * probabilities - 1.0)) / k)
        ),
    }


def peers(q, x, probabilities):
    if q < 1.0:
        return {}
    return {
        "pdf": lambda: peer.pdf(x, q, 0.0, 1.0),
        "logpdf": lambda: peer.logpdf(x, q, 0.0, 1.0),
        "cdf": lambda: peer.cdf(x, q, 0.0, 1.0),
        "sf": lambda: 1.0 - peer.cdf(x, q, 0.0, 1.0),
        "ppf": lambda: peer.ppf(probabilities, q, 0.0, 1.0),
    }


def ours(q, x, probabilities):
    return {
        "pdf": lambda: qgaussian.pdf(x, q),
        "logpdf": lambda: qgaussian.logpdf(x, q),
        "cdf": lambda: qgaussian.cdf(x, q),
        "sf": lambda: qgaussian.sf(x, q),
        "ppf": lambda: qgaussian.ppf(probabilities, q),
    }


def best_times(functions, repeat, clock):
    """Best-of-``repeat`` time of each function, timed in turn within each repeat."""
    for function in functions:
        function()  # compile / warm caches
    best = [math.inf] * len(functions)
    for _ in range(repeat):
        for i, function in enumerate(functions):
            start = clock()
            function()
            best[i] = min(best[i], clock() - start)
    return best


def successive_calls(points, calls):
    x = qgaussian.rvs(1.5, size=points, random_state=np.random.default_rng(1))
    qgaussian.pdf(x, 1.5)  # compiled
    for name, method in (("pdf", qgaussian.pdf), ("logpdf", qgaussian.logpdf)):
        times = []
        for _ in range(calls):
            start = time.perf_counter()
            method(x, 1.5)
            times.append(time.perf_counter() - start)
        print(f"{name:7s} median {1e3 * np.median(times):7.2f} ms, mean "
              f"{1e3 * np.mean(times):7.2f} ms over {calls} calls")  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, help="time the density's successive calls")
    parser.add_argument("--busy-core", type=int, help="pin a busy loop to this core")
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--q", type=float, nargs="+", default=[1.5])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--cpu-time", action="store_true", help="CPU time, not wall clock")
    args = parser.parse_args()
    clock = time.process_time if args.cpu_time else time.perf_counter
    print(
        f"# {args.points:.0e} points, numba threads = {numba.get_num_threads()}, "
        f"{os.cpu_count()} cpus, {platform.processor() or platform.machine()}, "
        f"load average {os.getloadavg()[0]:.1f}, best of {args.repeat}, "
        f"{'CPU time' if args.cpu_time else 'wall clock'}"
    )
    if args.calls:
        busy = None
        if args.busy_core is not None:
            loop = [sys.executable, "-c", "while 1: pass"]
            busy = subprocess.Popen(["taskset", "-c", str(args.busy_core), *loop])
        try:
            successive_calls(args.points, args.calls)
        finally:
            if busy is not None:
                busy.kill()
        return
    print(
        f"{'q':>5s} {'method':7s} {'superstat':>10s} {'scipy':>8s} {'numba-stats':>12s} "
        f"{'x scipy':>8s} {'x n-s':>6s} {'agree':>8s}   [ms]"
    )
    for q in args.q:
        rng = np.random.default_rng(1)
        x = qgaussian.rvs(q, size=args.points, random_state=rng)
        probabilities = rng.random(args.points)
        anchors, others = one_liners(q, x, probabilities), peers(q, x, probabilities)
        for name, function in ours(q, x, probabilities).items():
            functions = [function, anchors[name]] + ([others[name]] if others else [])
            times = best_times(functions, args.repeat, clock)
            ours_value, anchor_value = function(), anchors[name]()
            with np.errstate(divide="ignore", invalid="ignore"):
                difference = np.abs(ours_value - anchor_value) / np.abs(ours_value)
            agree = float(np.nanmax(np.where(ours_value == anchor_value, 0.0, difference)))
            peer_time, peer_ratio = (
                (f"{1e3 * times[2]:12.2f}", f"{times[2] / times[0]:6.2f}")
                if others
                else (f"{'-':>12s}", f"{'-':>6s}")
            )
            print(
                f"{q:5.2f} {name:7s} {1e3 * times[0]:10.2f} {1e3 * times[1]:8.2f} {peer_time} "
                f"{times[1] / times[0]:8.2f} {peer_ratio} {agree:8.1e}"
            )


if __name__ == "__main__":
    main()
