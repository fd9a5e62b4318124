"""A simulation: a state, the contact law, the velocity-Verlet integrator and writers."""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np
from tqdm.auto import tqdm

from superstat._threads import ThreadChoice

from . import checks, integrator
from .checks import InputError, InputTypeError
from .contact import ContactLaw
from .neighbours import build_half_list, cell_size_for, cell_sort_order
from .state import State

PAPER_TIME_STEP = 1.25e-4
#: The overlap (fraction of the smaller diameter) that stops a run, the default of every
#: simulation and scene: the first impacts of a paper-scale fill on the bare floor reach
#: 0.25 d (Hertz peak at ~16 sqrt(g d)), so the tighter 0.1 stopped legitimate runs; at 0.5 a
#: disk could pass from outside a contact to beyond the limit, or through its partner, in one
#: step. The stability estimate is taken at this overlap, where the Hertz spring is stiffest.
OVERLAP_LIMIT = 0.4
#: The longest drift of one step, as a fraction of the smallest diameter (or overlap_limit if
#: smaller): farther, a disk can pass from outside a contact deep into it, or through its
#: partner, in one step. Far below OVERLAP_LIMIT on purpose: a fill's fastest impacts move
#: 0.002 d a step at the paper's dt, a step of 0.1 d means dt is wrong.
STEP_LIMIT = 0.1


class DEMError(RuntimeError):
    """The run left the range where the integration is trustworthy. The state is left as
    the failing step found it: disks before the failing one (in the list's order) may
    already have moved into that step, so it shows where the run went wrong, but is no
    single instant to continue from (a protocol's run file keeps its last checkpoint)."""


@dataclass(frozen=True)
class StabilityEstimate:
    """Largest stable dt of the explicit scheme, term by term (``limit`` is the smallest),
    for a triangular packing of equal disks of mass m: the densest, where each disk has six
    contacts. Each term is 2/lambda, lambda the largest eigenvalue of the packing's
    linearised equations of motion (a damping rate, or omega for the spring); a lone pair
    would allow 4, 3 and sqrt(3) times longer steps, which a dense pile does not.

    * ``spring``: 2/omega with omega^2 = 6 k_eff/m, the Hertz stiffness
      k_eff = (3/2) k_n sqrt(xi) taken at the largest allowed overlap (the pair: 2 k_eff/m);
    * ``normal_damping``: 2/(6 gamma_n/m) (the pair: 2 gamma_n/m);
    * ``tangential_damping``: 2/(24 gamma_s/m), the stiff one: every disk spinning alike
      slides at all six contacts at once, and a spin's inverse inertia per contact is
      (d/2)^2/I = 2/m (the pair with both spins: 6 gamma_s/m).
    """

    spring: float
    normal_damping: float
    tangential_damping: float

    @property
    def limit(self) -> float:
        return min(self.spring, self.normal_damping, self.tangential_damping)


def stability_estimate(
    law: ContactLaw, diameter: float = 1.0, overlap_fraction: float = OVERLAP_LIMIT
) -> StabilityEstimate:
    """The three limits for a triangular packing of disks of ``diameter`` (the smallest in a
    system is the stiffest) at an overlap of ``overlap_fraction`` of it (Eqs. 2.1-2.2
    linearised). The eigenvalues are those of the infinite packing's Bloch modes (checked
    against the engine's own force Jacobian in tests/test_dem_engine.py); settled piles,
    monodisperse or polydisperse, measured below them."""
    if not isinstance(law, ContactLaw):
        raise InputTypeError(f"stability_estimate: law must be a ContactLaw, got {law!r}")
    diameter = checks.positive("stability_estimate", "diameter", diameter)
    overlap_fraction = checks.in_range(
        "stability_estimate", "overlap_fraction", overlap_fraction, 0.0, 0.5
    )
    mass = diameter**2
    stiffness = 1.5 * law.k_n * math.sqrt(overlap_fraction * diameter)
    spring = 2.0 / math.sqrt(6.0 * stiffness / mass)
    normal = 2.0 / (6.0 * law.gamma_n / mass) if law.gamma_n > 0 else math.inf
    tangential = 2.0 / (24.0 * law.gamma_s / mass) if law.frictional else math.inf
    return StabilityEstimate(spring, normal, tangential)


