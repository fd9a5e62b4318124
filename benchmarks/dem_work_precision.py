"""Error against run time for the DEM time step, printed side by side, and a plot.

    python benchmarks/dem_work_precision.py [--plot docs/dem_work_precision.png]

For dt = 1/4, 1/2, 1, 2 x the paper's 1.25e-4 (the largest just below the paper's law's
stability estimate for a dense pile, 2.8e-4):
* elastic box (gamma_n = gamma_s = mu = 0): largest relative energy deviation, wall time
  (without the energy probe's);
* head-on collision at V = 1 (paper's law): restitution error against the DOP853 reference,
  and its wall time, with the contact starting on a step and inside a step (gap 1e-3 d: the
  jump of Eq. 2.1 at xi = 0+ then falls inside a step, a first-order error; its time, a
  Python loop of single steps, is not the method's and is not printed).
"""

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from dem import verify
from dem.contact import ContactLaw
from dem.simulation import PAPER_TIME_STEP, Simulation
from dem.state import disks


def restitution_with_gap(dt: float, gap: float) -> float:
    """Restitution when the pair starts ``gap`` apart (the contact begins inside a step)."""
    state = disks([[0.0, 0.0], [1.0 + gap, 0.0]], velocities=[[0.5, 0.0], [-0.5, 0.0]])
    simulation = Simulation(state, ContactLaw(), dt=dt, gravity=(0.0, 0.0), skin=0.5, chunks=1)
    touched = False
    while simulation.steps * dt < 1.0:
        simulation.run(1)
        s = simulation.state
        order = np.argsort(s.ids)
        distance = abs(s.positions[order[1], 0] - s.positions[order[0], 0])
        touched |= distance < 1.0
        if touched and distance >= 1.0:
            return float(s.velocities[order[1], 0] - s.velocities[order[0], 0])
    return float("nan")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", type=Path, default=None)
    args = parser.parse_args()
    dts = PAPER_TIME_STEP * np.array([0.25, 0.5, 1.0, 2.0])
    verify.elastic_energy((PAPER_TIME_STEP,), duration=0.01)  # compile outside the timing
    verify.collision(1.0)
    energy = verify.elastic_energy(tuple(dts))
    reference = verify.collision_ode(1.0).restitution
    print(f"{'dt':>10s} {'energy err':>11s} {'energy wall':>12s} {'e err (on step)':>16s} "
          f"{'e err (in step)':>16s} {'collision wall':>15s}")  # fmt: skip
    on_step, in_step, walls = [], [], []
    for row in energy:
        start = time.perf_counter()
        on_step.append(abs(verify.collision(1.0, dt=row.dt).restitution / reference - 1))
        walls.append(time.perf_counter() - start)
        in_step.append(abs(restitution_with_gap(row.dt, 1e-3 + 0.37 * row.dt) / reference - 1))
        print(f"{row.dt:10.3g} {row.max_relative_energy_error:11.2e} {row.wall_time:11.2f}s "
              f"{on_step[-1]:16.2e} {in_step[-1]:16.2e} {walls[-1]:14.2f}s")  # fmt: skip
    if args.plot:
        figure, (left, middle, right) = plt.subplots(1, 3, figsize=(14, 4))
        left.loglog([r.wall_time for r in energy], [r.max_relative_energy_error for r in energy],
                    "o-")  # fmt: skip
        for r in energy:
            left.annotate(f"dt={r.dt:.2g}", (r.wall_time, r.max_relative_energy_error), fontsize=7)
        left.set(xlabel="wall time [s] (24 disks, 5 tau, run without the energy probe)",
                 ylabel="max |dE|/E", title="elastic box: second order")  # fmt: skip
        middle.loglog(walls, on_step, "o-")
        for dt, wall, error in zip(dts, walls, on_step, strict=True):
            middle.annotate(f"dt={dt:.2g}", (wall, error), fontsize=7)
        middle.set(xlabel="wall time [s] (one collision, V = 1)", ylabel="relative error of e",
                   title="collision vs ODE: error against time")  # fmt: skip
        right.loglog(dts, on_step, "o-", label="contact starts on a step")
        right.loglog(dts, in_step, "s--", label="contact starts inside a step")
        right.loglog(dts, on_step[0] * (dts / dts[0]) ** 2, "k:", lw=0.8, label="dt^2")
        right.loglog(dts, in_step[0] * dts / dts[0], "k-.", lw=0.8, label="dt")
        right.set(xlabel="dt", ylabel="relative error of e (V = 1)",
                  title="collision vs ODE: order in dt")  # fmt: skip
        right.legend(frameon=False, fontsize=8)
        figure.tight_layout()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(args.plot, dpi=110)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
