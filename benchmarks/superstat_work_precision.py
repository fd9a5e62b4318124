"""Error against run time for superstat's numerical methods, printed side by side.

    python benchmarks/superstat_work_precision.py [--plot docs/superstat_work_precision.png]

1. Quadrature of the superstatistical marginal (Eq. 4.2), swept over the tolerance: max
   relative error against the closed form Eq. 4.4, and wall time: c = 3/2 on |u| <= 6
   sigma, and the fat-tailed c = 0.2 out to |u| = 1e3.
2. Quantile function: max relative round-trip error |cdf(ppf(p)) - p|/p over
   p in [1e-300, 1/2] (against the mpmath cdf at 59 points: 40 log-spaced, 20 more in
   [1e-10, 1/2], where q < 1's quantiles are resolvable) and time per 1e6
   points, for superstat, numba-stats (q >= 1 only) and scipy.stats.t.ppf.
3. Samplers: KS distance to the exact cdf against sample size and time, for the generalised
   Box-Muller transform and for the chi-squared mixture (beta, then u | beta).
"""

import argparse
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mpmath as mp
import numpy as np
from numba_stats import qgaussian as peer
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import mpref
from superstat import mixtures, qgaussian


def timed(function, repeat=3):
    function()
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return result, best


# (c, label, u): the paper's c on |u| <= 6 sigma, where quad_vec is at float64's resolution
# from the loosest tolerance, and a fat-tailed c = 0.2 (q = 2.43) out to |u| = 1e3, where the
# tolerance buys its digits
QUADRATURE_CASES = (
    (1.5, "c = 3/2, |u| <= 6 sigma", np.linspace(-6, 6, 121)),
    (0.2, "c = 0.2, |u| <= 1e3", np.concatenate([[0.0], np.geomspace(1e-3, 1e3, 60)])),
)


def quadrature_sweep():
    print("\n# 1. Eq. 4.2 by quadrature (b = 2) vs the closed form Eq. 4.4")
    print(f"{'case':>24s} {'rtol':>8s} {'max rel err':>12s} {'reported abs err':>17s} "
          f"{'time [ms]':>10s}")  # fmt: skip
    rows = []
    for c, label, u in QUADRATURE_CASES:
        beta_law = mixtures.chi_squared_beta(c, 2.0)
        exact = mixtures.chi_squared_marginal(c, 2.0).pdf(u)
        for rtol in 10.0 ** -np.arange(2, 14):
            estimate, seconds = timed(
                lambda r=rtol, u=u, law=beta_law: mixtures.marginal_pdf(u, law, rtol=r)
            )
            error = float(np.max(np.abs(estimate.density / exact - 1)))
            rows.append((label, rtol, error, seconds))
            print(f"{label:>24s} {rtol:8.0e} {error:12.2e} {estimate.error:17.2e} "
                  f"{1e3 * seconds:10.2f}")  # fmt: skip
    return rows


def quantile_table(points=1_000_000):
    print("\n# 2. Quantile: worst round-trip error vs mpmath (p in [1e-300, 1/2]), time / 1e6")
    print(f"{'q':>6s} {'method':>12s} {'max rel err':>12s} {'time [ms]':>10s} {'scored':>7s}")
    # the far tails, and the bulk where q < 1's quantiles are resolvable (p >~ 5e-11 at 0.5)
    probabilities = np.union1d(np.geomspace(1e-300, 0.5, 40), np.geomspace(1e-10, 0.5, 20))
    bulk = np.random.default_rng(0).random(points)
    rows = []
    for q in (0.5, 1.5, 2.5):
        methods = {"superstat": lambda p, q=q: qgaussian.ppf(p, q)}
        if q >= 1:
            methods["numba-stats"] = lambda p, q=q: peer.ppf(p, q, 0.0, 1.0)
            dof, scale = (3 - q) / (q - 1), np.sqrt(2 / (3 - q))
            methods["scipy t.ppf"] = lambda p, d=dof, s=scale: stats.t.ppf(p, d, scale=s)
        reference_x = qgaussian.ppf(probabilities, q)
        # Quantiles that float64 cannot resolve (beyond 1e308, or within ulps of a q < 1
        # support edge, where one float spacing moves the tail by > 1e-12) are not scored.
        inward = np.nextafter(reference_x, 0.0)
        resolvable = np.isfinite(reference_x) & (
            np.abs(qgaussian.cdf(inward, q) - qgaussian.cdf(reference_x, q))
            <= 1e-12 * probabilities
        )
        for name, method in methods.items():
            x = method(probabilities)
            errors = []
            for xi, p, ok in zip(x, probabilities, resolvable, strict=True):
                if ok:
                    errors.append(float(abs(mpref.cdf(xi, q) / mp.mpf(p) - 1)))
            _, seconds = timed(lambda m=method: m(bulk))
            worst = max(errors)
            rows.append((q, name, worst, seconds))
            print(f"{q:6.2f} {name:>12s} {worst:12.2e} {1e3 * seconds:10.1f} {len(errors):7d}")
    return rows


