"""Structure of a settled packing: packing fraction, fill height, bond order, contacts."""

import math

import numpy as np
from scipy.spatial import cKDTree

from ..state import State


def packing_report(state: State, silo_width: float) -> dict:
    """Packing fraction, fill height, bond order psi_6 and contacts of a settled silo.

    ``fill_height``: the mean height of the top grain surface over the silo's width (the
    highest grain in each 1 d column, plus 1/2). ``packing_fraction``: grain area over
    the area of the bulk [2, W-2] x [2, fill_height - 5]. ``psi6_local``: mean |psi_6| of
    the bulk grains (neighbours within a gap of 0.2 d), ``psi6_global``: |mean psi_6|;
    ``mean_contacts``: disks touching (overlap > 0) a bulk grain. Unit disks. A measure that
    has no grain to average over is None, and ``note`` says why (a silo filled lower than
    7 d has no bulk).
    """
    mobile = ~state.fixed
    p = state.positions[mobile]
    if p.shape[0] == 0:
        return {"packing_fraction": None, "fill_height": None, "psi6_local": None,
                "psi6_global": None, "mean_contacts": None,
                "note": "no mobile grain: nothing to measure"}  # fmt: skip
    columns = np.clip((p[:, 0] // 1.0).astype(int), 0, int(silo_width) - 1)
    tops = np.full(int(silo_width), -np.inf)
    np.maximum.at(tops, columns, p[:, 1])
    fill_height = float(np.mean(tops[np.isfinite(tops)]) + 0.5)
    x, z = p[:, 0], p[:, 1]
    bulk = (x > 2) & (x < silo_width - 2) & (z > 2) & (z < fill_height - 5)
    if not np.any(bulk):
        return {"packing_fraction": None, "fill_height": fill_height, "psi6_local": None,
                "psi6_global": None, "mean_contacts": None,
                "note": f"no grain in the bulk [2, {silo_width - 2:g}] x [2, "
                        f"{fill_height - 5:.3g}] d (fill height {fill_height:.3g} d)"}  # fmt: skip
    area = (silo_width - 4) * (fill_height - 7)
    phi = float(np.count_nonzero(bulk) * math.pi / 4 / area)
    tree = cKDTree(p)
    pairs = tree.query_pairs(1.2, output_type="ndarray")
    angles = np.arctan2(*(p[pairs[:, 1]] - p[pairs[:, 0]]).T[::-1])
    bond = np.exp(6j * angles)
    total = np.zeros(len(p), dtype=complex)
    count = np.zeros(len(p))
    np.add.at(total, pairs[:, 0], bond)
    np.add.at(total, pairs[:, 1], bond)  # the reversed bond: angle + pi, same psi_6
    np.add.at(count, pairs.ravel(), 1)
    psi6 = np.where(count > 0, total / np.maximum(count, 1), 0)
    touching = cKDTree(state.positions).query_ball_point(p, 1.0, return_length=True) - 1
    return {
        "packing_fraction": phi, "fill_height": fill_height,
        "psi6_local": float(np.mean(np.abs(psi6[bulk]))),
        "psi6_global": float(np.abs(np.mean(psi6[bulk]))),
        "mean_contacts": float(np.mean(touching[bulk])),
    }  # fmt: skip
