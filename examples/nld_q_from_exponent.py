"""From a measured MSD exponent to q and nu: the paper's silo exponents.

    python examples/nld_q_from_exponent.py [--out DIR]

<x^2> ~ t^alpha of the NLDE solution has alpha = 2/(3 - q); the paper measures 1.33 and 1.37
(3.8 d outlet) and 1.5, 1.51 (11 d). 1.5 gives q = 5/3 exactly, the edge of finite variance,
and 1.51 lies beyond it: both are reported as such. Writes DIR/nld_q_from_exponent.png.
"""

import matplotlib.pyplot as plt
import numpy as np
from _common import output_directory

from nldiffusion import interpret_msd_exponent

out = output_directory(__doc__.splitlines()[0])
measured = {"<x^2>, 3.8 d": 1.33, "<z^2>, 3.8 d": 1.37, "<x^2>, 11 d": 1.50, "<z^2>, 11 d": 1.51}
for label, alpha in measured.items():
    reading = interpret_msd_exponent(alpha)
    print(f"{label}: alpha = {alpha:.2f} -> q = {reading.q:.4f}, nu = {reading.nu:.4f}")
    print(f"    {reading.note}")

alpha = np.linspace(0.6, 1.7, 300)
figure, axes = plt.subplots(figsize=(5.5, 4))
axes.plot(alpha, 3 - 2 / alpha, "k-", label="q = 3 - 2/alpha")
axes.axhline(5 / 3, color="C3", ls="--", label="q = 5/3: variance diverges")
for label, value in measured.items():
    axes.plot(value, 3 - 2 / value, "o", label=label)
axes.set(xlabel="MSD exponent alpha", ylabel="entropic index q")
axes.legend(frameon=False, fontsize=8)
figure.tight_layout()
figure.savefig(out / "nld_q_from_exponent.png", dpi=110)
print(f"wrote {out / 'nld_q_from_exponent.png'}")