def require_stable_dt(
    where: str, law: ContactLaw, dt: float, diameter: float, overlap_limit: float
) -> None:
    """Refuse (InputError) a ``dt`` above :func:`stability_estimate` for ``law``, the smallest
    ``diameter`` and ``overlap_limit``: the one stability check of scenes and simulations."""
    estimate = stability_estimate(law, diameter, overlap_limit)
    if dt > estimate.limit:
        raise checks.InputError(
            f"{where}: dt = {dt:.4g} exceeds the stability estimate {estimate.limit:.4g} "
            f"for this law and the smallest diameter {diameter:g} (spring "
            f"{estimate.spring:.4g}, normal damping {estimate.normal_damping:.4g}, tangential "
            f"damping {estimate.tangential_damping:.4g}); use a smaller dt"
        )


@dataclass
class Writer:
    """Calls ``function(simulation)`` every ``every`` steps (and at the start of a run).

    ``due``: for a writer with work on few of its steps (the silo discharge's exit and window
    scan), ``due(simulation)`` gives the arguments after ``positions`` of
    :func:`dem.measure.discharge.scan_due`, which the step kernel then tests on the writer's
    steps: ``function`` is called only where it holds (and at the start of a run), and the
    steps between stay in compiled code (see :mod:`dem.integrator`). One such writer per run.
    """

    every: int
    function: Callable
    due: Callable | None = None

    def __post_init__(self):
        checks.integer("Writer", "every", self.every, 1)
        if not callable(self.function):
            raise InputTypeError(f"Writer: function must be callable, got {self.function!r}")
        if self.due is not None and not callable(self.due):
            raise InputTypeError(f"Writer: due must be callable or None, got {self.due!r}")


# the scan of a run without a scanning writer (every = 0), typed as a scanning one's so that
# both use one compiled kernel
_NO_SCAN = (0, 0, np.zeros(0, np.int64), np.zeros(0, np.bool_), np.zeros(0, np.bool_), 0.0,
            np.zeros(4), np.zeros(0), 0.0, False)  # fmt: skip


