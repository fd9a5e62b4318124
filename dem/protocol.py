"""The paper's silo protocol (section 2 of the paper; ``docs/model.md``) as a resumable run
written to a run file (:mod:`dem.runfile`).

Phases: **fill** (grains fall from their lattice through the hopper into the closed silo and
settle), **open** (the hopper goes, the outlet of clear width D opens), **discharge** (grains
leave; measured until the top near the axis has dropped ``target_drop``, or a clog).

Everything is driven by simulated time in whole blocks of steps, so a run is a deterministic
function of (scene, seed), whatever the chunk and thread counts. Checkpoints fall on block
boundaries every ``checkpoint_interval``; each one re-sorts the neighbour list
(:meth:`Simulation.checkpoint`) in the uninterrupted run as in a resumed one, which is why a
resumed run ends with the same data bit for bit.
"""

import contextlib
import json
import math
import os
import time
import warnings
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from . import __version__, checks
from .measure import discharge as measure
from .measure.structure import packing_report
from .measure.velocity_field import coarse_grained_fields
from .runfile import (
    RunBusy,
    RunRecord,
    check_writable,
    exclusive,
    read_summary,
    source_digest,
)
from .scenes.silo import SiloScene, filling_silo, hopper_bottom, outlet_floor, outlet_gap, select
from .simulation import DEMError, Simulation, Writer
from .state import State

FILL_BLOCK = 0.5  # tau between fill/settle checks
WINDOW_CHECK_STEPS = 4  # steps between window/exit scans (5e-4 tau at the paper's dt)
FLOOR_LEVEL = -0.5  # a grain has left when its centre is below the floor disks' centres
REMOVAL_HEIGHT = -5.0
#: the snapshot series (``snapshots/NAME``): row shape and dtype; frame f is rows
#: ``offset[f]:offset[f+1]`` of the per-disk ones
SNAPSHOT_SERIES = {
    "time": ((), np.float64), "top_drop": ((), np.float64), "id": ((), np.int32),
    "position": ((2,), np.float32), "velocity": ((2,), np.float32), "spin": ((), np.float32),
    "diameter": ((), np.float32), "fixed": ((), np.bool_), "contacts": ((), np.int8),
}  # fmt: skip


class RunInterrupted(RuntimeError):
    """The run was stopped (Ctrl-C, or SIGTERM under ``dem run``); its file holds everything
    up to the stop."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (a batch scheduler's stop) in ``dem run``: handled as a Ctrl-C is."""


class RunFailed(RuntimeError):
    """The run stopped on an unexpected error; its file holds the data and the message."""


@dataclass
class Progress:
    """Where a run stands: the small state a checkpoint stores (as JSON) beside its arrays.

    ``phase``: fill, open, discharge or done. Times in tau: ``fill_time`` (no grain above
    the hopper mouth), ``settle_time``, ``drop_time`` (the target drop reached), ``duration``;
    ``top0`` (d): the top's height at the opening; ``window`` (x0, x1, z0, z1) in d;
    ``stage``: velocity-field stages written; ``frames``: window frames written;
    ``last_exit`` (tau); ``unclogs``; ``wall_time`` (s) per phase; ``rng``: the generator's
    state; ``lengths``: every series' length at the checkpoint; ``snapshot_next``: the time
    (tau) from which the next snapshot is due (None: no snapshots, as in a file whose
    discharge began before snapshots were recorded).
    """

    phase: str = "fill"
    fill_time: float | None = None
    settle_time: float | None = None
    drop_time: float | None = None
    duration: float | None = None
    top0: float | None = None
    window: list[float] | None = None
    stage: int = 0
    frames: int = 0
    last_exit: float = 0.0
    unclogs: int = 0
    wall_time: dict[str, float] = field(default_factory=lambda: {"fill": 0.0, "discharge": 0.0})
    rng: dict | None = None
    lengths: dict[str, int] = field(default_factory=dict)
    snapshot_next: float | None = None

    def to_json(self) -> dict:
        """A JSON-ready copy (nothing shared with this object)."""
        return json_copy(asdict(self))

    @classmethod
    def from_json(cls, data: dict) -> "Progress":
        """The progress of a checkpoint's state (keys it lacks take their defaults)."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise checks.InputError(f"run file: unknown checkpoint state {sorted(unknown)}")
        return cls(**json_copy(data))

    def summary(self) -> dict:
        """The run file's summary attributes."""
        keys = ("fill_time", "settle_time", "drop_time", "duration", "unclogs", "wall_time")
        return {key: getattr(self, key) for key in keys}


def json_copy(data):
    """A deep copy through JSON (what a checkpoint stores is exactly what a resume reads)."""
    return json.loads(json.dumps(data))


