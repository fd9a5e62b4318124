"""A 2D radially symmetric case on py-pde's PolarSymGrid: <r^2> ~ t^(2/(2 (nu - 1) + 2)).

    python examples/nld_radial_2d.py [--out DIR]

Fast diffusion at nu = 0.7 (exponent 2/(2 nu) = 1.43) and a porous medium at nu = 1.5
(exponent 2/3), each from the exact profile at t = 1 to t = 10. Writes DIR/nld_radial_2d.png.
"""

import matplotlib.pyplot as plt
from _common import output_directory

from nldiffusion import exact, scaling_check

out = output_directory(__doc__.splitlines()[0])
figure, axes = plt.subplots(figsize=(5.5, 4))
for index, nu in enumerate((0.7, 1.5)):
    check = scaling_check(nu, dimension=2)
    print(
        f"nu = {nu}: alpha = {check.alpha:.6f} (exact {check.alpha_exact:.6f}), "
        f"L1 = {check.l1_error:.1e}, wall {check.wall_time:.2f} s"
    )
    axes.loglog(check.times, check.second_moments, "o", color=f"C{index}", label=f"nu = {nu}")
    axes.loglog(check.times, exact.second_moment(check.times, nu, dimension=2), "k-", lw=0.8)
axes.set(xlabel="t", ylabel="<r^2>", title="2D radial nonlinear diffusion (lines: exact)")
axes.legend(frameon=False)
figure.tight_layout()
figure.savefig(out / "nld_radial_2d.png", dpi=110)
print(f"wrote {out / 'nld_radial_2d.png'}")