@dataclass
class Simulation:
    """Disks under the paper's contact law and gravity, integrated by velocity Verlet.

    ``removal_height``: mobile disks below it are removed at neighbour-list rebuilds (the
    outlet), at no per-step cost. ``overlap_limit``: the run stops with :class:`DEMError`
    when any overlap exceeds this fraction of the smaller diameter. ``chunks``: how many
    pair-balanced ranges a step is cut into (default 1, the serial kernel; more are run in
    parallel by numba's threads, at most one thread a chunk). A chunked step is the serial
    one bit for bit (:mod:`dem.integrator`), so neither ``chunks`` nor the thread count
    changes the run, and one thread runs the serial kernel itself. With
    ``adaptive_threads`` (the default) a chunked run picks, while it runs, whichever of one
    thread or numba's thread count advances it faster on the wall clock
    (``superstat._threads``): beside a busy core it falls back to the serial kernel. False
    runs on numba's thread count as set. Either way numba's count is as the caller set it
    between runs.

    A ``dt`` above :func:`stability_estimate` for the law and the smallest diameter is
    refused (InputError, a ValueError) unless ``allow_unstable_dt=True``, which the attribute
    records. In any case a step that would move a disk by more than :data:`STEP_LIMIT` (or
    ``overlap_limit``, if smaller) of the smallest diameter stops the run with
    :class:`DEMError`: farther, a disk can pass from outside a contact deep into it, or
    through its partner, in one step.
    """

    state: State
    law: ContactLaw = field(default_factory=ContactLaw)
    dt: float = PAPER_TIME_STEP
    gravity: tuple[float, float] = (0.0, -1.0)
    skin: float = 0.15
    overlap_limit: float = OVERLAP_LIMIT
    removal_height: float | None = None
    chunks: int = 1
    steps: int = 0
    rebuilds: int = 0
    allow_unstable_dt: bool = False
    adaptive_threads: bool = True

    def __post_init__(self):
        where = "Simulation"
        if not isinstance(self.state, State):
            raise InputTypeError(f"{where}: state must be a State (see disks), got {self.state!r}")
        if self.state.n == 0:
            raise InputError(f"{where}: state must hold at least one disk, it holds none")
        if not isinstance(self.law, ContactLaw):
            raise InputTypeError(f"{where}: law must be a ContactLaw, got {self.law!r}")
        self.dt = checks.positive(where, "dt", self.dt)
        self.skin = checks.positive(where, "skin", self.skin)
        self.overlap_limit = checks.in_range(where, "overlap_limit", self.overlap_limit, 0.0, 0.5)
        gravity = checks.real_array(where, "gravity", self.gravity, (2,))
        self.gravity = (float(gravity[0]), float(gravity[1]))
        if self.removal_height is not None:
            self.removal_height = checks.finite(where, "removal_height", self.removal_height)
        self.chunks = checks.integer(where, "chunks", self.chunks, 1)
        self.allow_unstable_dt = checks.flag(where, "allow_unstable_dt", self.allow_unstable_dt)
        self.adaptive_threads = checks.flag(where, "adaptive_threads", self.adaptive_threads)
        self._threads: ThreadChoice | None = None
        if not self.allow_unstable_dt:  # or allow_unstable_dt=True to run anyway
            require_stable_dt(where, self.law, self.dt, float(np.min(self.state.diameters)),
                              self.overlap_limit)  # fmt: skip
        self._law = np.array([self.law.k_n, self.law.gamma_n, self.law.gamma_s, self.law.mu])
        self._gravity = gravity
        self._compute_forces, self._advance = integrator.kernels(
            self.law.frictional, self.law.clip_attractive
        )
        if self.chunks > 1:  # the same steps on threads; one thread runs the serial kernel
            self._advance_chunked = integrator.kernels(
                self.law.frictional, self.law.clip_attractive, chunked=True
            )[1]
        self._pending = False
        self._rebuild()
        self._initial_forces()
        if self.chunks > 1:
            # both kernels loaded (or compiled) now, not inside a timed call: the thread
            # choice would count the first load against its count (0 steps change nothing)
            self._step_kernel(0, _NO_SCAN, False)
            self._step_kernel(0, _NO_SCAN, True)

    # -- the neighbour list -------------------------------------------------------------
    def _rebuild(self):
        s = self.state
        keep = np.ones(s.n, dtype=np.bool_)
        if self.removal_height is not None:
            keep &= s.fixed | (s.positions[:, 1] >= self.removal_height)
        cell = cell_size_for(s.diameters, self.skin)
        order, grid = cell_sort_order(s.positions, keep, cell)
        for name in (
            "positions",
            "velocities",
            "spins",
            "diameters",
            "fixed",
            "ids",
            "forces",
            "torques",
        ):
            # np.take, not fancy indexing: 8x faster on the (n, 2) arrays (19 vs 2.4 us)
            setattr(s, name, np.take(getattr(s, name), order, axis=0))
        if hasattr(self, "_predicted"):
            self._predicted = np.take(self._predicted, order, axis=0)
            self._predicted_spins = np.take(self._predicted_spins, order)
        else:
            self._predicted = s.velocities.copy()
            self._predicted_spins = s.spins.copy()
        self._inverse_mass = 1.0 / s.masses
        self._inverse_inertia = 1.0 / s.inertias
        self._mobile = ~s.fixed
        # the last list's size: the next is about as long (its buffer need not grow)
        previous = self._partners.size if hasattr(self, "_partners") else 0
        self._start, self._partners = build_half_list(
            s.positions, s.diameters, s.fixed, self.skin, cell, grid, previous + previous // 8
        )
        self._reference = s.positions.copy()
        # the longest drift of one step (a DEMError beyond): see the class docstring
        step = min(STEP_LIMIT, self.overlap_limit)
        self._step_limit = step * float(np.min(s.diameters)) if s.n else math.inf
        if self.chunks > 1:
            self._bounds = integrator.balanced_chunks(self._start, self.chunks)
            self._incoming = integrator.incoming_pairs(self._start, self._partners, self._bounds)
        self.rebuilds += 1

    def _initial_forces(self):
        s = self.state
        status, i, j, overlap = self._compute_forces(
            s.positions,
            s.velocities,
            s.spins,
            s.diameters,
            self._start,
            self._partners,
            self._law,
            s.forces,
            s.torques,
            self.overlap_limit,
        )
        if status != integrator.DONE:
            self._raise(status, i, j, overlap)

    def add_grains(self, grains: State) -> None:
        """Add disks (a hopper feed, say): one neighbour-list rebuild, no per-step cost.

        Call between runs (a run always ends on a completed step); the new disks get ids
        after the largest present.
        """
        if not isinstance(grains, State):
            raise InputTypeError(f"add_grains: grains must be a State (see disks), got {grains!r}")
        s = self.state
        if grains.n == 0:
            return
        if not self.allow_unstable_dt:
            smallest = float(min(np.min(grains.diameters), np.min(s.diameters, initial=np.inf)))
            require_stable_dt("add_grains", self.law, self.dt, smallest, self.overlap_limit)
        offset = int(s.ids.max()) + 1 if s.n else 0
        for name in ("positions", "velocities", "spins", "diameters", "fixed", "forces", "torques"):
            setattr(s, name, np.concatenate([getattr(s, name), getattr(grains, name)]))
        s.ids = np.concatenate([s.ids, grains.ids + offset])
        self._predicted = np.concatenate([self._predicted, grains.velocities])
        self._predicted_spins = np.concatenate([self._predicted_spins, grains.spins])
        self._rebuild()
        self._initial_forces()

    # -- running -------------------------------------------------------------------------
    def run(self, steps: int, *, writers: tuple[Writer, ...] = (), progress: bool = False):
        """Advance ``steps`` time steps (an integer >= 0), calling the writers on schedule."""
        steps = checks.integer("run", "steps", steps, 0)
        if not (isinstance(writers, tuple | list) and all(isinstance(w, Writer) for w in writers)):
            raise InputTypeError(f"run: writers must be a tuple of Writer, got {writers!r}")
        scanning = [w for w in writers if w.due is not None]
        if len(scanning) > 1:
            raise InputError(f"run: at most one writer may have a due test, got {len(scanning)}")
        scanning = scanning[0] if scanning else None
        plain = [w for w in writers if w.due is None]
        end = self.steps + steps
        for writer in writers:
            if self.steps % writer.every == 0:
                writer.function(self)
        bar = tqdm(total=steps, unit="step", disable=not progress, leave=False)
        while self.steps < end:
            next_write = min([end] + [(self.steps // w.every + 1) * w.every for w in plain])
            done, scan_due = self._advance_until(next_write, scanning)
            bar.update(done)
            for writer in writers:
                if self.steps % writer.every == 0 and (writer.due is None or scan_due):
                    writer.function(self)
        bar.close()

    def _advance_until(self, target: int, scanning: Writer | None) -> tuple[int, bool]:
        """Steps up to ``target``, or to the first of the scanning writer's steps where its
        test holds; returns (steps done, whether that test stopped them)."""
        caller = numba.get_num_threads()
        most = min(caller, self.chunks)  # 1 for the serial kernel
        if not self.adaptive_threads or most == 1:
            return self._advance_on(target, scanning, None)
        if self._threads is None or self._threads.most != most:
            self._threads = ThreadChoice(most)
        try:
            return self._advance_on(target, scanning, self._threads)
        finally:
            numba.set_num_threads(caller)

    def _advance_on(self, target: int, scanning: Writer | None,
                    choice: ThreadChoice | None) -> tuple[int, bool]:  # fmt: skip
        """:meth:`_advance_until`; with a ``choice``, each kernel call on its thread count
        and step budget, timed for it."""
        s = self.state
        before = self.steps
        while self.steps < target:
            steps = target - self.steps
            if choice is not None:
                threads, budget = choice.next()
                numba.set_num_threads(threads)
                steps = min(steps, budget)
            scan = ((self.steps, scanning.every, *scanning.due(self)) if scanning is not None
                    else _NO_SCAN)  # fmt: skip
            parallel = self.chunks > 1 and numba.get_num_threads() > 1
            started = time.perf_counter()
            completed, status, i, j, overlap = self._step_kernel(steps, scan, parallel)
            if choice is not None:
                choice.record(completed, time.perf_counter() - started)
            self._pending = False
            self.steps += completed
            s.time = self.steps * self.dt
            if status == integrator.NEEDS_REBUILD:
                self._rebuild()
                self._pending = True
            elif status == integrator.SCAN_DUE:
                return self.steps - before, True
            elif status != integrator.DONE:
                self._raise(status, i, j, overlap)
        return self.steps - before, False

    def _step_kernel(self, steps: int, scan: tuple, parallel: bool) -> tuple:
        """Up to ``steps`` steps in the serial kernel or (``parallel``) the chunked one: the
        same steps to the last bit (:mod:`dem.integrator`)."""
        s = self.state
        arguments = (
            s.positions, s.velocities, s.spins, s.forces, s.torques, self._predicted,
            self._predicted_spins, self._reference, s.diameters, self._inverse_mass,
            self._inverse_inertia, self._mobile, self._start, self._partners, self._law,
            self._gravity, self.dt, self.skin, self.overlap_limit, self._step_limit, steps,
            self._pending, scan,
        )  # fmt: skip
        if parallel:
            return self._advance_chunked(*arguments, self._bounds, self._incoming)
        return self._advance(*arguments)

    def _raise(self, status, i, j, overlap):
        s = self.state
        estimate = stability_estimate(self.law, float(np.min(s.diameters)), self.overlap_limit)
        advice = (
            f"largest stable dt estimate {estimate.limit:.3g} (spring {estimate.spring:.3g}, "
            f"normal damping {estimate.normal_damping:.3g}, tangential damping "
            f"{estimate.tangential_damping:.3g}); dt = {self.dt:.3g}"
        )
        where = f"at step {self.steps + 1} (t = {(self.steps + 1) * self.dt:.6g})"
        if status == integrator.OVERLAP_TOO_LARGE:
            message = (
                f"grains {s.ids[i]} and {s.ids[j]} overlap by {overlap:.4g} (more than "
                f"{self.overlap_limit:g} of a diameter) {where}; {advice}"
            )
        elif status == integrator.STEP_TOO_LONG:
            message = (
                f"grain {s.ids[i]} would move by {overlap:.4g} in one step (more than "
                f"{min(STEP_LIMIT, self.overlap_limit):g} of the smallest diameter, "
                f"{self._step_limit:.4g}: "
                f"farther than a contact can resolve) {where}; {advice}"
            )
        else:
            message = f"grain {s.ids[i]} has a non-finite position {where}; {advice}"
        raise DEMError(message)

    # -- checkpoints ---------------------------------------------------------------------
    CHECKPOINT_ARRAYS = (
        "positions", "velocities", "spins", "diameters", "fixed", "ids", "forces", "torques",
    )  # fmt: skip

    def checkpoint(self) -> dict[str, np.ndarray]:
        """Rebuild the neighbour list now and return all a bit-identical continuation needs.

        The rebuild is part of the trajectory: a run that checkpoints at step N and one
        resumed from that checkpoint both continue from the freshly re-sorted state.
        """
        self._rebuild()
        s = self.state
        arrays = {name: getattr(s, name).copy() for name in self.CHECKPOINT_ARRAYS}
        arrays["predicted"] = self._predicted.copy()
        arrays["predicted_spins"] = self._predicted_spins.copy()
        arrays["counters"] = np.array([self.steps, self.rebuilds], dtype=np.int64)
        return arrays

    @classmethod
    def from_checkpoint(cls, arrays: dict[str, np.ndarray], **settings) -> "Simulation":
        """The simulation saved by :meth:`checkpoint`; ``settings`` are the constructor's
        (law, dt, gravity, skin, overlap_limit, removal_height, chunks, allow_unstable_dt)
        and must be the original ones for the continuation to be bit-identical."""
        state = State(*(np.asarray(arrays[name]) for name in cls.CHECKPOINT_ARRAYS))
        simulation = cls(state, **settings)
        # the constructor's rebuild of a just-sorted state keeps its order (a stable sort);
        # its initial forces used the velocities, the saved ones the predicted velocities
        s = simulation.state
        if not np.array_equal(s.ids, np.asarray(arrays["ids"])):
            raise InputError("from_checkpoint: the saved state is not in neighbour-list order")
        s.forces[:] = arrays["forces"]
        s.torques[:] = arrays["torques"]
        simulation._predicted = np.ascontiguousarray(arrays["predicted"], dtype=np.float64)
        simulation._predicted_spins = np.ascontiguousarray(
            arrays["predicted_spins"], dtype=np.float64
        )
        simulation.steps, simulation.rebuilds = (int(v) for v in arrays["counters"])
        s.time = simulation.steps * simulation.dt
        return simulation
