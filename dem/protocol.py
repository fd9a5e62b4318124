"""The paper's silo protocol (PAPER.md section 2) as a resumable run written to a run file.

Phases: **fill** (grains fall from their lattice through the hopper into the closed silo and
settle), **open** (the hopper goes, the outlet of clear width D opens), **discharge** (grains
leave; measured until the top near the axis has dropped ``target_drop``, or a clog).

Everything is driven by simulated time in whole blocks of steps, so a run is a deterministic
function of (scene, seed, chunks). Checkpoints fall on block boundaries every
``checkpoint_interval``; each one re-sorts the neighbour list (:meth:`Simulation.checkpoint`)
in the uninterrupted run as in a resumed one, which is why a resumed run ends with the same
data bit for bit.
"""

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from tqdm.auto import tqdm

from . import __version__
from .checks import InputError
from .io import RunRecord
from .measure import discharge as measure
from .measure.velocity_field import coarse_grained_fields
from .scenes.silo import SiloScene, filling_silo, hopper_bottom, outlet_floor, outlet_gap, select
from .simulation import DEMError, Simulation, Writer
from .state import State

FILL_BLOCK = 0.5  # tau between fill/settle checks
WINDOW_CHECK_STEPS = 4  # steps between window/exit scans (5e-4 tau at the paper's dt)
FLOOR_LEVEL = -0.5  # a grain has left when its centre is below the floor disks' centres
REMOVAL_HEIGHT = -5.0
#: fill-relevant scene fields: two scenes that agree on these share a packing
PACKING_FIELDS = (
    "grains", "silo_width", "hopper_mouth", "hopper_angle", "lattice_spacing",
    "initial_speed", "settle_energy", "max_fill_time", "k_n", "gamma_n", "gamma_s", "mu",
    "clip_attractive", "dt", "skin", "overlap_limit", "checkpoint_interval",
)  # fmt: skip


class RunInterrupted(RuntimeError):
    """The run was stopped (Ctrl-C); its file holds everything up to the stop."""


class RunFailed(RuntimeError):
    """The run stopped on an unexpected error; its file holds the data and the message."""


@dataclass
class _Clock:
    """Steps per block of the phase, and blocks between checkpoints."""

    block: int
    checkpoint_blocks: int


