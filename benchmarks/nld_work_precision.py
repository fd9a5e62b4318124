"""Error against run time for the nonlinear diffusion solvers, printed side by side.

    python benchmarks/nld_work_precision.py [--nu 0.5 1 2] [--budget 20] [--plot PATH]

For each nu: exact Barenblatt start at t0 = 1, solve to t1 = 10, measure the L1 error against
the exact solution at t1 (relative to the mass), the relative error of the fitted exponent
of <x^2> ~ t^alpha (20 log-spaced samples), and the wall time after compilation. Sweeps:
formulation (uniform grid on [-L, L] vs sinh-stretched), grid size, tolerance, solver (py-pde
euler / runge-kutta / implicit / crank-nicolson, scipy BDF / LSODA / Radau). Runs that exceed
``--budget`` seconds of wall time are stopped and reported as such (checked at the 20 sample
times, so a run may overrun by one sample interval). The plain-py-pde baseline
``PDE({'p': 'laplace(p**nu)'})`` on a uniform grid (L = 100, N = 400) is timed including its
compilation, the way a user meets it.
"""

import argparse
import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from pde import PDE, FixedInterrupts, ScalarField
from pde.trackers import CallbackTracker

from nldiffusion import (
    MomentTracker,
    NonlinearDiffusionPDE,
    design_grid,
    exact,
    line_grid,
)

T0, T1, SAMPLES = 1.0, 10.0, 20


class OverBudget(Exception):
    pass


def _measure(nu, grid, stretch, solver, budget, **options):
    equation = NonlinearDiffusionPDE(nu, stretch=stretch)
    geometry = equation.geometry(grid)
    state = ScalarField(grid, exact.cell_masses(geometry.faces, T0, nu) / geometry.volumes)
    # compile once outside the timing
    equation.make_pde_rhs(state, backend="numba")(state.data, 0.0)
    # wall_tolerance = 1: the uniform rows measure what a near wall costs, so the tracker's
    # wall check must not stop them
    moments = MomentTracker(
        geometry, FixedInterrupts(np.geomspace(T0, T1, SAMPLES)), wall_tolerance=1.0
    )
    start = time.perf_counter()

    def guard(_state, _t):
        if time.perf_counter() - start > budget:
            raise OverBudget

    # the budget is checked where the moments are sampled: a check on the wall clock would
    # interrupt the solver at moments set by the machine's load, and adaptive solvers would
    # take other steps (L1 moved in its 11th digit from one call to the next)
    trackers = [moments, CallbackTracker(guard, FixedInterrupts(np.geomspace(T0, T1, SAMPLES)))]
    try:
        final = equation.solve(state, t_range=(T0, T1), tracker=trackers, solver=solver, **options)
    except OverBudget:
        return math.nan, math.nan, math.inf, "over budget"
    except Exception as error:  # a failing solver is a result here, not a crash
        return math.nan, math.nan, time.perf_counter() - start, type(error).__name__
    wall = time.perf_counter() - start
    reference = exact.cell_masses(geometry.faces, T1, nu) / geometry.volumes
    l1 = float(np.dot(np.abs(final.data - reference), geometry.volumes))
    alpha = moments.fitted_exponent()
    alpha_error = abs(alpha / exact.msd_exponent(nu) - 1) if nu > 1 / 3 else math.nan
    return l1, alpha_error, wall, ""


def _plain_py_pde(nu, budget):
    grid, _ = line_grid(100.0, 400)
    geometry_faces = np.linspace(-100, 100, 401)
    widths = np.diff(geometry_faces)
    centres = 0.5 * (geometry_faces[1:] + geometry_faces[:-1])
    state = ScalarField(grid, exact.cell_masses(geometry_faces, T0, nu) / widths)
    equation = PDE({"p": f"laplace(p**{nu})"}, bc={"derivative": 0})
    samples = []
    start = time.perf_counter()

    def record(field, t):
        if time.perf_counter() - start > budget:
            raise OverBudget
        samples.append((t, np.dot(field.data * widths, centres**2) / np.dot(field.data, widths)))

    try:
        final = equation.solve(
            state,
            t_range=(T0, T1),
            tracker=[CallbackTracker(record, FixedInterrupts(np.geomspace(T0, T1, SAMPLES)))],
        )
    except OverBudget:
        return math.nan, math.nan, math.inf, "over budget"
    except Exception as error:
        return math.nan, math.nan, time.perf_counter() - start, type(error).__name__
    wall = time.perf_counter() - start
    reference = exact.cell_masses(geometry_faces, T1, nu) / widths
    l1 = float(np.dot(np.abs(final.data - reference), widths))
    t, moment = map(np.array, zip(*samples, strict=True))
    alpha = np.polyfit(np.log(t), np.log(moment), 1)[0]
    return l1, abs(alpha / exact.msd_exponent(nu) - 1), wall, "incl. compilation"