def sampler_sweep():
    print("\n# 3. Samplers at q = 3/2: KS distance to the exact cdf vs size and time")
    print(f"{'n':>9s} {'method':>14s} {'KS D':>9s} {'sqrt(n) D':>10s} {'time [ms]':>10s}")
    cdf = lambda x: qgaussian.cdf(np.asarray(x, float), 1.5, 0.0, 0.5)  # noqa: E731
    beta_law = mixtures.chi_squared_beta(1.5, 2.0)
    rows = []
    for n in (10**3, 10**4, 10**5, 10**6, 10**7):
        samplers = {
            "box-muller": lambda n=n: qgaussian.rvs(
                1.5, scale=0.5, size=n, random_state=np.random.default_rng(n)
            ),
            "chi2 mixture": lambda n=n: mixtures.sample_superstatistics(
                beta_law, n, np.random.default_rng(n)
            )[0],
        }
        for name, sampler in samplers.items():
            sample, seconds = timed(sampler, repeat=1)
            distance = stats.kstest(sample, cdf).statistic
            rows.append((n, name, distance, seconds))
            print(
                f"{n:9d} {name:>14s} {distance:9.2e} {np.sqrt(n) * distance:10.3f} "
                f"{1e3 * seconds:10.1f}"
            )
    return rows


def plot(quadrature, quantiles, samplers, path):
    figure, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for (_, label, _), marker in zip(QUADRATURE_CASES, ("o-", "s--"), strict=True):
        rtol, error, seconds = map(np.array, zip(*[r[1:] for r in quadrature if r[0] == label],
                                                 strict=True))  # fmt: skip
        axes[0].loglog(seconds * 1e3, error, marker, label=label)
        for r, e, s in zip(rtol, error, seconds, strict=True):
            axes[0].annotate(f"{r:.0e}", (s * 1e3, e), fontsize=6)
    axes[0].set(xlabel="time [ms]", ylabel="max relative error", title="Eq. 4.2 quadrature")
    axes[0].legend(frameon=False, fontsize=7)
    for name, marker in (("superstat", "o"), ("numba-stats", "s"), ("scipy t.ppf", "^")):
        chosen = [row for row in quantiles if row[1] == name]
        if chosen:
            axes[1].loglog(
                [1e3 * row[3] for row in chosen],
                [min(max(row[2], 1e-17), 1.0) for row in chosen],
                marker,
                label=name,
            )
    axes[1].set(
        xlabel="time per 1e6 [ms]",
        ylabel="worst round-trip error (1 = wrong)",
        title="ppf, q = 0.5, 1.5, 2.5",
        ylim=(1e-17, 10),
    )
    axes[1].legend(frameon=False, fontsize=7)
    for name, marker in (("box-muller", "o-"), ("chi2 mixture", "s--")):
        chosen = [row for row in samplers if row[1] == name]
        axes[2].loglog([1e3 * r[3] for r in chosen], [r[2] for r in chosen], marker, label=name)
    axes[2].set(xlabel="time [ms]", ylabel="KS distance", title="samplers (n = 1e3 ... 1e7)")
    axes[2].legend(frameon=False, fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    print(f"\nwrote {path}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", type=Path, default=None)
    args = parser.parse_args()
    results = quadrature_sweep(), quantile_table(), sampler_sweep()
    if args.plot:
        plot(*results, args.plot)


if __name__ == "__main__":
    main()
