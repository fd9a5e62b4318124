"""The HDF5 run file: one file per run, the unit of data (layout: ``docs/data-format.md``).

The one module that writes and reads run files: :class:`RunRecord` (a run's record in memory,
written atomically), :func:`open_run` (the one opener and format check), :func:`read_run` (a
file read once into a typed :class:`Run`: its :class:`RunSummary` and the arrays the analysis
takes) and the readers of several files (:func:`read_tracks`, :func:`read_velocity_stages`,
:func:`read_local_velocity`). The analysis (:mod:`dem.analysis`) takes arrays and never opens
a file.

A run keeps its record in memory (a few MB even at the paper's scale) and writes the whole
file anew at every flush: into ``NAME.partial`` first, then ``os.replace`` onto ``NAME``.
HDF5 itself is not safe against a process killed in the middle of a write (its metadata can
be left inconsistent, the file unreadable); a rename is atomic, so at any moment the file on
disk is the complete record of the last flush, its checkpoint included. Nothing is pickled:
datasets are numeric arrays, the scene is TOML text, small state is JSON text.
"""

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ._json import json_ready
from .analysis.drift import GriddedVelocity
from .analysis.tracks import Tracks, build_tracks
from .checks import InputError
from .measure.velocity_field import velocity_from
from .scenes.silo import SiloScene

FORMAT = "silo-superstat run"
FORMAT_VERSION = 1
#: the statuses of a run that ended by the protocol's own rule (its data is complete)
FINISHED = ("complete", "clogged", "timeout")