def sweep(nu, budget):
    rows = []
    designed = design_grid(nu, T0, T1)
    half_width = designed.half_width
    sigma0 = float(exact.barenblatt_scale(T0, nu))
    uniform_width = min(half_width, 100.0 * float(exact.barenblatt_scale(T1, nu)))

    def add(label, grid, stretch, solver, **options):
        l1, alpha_error, wall, status = _measure(nu, grid, stretch, solver, budget, **options)
        rows.append((label, l1, alpha_error, wall, status))
        print(f"  {label:44s} {l1:10.2e} {alpha_error:10.2e} {wall:9.2f}  {status}", flush=True)

    print(f"\n# nu = {nu}: {'method':39s} {'L1 error':>10s} {'alpha err':>10s} {'wall [s]':>9s}")
    for cells in (200, 400, 800, 1600):
        grid, stretch = line_grid(half_width, cells, stretch_length=sigma0)
        add(f"stretched N={cells} banded-bdf rtol=1e-8", grid, stretch, "banded-bdf")
    for cells in (400, 1600):
        grid, stretch = line_grid(uniform_width, cells)
        add(f"uniform L={uniform_width:.0f} N={cells} banded-bdf", grid, stretch, "banded-bdf")
    grid, stretch = designed.grid, designed.stretch
    cells = grid.shape[0]
    for rtol in (1e-5, 1e-6, 1e-10):
        add(
            f"designed N={cells} banded-bdf rtol={rtol:.0e}", grid, stretch, "banded-bdf", rtol=rtol
        )
    for rtol in (1e-6, 1e-8, 1e-10):
        add(
            f"designed N={cells} banded-lsoda rtol={rtol:.0e}",
            grid,
            stretch,
            "banded-lsoda",
            rtol=rtol,
        )
    add(f"designed N={cells} banded-bdf rtol=1e-8 DEFAULT", grid, stretch, "banded-bdf")
    sparsity = NonlinearDiffusionPDE(nu).jacobian_sparsity(ScalarField(grid))
    add(
        f"designed N={cells} scipy Radau + band",
        grid,
        stretch,
        "scipy",
        method="Radau",
        jac_sparsity=sparsity,
        rtol=1e-8,
        atol=1e-14,
    )
    add(
        f"designed N={cells} scipy LSODA lband=uband=1",
        grid,
        stretch,
        "scipy",
        method="LSODA",
        lband=1,
        uband=1,
        rtol=1e-8,
        atol=1e-14,
    )
    add(f"designed N={cells} scipy BDF, no band", grid, stretch, "scipy", method="BDF")
    small, small_stretch = line_grid(half_width, 200, stretch_length=sigma0)
    for solver, options in (
        ("euler", {"adaptive": True}),
        ("runge-kutta", {"adaptive": True}),
        ("implicit", {"dt": 1e-3}),
        ("crank-nicolson", {"dt": 1e-3}),
    ):
        add(f"stretched N=200 py-pde {solver}", small, small_stretch, solver, **options)
    l1, alpha_error, wall, status = _plain_py_pde(nu, budget)
    rows.append(("plain py-pde PDE('laplace(p**nu)') L=100 N=400", l1, alpha_error, wall, status))
    print(
        f"  {'plain py-pde laplace(p**nu) L=100 N=400':44s} {l1:10.2e} {alpha_error:10.2e} "
        f"{wall:9.2f}  {status}"
    )
    return rows


def plot(results, path):
    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    for index, (nu, rows) in enumerate(results.items()):
        for row in rows:
            label, l1, alpha_error, wall, _ = row
            if not np.isfinite(wall) or not np.isfinite(l1):
                continue
            marker = "o" if "stretched" in label or "designed" in label else "s"
            if "plain" in label:
                marker = "x"
            if "py-pde" in label and "plain" not in label:
                marker = "^"
            color = f"C{index}"
            axes[0].loglog(wall, max(l1, 1e-12), marker, color=color, alpha=0.8)
            if np.isfinite(alpha_error):
                axes[1].loglog(wall, max(alpha_error, 1e-9), marker, color=color, alpha=0.8)
        axes[0].plot([], [], "o", color=f"C{index}", label=f"nu = {nu}")
    axes[0].set(xlabel="wall time [s]", ylabel="L1 error at t1", title="profile")
    axes[1].set(xlabel="wall time [s]", ylabel="relative error of alpha", title="MSD exponent")
    axes[0].legend(frameon=False, title="o stretched  s uniform\n^ py-pde solvers  x plain")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    print(f"\nwrote {path}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nu", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    parser.add_argument("--budget", type=float, default=20.0)
    parser.add_argument("--plot", type=Path, default=None)
    args = parser.parse_args()
    results = {nu: sweep(nu, args.budget) for nu in args.nu}
    if args.plot:
        plot(results, args.plot)


if __name__ == "__main__":
    main()