class SiloRun:
    """One run of the protocol, written to ``path`` (see ``docs/data-format.md``).

    ``chunks``: the force loop's chunk count (the trajectory depends on it, not on the
    thread count; recorded). ``packing``: a file holding the settled packing of this seed:
    used if it exists (the fill is skipped), written after the fill otherwise.
    """

    def __init__(
        self, scene: SiloScene, seed: int, path: str | Path, *, chunks: int | None = None,
        packing: str | Path | None = None, progress: bool = False,
    ):  # fmt: skip
        if not isinstance(scene, SiloScene):
            raise TypeError(f"SiloRun: scene must be a SiloScene, got {scene!r}")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise InputError(f"SiloRun: seed must be an integer >= 0, got {seed!r}")
        self.scene, self.seed, self.path = scene, int(seed), Path(path)
        self.chunks = numba.get_num_threads() if chunks is None else int(chunks)
        if self.chunks < 1:
            raise InputError(f"SiloRun: chunks must be >= 1, got {chunks!r}")
        self.packing = None if packing is None else Path(packing)
        if self.packing is not None and self.packing.is_file():
            self._load_packing()  # bad input fails here, before anything runs
        self.progress = progress
        self.rng = np.random.default_rng(self.seed)
        self.record = RunRecord(
            {
                "library_version": __version__, "seed": self.seed, "scene": scene.to_toml(),
                "scene_name": scene.name, "status": "running", "phase": "fill",
                "chunks": self.chunks, "outlet_width": scene.outlet_width,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "packing_file": "" if packing is None else str(packing),
            }
        )  # fmt: skip
        self.simulation: Simulation | None = None
        self._last_good: tuple[dict | None, dict] = (None, {})  # checkpoint, its state
        self.memo: dict = {"wall_time": {"fill": 0.0, "discharge": 0.0}}
        self._arrays: dict[str, np.ndarray] = {}

    # -- resuming -------------------------------------------------------------------------
    @classmethod
    def resume(cls, path: str | Path, *, progress: bool = False) -> "SiloRun":
        """The run in ``path`` at its last checkpoint (data after it is dropped and redone)."""
        record = RunRecord.load(path)
        if record.checkpoint is None:
            raise InputError(f"{path}: the run file has no checkpoint to resume from")
        scene = SiloScene.from_toml(record.attrs["scene"], source=f"{path} (scene)")
        packing = record.attrs.get("packing_file") or None
        run = cls(scene, record.attrs["seed"], path, chunks=record.attrs["chunks"],
                  packing=packing, progress=progress)  # fmt: skip
        run._restore(record)
        return run

    def _restore(self, record: RunRecord) -> None:
        memo = record.checkpoint_attrs
        if memo["phase"] == "done":
            raise InputError(
                f"{self.path}: the run is finished (status {record.attrs['status']}): "
                "nothing to resume"
            )
        record.truncate(memo["lengths"])
        record.attrs["status"] = "running"
        record.attrs.pop("message", None)
        self._last_good = (record.checkpoint, memo)
        self.record, self.memo = record, memo
        self.rng.bit_generator.state = memo["rng"]
        arrays = dict(record.checkpoint)
        self._arrays = {k: arrays.pop(k) for k in ("exited", "last_z") if k in arrays}
        if memo["phase"] == "open":
            self._settled = arrays
        else:
            self.simulation = Simulation.from_checkpoint(arrays, **self._settings(memo["phase"]))

    # -- the protocol ---------------------------------------------------------------------
    def execute(self) -> str:
        """Run (or continue) to the end; returns the status written to the file."""
        try:
            if self.memo.get("phase", "fill") == "fill":
                self._start_or_reuse_fill()
            if self.memo["phase"] == "fill":
                self._fill()
            if self.memo["phase"] == "open":
                self._open()
            if self.memo["phase"] == "discharge":
                self._discharge()
        except KeyboardInterrupt:
            self._finish("interrupted", "stopped by the user (Ctrl-C); resume with --resume")
            raise RunInterrupted(
                f"{self.path}: interrupted; resume with dem run --resume"
            ) from None
        except DEMError as error:
            self._finish("failed", str(error))
            raise
        except Exception as error:
            message = f"{type(error).__name__}: {error}"
            self._finish("failed", message)
            raise RunFailed(f"{self.path}: {message}") from error
        return self.record.attrs["status"]

    def _settings(self, phase: str) -> dict:
        scene = self.scene
        settings = dict(law=scene.law, dt=scene.dt, skin=scene.skin,
                        overlap_limit=scene.overlap_limit, chunks=self.chunks)  # fmt: skip
        if phase == "discharge":
            settings["removal_height"] = REMOVAL_HEIGHT
        return settings

    def _start_or_reuse_fill(self) -> None:
        if self.simulation is not None:
            return  # resumed inside the fill
        if self.packing is not None and self.packing.is_file():
            self._reuse_packing()
            return
        state = filling_silo(self.scene, self.rng)
        self.simulation = Simulation(state, **self._settings("fill"))
        self.memo.update(phase="fill", fill_time=None)

    def _load_packing(self) -> RunRecord:
        """The packing file's record, checked against this run (ValueError otherwise)."""
        packing = RunRecord.load(self.packing)
        theirs = SiloScene.from_toml(packing.attrs["scene"], source=str(self.packing))
        mismatch = [f for f in PACKING_FIELDS if getattr(theirs, f) != getattr(self.scene, f)]
        if mismatch or packing.attrs["seed"] != self.seed:
            raise InputError(
                f"packing {self.packing}: made for another scene or seed (differs in "
                f"{', '.join(mismatch) or 'seed'})"
            )
        if (
            packing.checkpoint_attrs.get("phase") != "open"
            or packing.attrs["chunks"] != self.chunks
        ):
            raise InputError(
                f"packing {self.packing}: not a settled packing for chunks = {self.chunks}"
            )
        return packing

    def _reuse_packing(self) -> None:
        packing = self._load_packing()
        for name, parts in packing.series.items():
            self.record.series[name] = parts
        self.record.group_attrs.update(packing.group_attrs)
        self.memo = packing.checkpoint_attrs
        self.rng.bit_generator.state = self.memo["rng"]
        self._settled = packing.checkpoint
        # this run spent no time filling: the packing's cost is recorded apart
        self.record.attrs["packing_reused"] = True
        self.record.attrs["packing_fill_wall_time"] = self.memo["wall_time"]["fill"]
        self.memo["wall_time"]["fill"] = 0.0

    def _clock(self, block_time: float) -> _Clock:
        block = max(WINDOW_CHECK_STEPS, round(block_time / self.scene.dt))
        block -= block % WINDOW_CHECK_STEPS
        blocks = max(1, round(self.scene.checkpoint_interval / (block * self.scene.dt)))
        return _Clock(block, blocks)

    def _fill(self) -> None:
        scene, simulation = self.scene, self.simulation
        clock = self._clock(FILL_BLOCK)
        below = hopper_bottom(scene) - 0.5
        started = time.perf_counter()
        bar = tqdm(total=round(scene.max_fill_time), unit="tau", desc="fill+settle",
                   disable=not self.progress, initial=round(simulation.state.time))  # fmt: skip
        settled = False
        while not settled:
            simulation.run(clock.block)
            s = simulation.state
            mobile = ~s.fixed
            in_hopper = int(np.count_nonzero(s.positions[mobile, 1] > below))
            energy = s.kinetic_energy() / np.count_nonzero(mobile)
            self.record.append("fill/time", [s.time])
            self.record.append("fill/kinetic_energy", [energy])
            self.record.append("fill/grains_above_mouth", [in_hopper])
            if in_hopper == 0 and self.memo["fill_time"] is None:
                self.memo["fill_time"] = s.time
            settled = in_hopper == 0 and energy < scene.settle_energy
            bar.update(round(s.time) - bar.n)
            bar.set_postfix(above_mouth=in_hopper, energy=f"{energy:.2g}", refresh=False)
            if not settled and s.time >= scene.max_fill_time:
                bar.close()
                self.memo["wall_time"]["fill"] += time.perf_counter() - started
                self._finish(
                    "failed",
                    f"not settled after max_fill_time = {scene.max_fill_time:g} tau "
                    f"({in_hopper} grains above the mouth, energy {energy:.3g} per grain)",
                )
                return
            if settled or (simulation.steps // clock.block) % clock.checkpoint_blocks == 0:
                self.memo["wall_time"]["fill"] += time.perf_counter() - started
                started = time.perf_counter()
                if settled:
                    self.memo.update(phase="open", settle_time=s.time)
                self._flush()
        bar.close()
        self._settled = self.record.checkpoint
        if self.packing is not None and not self.packing.is_file():
            self.record.save(self.packing)

    def _open(self) -> None:
        scene = self.scene
        settled = State(*(self._settled[name] for name in Simulation.CHECKPOINT_ARRAYS))
        silo = settled.positions[:, 1] < scene.wall_height + 1.0  # the hopper goes
        closed = select(settled, silo | ~settled.fixed)
        self.record.group_attrs["packing"] = packing_report(closed, scene)
        opened, removed = outlet_floor(closed, scene.axis, scene.outlet_width)
        self.record.arrays["opening/removed_ids"] = removed
        simulation = Simulation(opened, **self._settings("discharge"))
        top = measure.top_height(opened.positions, opened.fixed, scene.axis, scene.top_band,
                                 scene.top_grains)  # fmt: skip
        x_centres = np.arange(0.5 * scene.grid_spacing, scene.silo_width, scene.grid_spacing)
        # one grid for every run of the scene (so that runs can be averaged)
        z_centres = np.arange(0.5 * scene.grid_spacing, scene.wall_height, scene.grid_spacing)
        self.record.arrays["velocity_field/x"] = x_centres
        self.record.arrays["velocity_field/z"] = z_centres
        window_low = scene.window_height * top - 0.5 * scene.window_size
        window = [scene.axis - 0.5 * scene.window_size, scene.axis + 0.5 * scene.window_size,
                  window_low, window_low + scene.window_size]  # fmt: skip
        self.record.group_attrs["tracking"] = {"window": window, "resolution": scene.resolution}
        self.record.group_attrs["velocity_field"] = {"kernel_width": scene.kernel_width}
        self.record.attrs["outlet_gap"] = outlet_gap(opened, scene.axis)
        self.record.attrs["mobile_grains"] = int(np.count_nonzero(~opened.fixed))
        for name, tail, dtype in (
            ("exits/time", (), np.float64), ("exits/id", (), np.int64),
            ("tracking/time", (), np.float64), ("tracking/id", (), np.int64),
            ("tracking/position", (2,), np.float64), ("clogs/time", (), np.float64),
            ("clogs/unclogged", (), np.int8), ("velocity_field/stage_time", (), np.float64),
            ("velocity_field/stage_drop", (), np.float64),
            ("velocity_field/density", (len(z_centres), len(x_centres)), np.float64),
            ("velocity_field/momentum", (len(z_centres), len(x_centres), 2), np.float64),
        ):  # fmt: skip
            self.record.declare(name, tail, dtype)
        self.record.append("tracking/offset", np.zeros(1, dtype=np.int64))
        size = int(opened.ids.max()) + 1
        self._arrays = {"exited": np.zeros(size, dtype=np.bool_),
                        "last_z": np.full(size, np.nan)}  # fmt: skip
        self.memo.update(phase="discharge", top0=top, window=window, stage=0, frames=0,
                         last_exit=0.0, unclogs=0)  # fmt: skip
        self.simulation = simulation
        self._observe()
        self._flush()

    def _discharge(self) -> None:
        scene, simulation, memo = self.scene, self.simulation, self.memo
        clock = self._clock(scene.observe_interval)
        scan = _Scanner(self)
        started = time.perf_counter()
        bar = tqdm(total=100, unit="%", desc=f"discharge (top drop of {scene.target_drop:g} d)",
                   disable=not self.progress)  # fmt: skip
        writers = (Writer(WINDOW_CHECK_STEPS, scan),)
        status = None
        while status is None:
            simulation.run(clock.block, writers=writers)
            t = simulation.state.time
            drop, energy = self._observe()
            bar.update(
                int(100 * min(max(drop, 0.0), scene.target_drop) / scene.target_drop) - bar.n
            )
            bar.set_postfix(t=f"{t:.1f}", exits=len(self.record.column("exits/id")),
                            refresh=False)  # fmt: skip
            if drop >= scene.target_drop:
                memo["drop_time"] = t
                status = "complete"
            elif t - memo["last_exit"] >= scene.clog_time and energy < scene.clog_energy:
                unclog = scene.unclog and memo["unclogs"] < scene.max_unclogs
                self.record.append("clogs/time", [t])
                self.record.append("clogs/unclogged", [int(unclog)])
                if unclog:
                    self._blow_the_arch()
                else:
                    status = "clogged"
            elif t >= scene.max_duration:
                status = "timeout"
            if status or (simulation.steps // clock.block) % clock.checkpoint_blocks == 0:
                memo["wall_time"]["discharge"] += time.perf_counter() - started
                started = time.perf_counter()
                if status:
                    memo["phase"] = "done"
                    memo["duration"] = t
                self._flush(status or "running")
        bar.close()

    def _blow_the_arch(self) -> None:
        """Unclogging (opt-in), like the air blow of experiments: each grain within D + 1 of
        the outlet's centre gets an upward kick uniform in [0.5, 1] sqrt(gd) and a sideways
        one of standard deviation 0.25 sqrt(gd), from the run's own generator."""
        s, scene = self.simulation.state, self.scene
        near = ~s.fixed & (np.hypot(s.positions[:, 0] - scene.axis, s.positions[:, 1])
                           < scene.outlet_width + 1.0)  # fmt: skip
        count = int(np.count_nonzero(near))
        s.velocities[near, 0] += self.rng.normal(0.0, 0.25, count)
        s.velocities[near, 1] += self.rng.uniform(0.5, 1.0, count)
        self.memo["unclogs"] += 1
        self.memo["last_exit"] = s.time

    def _observe(self) -> tuple[float, float]:
        """Observables now; the velocity-field stages the drop has reached."""
        scene, s, memo = self.scene, self.simulation.state, self.memo
        mobile = ~s.fixed
        inside = mobile & (s.positions[:, 1] > FLOOR_LEVEL)
        energy = s.kinetic_energy() / max(1, np.count_nonzero(mobile))
        top = measure.top_height(s.positions, s.fixed, scene.axis, scene.top_band,
                                 scene.top_grains)  # fmt: skip
        drop = memo["top0"] - top
        contacts, neighbours = measure.contact_counts(s.positions, s.diameters,
                                                      scene.neighbour_gap)  # fmt: skip
        x, z = s.positions[:, 0], s.positions[:, 1]
        bulk = inside & (x > 2.0) & (x < scene.silo_width - 2.0) & (z > 2.0) & (z < top - 3.0)
        window = measure.in_window(s.positions, s.fixed, np.asarray(memo["window"]))
        row = {
            "time": s.time, "kinetic_energy": energy, "top_drop": drop,
            "mobile_grains": int(np.count_nonzero(inside)),
            "contacts_bulk": _mean(contacts, bulk), "contacts_window": _mean(contacts, window),
            "neighbours_bulk": _mean(neighbours, bulk),
            "neighbours_window": _mean(neighbours, window),
        }  # fmt: skip
        for name, value in row.items():
            self.record.append(f"observables/{name}", [value])
        levels = scene.target_drop * np.arange(1, scene.stages + 1) / scene.stages
        while memo["stage"] < scene.stages and drop >= levels[memo["stage"]]:
            density, momentum = coarse_grained_fields(
                s.positions[mobile], s.velocities[mobile], s.masses[mobile],
                self.record.arrays["velocity_field/x"], self.record.arrays["velocity_field/z"],
                scene.kernel_width,
            )  # fmt: skip
            self.record.append("velocity_field/density", density[None])
            self.record.append("velocity_field/momentum", momentum[None])
            self.record.append("velocity_field/stage_time", [s.time])
            self.record.append("velocity_field/stage_drop", [levels[memo["stage"]]])
            memo["stage"] += 1
        return drop, energy

    # -- files ----------------------------------------------------------------------------
    def _flush(self, status: str = "running") -> None:
        """Checkpoint (re-sorting the list) and write the whole file atomically."""
        record, memo = self.record, self.memo
        arrays = record.checkpoint
        if self.simulation is not None:
            arrays = self.simulation.checkpoint()
            if memo["phase"] == "discharge":  # copies: the scanner goes on changing them
                arrays.update({name: a.copy() for name, a in self._arrays.items()})
        memo["rng"] = self.rng.bit_generator.state
        memo["lengths"] = record.lengths()
        attrs = json.loads(json.dumps(memo))
        record.checkpoint, record.checkpoint_attrs = arrays, attrs
        record.attrs.update(status=status, phase=memo["phase"], **_summary(memo))
        record.save(self.path)
        self._last_good = (arrays, attrs)

    def _finish(self, status: str, message: str) -> None:
        """End the run with ``status``: the data up to now is written, with the checkpoint of
        the last flush (a resume continues from there and drops what came after)."""
        record = self.record
        record.checkpoint, record.checkpoint_attrs = self._last_good
        record.attrs.update(status=status, message=message, **_summary(self.memo))
        record.save(self.path)


class _Scanner:
    """The writer of the discharge: exits and window frames every few steps."""

    def __init__(self, run: SiloRun):
        self.run = run
        self.window = np.asarray(run.memo["window"], dtype=np.float64)

    def __call__(self, simulation: Simulation) -> None:
        run, s = self.run, simulation.state
        record, memo, arrays = run.record, run.memo, run._arrays
        gone = measure.new_exits(s.ids, s.positions, s.fixed, arrays["exited"], FLOOR_LEVEL)
        if gone.size:
            record.append("exits/time", np.full(gone.size, s.time))
            record.append("exits/id", gone)
            memo["last_exit"] = s.time
        if memo["frames"]:
            mean, count = measure.window_mean_drop(
                s.ids, s.positions, s.fixed, self.window, arrays["last_z"]
            )
            if count == 0 or mean < run.scene.resolution:
                return
        inside = measure.in_window(s.positions, s.fixed, self.window)
        ids = s.ids[inside]
        record.append("tracking/time", [s.time])
        record.append("tracking/id", ids)
        record.append("tracking/position", s.positions[inside])
        total = int(record.series["tracking/offset"][-1][-1]) + ids.size
        record.append("tracking/offset", np.array([total], dtype=np.int64))
        arrays["last_z"].fill(np.nan)
        arrays["last_z"][ids] = s.positions[inside, 1]
        memo["frames"] += 1


def _mean(values: np.ndarray, mask: np.ndarray) -> float:
    return float(np.mean(values[mask])) if np.any(mask) else math.nan


def _summary(memo: dict) -> dict:
    keys = ("fill_time", "settle_time", "drop_time", "duration", "unclogs")
    out = {key: memo.get(key) for key in keys}
    out["wall_time"] = memo["wall_time"]
    return out


def packing_report(state: State, scene: SiloScene) -> dict:
    """Packing fraction, fill height, bond order psi_6 and contacts of a settled silo.

    ``fill_height``: the mean height of the top grain surface over the silo's width (the
    highest grain in each 1 d column, plus 1/2). ``packing_fraction``: grain area over
    the area of the bulk [2, W-2] x [2, fill_height - 5]. ``psi6_local``: mean |psi_6| of
    the bulk grains (neighbours within a gap of 0.2 d), ``psi6_global``: |mean psi_6|;
    ``mean_contacts``: disks touching (overlap > 0) a bulk grain.
    """
    from scipy.spatial import cKDTree

    mobile = ~state.fixed
    p = state.positions[mobile]
    columns = np.clip((p[:, 0] // 1.0).astype(int), 0, int(scene.silo_width) - 1)
    tops = np.full(int(scene.silo_width), -np.inf)
    np.maximum.at(tops, columns, p[:, 1])
    fill_height = float(np.mean(tops[np.isfinite(tops)]) + 0.5)
    x, z = p[:, 0], p[:, 1]
    bulk = (x > 2) & (x < scene.silo_width - 2) & (z > 2) & (z < fill_height - 5)
    area = (scene.silo_width - 4) * (fill_height - 7)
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


FINISHED = ("complete", "clogged", "timeout")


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


def run_summary(path: str | Path) -> dict:
    """The summary of a run file (what ``dem info --json`` prints)."""
    from .io import open_run

    with open_run(path) as f:
        attrs = f.attrs
        wall = json.loads(attrs["wall_time"]) if "wall_time" in attrs else {}
        exits = f["exits/time"][()] if "exits/time" in f else np.empty(0)
        packing = dict(f["packing"].attrs) if "packing" in f else {}

        def number(key):
            value = attrs.get(key)
            return None if value is None or value == "null" else float(value)

        status = str(attrs["status"])
        return {
            "path": str(path),
            "status": status,
            "phase": str(attrs.get("phase", "")),
            "message": str(attrs.get("message", "")),
            "scene": str(attrs.get("scene_name", "")),
            "scene_toml": str(attrs["scene"]),
            "seed": int(attrs["seed"]),
            "library_version": str(attrs["library_version"]),
            "chunks": int(attrs["chunks"]),
            "outlet_width": number("outlet_gap"),
            "mobile_grains": int(attrs["mobile_grains"]) if "mobile_grains" in attrs else None,
            "duration": number("duration"),
            "exits": int(exits.size),
            "flow_rate": flow_rate(exits),
            "drop_time": number("drop_time"),
            "clogged": status == "clogged",
            "clogs": int(f["clogs/time"].size) if "clogs/time" in f else 0,
            "unclogs": int(attrs.get("unclogs") or 0),
            "fill_time": number("fill_time"),
            "settle_time": number("settle_time"),
            "packing": {k: float(v) for k, v in packing.items()},
            "frames": int(f["tracking/time"].size) if "tracking/time" in f else 0,
            "wall_time": float(sum(wall.values())),
            "wall_time_phases": wall,
        }