@dataclass
class _Clock:
    """Steps per block of the phase, and blocks between checkpoints."""

    block: int
    checkpoint_blocks: int

    def checkpoint_due(self, steps: int) -> bool:
        """Whether a run at ``steps`` (a block boundary) checkpoints now."""
        return (steps // self.block) % self.checkpoint_blocks == 0


class SiloRun:
    """One run of the protocol, written to ``path`` (see ``docs/data-format.md``).

    ``chunks``: how many threads can share a step (default the scene's ``[integration]
    chunks``; recorded; a chunked step is the serial one bit for bit). ``packing``: a file
    holding the settled packing of this seed: used if it exists (the fill is skipped),
    written after the fill otherwise. ``progress``:
    show progress bars. The run's state is :attr:`progress` (a :class:`Progress`), its data
    :attr:`record`; the phases are :meth:`fill`, :meth:`open` and :meth:`discharge`, and
    :meth:`execute` runs whichever are left.
    """

    def __init__(
        self, scene: SiloScene, seed: int, path: str | Path, *, chunks: int | None = None,
        packing: str | Path | None = None, progress: bool = False,
    ):  # fmt: skip
        if not isinstance(scene, SiloScene):
            raise checks.InputTypeError(f"SiloRun: scene must be a SiloScene, got {scene!r}")
        self.scene, self.path = scene, Path(path)
        self.seed = checks.integer("SiloRun", "seed", seed, 0)
        if self.seed >= 2**63:  # the run file stores it as an HDF5 int64
            raise checks.InputError(f"SiloRun: seed must be < 2**63, got {self.seed}")
        self.chunks = checks.integer(
            "SiloRun", "chunks", scene.integration.chunks if chunks is None else chunks, 1
        )
        self.packing = None if packing is None else Path(packing)
        if self.packing is not None and self.packing.is_file():
            self._load_packing()  # bad input fails here, before anything runs
        # a file that cannot be written fails now, not at the first flush after the fill
        check_writable("SiloRun", "path", self.path)
        if self.packing is not None and not self.packing.is_file():
            check_writable("SiloRun", "packing", self.packing)
        self.show_progress = progress
        self.rng = np.random.default_rng(self.seed)
        self.record = RunRecord(
            {
                "library_version": __version__, "source_digest": source_digest(),
                "seed": self.seed, "scene": scene.to_toml(),
                "scene_name": scene.name, "status": "running", "phase": "fill",
                "chunks": self.chunks, "outlet_width": scene.silo.outlet_width,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                # absolute: a resume from another working folder finds the same file
                "packing_file": "" if packing is None else os.path.abspath(packing),
                "packing_reused": False,
            }
        )  # fmt: skip
        self.progress = Progress()
        self.simulation: Simulation | None = None
        self.scanner: _Scanner | None = None
        self._settled: dict | None = None  # the settled packing's arrays (phase "open")
        self._last_good: tuple[dict | None, dict] = (None, {})  # checkpoint, its state

    # -- resuming -------------------------------------------------------------------------
    @classmethod
    def resume(cls, path: str | Path, *, progress: bool = False) -> "SiloRun":
        """The run in ``path`` at its last checkpoint (data after it is dropped and redone)."""
        summary = read_summary(path)  # every attribute checked, a damaged one named
        _check_version(f"{path}: the run", summary.library_version,
                       "not resumed (run the seed anew)")  # fmt: skip
        record = RunRecord.load(path)
        if record.checkpoint is None:
            raise checks.InputError(f"{path}: the run file has no checkpoint to resume from")
        # the packing matters only to a fill: past it, a resume neither reads nor writes it
        checked = _checkpoint_progress(Path(path), record)
        packing = (record.attrs.get("packing_file") or None) if checked.phase == "fill" else None
        run = cls(summary.scene, summary.seed, path, chunks=summary.chunks, packing=packing,
                  progress=progress)  # fmt: skip
        run._restore(record, checked)
        return run

    def _restore(self, record: RunRecord, progress: Progress) -> None:
        """Continue from ``record``'s checkpoint, whose ``progress`` was checked."""
        if progress.phase == "done":
            raise checks.InputError(
                f"{self.path}: the run is finished (status {record.attrs['status']}): "
                "nothing to resume"
            )
        _check_lengths(self.path, record, progress.lengths)
        if progress.phase == "discharge":
            _check_opened(self.path, record)
        record.truncate(progress.lengths)
        record.attrs["status"] = "running"
        record.attrs.pop("message", None)
        # resumed by other code of the same version: the file says that both made it
        made_by = str(record.attrs.get("source_digest", ""))
        if source_digest() not in made_by.split("+"):
            record.attrs["source_digest"] = "+".join(filter(None, [made_by, source_digest()]))
        record.attrs.setdefault("packing_reused", False)
        self._last_good = (record.checkpoint, record.checkpoint_attrs)
        self.record, self.progress = record, progress
        try:
            self.rng.bit_generator.state = progress.rng
        except (TypeError, ValueError, KeyError):
            raise checks.InputError(
                f"{self.path}: damaged run file: the checkpoint's attribute 'state' holds no "
                "valid generator state (rng); not resumed"
            ) from None
        arrays = dict(record.checkpoint)
        scanned = {k: arrays.pop(k) for k in ("exited", "last_z") if k in arrays}
        if progress.phase == "open":
            self._settled = arrays
            return
        self.simulation = Simulation.from_checkpoint(arrays, **self._settings(progress.phase))
        if progress.phase == "discharge":
            self.scanner = _Scanner(self.scene, record, progress, **scanned)

    # -- the protocol ---------------------------------------------------------------------
    def execute(self) -> str:
        """Run (or continue) to the end; returns the status written to the file. The run file
        is locked meanwhile, and a packing file while this run's fill writes it: a second
        process that would run either gets :class:`dem.runfile.RunBusy` (before anything is
        written), and the file is left to the first."""
        with exclusive(self.path):
            return self._execute()

    def _execute(self) -> str:
        try:
            if self.progress.phase == "fill":
                writes = self.packing is not None and not self.packing.is_file()
                with exclusive(self.packing) if writes else contextlib.nullcontext():
                    self.fill()  # which reuses a packing made meanwhile by another process
            if self.progress.phase == "open":
                self.open()
            if self.progress.phase == "discharge":
                self.discharge()
        except KeyboardInterrupt as stop:
            self._interrupted(stop)
        except RunBusy:  # the packing: nothing of this run has been written
            raise
        except DEMError as error:
            self._finish("failed", str(error))
            raise
        except Exception as error:
            stop = _caused_by_ctrl_c(error)
            if stop is not None:  # a library wrapped the KeyboardInterrupt
                self._interrupted(stop)
            message = f"{type(error).__name__}: {error}"
            self._finish("failed", message)
            raise RunFailed(f"{self.path}: {message}") from error
        return self.record.attrs["status"]

    def _interrupted(self, stop: KeyboardInterrupt):
        """Save the run as interrupted, saying by what, and raise RunInterrupted."""
        how = "by SIGTERM" if isinstance(stop, Terminated) else "by the user (Ctrl-C)"
        self._finish("interrupted", f"stopped {how}; resume with --resume")
        raise RunInterrupted(
            f"{self.path}: interrupted; resume with: dem run --resume {self.path}"
        ) from None

    def _settings(self, phase: str) -> dict:
        integration = self.scene.integration
        settings = dict(law=self.scene.law, dt=integration.dt, skin=integration.skin,
                        overlap_limit=integration.overlap_limit, chunks=self.chunks)  # fmt: skip
        if phase == "discharge":
            settings["removal_height"] = REMOVAL_HEIGHT
        return settings

    def _load_packing(self) -> RunRecord:
        """The packing file's record, checked against this run (InputError otherwise)."""
        try:
            summary = read_summary(self.packing)
        except checks.InputError as error:  # it is the packing file, not a run file, here
            raise type(error)(f"packing {self.packing}: {error}") from None
        _check_version(
            f"packing {self.packing}", summary.library_version,
            "not used (delete it to fill it anew, or name another packing file)",
        )  # fmt: skip
        packing = RunRecord.load(self.packing)
        mismatch = self.scene.packing_differences(summary.scene)
        if mismatch or summary.seed != self.seed:
            seed = [f"seed: {summary.seed}, not {self.seed}"] if summary.seed != self.seed else []
            differs = ", ".join([*mismatch, *seed])
            raise checks.InputError(
                f"packing {self.packing}: made for another scene or seed (differs in {differs})"
            )
        if packing.checkpoint_attrs.get("phase") != "open":
            raise checks.InputError(f"packing {self.packing}: not a settled packing")
        # its checkpoint is what the discharge starts from: checked as a resume's, by name
        _checkpoint_progress(self.packing, packing)
        return packing

    def _reuse_packing(self) -> None:
        packing = self._load_packing()
        for name, parts in packing.series.items():
            self.record.series[name] = parts
        self.record.group_attrs.update(packing.group_attrs)
        self.progress = Progress.from_json(packing.checkpoint_attrs)
        self.rng.bit_generator.state = self.progress.rng
        self._settled = packing.checkpoint
        # this run spent no time filling: the packing's cost is recorded apart
        self.record.attrs["packing_reused"] = True
        self.record.attrs["packing_fill_wall_time"] = self.progress.wall_time["fill"]
        self.progress.wall_time["fill"] = 0.0

    def _clock(self, block_time: float) -> _Clock:
        dt = self.scene.integration.dt
        block = max(WINDOW_CHECK_STEPS, round(block_time / dt))
        block -= block % WINDOW_CHECK_STEPS
        interval = self.scene.discharge.checkpoint_interval
        return _Clock(block, max(1, round(interval / (block * dt))))

    def fill(self) -> None:
        """Fill and settle (or take the settled packing of this seed from ``packing``)."""
        if self.simulation is None:  # not resumed inside the fill
            if self.packing is not None and self.packing.is_file():
                self._reuse_packing()
                return
            self.simulation = Simulation(filling_silo(self.scene, self.rng),
                                         **self._settings("fill"))  # fmt: skip
        fill, simulation, progress = self.scene.fill, self.simulation, self.progress
        clock = self._clock(FILL_BLOCK)
        below = hopper_bottom(self.scene) - 0.5
        started = time.perf_counter()
        bar = _FillBar(int(np.count_nonzero(~simulation.state.fixed)), fill,
                       self.show_progress)  # fmt: skip
        settled = False
        try:  # closed before a Ctrl-C's message, not redrawn after it at exit
            while not settled:
                simulation.run(clock.block)
                s = simulation.state
                mobile = ~s.fixed
                in_hopper = int(np.count_nonzero(s.positions[mobile, 1] > below))
                energy = s.kinetic_energy() / np.count_nonzero(mobile)
                self.record.append("fill/time", [s.time])
                self.record.append("fill/kinetic_energy", [energy])
                self.record.append("fill/grains_above_mouth", [in_hopper])
                if in_hopper == 0 and progress.fill_time is None:
                    progress.fill_time = s.time
                settled = in_hopper == 0 and energy < fill.settle_energy
                bar.update(s.time, in_hopper, energy)
                if not settled and s.time >= fill.max_fill_time:
                    progress.wall_time["fill"] += time.perf_counter() - started
                    self._finish(
                        "failed",
                        f"not settled after max_fill_time = {fill.max_fill_time:g} tau "
                        f"({in_hopper} grains above the mouth, energy {energy:.3g} per grain)",
                    )
                    return
                if settled or clock.checkpoint_due(simulation.steps):
                    progress.wall_time["fill"] += time.perf_counter() - started
                    started = time.perf_counter()
                    if settled:
                        progress.phase, progress.settle_time = "open", s.time
                    self._flush()
        finally:
            bar.close()
        self._settled = self.record.checkpoint
        if self.packing is not None and not self.packing.is_file():
            self.record.save(self.packing)

    def open(self) -> None:
        """The hopper goes, the outlet opens; the grids, the window and the series are laid."""
        scene, record, progress = self.scene, self.record, self.progress
        measures = scene.measure
        settled = State(*(self._settled[name] for name in Simulation.CHECKPOINT_ARRAYS))
        silo = settled.positions[:, 1] < scene.wall_height + 1.0  # the hopper goes
        closed = select(settled, silo | ~settled.fixed)
        record.group_attrs["packing"] = packing_report(closed, scene.silo.silo_width)
        opened, removed = outlet_floor(closed, scene.axis, scene.silo.outlet_width)
        record.arrays["opening/removed_ids"] = removed
        simulation = Simulation(opened, **self._settings("discharge"))
        top = self._top(opened)
        spacing, width = measures.grid_spacing, scene.silo.silo_width
        x_centres = np.arange(0.5 * spacing, width, spacing)
        # one grid for every run of the scene (so that runs can be averaged)
        z_centres = np.arange(0.5 * spacing, scene.wall_height, spacing)
        record.arrays["velocity_field/x"] = x_centres
        record.arrays["velocity_field/z"] = z_centres
        size = measures.window_size
        window_low = measures.window_height * top - 0.5 * size
        window = [scene.axis - 0.5 * size, scene.axis + 0.5 * size, window_low,
                  window_low + size]  # fmt: skip
        if window_low < 0.0 or window_low + size > top:  # said, not analysed silently
            warnings.warn(
                f"{self.path}: the tracking window z = {window_low:.3g} to "
                f"{window_low + size:.3g} d reaches outside the pile (floor at 0, top at "
                f"{top:.3g} d): its tracks include grains in the outlet's jet or above the "
                "surface; take a smaller [measure] window_size or more grains",
                stacklevel=2,
            )
        record.group_attrs["tracking"] = {"window": window, "resolution": measures.resolution}
        record.group_attrs["velocity_field"] = {"kernel_width": measures.kernel_width}
        record.attrs["outlet_gap"] = outlet_gap(opened, scene.axis)
        record.attrs["mobile_grains"] = int(np.count_nonzero(~opened.fixed))
        for name, tail, dtype in (
            ("exits/time", (), np.float64), ("exits/id", (), np.int64),
            ("tracking/time", (), np.float64), ("tracking/id", (), np.int64),
            ("tracking/position", (2,), np.float64), ("clogs/time", (), np.float64),
            ("clogs/unclogged", (), np.int8), ("velocity_field/stage_time", (), np.float64),
            ("velocity_field/stage_drop", (), np.float64),
            ("velocity_field/density", (len(z_centres), len(x_centres)), np.float64),
            ("velocity_field/momentum", (len(z_centres), len(x_centres), 2), np.float64),
        ):  # fmt: skip
            record.declare(name, tail, dtype)
        record.append("tracking/offset", np.zeros(1, dtype=np.int64))
        for name, (tail, dtype) in SNAPSHOT_SERIES.items():
            record.declare(f"snapshots/{name}", tail, dtype)
        record.append("snapshots/offset", np.zeros(1, dtype=np.int64))
        grains = int(opened.ids.max()) + 1
        progress.phase, progress.top0, progress.window = "discharge", top, window
        progress.snapshot_next = opened.time
        self.scanner = _Scanner(scene, record, progress, np.zeros(grains, dtype=np.bool_),
                                np.full(grains, np.nan))  # fmt: skip
        self.simulation = simulation
        self._observe()
        self._flush()

    def _top(self, state: State) -> float:
        d = self.scene.discharge
        return measure.top_height(state.positions, state.fixed, self.scene.axis, d.top_band,
                                  d.top_grains)  # fmt: skip

    def discharge(self) -> None:
        """Grains leave until the top has dropped ``target_drop``, a clog, or the time is up."""
        d, simulation, progress = self.scene.discharge, self.simulation, self.progress
        clock = self._clock(self.scene.measure.observe_interval)
        started = time.perf_counter()
        bar = tqdm(total=100, unit="%", desc=f"discharge (top drop of {d.target_drop:g} d)",
                   disable=not self.show_progress)  # fmt: skip
        writers = (Writer(WINDOW_CHECK_STEPS, self.scanner, due=self.scanner.due),)
        status = None
        try:  # closed before a Ctrl-C's message, not redrawn after it at exit
            while status is None:
                simulation.run(clock.block, writers=writers)
                t = simulation.state.time
                drop, energy = self._observe()
                bar.update(int(100 * min(max(drop, 0.0), d.target_drop) / d.target_drop) - bar.n)
                bar.set_postfix(t=f"{t:.1f}", exits=len(self.record.column("exits/id")),
                                refresh=False)  # fmt: skip
                if drop >= d.target_drop:
                    progress.drop_time = t
                    status = "complete"
                elif t - progress.last_exit >= d.clog_time and energy < d.clog_energy:
                    unclog = d.unclog and progress.unclogs < d.max_unclogs
                    self.record.append("clogs/time", [t])
                    self.record.append("clogs/unclogged", [int(unclog)])
                    if unclog:
                        self._blow_the_arch()
                    else:
                        status = "clogged"
                elif t >= d.max_duration:
                    status = "timeout"
                    self.record.attrs["message"] = (
                        f"max_duration = {d.max_duration:g} tau reached before the top dropped "
                        f"target_drop = {d.target_drop:g} d (it dropped {drop:.3g} d)"
                    )
                if status or clock.checkpoint_due(simulation.steps):
                    progress.wall_time["discharge"] += time.perf_counter() - started
                    started = time.perf_counter()
                    if status:
                        progress.phase, progress.duration = "done", t
                    self._flush(status or "running")
        finally:
            bar.close()

    def _blow_the_arch(self) -> None:
        """Unclogging (opt-in), like the air blow of experiments: each grain within D + 1 of
        the outlet's centre gets an upward kick uniform in [0.5, 1] sqrt(gd) and a sideways
        one of standard deviation 0.25 sqrt(gd), from the run's own generator."""
        s, scene = self.simulation.state, self.scene
        near = ~s.fixed & (np.hypot(s.positions[:, 0] - scene.axis, s.positions[:, 1])
                           < scene.silo.outlet_width + 1.0)  # fmt: skip
        count = int(np.count_nonzero(near))
        s.velocities[near, 0] += self.rng.normal(0.0, 0.25, count)
        s.velocities[near, 1] += self.rng.uniform(0.5, 1.0, count)
        self.progress.unclogs += 1
        self.progress.last_exit = s.time

    def _observe(self) -> tuple[float, float]:
        """Observables now; the velocity-field stages the drop has reached."""
        scene, s, progress, record = self.scene, self.simulation.state, self.progress, self.record
        mobile = ~s.fixed
        inside = mobile & (s.positions[:, 1] > FLOOR_LEVEL)
        energy = s.kinetic_energy() / max(1, np.count_nonzero(mobile))
        top = self._top(s)
        drop = progress.top0 - top
        contacts, neighbours = measure.contact_counts(s.positions, s.diameters,
                                                      scene.measure.neighbour_gap)  # fmt: skip
        x, z = s.positions[:, 0], s.positions[:, 1]
        width = scene.silo.silo_width
        bulk = inside & (x > 2.0) & (x < width - 2.0) & (z > 2.0) & (z < top - 3.0)
        window = measure.in_window(s.positions, s.fixed, self.scanner.window)
        row = {
            "time": s.time, "kinetic_energy": energy, "top_drop": drop,
            "mobile_grains": int(np.count_nonzero(inside)),
            "contacts_bulk": _mean(contacts, bulk), "contacts_window": _mean(contacts, window),
            "neighbours_bulk": _mean(neighbours, bulk),
            "neighbours_window": _mean(neighbours, window),
        }  # fmt: skip
        for name, value in row.items():
            record.append(f"observables/{name}", [value])
        if progress.snapshot_next is not None and s.time >= progress.snapshot_next - 0.5 * (
            scene.integration.dt
        ):
            self._snapshot(contacts, drop)
        stages, target = scene.measure.stages, scene.discharge.target_drop
        levels = target * np.arange(1, stages + 1) / stages
        while progress.stage < stages and drop >= levels[progress.stage]:
            density, momentum = coarse_grained_fields(
                s.positions[mobile], s.velocities[mobile], s.masses[mobile],
                record.arrays["velocity_field/x"], record.arrays["velocity_field/z"],
                scene.measure.kernel_width,
            )  # fmt: skip
            record.append("velocity_field/density", density[None])
            record.append("velocity_field/momentum", momentum[None])
            record.append("velocity_field/stage_time", [s.time])
            record.append("velocity_field/stage_drop", [levels[progress.stage]])
            progress.stage += 1
        return drop, energy

    def _snapshot(self, contacts: np.ndarray, drop: float) -> None:
        """Every disk now, in float32 (``snapshots/``, CSR like the window frames: grains
        leave, so frames differ in length); the next one is due ``snapshot_interval`` on."""
        s, record, progress = self.simulation.state, self.record, self.progress
        columns = {
            "id": s.ids, "position": s.positions, "velocity": s.velocities, "spin": s.spins,
            "diameter": s.diameters, "fixed": s.fixed, "contacts": contacts,
        }  # fmt: skip
        for name, values in columns.items():
            record.append(f"snapshots/{name}", values.astype(SNAPSHOT_SERIES[name][1]))
        record.append("snapshots/time", [s.time])
        record.append("snapshots/top_drop", [drop])
        total = int(record.series["snapshots/offset"][-1][-1]) + s.n
        record.append("snapshots/offset", np.array([total], dtype=np.int64))
        interval = self.scene.measure.snapshot_interval
        while progress.snapshot_next <= s.time + 0.5 * self.scene.integration.dt:
            progress.snapshot_next += interval

    # -- files ----------------------------------------------------------------------------
    def _flush(self, status: str = "running") -> None:
        """Checkpoint (re-sorting the list) and write the whole file atomically."""
        record, progress = self.record, self.progress
        arrays = record.checkpoint
        if self.simulation is not None:
            arrays = self.simulation.checkpoint()
            if self.scanner is not None:
                arrays.update(self.scanner.checkpoint())
        progress.rng = self.rng.bit_generator.state
        progress.lengths = record.lengths()
        state = progress.to_json()
        record.checkpoint, record.checkpoint_attrs = arrays, state
        record.attrs.update(status=status, phase=progress.phase, **progress.summary())
        record.save(self.path)
        self._last_good = (arrays, state)

    def _finish(self, status: str, message: str) -> None:
        """End the run with ``status``: the data up to now is written, with the checkpoint of
        the last flush (a resume continues from there and drops what came after)."""
        record = self.record
        record.checkpoint, record.checkpoint_attrs = self._last_good
        record.attrs.update(status=status, message=message, **self.progress.summary())
        record.save(self.path)


class _FillBar:
    """The fill's progress toward the settle criterion, not toward the time bound
    ``max_fill_time`` (an ETA in hours): first the grains below the hopper mouth, then the
    kinetic energy per grain on its way down to ``settle_energy``, on a log scale from where
    it stood when the last grain passed the mouth (it decays roughly exponentially)."""

    def __init__(self, grains: int, fill, show: bool):
        self.grains, self.fill = grains, fill
        self.start: float | None = None  # the energy when settling began
        self.bar = tqdm(total=grains, unit="grains", desc="fill: grains below the hopper mouth",
                        disable=not show)  # fmt: skip

    def update(self, t: float, in_hopper: int, energy: float) -> None:
        bar, fill = self.bar, self.fill
        if self.start is None and in_hopper == 0:
            self.start = energy
            bar.reset(total=100)
            bar.unit, bar.desc = "%", f"settle: energy per grain down to {fill.settle_energy:g}"
        if self.start is None:
            bar.update(max(0, self.grains - in_hopper - bar.n))
        else:
            span = math.log(self.start / fill.settle_energy)
            done = 1.0 if span <= 0 or energy <= 0 else math.log(self.start / energy) / span
            bar.update(max(0, min(100, int(100 * done)) - bar.n))  # never backwards
        bar.set_postfix_str(f"t={t:.1f} of at most {fill.max_fill_time:g} tau, "
                            f"energy {energy:.2g}, above the mouth {in_hopper}",
                            refresh=False)  # fmt: skip

    def close(self) -> None:
        self.bar.close()


class _Scanner:
    """The writer of the discharge: exits and window frames every few steps.

    Per-grain memory, indexed by id: ``exited`` (the grain has left) and ``last_z`` (its
    height in the last frame, NaN if it was not in the window then).
    """

    def __init__(self, scene: SiloScene, record: RunRecord, progress: Progress,
                 exited: np.ndarray, last_z: np.ndarray):  # fmt: skip
        self.record, self.progress = record, progress
        self.resolution = scene.measure.resolution
        self.window = np.asarray(progress.window, dtype=np.float64)
        self.exited, self.last_z = exited, last_z

    def due(self, simulation: Simulation) -> tuple:
        """The arguments of :func:`dem.measure.discharge.scan_due` after ``positions``: the
        step kernel calls this writer only where it has work."""
        s = simulation.state
        return (s.ids, s.fixed, self.exited, FLOOR_LEVEL, self.window, self.last_z,
                self.resolution, self.progress.frames > 0)  # fmt: skip

    def checkpoint(self) -> dict[str, np.ndarray]:
        """Copies of the per-grain memory (the scan goes on changing it)."""
        return {"exited": self.exited.copy(), "last_z": self.last_z.copy()}

    def __call__(self, simulation: Simulation) -> None:
        record, progress, s = self.record, self.progress, simulation.state
        gone = measure.new_exits(s.ids, s.positions, s.fixed, self.exited, FLOOR_LEVEL)
        if gone.size:
            record.append("exits/time", np.full(gone.size, s.time))
            record.append("exits/id", gone)
            progress.last_exit = s.time
        if progress.frames:
            mean, count = measure.window_mean_drop(
                s.ids, s.positions, s.fixed, self.window, self.last_z
            )
            if not measure.frame_due(mean, count, self.resolution):
                return
        inside = measure.in_window(s.positions, s.fixed, self.window)
        ids = s.ids[inside]
        record.append("tracking/time", [s.time])
        record.append("tracking/id", ids)
        record.append("tracking/position", s.positions[inside])
        total = int(record.series["tracking/offset"][-1][-1]) + ids.size
        record.append("tracking/offset", np.array([total], dtype=np.int64))
        self.last_z.fill(np.nan)
        self.last_z[ids] = s.positions[inside, 1]
        progress.frames += 1


def _check_version(what: str, version: str, refusal: str) -> None:
    """A run file holds one library version's trajectory, the one it names: another
    version's run is not continued, nor its packing discharged (InputError ending in
    ``refusal``: what is not done, and the remedy)."""
    if version != __version__:
        raise checks.InputError(
            f"{what} was written by silo-superstat {version}, this is {__version__}: a run "
            f"file holds the trajectory of one version; {refusal}"
        )


def _caused_by_ctrl_c(error: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (a Ctrl-C, or :class:`Terminated`) in the chain of causes of
    ``error``, or None."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, KeyboardInterrupt):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


#: the checkpoint's arrays: the simulation's (:meth:`Simulation.checkpoint`), and from the
#: opening on the exit scan's per-grain memory
_SIMULATION_ARRAYS = (*Simulation.CHECKPOINT_ARRAYS, "predicted", "predicted_spins", "counters")
_SCANNER_ARRAYS = ("exited", "last_z")


def _checkpoint_progress(path: Path, record: RunRecord) -> Progress:
    """The checkpoint's progress, refused (naming the file and what is wrong) unless its
    state holds what a resume starts from and its arrays are all there."""
    state = record.checkpoint_attrs
    missing = [key for key in ("phase", "rng", "lengths") if key not in state]
    unknown = sorted(set(state) - {f.name for f in fields(Progress)})
    if missing or unknown:
        raise checks.InputError(
            f"{path}: damaged run file: the checkpoint's attribute 'state' "
            + (f"lacks {', '.join(missing)}" if missing else f"has unknown keys {unknown}")
            + "; not resumed"
        )
    progress = Progress.from_json(state)
    phases = ("fill", "open", "discharge", "done")
    if progress.phase not in phases or not isinstance(progress.lengths, dict):
        raise checks.InputError(
            f"{path}: damaged run file: the checkpoint's attribute 'state' has phase "
            f"{progress.phase!r} (one of {', '.join(phases)}) and lengths "
            f"{type(progress.lengths).__name__} (a JSON object); not resumed"
        )
    _check_state_values(path, progress)
    if progress.phase != "done":
        needed = _SIMULATION_ARRAYS + (_SCANNER_ARRAYS if progress.phase == "discharge" else ())
        absent = [name for name in needed if name not in record.checkpoint]
        if absent:
            raise checks.InputError(
                f"{path}: damaged run file, missing dataset "
                f"{', '.join('checkpoint/' + name for name in absent)}; not resumed"
            )
    return progress


def _check_state_values(path: Path, progress: Progress) -> None:
    """Refuse a checkpoint state whose values are not what a resume computes with (a
    rewritten attribute: the state is JSON text, under no checksum)."""

    def number(value) -> bool:
        real = isinstance(value, int | float) and not isinstance(value, bool)
        return real and math.isfinite(value)

    def count(value) -> bool:
        return isinstance(value, int) and not isinstance(value, bool) and value >= 0

    expected = {
        "fill_time": "a finite number or null", "settle_time": "a finite number or null",
        "drop_time": "a finite number or null", "duration": "a finite number or null",
        "top0": "a finite number or null", "snapshot_next": "a finite number or null",
        "window": "4 finite numbers or null", "stage": "an integer >= 0",
        "frames": "an integer >= 0", "unclogs": "an integer >= 0",
        "last_exit": "a finite number", "wall_time": "an object of numbers",
        "lengths": "an object of integers >= 0",
    }  # fmt: skip
    valid = {
        "window": lambda v: v is None or (isinstance(v, list) and len(v) == 4
                                          and all(number(x) for x in v)),
        "stage": count, "frames": count, "unclogs": count, "last_exit": number,
        "wall_time": lambda v: isinstance(v, dict) and all(number(x) for x in v.values()),
        "lengths": lambda v: isinstance(v, dict) and all(count(x) for x in v.values()),
    }  # fmt: skip
    for key, words in expected.items():
        value = getattr(progress, key)
        ok = valid[key](value) if key in valid else value is None or number(value)
        if key in ("window", "top0") and progress.phase == "discharge":  # set at the opening
            ok, words = ok and value is not None, words.replace(" or null", "")
        if not ok:
            raise checks.InputError(
                f"{path}: damaged run file: the checkpoint's attribute 'state' has {key} = "
                f"{value!r:.60}, expected {words}; not resumed"
            )


def _check_lengths(path: Path, record: RunRecord, lengths: dict[str, int]) -> None:
    """Refuse to resume a file whose series are shorter than its checkpoint recorded, or
    whose frames no longer match their ids (a damaged file would end finished and corrupt)."""
    have = record.lengths()
    for name, length in lengths.items():
        if name not in have:
            raise checks.InputError(
                f"{path}: damaged run file, missing dataset {name} (the checkpoint recorded "
                f"{length} rows); not resumed"
            )
        if have[name] < length:
            raise checks.InputError(
                f"{path}: damaged run file: series {name} has {have.get(name, 0)} rows, its "
                f"checkpoint recorded {length}; not resumed"
            )
    for group in ("tracking", "snapshots"):
        if f"{group}/offset" not in lengths:
            continue
        offsets = record.column(f"{group}/offset")[: lengths[f"{group}/offset"]]
        if offsets.size and offsets[-1] != lengths.get(f"{group}/id", 0):
            raise checks.InputError(
                f"{path}: damaged run file: {group}/offset ends at {offsets[-1]}, the "
                f"checkpoint recorded {lengths.get(f'{group}/id', 0)} {group} ids; not resumed"
            )


#: the group attributes the opening writes once (its datasets: runfile.DISCHARGE_DATASETS,
#: checked by read_summary)
_OPENING_ATTRS = {"tracking": ("window", "resolution"), "velocity_field": ("kernel_width",)}


def _check_opened(path: Path, record: RunRecord) -> None:
    """Refuse to resume a discharge whose file lost an attribute the opening wrote once (the
    resumed run would end with a file the readers refuse)."""
    for group, keys in _OPENING_ATTRS.items():
        for key in keys:
            if key not in record.group_attrs.get(group, {}):
                raise checks.InputError(
                    f"{path}: damaged run file, missing attribute {key!r} of {group}; not resumed"
                )


def _mean(values: np.ndarray, mask: np.ndarray) -> float:
    return float(np.mean(values[mask])) if np.any(mask) else math.nan
