"""Structure of a settled packing: packing fraction, fill height, bond order, contacts."""

import math

import numpy as np
from scipy.spatial import cKDTree

from ..state import State


def local_psi6(positions: np.ndarray, diameters: np.ndarray, gap: float = 0.2) -> np.ndarray:
    """Each disk's bond order psi_6 = mean over its neighbours (surface gap below ``gap``, d)
    of exp(6 i theta), theta the bond's angle; 0 for a disk without neighbours. |psi_6| is 1
    in a perfect triangular lattice."""
    p = np.asarray(positions, dtype=float)
    bonds = _pairs_within(p, np.asarray(diameters, dtype=float), gap)
    angles = np.arctan2(*(p[bonds[:, 1]] - p[bonds[:, 0]]).T[::-1])
    bond = np.exp(6j * angles)
    total = np.zeros(len(p), dtype=complex)
    count = np.zeros(len(p))
    np.add.at(total, bonds[:, 0], bond)
    np.add.at(total, bonds[:, 1], bond)  # the reversed bond: angle + pi, same psi_6
    np.add.at(count, bonds.ravel(), 1)
    return np.where(count > 0, total / np.maximum(count, 1), 0)


def packing_report(state: State, silo_width: float) -> dict:
    """Packing fraction, fill height, bond order psi_6 and contacts of a settled silo.

    ``fill_height``: the mean height of the top grain surface over the silo's width (the
    highest grain centre in each 1 d column plus its radius). ``packing_fraction``: grain
    area over the area of the bulk [2, W-2] x [2, fill_height - 5]. ``psi6_local``: mean
    |psi_6| of the bulk grains (neighbours: surface gap below 0.2 d), ``psi6_global``:
    |mean psi_6|; ``mean_contacts``: disks touching (overlap >= 0) a bulk grain. A measure
    that has no grain to average over is None, and ``note`` says why (a silo filled lower
    than 7 d has no bulk).
    """
    mobile = ~state.fixed
    p, diameters = state.positions[mobile], state.diameters[mobile]
    if p.shape[0] == 0:
        return {"packing_fraction": None, "fill_height": None, "psi6_local": None,
                "psi6_global": None, "mean_contacts": None,
                "note": "no mobile grain: nothing to measure"}  # fmt: skip
    columns = np.clip((p[:, 0] // 1.0).astype(int), 0, int(silo_width) - 1)
    tops = np.full(int(silo_width), -np.inf)
    np.maximum.at(tops, columns, p[:, 1] + 0.5 * diameters)
    fill_height = float(np.mean(tops[np.isfinite(tops)]))
    x, z = p[:, 0], p[:, 1]
    bulk = (x > 2) & (x < silo_width - 2) & (z > 2) & (z < fill_height - 5)
    if not np.any(bulk):
        return {"packing_fraction": None, "fill_height": fill_height, "psi6_local": None,
                "psi6_global": None, "mean_contacts": None,
                "note": f"no grain in the bulk [2, {silo_width - 2:g}] x [2, "
                        f"{fill_height - 5:.3g}] d (fill height {fill_height:.3g} d)"}  # fmt: skip
    area = (silo_width - 4) * (fill_height - 7)
    phi = float(np.sum(diameters[bulk] ** 2) * math.pi / 4 / area)
    psi6 = local_psi6(p, diameters)
    touching = np.zeros(state.n)
    np.add.at(touching, _pairs_within(state.positions, state.diameters, 0.0).ravel(), 1)
    return {
        "packing_fraction": phi, "fill_height": fill_height,
        "psi6_local": float(np.mean(np.abs(psi6[bulk]))),
        "psi6_global": float(np.abs(np.mean(psi6[bulk]))),
        "mean_contacts": float(np.mean(touching[mobile][bulk])),
    }  # fmt: skip


def _pairs_within(positions: np.ndarray, diameters: np.ndarray, gap: float) -> np.ndarray:
    """Index pairs (i < j) whose surfaces are at most ``gap`` apart."""
    pairs = cKDTree(positions).query_pairs(float(diameters.max()) + gap, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    distance = np.linalg.norm(positions[i] - positions[j], axis=1)
    return pairs[distance <= 0.5 * (diameters[i] + diameters[j]) + gap]
