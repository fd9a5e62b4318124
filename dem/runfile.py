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

Every dataset is written by :func:`create_dataset`: chunked, each chunk with HDF5's Fletcher-32
checksum, which HDF5 verifies whenever the chunk is read. A flipped byte in the data is then an
:class:`InputError` naming the file and the dataset, never a silently different number. Files
written before the checksums (same format version, see ``docs/data-format.md``) read as before,
unchecked. Every reader error names the file and the dataset or attribute.
"""

import contextlib
import functools
import hashlib
import json
import os
import tempfile
import threading
from collections.abc import Iterator, Sequence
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
#: every status a writer can leave (docs/data-format.md)
STATUSES = ("running", "interrupted", "failed", *FINISHED)
#: every phase, in order; the discharge's datasets exist from the opening on (OPENED)
PHASES = ("fill", "open", "discharge", "done")
OPENED = ("discharge", "done")
#: the series under /observables, one row per observation
OBSERVABLES = (
    "time", "kinetic_energy", "top_drop", "mobile_grains", "contacts_bulk", "contacts_window",
    "neighbours_bulk", "neighbours_window",
)  # fmt: skip
#: the datasets every run has from its opening on (``docs/data-format.md``)
DISCHARGE_DATASETS = (
    "opening/removed_ids", "exits/time", "exits/id", "clogs/time", "clogs/unclogged",
    "tracking/time", "tracking/offset", "tracking/id", "tracking/position",
    "velocity_field/x", "velocity_field/z", "velocity_field/stage_drop",
    "velocity_field/stage_time", "velocity_field/density", "velocity_field/momentum",
    *(f"observables/{name}" for name in OBSERVABLES),
)  # fmt: skip


#: datasets stored compressed (by name prefix)
COMPRESSED = ("snapshots/",)


def create_dataset(group: h5py.Group, name: str, data: np.ndarray, *,
                   appendable: bool = False) -> h5py.Dataset:  # fmt: skip
    """Dataset ``name`` of ``group`` holding ``data`` (one or more dimensions), chunked, with
    the Fletcher-32 checksum of each chunk (HDF5 checks it on every read). ``appendable``:
    unlimited along the first axis (a series that grows from flush to flush). The snapshot
    series (:data:`COMPRESSED`) are gzip-compressed too."""
    data = np.asarray(data)
    maxshape = (None, *data.shape[1:]) if appendable else data.shape
    # the snapshots are most of a file (every disk every snapshot_interval): gzip with the
    # shuffle filter, ~17 bytes a disk a snapshot
    compression = (
        {"compression": "gzip", "compression_opts": 4, "shuffle": True}
        if name.startswith(COMPRESSED) else {}
    )  # fmt: skip
    return group.create_dataset(name, data=data, maxshape=maxshape, chunks=True,
                                fletcher32=True, **compression)  # fmt: skip


def check_writable(where: str, name: str, path: str | os.PathLike) -> None:
    """Fail now, before any compute, if a run file cannot be written at ``path`` (its folder
    missing or read-only, ``path`` a folder, ...): :class:`InputError` naming ``name`` and
    the operating system's reason. The probe is a file of its own beside ``path``, made
    and removed: never ``NAME.partial``, which another process running this file may be
    writing (before 2026-12-25 a refused second resume truncated it mid-save)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{where}: {name} = {str(path)!r} is a folder, not a run file")
    try:
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.probe-"):
            pass
    except OSError as error:
        raise InputError(
            f"{where}: {name} = {str(path)!r} cannot be written: {error.strerror or error}"
        ) from None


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
        """Write the whole record to ``path`` atomically (see the module docstring). A save
        that fails removes its partial file (a full disk keeps no half-written copy); one
        that cannot open it (HDF5's lock: another process writing it) leaves it alone. A run
        holds its file's :func:`exclusive` lock while it saves, so that a second writer is
        refused before it begins."""
        path = Path(path)
        partial = path.with_name(path.name + ".partial")
        handle = h5py.File(partial, "w")
        try:
            with handle as f:
                self._write(f)
            os.replace(partial, path)
        except BaseException:
            partial.unlink(missing_ok=True)
            raise

    def _write(self, f: h5py.File) -> None:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        for key, value in self.attrs.items():
            f.attrs[key] = _attr(value)
        for name, parts in self.series.items():
            data = np.concatenate(parts) if len(parts) > 1 else parts[0]
            create_dataset(f, name, data, appendable=True)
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
                        record.series[name] = [_read(f, name, path)]
                    else:
                        record.arrays[name] = _read(f, name, path)
                elif item.attrs:
                    record.group_attrs[name] = {k: _python(v) for k, v in item.attrs.items()}

            f.visititems(visit)
            if "checkpoint" in f:
                g = f["checkpoint"]
                record.checkpoint = {name: _read(g, name, path) for name in g}
                record.checkpoint_attrs = _attribute(g, "state", path, _json_object)
        return record


