"""Structure of a settled packing: packing fraction, fill height, bond order, contacts."""

import math

import numpy as np
from scipy.spatial import cKDTree

from ..state import State


def local_psi6(positions: np.ndarray, cutoff: float = 1.2) -> np.ndarray:
    """Each disk's bond order psi_6 = mean over its neighbours (centres within ``cutoff``,
    d) of exp(6 i theta), theta the bond's angle; 0 for a disk without neighbours. |psi_6| is
    1 in a perfect triangular lattice."""
    p = np.asarray(positions, dtype=float)
    pairs = cKDTree(p).query_pairs(cutoff, output_type="ndarray")
    angles = np.arctan2(*(p[pairs[:, 1]] - p[pairs[:, 0]]).T[::-1])
    bond = np.exp(6j * angles)
    total = np.zeros(len(p), dtype=complex)
    count = np.zeros(len(p))
    np.add.at(total, pairs[:, 0], bond)
    np.add.at(total, pairs[:, 1], bond)  # the reversed bond: angle + pi, same psi_6
    np.add.at(count, pairs.ravel(), 1)
    return np.where(count > 0, total / np.maximum(count, 1), 0)


def packing_report(state: State, silo_width: float) -> dict:
    """Packing fraction, fill height, bond order psi_6 and contacts of a settled silo.

    ``fill_height``: the mean height of the top grain surface over the silo's width (the
    highest grain in each 1 d column, plus 1/2). ``packing_fraction``: grain area over
    the area of the bulk [2, W-2] x [2, fill_height - 5]. ``psi6_local``: mean |psi_6| of
    the bulk grains (neighbours within a gap of 0.2 d), ``psi6_global``: |mean psi_6|;
    ``mean_contacts``: disks touching (overlap > 0) a bulk grain. Unit disks.
    """
    mobile = ~state.fixed
    p = state.positions[mobile]
    columns = np.clip((p[:, 0] // 1.0).astype(int), 0, int(silo_width) - 1)
    tops = np.full(int(silo_width), -np.inf)
    np.maximum.at(tops, columns, p[:, 1])
    fill_height = float(np.mean(tops[np.isfinite(tops)]) + 0.5)
    x, z = p[:, 0], p[:, 1]
    bulk = (x > 2) & (x < silo_width - 2) & (z > 2) & (z < fill_height - 5)
    area = (silo_width - 4) * (fill_height - 7)
    phi = float(np.count_nonzero(bulk) * math.pi / 4 / area)
    psi6 = local_psi6(p)
    touching = cKDTree(state.positions).query_ball_point(p, 1.0, return_length=True) - 1
    return {
        "packing_fraction": phi, "fill_height": fill_height,
        "psi6_local": float(np.mean(np.abs(psi6[bulk]))),
        "psi6_global": float(np.abs(np.mean(psi6[bulk]))),
        "mean_contacts": float(np.mean(touching[bulk])),
    }  # fmt: skip
