"""Worst relative error of superstat.qgaussian against mpmath over the tested (q, x) grid.

    python benchmarks/qgaussian_accuracy.py

q in [-5, 2.999] with q = 1 +- 1e-12, |x| up to 1e30 inside the support, both tails;
quantile round trips for p in [1e-300, 1/2] where float64 resolves the quantile. The same
grid as tests/test_qgaussian.py, reported as numbers rather than asserted.
"""

import sys
from pathlib import Path

import mpmath as mp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import mpref
from superstat import qgaussian

Q = [
    -5.0,
    -1.0,
    0.0,
    0.5,
    0.9,
    1 - 1e-12,
    1.0,
    1 + 1e-12,
    1.2,
    1.5,
    5 / 3,
    1.9,
    2.0,
    2.5,
    2.9,
    2.999,
]
X = [0.0, 1e-8, 0.3, 1.0, 2.0, 5.0, 37.0, 1e3, 1e8, 1e15, 1e30]


def relative(value, reference):
    return float(abs((mp.mpf(value) - reference) / reference))


def main():
    print(f"{'q':>16s} {'pdf':>9s} {'logpdf':>9s} {'cdf':>9s} {'sf':>9s} {'ppf rt':>9s}")
    worst_all = np.zeros(5)
    for q in Q:
        x = np.array([v for v in X if q >= 1 or v * v < 2 / (1 - q)])
        x = np.concatenate([-x[::-1], x])
        worst = np.zeros(5)
        for xi, p, lp, c, s in zip(
            x,
            qgaussian.pdf(x, q),
            qgaussian.logpdf(x, q),
            qgaussian.cdf(x, q),
            qgaussian.sf(x, q),
            strict=True,
        ):
            reference = mpref.logpdf(xi, q)
            if mp.exp(reference) > 1e-300:
                worst[0] = max(worst[0], relative(p, mp.exp(reference)))
            worst[1] = max(worst[1], relative(lp, reference) if reference != 0 else 0.0)
            for column, value, exact in ((2, c, mpref.cdf(xi, q)), (3, s, mpref.sf(xi, q))):
                if exact > 1e-300:
                    worst[column] = max(worst[column], relative(value, exact))
        probability = np.geomspace(1e-300, 0.5, 61)
        quantile = qgaussian.ppf(probability, q)
        inward = np.nextafter(quantile, 0.0)
        resolvable = np.isfinite(quantile) & (
            np.abs(qgaussian.cdf(inward, q) - qgaussian.cdf(quantile, q)) <= 1e-12 * probability
        )
        for xi, p in zip(quantile[resolvable], probability[resolvable], strict=True):
            worst[4] = max(worst[4], relative(mpref.cdf(xi, q), mp.mpf(p)))
        worst_all = np.maximum(worst_all, worst)
        print(f"{q!r:>16s} " + " ".join(f"{w:9.1e}" for w in worst))
    print(f"{'worst':>16s} " + " ".join(f"{w:9.1e}" for w in worst_all))


if __name__ == "__main__":
    main()
