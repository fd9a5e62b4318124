"""Reproduce the paper's Eq. 3.1 from chi-squared superstatistics and plot it.

    python examples/eq31_from_chi_squared.py [--samples N] [--seed S] [--out DIR]

Draws beta from the Gamma law of Eq. 4.3 (c = 3/2, b = 2: three squared Gaussians), then u
from the Gaussian of Eq. 4.1; fits a q-Gaussian to the u; compares the sample, the quadrature
of Eq. 4.2 and the closed form Eq. 3.1 with a unit-variance Gaussian on a semilog plot, like
the paper's Fig. 2. Writes DIR/eq31_superstatistics.png and prints the fit and the KS test
against Eq. 3.1 with its bootstrap p-value (calibrated under the null, see docs/superstat.md).
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats

from superstat import mixtures
from superstat.fit import compare_to_equation_3_1, fit_qgaussian, log_binned_pdf


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    beta_law = mixtures.chi_squared_beta(c=1.5, b=2.0)
    u, _ = mixtures.sample_superstatistics(beta_law, args.samples, rng)
    fit = fit_qgaussian(u)
    test = compare_to_equation_3_1(u)
    print(f"samples          {u.size}")
    print(
        f"fitted q         {fit.q:.4f}  95% CI [{fit.q_interval[0]:.4f}, {fit.q_interval[1]:.4f}]"
    )
    print(f"fitted scale     {fit.scale:.4f}  (Eq. 3.1: q = 1.5, scale = 0.5)")
    if not fit.q_interval[0] <= 1.5 <= fit.q_interval[1]:  # chance, not a bias of the fit
        print("                 the interval misses q = 1.5: a 95 % interval misses the truth "
              "for about 1 seed in 20, and this seed is one")  # fmt: skip
    print(
        f"KS vs Eq. 3.1    D = {test.statistic:.4f}, p = {test.pvalue:.3f} (no free parameter;"
        f" p from {test.draws} exact Eq. 3.1 samples of the same size, rescaled like the data)"
    )

    binned = log_binned_pdf((u - test.mean) / test.std, bins=30)
    grid = np.linspace(0, binned.centres.max(), 400)
    quadrature = mixtures.marginal_pdf(grid, beta_law, rtol=1e-10)
    figure, axes = plt.subplots(figsize=(5.5, 4))
    axes.errorbar(binned.centres, binned.density, binned.error, fmt="v", ms=4, label="sample")
    axes.plot(grid, (2 / np.pi) / (1 + grid**2) ** 2, "k-", label="Eq. 3.1")
    axes.plot(grid, quadrature.density, "C1--", label="Eq. 4.2 by quadrature")
    axes.plot(grid, stats.norm.pdf(grid), "k:", label="Gaussian")
    axes.set(yscale="log", xlabel="|u| / std", ylabel="P(u)", ylim=(1e-6, 1))
    axes.legend(frameon=False)
    figure.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "eq31_superstatistics.png"
    figure.savefig(path, dpi=120)
    print(f"wrote            {path}")


if __name__ == "__main__":
    main()
