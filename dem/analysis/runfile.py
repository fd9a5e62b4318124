"""Thin readers of silo run files (HDF5, format "silo-superstat run", version 1).

Layout used here (times in tau since the outlet opened, lengths in d; x from the left wall,
z from the floor): /tracking/{time (F,), offset (F+1,), id (N,), position (N, 2)} in CSR per
frame; /velocity_field/{x, z, stage_drop, stage_time, density (K, nz, nx),
momentum (K, nz, nx, 2)} with attr kernel_width. A grain's track is its positions in the
frames where it is in the window; a missed frame is a gap in the track (``Tracks``), not a new
track. Files are only ever read with h5py datasets (nothing is unpickled).
"""

from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike

import h5py
import numpy as np

from dem.measure.velocity_field import velocity_from

from .drift import GriddedVelocity
from .tracks import Tracks, build_tracks

FORMAT = "silo-superstat run"
FORMAT_VERSION = 1

Path = str | PathLike


def _paths(paths) -> list:
    return [paths] if isinstance(paths, str | PathLike) else list(paths)


def _open(path) -> h5py.File:
    handle = h5py.File(path, "r")
    name, version = handle.attrs.get("format"), handle.attrs.get("format_version")
    if name != FORMAT or version != FORMAT_VERSION:
        handle.close()
        raise ValueError(
            f"{path}: not a {FORMAT!r} file of version {FORMAT_VERSION} "
            f"(format={name!r}, format_version={version!r})"
        )
    return handle


def read_tracks(paths: "Path | Sequence[Path]") -> Tracks:
    """Tracks of every grain in the window, from one run file or several (one run each).

    Frame labels are made unique across files; ``run`` is the file's index in ``paths``.
    """
    pieces = []
    frame_base = 0
    for run, path in enumerate(_paths(paths)):
        with _open(path) as handle:
            group = handle["tracking"]
            time = group["time"][()]
            offset = group["offset"][()].astype(np.int64)
            grain = group["id"][()].astype(np.int64)
            position = group["position"][()]
        if offset.shape != (time.size + 1,) or offset[-1] != grain.size != position.shape[0]:
            raise ValueError(f"{path}: /tracking offsets do not match id and position")
        frame = np.repeat(np.arange(time.size), np.diff(offset))
        order = np.lexsort((frame, grain))  # by grain, then frame
        grain, frame, position = grain[order], frame[order], position[order]
        # A track ends where the grain changes; a missed frame is a gap in its frame labels.
        breaks = np.flatnonzero(np.diff(grain) != 0) + 1
        bounds = np.concatenate([[0], breaks, [grain.size]])
        long_enough = np.diff(bounds) >= 2  # a single sample has no displacement
        keep = np.repeat(long_enough, np.diff(bounds))
        lengths = np.diff(bounds)[long_enough]
        pieces.append((position[keep], lengths, frame[keep] + frame_base, time[frame[keep]], run))
        frame_base += time.size
    positions = np.concatenate([p[0] for p in pieces])
    lengths = np.concatenate([p[1] for p in pieces])
    if lengths.size == 0:
        raise ValueError("read_tracks: no grain stays in the window for two frames")
    return build_tracks(
        positions,
        np.concatenate([[0], np.cumsum(lengths)]),
        np.concatenate([p[2] for p in pieces]),
        np.concatenate([p[3] for p in pieces]),
        np.concatenate([np.full(p[1].size, p[4]) for p in pieces]),
    )


@dataclass(frozen=True)
class VelocityStages:
    """The /velocity_field of several runs, stacked along a first run axis."""

    x: np.ndarray  # (nx,)
    z: np.ndarray  # (nz,)
    stage_drop: np.ndarray  # (K,) top-grain drop of each stage, d
    stage_time: np.ndarray  # (R, K) time of each stage in each run
    density: np.ndarray  # (R, K, nz, nx)
    momentum: np.ndarray  # (R, K, nz, nx, 2)
    kernel_width: float


def read_velocity_stages(paths: "Path | Sequence[Path]") -> VelocityStages:
    """Velocity-field stages of one or several runs (same grid, stages and kernel)."""
    runs = []
    for path in _paths(paths):
        with _open(path) as handle:
            group = handle["velocity_field"]
            runs.append(
                {
                    key: group[key][()]
                    for key in ("x", "z", "stage_drop", "stage_time", "density", "momentum")
                }
                | {"kernel_width": float(group.attrs["kernel_width"])}
            )
    first = runs[0]
    for path, run in zip(_paths(paths), runs, strict=True):
        for key in ("x", "z", "stage_drop"):
            if run[key].shape != first[key].shape or not np.array_equal(run[key], first[key]):
                raise ValueError(
                    f"read_velocity_stages: {path} has another {key} than the first file"
                )
        if run["kernel_width"] != first["kernel_width"]:
            raise ValueError(f"read_velocity_stages: {path} has another kernel_width")
    return VelocityStages(
        first["x"],
        first["z"],
        first["stage_drop"],
        np.stack([r["stage_time"] for r in runs]),
        np.stack([r["density"] for r in runs]),
        np.stack([r["momentum"] for r in runs]),
        first["kernel_width"],
    )


def read_local_velocity(path: Path, *, min_density: float) -> GriddedVelocity:
    """One run's stage velocities as a field in space and time (input of drift reading d)."""
    stages = read_velocity_stages(path)
    velocity = np.stack(
        [
            velocity_from(d, m, min_density=min_density)
            for d, m in zip(stages.density[0], stages.momentum[0], strict=True)
        ]
    )
    return GriddedVelocity(stages.x, stages.z, stages.stage_time[0], velocity)