class RunBusy(InputError):
    """Another process (or another thread of this one) is running this run file
    (:func:`exclusive`)."""


_HELD: dict[str, int] = {}  # the lock files this process holds: key -> the holding thread


@contextlib.contextmanager
def exclusive(path: str | os.PathLike) -> Iterator[None]:
    """Hold ``NAME.lock`` beside the file ``path`` while the block runs, so that a second
    process (a second ``dem run --resume``, a second ensemble over one folder) gets
    :class:`RunBusy` at once instead of racing the first one's saves. The lock is fcntl's
    advisory ``flock``: the system drops it when its process dies, so it is never stale, and
    the lock file is removed on release. Re-entrant within a thread; another thread of the
    process (a dask worker of several threads) gets RunBusy as another process does. Where
    there is no ``flock`` (Windows), or the folder cannot hold a lock file, no lock is
    taken."""
    key, thread = os.path.realpath(path), threading.get_ident()
    if key in _HELD:
        if _HELD[key] != thread:
            raise RunBusy(f"{path}: another thread of this process is running this run")
        yield
        return
    lock = key + ".lock"
    handle = _lock(lock, path)
    if handle is None:
        yield
        return
    _HELD[key] = thread
    try:
        yield
    finally:
        del _HELD[key]
        with contextlib.suppress(OSError):
            os.unlink(lock)  # before the release: a process waiting on it opens a fresh one
        os.close(handle)


def _lock(lock: str, path) -> int | None:
    """The descriptor of ``lock``, flocked; None where no lock can be taken."""
    try:
        import fcntl
    except ImportError:
        return None
    while True:
        try:
            handle = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:
            return None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(handle, 32).decode(errors="replace").strip()
            os.close(handle)
            raise RunBusy(
                f"{path}: another process{f' ({holder})' if holder else ''} is running this "
                f"run (it holds {os.path.basename(lock)}): wait for it, or stop it and resume"
            ) from None
        except OSError:  # a file system without locks: no lock, and no lock file left
            os.close(handle)
            with contextlib.suppress(OSError):
                os.unlink(lock)
            return None
        try:  # the previous holder may have removed the file between our open and our lock
            if os.path.samestat(os.fstat(handle), os.stat(lock)):
                os.ftruncate(handle, 0)
                os.write(handle, f"pid {os.getpid()}".encode())
                return handle
        except FileNotFoundError:
            pass
        os.close(handle)