class RunRecord:
    """Attributes, appendable series and fixed arrays of one run, plus its checkpoint.

    ``series`` are datasets that grow along their first axis (exits, frames, observables);
    ``arrays`` are written once (the velocity-field grid); names are HDF5 paths such as
    ``"tracking/time"``. ``group_attrs`` holds attributes of groups (``"packing"``, ...).
    """

    def __init__(self, attrs: dict | None = None):
        self.attrs: dict = dict(attrs or {})
        self.series: dict[str, list[np.ndarray]] = {}
        self.arrays: dict[str, np.ndarray] = {}
        self.group_attrs: dict[str, dict] = {}
        self.checkpoint: dict[str, np.ndarray] | None = None
        self.checkpoint_attrs: dict = {}

    # -- building ---------------------------------------------------------------------
    def append(self, name: str, values) -> None:
        values = np.asarray(values)
        self.series.setdefault(name, []).append(values)

    def declare(self, name: str, shape_tail: tuple[int, ...] = (), dtype=np.float64) -> None:
        """An empty series, so that the file has the dataset even if nothing is appended."""
        if name not in self.series:
            self.series[name] = [np.empty((0, *shape_tail), dtype=dtype)]

    def column(self, name: str) -> np.ndarray:
        parts = self.series.get(name)
        if not parts:
            raise KeyError(f"run record: no series {name!r}")
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def lengths(self) -> dict[str, int]:
        return {name: sum(len(part) for part in parts) for name, parts in self.series.items()}

    def truncate(self, lengths: dict[str, int]) -> None:
        """Cut every series back to ``lengths`` (a checkpoint's); later series go."""
        for name in list(self.series):
            if name not in lengths:
                del self.series[name]
                continue
            self.series[name] = [self.column(name)[: lengths[name]]]

    # -- files ------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write the whole record to ``path`` atomically (see the module docstring)."""
        path = Path(path)
        partial = path.with_name(path.name + ".partial")
        with h5py.File(partial, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            for key, value in self.attrs.items():
                f.attrs[key] = _attr(value)
            for name, parts in self.series.items():
                data = np.concatenate(parts) if len(parts) > 1 else parts[0]
                create_dataset(f, name, data, growing=True)
            for name, data in self.arrays.items():
                create_dataset(f, name, data)
            for group, attrs in self.group_attrs.items():
                g = f.require_group(group)
                for key, value in attrs.items():
                    g.attrs[key] = _attr(value)
            if self.checkpoint is not None:
                g = f.create_group("checkpoint")
                for name, data in self.checkpoint.items():
                    create_dataset(g, name, data)
                g.attrs["state"] = json.dumps(self.checkpoint_attrs)
            f.flush()
            os.fsync(f.id.get_vfd_handle())
        os.replace(partial, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "RunRecord":
        """The record of a run file (to resume it or to add to it)."""
        record = cls()
        with open_run(path) as f:
            record.attrs = {key: _python(value) for key, value in f.attrs.items()}
            record.attrs.pop("format"), record.attrs.pop("format_version")

            def visit(name, item):
                if name.startswith("checkpoint"):
                    return
                if isinstance(item, h5py.Dataset):
                    if item.maxshape and item.maxshape[0] is None:
                        record.series[name] = [item[()]]
                    else:
                        record.arrays[name] = item[()]
                elif item.attrs:
                    record.group_attrs[name] = {k: _python(v) for k, v in item.attrs.items()}

            f.visititems(visit)
            if "checkpoint" in f:
                g = f["checkpoint"]
                record.checkpoint = {name: g[name][()] for name in g}
                record.checkpoint_attrs = json.loads(g.attrs["state"])
        return record


#: series stored compressed (they are most of a file: every disk every snapshot)
COMPRESSED = ("snapshots/",)


def create_dataset(group: h5py.Group, name: str, data: np.ndarray, *,
                   growing: bool = False) -> h5py.Dataset:  # fmt: skip
    """The one place where run-file datasets are made: ``growing`` ones (series) are chunked
    and resizable along their first axis; the snapshot series are gzip-compressed with the
    shuffle filter (float32 positions compress by about a third, ids and flags to little)."""
    options = {}
    if growing:
        options.update(maxshape=(None, *data.shape[1:]), chunks=True)
    if name.startswith(COMPRESSED):
        options.update(compression="gzip", compression_opts=4, shuffle=True)
    return group.create_dataset(name, data=data, **options)


def open_run(path: str | os.PathLike) -> h5py.File:
    """Open a run file read-only, checking that it is one of a version this library reads
    (:class:`InputError` naming the file otherwise)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"run file {str(path)!r} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as error:
        raise InputError(f"run file {str(path)!r} is not an HDF5 file: {error}") from None
    name, version = f.attrs.get("format"), f.attrs.get("format_version")
    version = version.item() if isinstance(version, np.generic) else version
    if name != FORMAT:
        f.close()
        raise InputError(f"{str(path)!r} is not a silo run file (no format = {FORMAT!r})")
    if not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        f.close()
        readable = "1" if FORMAT_VERSION == 1 else f"1 to {FORMAT_VERSION}"
        raise InputError(
            f"{str(path)!r} has format_version {version!r}; this library reads {readable}"
        )
    return f


# -- reading: a file read once -----------------------------------------------------------------
def flow_rate(exit_times: np.ndarray) -> float | None:
    """Grains per tau: the least-squares slope of the cumulative exit count against time over
    the second half of the exits (the first half holds the start-up of the flow); None with
    fewer than 10 exits."""
    times = np.sort(np.asarray(exit_times, dtype=float))
    if times.size < 10:
        return None
    late = times[times.size // 2 :]
    count = np.arange(times.size // 2, times.size) + 1.0
    if np.ptp(late) == 0:
        return None
    return float(np.polyfit(late, count, 1)[0])


@dataclass(frozen=True)
class RunSummary:
    """What a run file says about its run (``dem info``). Times in tau, lengths in d; None
    where the run has not got that far. ``outlet_gap``: the measured clear width of the
    outlet (the scene's ``outlet_width`` up to the floor's float arithmetic)."""

    path: str
    status: str
    phase: str
    message: str
    scene: SiloScene
    seed: int
    library_version: str
    chunks: int
    outlet_gap: float | None
    mobile_grains: int | None
    duration: float | None
    exits: int
    flow_rate: float | None
    drop_time: float | None
    clogs: int
    unclogs: int
    fill_time: float | None
    settle_time: float | None
    packing: dict = field(repr=False)
    frames: int
    wall_time_phases: dict = field(repr=False)
    packing_reused: bool

    @property
    def finished(self) -> bool:
        return self.status in FINISHED

    @property
    def clogged(self) -> bool:
        return self.status == "clogged"

    @property
    def wall_time(self) -> float:
        """Wall time of this run's own phases, s (a reused packing's fill is not counted)."""
        return float(sum(self.wall_time_phases.values()))

    def as_dict(self) -> dict:
        """The summary as JSON-ready values, null for what was not measured (what
        ``dem info --json`` prints)."""
        return json_ready({
            "path": self.path, "status": self.status, "phase": self.phase,
            "message": self.message, "scene": self.scene.name, "scene_key": self.scene.key(),
            "scene_toml": self.scene.to_toml(), "seed": self.seed,
            "library_version": self.library_version, "chunks": self.chunks,
            "outlet_width": self.scene.silo.outlet_width, "outlet_gap": self.outlet_gap,
            "mobile_grains": self.mobile_grains, "duration": self.duration,
            "exits": self.exits, "flow_rate": self.flow_rate, "drop_time": self.drop_time,
            "clogged": self.clogged, "clogs": self.clogs, "unclogs": self.unclogs,
            "fill_time": self.fill_time, "settle_time": self.settle_time,
            "packing": self.packing, "packing_reused": self.packing_reused,
            "frames": self.frames, "wall_time": self.wall_time,
            "wall_time_phases": self.wall_time_phases,
        })  # fmt: skip


@dataclass(frozen=True)
class Tracking:
    """The window's frames in CSR layout: frame f holds rows ``offset[f]:offset[f+1]``."""

    time: np.ndarray  # (F,) tau
    offset: np.ndarray  # (F + 1,)
    id: np.ndarray  # (N,)
    position: np.ndarray  # (N, 2) d
    window: tuple  # (x0, x1, z0, z1) d
    resolution: float  # d of mean fall between frames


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


@dataclass(frozen=True)
class Run:
    """One run file read once: its summary and the arrays the analysis takes."""

    summary: RunSummary
    tracking: Tracking | None
    stages: VelocityStages | None  # one run: R = 1
    observables: dict = field(repr=False)  # name -> (observations,) array
    exit_times: np.ndarray = field(repr=False)
    # the first snapshot (the packing at the opening): position, diameter, fixed; or None
    settled: dict | None = field(default=None, repr=False)


def read_summary(path: str | os.PathLike) -> RunSummary:
    """The summary of a run file (attributes only: cheap)."""
    with open_run(path) as f:
        return _summary(f, path)


def read_run(path: str | os.PathLike) -> Run:
    """Everything the analysis needs from one run file, read in one opening."""
    with open_run(path) as f:
        summary = _summary(f, path)
        tracking = _tracking(f, path) if "tracking/time" in f else None
        stages = _stages(f) if "velocity_field/density" in f else None
        observables = (
            {name: f["observables"][name][()] for name in f["observables"]}
            if "observables" in f else {}
        )  # fmt: skip
        exit_times = f["exits/time"][()] if "exits/time" in f else np.empty(0)
        settled = None
        if "snapshots/time" in f and f["snapshots/time"].size:
            rows = slice(*(int(v) for v in f["snapshots/offset"][:2]))
            settled = {name: f["snapshots"][name][rows] for name in ("position", "diameter")}
            settled["fixed"] = f["snapshots/fixed"][rows].astype(bool)
    return Run(summary, tracking, stages, observables, exit_times, settled)


def _summary(f: h5py.File, path) -> RunSummary:
    attrs = f.attrs

    def number(key):
        value = attrs.get(key)
        return None if value is None or value == "null" else float(value)

    try:
        scene = SiloScene.from_toml(str(attrs["scene"]), source=f"{path} (scene)")
        exits = f["exits/time"][()] if "exits/time" in f else np.empty(0)
        return RunSummary(
            path=str(path), status=str(attrs["status"]), phase=str(attrs.get("phase", "")),
            message=str(attrs.get("message", "")), scene=scene, seed=int(attrs["seed"]),
            library_version=str(attrs["library_version"]), chunks=int(attrs["chunks"]),
            outlet_gap=number("outlet_gap"),
            mobile_grains=int(attrs["mobile_grains"]) if "mobile_grains" in attrs else None,
            duration=number("duration"), exits=int(exits.size), flow_rate=flow_rate(exits),
            drop_time=number("drop_time"),
            clogs=int(f["clogs/time"].size) if "clogs/time" in f else 0,
            unclogs=int(number("unclogs") or 0), fill_time=number("fill_time"),
            settle_time=number("settle_time"),
            packing={k: float(v) for k, v in f["packing"].attrs.items()} if "packing" in f else {},
            frames=int(f["tracking/time"].size) if "tracking/time" in f else 0,
            wall_time_phases=json.loads(attrs["wall_time"]) if "wall_time" in attrs else {},
            packing_reused=bool(attrs.get("packing_reused", False)),
        )  # fmt: skip
    except KeyError as error:
        raise InputError(f"{path}: damaged run file, missing {error}") from None


def _tracking(f: h5py.File, path) -> Tracking:
    group = f["tracking"]
    tracking = Tracking(
        group["time"][()], group["offset"][()].astype(np.int64),
        group["id"][()].astype(np.int64), group["position"][()],
        tuple(float(v) for v in group.attrs.get("window", ())),
        float(group.attrs["resolution"]),
    )  # fmt: skip
    offset, frames = tracking.offset, tracking.time.size
    rows = tracking.id.size
    if offset.shape != (frames + 1,) or offset[-1] != rows or tracking.position.shape[0] != rows:
        raise InputError(f"{path}: /tracking offsets do not match id and position")
    return tracking


def _stages(f: h5py.File) -> VelocityStages:
    group = f["velocity_field"]
    return VelocityStages(
        group["x"][()], group["z"][()], group["stage_drop"][()], group["stage_time"][()][None],
        group["density"][()][None], group["momentum"][()][None],
        float(group.attrs["kernel_width"]),
    )  # fmt: skip


@dataclass(frozen=True)
class Snapshots:
    """The full-state snapshots of a discharge (``snapshots/``), CSR like :class:`Tracking`:
    frame f holds rows ``offset[f]:offset[f+1]`` of the per-disk arrays (float32 for
    ``position`` (N, 2) d, ``velocity`` (N, 2) sqrt(g d), ``spin`` (N,) 1/tau, ``diameter``
    (N,) d; ``fixed`` (N,) bool, ``id`` (N,) int32, ``contacts`` (N,) int8). ``time`` (F,)
    tau, ``top_drop`` (F,) d; ``window`` (x0, x1, z0, z1) d; ``scene`` the run's."""

    path: str
    scene: SiloScene
    time: np.ndarray
    top_drop: np.ndarray
    offset: np.ndarray
    id: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    diameter: np.ndarray
    fixed: np.ndarray
    contacts: np.ndarray
    window: tuple

    @property
    def frames(self) -> int:
        return int(self.time.size)

    def frame(self, k: int) -> slice:
        """The rows of frame ``k`` in the per-disk arrays."""
        return slice(int(self.offset[k]), int(self.offset[k + 1]))


#: the per-disk snapshot datasets (the rest: time, top_drop, offset)
SNAPSHOT_COLUMNS = ("id", "position", "velocity", "spin", "diameter", "fixed", "contacts")


def read_snapshots(path: str | os.PathLike) -> Snapshots:
    """The snapshots of one run file; :class:`InputError` for a file without any (written
    before snapshots were recorded, or stopped before the discharge)."""
    with open_run(path) as f:
        if "snapshots/time" not in f or f["snapshots/time"].size == 0:
            raise InputError(
                f"{path}: the run file holds no snapshots (it was written before the library "
                "recorded them, or stopped before the discharge): rerun the scene to get "
                "frames to export or render"
            )
        scene = SiloScene.from_toml(str(f.attrs["scene"]), source=f"{path} (scene)")
        group = f["snapshots"]
        columns = {name: group[name][()] for name in SNAPSHOT_COLUMNS}
        columns["fixed"] = columns["fixed"].astype(bool)
        window = tuple(float(v) for v in f["tracking"].attrs.get("window", ()))
        snapshots = Snapshots(
            str(path), scene, group["time"][()], group["top_drop"][()],
            group["offset"][()].astype(np.int64), window=window, **columns,
        )  # fmt: skip
    offset, rows = snapshots.offset, snapshots.id.size
    if (offset.shape != (snapshots.frames + 1,) or offset[-1] != rows
            or any(v.shape[0] != rows for v in columns.values())):  # fmt: skip
        raise InputError(f"{path}: /snapshots offsets do not match the per-disk arrays")
    return snapshots


# -- several runs -------------------------------------------------------------------------------
RunFiles = str | os.PathLike | Sequence[str | os.PathLike]


def _paths(paths: RunFiles) -> list:
    return [paths] if isinstance(paths, str | os.PathLike) else list(paths)


def tracks_from(trackings: Sequence[Tracking]) -> Tracks:
    """Tracks of every grain in the window of several runs (one :class:`Tracking` each).

    A grain's track is its positions in the frames where it is in the window; a missed frame
    is a gap in the track (:class:`Tracks` keeps the frame labels), not a new track. Frame
    labels are made unique across runs; ``run`` is the index in ``trackings``.
    """
    pieces = []
    frame_base = 0
    for run, tracking in enumerate(trackings):
        time, grain, position = tracking.time, tracking.id, tracking.position
        frame = np.repeat(np.arange(time.size), np.diff(tracking.offset))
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
        raise InputError("tracks: no grain stays in the window for two frames")
    return build_tracks(
        positions,
        np.concatenate([[0], np.cumsum(lengths)]),
        np.concatenate([p[2] for p in pieces]),
        np.concatenate([p[3] for p in pieces]),
        np.concatenate([np.full(p[1].size, p[4]) for p in pieces]),
    )


def read_tracks(paths: RunFiles) -> Tracks:
    """Tracks of every grain in the window, from one run file or several (one run each);
    ``run`` is the file's index in ``paths``."""
    trackings = []
    for path in _paths(paths):
        with open_run(path) as f:
            trackings.append(_tracking(f, path))
    return tracks_from(trackings)


def stack_stages(stages: Sequence[VelocityStages], names: Sequence[str]) -> VelocityStages:
    """Velocity-field stages of several runs stacked (same grid, stages and kernel; ``names``
    name the runs in errors)."""
    first = stages[0]
    for name, run in zip(names, stages, strict=True):
        for key in ("x", "z", "stage_drop"):
            mine, theirs = getattr(run, key), getattr(first, key)
            if mine.shape != theirs.shape or not np.array_equal(mine, theirs):
                raise InputError(f"velocity stages: {name} has another {key} than {names[0]}")
        if run.kernel_width != first.kernel_width:
            raise InputError(f"velocity stages: {name} has another kernel_width")
    return VelocityStages(
        first.x, first.z, first.stage_drop,
        *(np.concatenate([getattr(s, key) for s in stages])
          for key in ("stage_time", "density", "momentum")),
        first.kernel_width,
    )  # fmt: skip


def read_velocity_stages(paths: RunFiles) -> VelocityStages:
    """Velocity-field stages of one or several runs (same grid, stages and kernel)."""
    paths = _paths(paths)
    stages = []
    for path in paths:
        with open_run(path) as f:
            stages.append(_stages(f))
    return stack_stages(stages, [str(p) for p in paths])


def local_velocity(stages: VelocityStages, *, min_density: float) -> GriddedVelocity:
    """One run's stage velocities as a field in space and time (input of drift reading d)."""
    velocity = np.stack(
        [
            velocity_from(d, m, min_density=min_density)
            for d, m in zip(stages.density[0], stages.momentum[0], strict=True)
        ]
    )
    return GriddedVelocity(stages.x, stages.z, stages.stage_time[0], velocity)


def read_local_velocity(path: str | os.PathLike, *, min_density: float) -> GriddedVelocity:
    """:func:`local_velocity` of one run file."""
    return local_velocity(read_velocity_stages(path), min_density=min_density)


def _attr(value):
    if value is None:
        return "null"
    if isinstance(value, dict | list | tuple) and not isinstance(value, np.ndarray):
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in value) and (
            not isinstance(value, dict)
        ):
            return np.asarray(value, dtype=float)
        return json.dumps(value)
    return value


def _python(value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if value == "null":
        return None
    return value
