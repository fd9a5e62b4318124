"""A porous-medium front (nu = 2, q = 0): compact support whose edge moves as t^(1/3).

    python examples/nld_porous_medium_front.py [--out DIR]

Solves dp/dt = d2(p^2)/dx2 from the exact profile at t = 1 and draws the numerical profile
at five times over the exact Barenblatt solution, with the exact front positions.
Writes DIR/nld_porous_medium_front.png.
"""

import matplotlib.pyplot as plt
import numpy as np
from _common import output_directory
from pde import FixedInterrupts, ScalarField
from pde.trackers import CallbackTracker

from nldiffusion import NonlinearDiffusionPDE, design_grid, exact

out = output_directory(__doc__.splitlines()[0])
nu, t0, t1 = 2.0, 1.0, 50.0
domain = design_grid(nu, t0, t1)
equation = NonlinearDiffusionPDE(nu, stretch=domain.stretch)
geometry = equation.geometry(domain.grid)
state = ScalarField(domain.grid, exact.cell_masses(geometry.faces, t0, nu) / geometry.volumes)
times = np.geomspace(t0, t1, 5)
snapshots = []
equation.solve(
    state,
    t_range=(t0, t1),
    tracker=[
        CallbackTracker(lambda s, t: snapshots.append((t, s.data.copy())), FixedInterrupts(times))
    ],
)
figure, axes = plt.subplots(figsize=(6, 4))
for index, (t, density) in enumerate(snapshots):
    color = f"C{index}"
    axes.plot(geometry.centres, density, ".", color=color, ms=3, label=f"t = {t:.3g}")
    axes.plot(geometry.centres, exact.barenblatt(geometry.centres, t, nu), "-", color=color, lw=0.8)
    front = float(exact.front_position(t, nu))
    axes.axvline(front, color=color, ls=":", lw=0.8)
    numerical_front = geometry.centres[density > 1e-8 * density.max()].max()
    print(f"t = {t:7.3f}: front {front:.4f} exact, {numerical_front:.4f} last occupied cell")
axes.set(xlabel="x", ylabel="p(x, t)", xlim=(0, 1.05 * domain.half_width))
axes.legend(frameon=False)
figure.tight_layout()
figure.savefig(out / "nld_porous_medium_front.png", dpi=110)
print(f"wrote {out / 'nld_porous_medium_front.png'}")