def open_run(path: str | os.PathLike) -> h5py.File:
    """Open a run file read-only, checking that it is one of a version this library reads
    (:class:`InputError` naming the file otherwise)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"run file {str(path)!r} is a folder")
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


def digest_of_sources(roots: Sequence[Path]) -> str:
    """The first 16 hex digits of the SHA-256 of every ``*.py`` file under ``roots`` (their
    paths relative to each root's parent, and their bytes), in sorted order."""
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(Path(root).rglob("*.py")):
            digest.update(path.relative_to(Path(root).parent).as_posix().encode() + b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@functools.cache
def source_digest() -> str:
    """:func:`digest_of_sources` of the installed dem, superstat and nldiffusion: what a run
    file records as ``source_digest``. The version string stays the same between releases;
    two files with different digests were made by different code, equal ones by the same."""
    import importlib.util

    packages = ("dem", "superstat", "nldiffusion")  # found, not imported
    return digest_of_sources([Path(importlib.util.find_spec(p).origin).parent for p in packages])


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
    packing_fill_wall_time: float | None  # s: the fill of a reused packing, where it was made
    source_digest: str = ""  # source_digest() of the code that made it ("" before 2026-12-25)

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
            "library_version": self.library_version, "source_digest": self.source_digest,
            "chunks": self.chunks,
            "outlet_width": self.scene.silo.outlet_width, "outlet_gap": self.outlet_gap,
            "mobile_grains": self.mobile_grains, "duration": self.duration,
            "exits": self.exits, "flow_rate": self.flow_rate, "drop_time": self.drop_time,
            "clogged": self.clogged, "clogs": self.clogs, "unclogs": self.unclogs,
            "fill_time": self.fill_time, "settle_time": self.settle_time,
            "packing": self.packing, "packing_reused": self.packing_reused,
            "packing_fill_wall_time": self.packing_fill_wall_time,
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
        opened = summary.phase in OPENED  # from then on the discharge's datasets must be there
        tracking = _tracking(f, path) if opened or "tracking/time" in f else None
        stages = _stages(f, path) if opened or "velocity_field/density" in f else None
        present = tuple(f["observables"]) if "observables" in f else ()
        names = dict.fromkeys((*OBSERVABLES, *present)) if opened else present
        observables = {name: _read(f, f"observables/{name}", path) for name in names}
        lengths = {name: len(series) for name, series in observables.items()}
        # one row per observation in every series of a finished run (a stop can land
        # between two series' appends: an unfinished file may be ragged, and is skipped)
        if summary.finished and len(set(lengths.values())) > 1:
            raise InputError(f"{path}: damaged run file: the /observables series differ in "
                             f"length ({lengths})")  # fmt: skip
        exit_times = _read(f, "exits/time", path) if opened or "exits/time" in f else np.empty(0)
        settled = None
        if "snapshots/time" in f and f["snapshots/time"].size:
            rows = slice(*(int(v) for v in _read(f, "snapshots/offset", path)[:2]))
            settled = {name: _read(f, f"snapshots/{name}", path, rows)
                       for name in ("position", "diameter", "fixed")}  # fmt: skip
            settled["fixed"] = settled["fixed"].astype(bool)
    return Run(summary, tracking, stages, observables, exit_times, settled)


def _summary(f: h5py.File, path) -> RunSummary:
    def attribute(key, convert, default=_REQUIRED):
        return _attribute(f, key, path, convert, default)

    scene = SiloScene.from_toml(attribute("scene", _text), source=f"{path} (scene)", recorded=True)
    phase = attribute("phase", _one_of(PHASES), "")
    opened = phase in OPENED
    if opened:  # a deleted dataset is damage, not an empty series (names only: cheap)
        for name in DISCHARGE_DATASETS:
            _dataset(f, name, path)

    def rows(name) -> int:  # the length of a series, which exists once the outlet opened
        return _dataset(f, name, path).shape[0] if opened or name in f else 0

    exits = _read(f, "exits/time", path) if opened or "exits/time" in f else np.empty(0)
    if not np.all(np.isfinite(exits)):  # a rewritten dataset (checksums catch flipped bits)
        raise InputError(f"{path}: damaged run file: exits/time holds non-finite times")
    return RunSummary(
        path=str(path), status=attribute("status", _one_of(STATUSES)), phase=phase,
        message=attribute("message", _text, ""), scene=scene, seed=attribute("seed", _integer),
        library_version=attribute("library_version", _text),
        chunks=attribute("chunks", _integer), outlet_gap=attribute("outlet_gap", _number, None),
        mobile_grains=attribute("mobile_grains", _integer, None),
        duration=attribute("duration", _number, None), exits=int(exits.size),
        flow_rate=flow_rate(exits), drop_time=attribute("drop_time", _number, None),
        clogs=rows("clogs/time"), unclogs=attribute("unclogs", _integer, 0),
        fill_time=attribute("fill_time", _number, None),
        settle_time=attribute("settle_time", _number, None),
        packing=_packing(f, path) if opened or "packing" in f else {},
        frames=rows("tracking/time"),
        wall_time_phases=attribute("wall_time", _seconds, {}),
        packing_reused=attribute("packing_reused", _flag, False),
        packing_fill_wall_time=attribute("packing_fill_wall_time", _number, None),
        source_digest=attribute("source_digest", _text, ""),
    )  # fmt: skip


def _packing(f: h5py.File, path) -> dict:
    """The settled packing's measures: numbers, null where not measured, and the ``note``
    that says why (the group is written at the opening: from then on, missing is damage)."""
    group = _dataset(f, "packing", path)
    return {
        key: _attribute(group, key, path, _text if key == "note" else _number)
        for key in group.attrs
    }


def _tracking(f: h5py.File, path) -> Tracking:
    group = _dataset(f, "tracking", path)
    tracking = Tracking(
        _read(f, "tracking/time", path), _read(f, "tracking/offset", path).astype(np.int64),
        _read(f, "tracking/id", path).astype(np.int64), _read(f, "tracking/position", path),
        tuple(_attribute(group, "window", path, _window)),
        _attribute(group, "resolution", path, _number),
    )  # fmt: skip
    offset, frames = tracking.offset, tracking.time.size
    rows = tracking.id.size
    if (offset.shape != (frames + 1,) or offset[0] != 0 or np.any(np.diff(offset) < 0)
            or offset[-1] != rows or tracking.position.shape != (rows, 2)):  # fmt: skip
        raise InputError(f"{path}: /tracking offsets do not match id and position")
    return tracking


def _stages(f: h5py.File, path) -> VelocityStages:
    group = _dataset(f, "velocity_field", path)

    def read(name):
        return _read(f, f"velocity_field/{name}", path)

    stages = VelocityStages(
        read("x"), read("z"), read("stage_drop"), read("stage_time")[None],
        read("density")[None], read("momentum")[None],
        _attribute(group, "kernel_width", path, _number),
    )  # fmt: skip
    grid = (stages.stage_drop.size, stages.z.size, stages.x.size)
    shapes = {"stage_time": (grid[0],), "density": grid, "momentum": (*grid, 2)}
    wrong = {name: getattr(stages, name).shape[1:] for name, shape in shapes.items()
             if getattr(stages, name).shape[1:] != shape}  # fmt: skip
    if wrong or stages.x.ndim != 1 or stages.z.ndim != 1 or stages.stage_drop.ndim != 1:
        raise InputError(
            f"{path}: damaged run file: /velocity_field shapes do not match its grid "
            f"(stages, z, x) = {grid}: {wrong or 'x, z and stage_drop must be 1-D'}"
        )
    return stages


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
            stopped = _attribute(f, "status", path, _text, "") in ("running", "interrupted")
            remedy = (
                f"resume it (dem run --resume {path}) to get frames to export or render"
                if stopped
                else "rerun the scene to get frames to export or render"
            )
            raise InputError(
                f"{path}: the run file holds no snapshots (it was written before the library "
                f"recorded them, or stopped before the discharge): {remedy}"
            )
        scene = SiloScene.from_toml(
            _attribute(f, "scene", path, _text), source=f"{path} (scene)", recorded=True
        )
        columns = {name: _read(f, f"snapshots/{name}", path) for name in SNAPSHOT_COLUMNS}
        columns["fixed"] = columns["fixed"].astype(bool)
        window = tuple(float(v) for v in _dataset(f, "tracking", path).attrs.get("window", ()))
        snapshots = Snapshots(
            str(path), scene, _read(f, "snapshots/time", path),
            _read(f, "snapshots/top_drop", path),
            _read(f, "snapshots/offset", path).astype(np.int64), window=window, **columns,
        )  # fmt: skip
    offset, rows = snapshots.offset, snapshots.id.size
    if (offset.shape != (snapshots.frames + 1,) or offset[0] != 0
            or np.any(np.diff(offset) < 0) or offset[-1] != rows
            or any(v.shape[0] != rows for v in columns.values())):  # fmt: skip
        raise InputError(f"{path}: /snapshots offsets do not match the per-disk arrays")
    return snapshots


def _check_opened(f: h5py.File, path, what: str) -> None:
    """A run that has not reached its opening has no discharge data yet: say so (not
    "damaged") when ``what`` is asked of it."""
    phase = _attribute(f, "phase", path, _text, "")
    if phase and phase not in OPENED:
        raise InputError(f"{path}: no {what}: the run has not reached its opening (phase {phase})")


# -- reading one item, naming the file and the item in every error --------------------------------
_REQUIRED = object()


def _dataset(f: h5py.Group, name: str, path):
    """The dataset (or group) ``name``; missing: an InputError naming the file and ``name``."""
    if name not in f:
        kind = "group" if name in ("tracking", "velocity_field", "packing") else "dataset"
        raise InputError(f"{path}: damaged run file, missing {kind} {name}")
    return f[name]


def _read(f: h5py.Group, name: str, path, rows=()) -> np.ndarray:
    """The data of dataset ``name`` (``rows`` of it), every chunk's checksum verified by HDF5:
    a missing or unreadable dataset is an InputError naming the file and the dataset."""
    dataset = _dataset(f, name, path)
    try:
        return dataset[rows]
    except OSError as error:  # HDF5 refuses a chunk whose Fletcher-32 checksum fails
        where = dataset.name.lstrip("/")
        check = "fails its checksum" if dataset.fletcher32 else "cannot be read"
        raise InputError(
            f"{path}: damaged run file: dataset {where} {check}, the file is corrupt ({error})"
        ) from None


def _attribute(item: h5py.Group | h5py.Dataset, key: str, path, convert, default=_REQUIRED):
    """Attribute ``key`` of ``item`` through ``convert`` (which raises ValueError saying what
    it expected); missing (without a default) or of another kind: an InputError naming the
    file and the attribute."""
    where = f"attribute {key!r}" + (f" of {item.name.lstrip('/')}" if item.name != "/" else "")
    if key not in item.attrs:
        if default is _REQUIRED:
            raise InputError(f"{path}: damaged run file, missing {where}")
        return default
    value = _python(item.attrs[key])
    try:
        return convert(value)
    except ValueError as error:
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise InputError(f"{path}: damaged run file: {where} = {shown}, expected {error}") from None


def _text(value) -> str:
    if not isinstance(value, str):
        raise ValueError("text")
    return value


def _one_of(allowed: tuple[str, ...]):
    """A converter for :func:`_attribute`: one of the ``allowed`` words."""

    def convert(value) -> str:
        if value not in allowed:
            raise ValueError("one of " + ", ".join(allowed))
        return value

    return convert


def _integer(value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError("an integer")
    return value


def _number(value) -> float | None:
    """A number; None for null (not measured)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError("a number or null")
    return float(value)


def _flag(value) -> bool:
    if not isinstance(value, bool):
        raise ValueError("true or false")
    return value


def _window(value) -> list[float]:
    if not (isinstance(value, list) and len(value) == 4 and all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value)):  # fmt: skip
        raise ValueError("[x_min, x_max, z_min, z_max]")
    return [float(v) for v in value]


def _json_object(value) -> dict:
    """A JSON object given as text."""
    try:
        data = json.loads(value) if isinstance(value, str) else None
    except json.JSONDecodeError:
        data = None
    if not isinstance(data, dict):
        raise ValueError("a JSON object")
    return data


def _seconds(value) -> dict[str, float]:
    """JSON ``{phase: seconds}``."""
    data = _json_object(value)
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in data.values()):
        raise ValueError('a JSON object {"phase": seconds}')
    return {key: float(v) for key, v in data.items()}


# -- several runs -------------------------------------------------------------------------------
RunFiles = str | os.PathLike | Sequence[str | os.PathLike]


def _paths(paths: RunFiles, where: str) -> list:
    paths = [paths] if isinstance(paths, str | os.PathLike) else list(paths)
    if not paths:
        raise InputError(f"{where}: paths must name at least one run file, got none")
    return paths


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
    for path in _paths(paths, "read_tracks"):
        with open_run(path) as f:
            _check_opened(f, path, "tracks")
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
    paths = _paths(paths, "read_velocity_stages")
    stages = []
    for path in paths:
        with open_run(path) as f:
            _check_opened(f, path, "velocity stages")
            stages.append(_stages(f, path))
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
