"""Error against run time of ``scaling_check``, the check docs/nldiffusion.md tabulates.

    python benchmarks/nld_scaling.py [--repeats 3] [--nu 0.4 0.5 ...] [--radial]

For each nu (1D; with --radial also the 2D and 3D cases of the docs), ``scaling_check(nu)``
from the exact Barenblatt profile at t0 = 1 to t1 = 10 (40 samples): the relative error of
the fitted MSD exponent against 2/(3 - q), the L1 error of the final profile against the
exact one (relative to the mass), the mass error, the grid's cells, and the wall time (the
median of ``--repeats`` calls after one untimed call that compiles). The references are the
closed forms of ``nldiffusion.exact``, not the solver.
"""

import argparse
import statistics
import time

from nldiffusion import scaling_check

ONE_D = (0.4, 0.5, 0.6, 1.0, 1.5, 2.0, 3.0)  # the docs' table
RADIAL = ((0.6, 2), (1.5, 2), (0.8, 3), (2.0, 3))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nu", type=float, nargs="*", default=list(ONE_D))
    parser.add_argument("--radial", action="store_true", help="also the 2D and 3D cases")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    cases = [(nu, 1) for nu in args.nu] + (list(RADIAL) if args.radial else [])
    print("| d | nu | q | alpha rel. error | L1 error | mass error | cells | wall [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for nu, dimension in cases:
        scaling_check(nu, dimension=dimension)  # compiles, and warms the grid's caches
        walls = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            result = scaling_check(nu, dimension=dimension)
            walls.append(time.perf_counter() - start)
        print(f"| {dimension} | {nu:g} | {result.q:g} | {result.alpha_relative_error:.1e} | "
              f"{result.l1_error:.1e} | {result.mass_error:.0e} | {result.cells} | "
              f"{statistics.median(walls):.2f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
