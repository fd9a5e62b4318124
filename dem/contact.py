"""The contact law of the paper, Eqs. 2.1-2.3: the only place it lives (the paper's constants
and what it leaves open: docs/model.md).

Conventions, fixed once (and checked by the oblique-collision test):

* For a pair (i, j): ``n = (r_i - r_j)/|r_i - r_j|`` points from j to i; the overlap is
  ``xi = (a_i + a_j)/2 - |r_i - r_j|`` (diameters a).
* ``v_n = (v_i - v_j) . n`` is the rate at which the centres separate (negative while they
  approach). Eq. 2.1 ``F_n = k_n xi^(3/2) - gamma_n v_n`` is the repulsive force on i along
  +n (on j along -n): the damping adds repulsion while approaching and subtracts it while
  separating, so it always resists the relative normal motion. (The paper's Section 2 does
  not give the sign of v_n; it calls the term a dissipation, which it is only with v_n the
  separation rate: its power on the pair is -gamma_n v_n^2.)
* ``s = (n_y, -n_x)``, n turned clockwise. Eq. 2.3 ``v_s = (v_i - v_j) . s +
  (a_i omega_i + a_j omega_j)/2`` is then the slip velocity of i's surface relative to j's at
  the contact point (spins counter-clockwise positive).
* Eq. 2.2 ``F_t = -min(mu |F_n|, gamma_s |v_s|) sign(v_s)`` acts on i along s (on j along -s);
  both disks then receive the torque ``(a/2) F_t`` of their own lever arm, which reduces v_s:
  friction opposes slip.
* ``clip_attractive``: whether a negative F_n (the damping outweighing the spring near the end
  of a contact) is cut to 0. Without the cut, the paper's damping glues two disks together.
"""

import math
from dataclasses import asdict, dataclass

from numba import njit

from . import checks


@dataclass(frozen=True)
class ContactLaw:
    """Parameters of Eqs. 2.1-2.3 in reduced units (defaults: the paper's)."""

    k_n: float = 1e4
    gamma_n: float = 100.0
    gamma_s: float = 300.0
    mu: float = 0.5
    clip_attractive: bool = True

    def __post_init__(self):
        for name in ("k_n", "gamma_n", "gamma_s", "mu"):
            value = checks.non_negative("ContactLaw", name, getattr(self, name))
            object.__setattr__(self, name, value)  # frozen: store the plain float
        checks.positive("ContactLaw", "k_n", self.k_n)
        checks.flag("ContactLaw", "clip_attractive", self.clip_attractive)

    @property
    def frictional(self) -> bool:
        """Whether Eq. 2.2 can be non-zero (and disks need spins at all)."""
        return self.mu > 0 and self.gamma_s > 0

    def as_dict(self) -> dict:
        return asdict(self)


@njit(cache=True, inline="always")
def normal_force_eq_2_1(overlap, separation_speed, k_n, gamma_n, clip_attractive):
    """Eq. 2.1: F_n = k_n xi^(3/2) - gamma_n v_n (optionally cut at 0)."""
    force = k_n * overlap * math.sqrt(overlap) - gamma_n * separation_speed
    if clip_attractive and force < 0.0:
        return 0.0
    return force


@njit(cache=True, inline="always")
def slip_velocity_eq_2_3(relative_velocity_s, diameter_i, spin_i, diameter_j, spin_j):
    """Eq. 2.3: v_s = (dr_ij/dt) . s + (a_i omega_i + a_j omega_j)/2."""
    return relative_velocity_s + 0.5 * (diameter_i * spin_i + diameter_j * spin_j)


@njit(cache=True, inline="always")
def tangential_force_eq_2_2(normal_force, slip, mu, gamma_s):
    """Eq. 2.2: F_t = -min(mu |F_n|, gamma_s |v_s|) sign(v_s)."""
    viscous = gamma_s * abs(slip)
    coulomb = mu * abs(normal_force)
    magnitude = viscous if viscous < coulomb else coulomb
    return -magnitude if slip > 0.0 else (magnitude if slip < 0.0 else 0.0)
