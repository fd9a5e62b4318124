"""Power of ``compare_to_equation_3_1`` against laws near Eq. 3.1, beside its size, and the
same question put to ``fit_qgaussian``'s profile interval of q.

For each n and law: the fraction of ``repeats`` samples rejected at the 5 % and the 1 % level
(the default shared null of 2000 draws, seed 0) and, with ``--fit``, the fraction whose 95 %
profile interval of q (loc held at 0) excludes 3/2. The laws: Eq. 3.1 itself
(``qgaussian(1.5, scale=0.5)``: the test's size), q-Gaussians of q = 1.3, 1.4 and 1.6, the
Gaussian and the Laplace law (the scale does not matter: the test rescales by the std).
Prints the Markdown table of docs/superstat.md.

    python benchmarks/eq31_power.py --repeats 400 --fit
"""

import argparse
import os
import tempfile

import numpy as np

from superstat import qgaussian
from superstat.fit import compare_to_equation_3_1, fit_qgaussian

SIZES = (200, 1000, 10_000)
LAWS = {
    "Eq. 3.1 (q = 1.5)": lambda rng, n: qgaussian.rvs(1.5, scale=0.5, size=n, random_state=rng),
    "q = 1.3": lambda rng, n: qgaussian.rvs(1.3, size=n, random_state=rng),
    "q = 1.4": lambda rng, n: qgaussian.rvs(1.4, size=n, random_state=rng),
    "q = 1.6": lambda rng, n: qgaussian.rvs(1.6, size=n, random_state=rng),
    "Gaussian": lambda rng, n: rng.normal(size=n),
    "Laplace": lambda rng, n: rng.laplace(size=n),
}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=400)
    parser.add_argument("--seed", type=int, default=53)
    parser.add_argument("--sizes", type=int, nargs="*", default=SIZES)
    parser.add_argument("--fit", action="store_true", help="also the profile interval of q")
    args = parser.parse_args()
    os.environ.setdefault("SUPERSTAT_CACHE_DIR", tempfile.mkdtemp(prefix="eq31-power-"))
    print(f"{args.repeats} samples a cell; rejected at 5 % / at 1 %"
          + ("; q's 95 % profile interval excludes 3/2" if args.fit else ""))  # fmt: skip
    header = ["law"] + [f"n = {n}" for n in args.sizes]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for name, draw in LAWS.items():
        cells = []
        for n in args.sizes:
            rng = np.random.default_rng([args.seed, n, list(LAWS).index(name)])
            pvalues, excluded = [], []
            for _ in range(args.repeats):
                sample = draw(rng, n)
                pvalues.append(compare_to_equation_3_1(sample).pvalue)
                if args.fit:
                    low, high = fit_qgaussian(sample, loc=0.0).q_interval
                    excluded.append(not low <= 1.5 <= high)
            pvalues = np.array(pvalues)
            cell = f"{np.mean(pvalues <= 0.05):.2f} / {np.mean(pvalues <= 0.01):.2f}"
            if args.fit:
                cell += f"; {np.mean(excluded):.2f}"
            cells.append(cell)
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
