"""Fast diffusion at q = 3/2 (nu = 1/2): <x^2> grows as t^(4/3), the paper's 3.8 d exponent.

    python examples/nld_fast_diffusion.py [--out DIR]

Solves dp/dt = d2(p^(1/2))/dx2 from the exact profile at t = 1 to t = 100 on a sinh-stretched
grid, and plots the tracked <x^2>(t) against the exact t^(4/3) line and the final profile
against the exact q-Gaussian. Writes DIR/nld_fast_diffusion.png.
"""

import matplotlib.pyplot as plt
import numpy as np
from _common import output_directory

from nldiffusion import exact, scaling_check

out = output_directory(__doc__.splitlines()[0])
nu, t0, t1 = 0.5, 1.0, 100.0
check = scaling_check(nu, t0=t0, t1=t1)
print(
    f"alpha = {check.alpha:.6f} (exact {check.alpha_exact:.6f}), q from alpha = "
    f"{check.q_from_alpha:.6f}, L1 = {check.l1_error:.1e}, wall {check.wall_time:.2f} s"
)

figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
left.loglog(check.times, check.second_moments, "o", label="solver")
left.loglog(check.times, exact.second_moment(check.times, nu), "k-", label="exact ~ t^(4/3)")
left.set(xlabel="t", ylabel="<x^2>", title=f"alpha = {check.alpha:.5f}")
left.legend(frameon=False)
x = np.geomspace(1e-2, 1e6, 300)
positive = check.centres > 1e-2
right.loglog(check.centres[positive][::8], check.density[positive][::8], "o", ms=3, label="solver")
right.loglog(x, exact.barenblatt(x, t1, nu), "k-", label=f"exact, t = {t1:g}")
right.loglog(x, exact.barenblatt(x, t0, nu), "k:", label=f"exact, t = {t0:g}")
right.set(xlabel="x", ylabel="p(x, t)", title="fat tails ~ |x|^-4")
right.legend(frameon=False)
figure.tight_layout()
figure.savefig(out / "nld_fast_diffusion.png", dpi=110)
print(f"wrote {out / 'nld_fast_diffusion.png'}")
