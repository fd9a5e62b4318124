"""Ensembles of independent silo runs on dask.distributed (the paper: 20 runs per outlet).

Runs with seeds ``seed0 .. seed0 + runs - 1`` go to a ``LocalCluster`` (one single-threaded
process per worker by default) or to an existing scheduler. Each task sets numba's thread
count to its share of the cores, so workers x threads never oversubscribes the machine.
A finished run file is skipped, an interrupted or failed one resumed; a run that raises is
retried once from scratch and then reported, never dropped, except where the integration left
its trustworthy range (DEMError: the same steps would fail again), which is reported at once.
A run file of another library version is reused if finished; otherwise it cannot be continued
here (:meth:`dem.protocol.SiloRun.resume`), so it is kept beside, renamed
``seed_NNNN.h5.v<version>-kept``, and the seed runs anew.

With ``reuse_packing`` one settled packing per seed serves every scene of the ensemble that
has the same fill (all fill fields equal, e.g. ``paper-3.8d`` and ``paper-11d``): the fill,
most of the cost, is done once per seed and fill. Runs of one outlet stay independent of each other.

Tasks start longest first (:func:`task_cost`): a long task started last would leave the other
workers idle while it finishes.
"""

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from . import __version__
from .checks import InputError, InputTypeError, integer, output_folder
from .scenes.silo import RUN_SETTINGS, SiloScene
from .simulation import DEMError


@dataclass(frozen=True)
class EnsembleResult:
    scene: str
    seed: int
    path: str
    status: str  # a run status, or "error" when it failed twice
    message: str = ""
    skipped: bool = False
    kept: str = ""  # another version's run file not reused, renamed (the seed started anew)


def run_path(out: Path, scene: SiloScene, seed: int) -> Path:
    return Path(out) / scene.name / f"seed_{seed:04d}.h5"


def packing_path(out: Path, scene: SiloScene, seed: int) -> Path:
    """Where the settled packing of ``seed`` for every scene with this fill is kept (any
    chunk count: a chunked fill is the serial one bit for bit), one per library version (a
    run discharges only a packing of its own version)."""
    name = f"{scene.fill_key()}_seed_{seed:04d}_v{__version__}.h5"
    return Path(out) / "packings" / name


#: a fill's cost in discharges of the same scene, only to order the tasks (quick scale: a fill
#: 12-17 s of one core, a discharge 2-9 s; paper scale: 104 s, 17-69 s)
FILL_COST = 3.0


def task_cost(scenes: list[SiloScene], seed: int, out: Path, reuse: bool) -> float:
    """The work of one task (:func:`_one_seed`) in grain-steps per unit of simulated time,
    roughly: grains / dt for each run still to do, and :data:`FILL_COST` such runs for a fill
    that no packing on disk spares. It orders the tasks only; the runs do not depend on it."""
    pending = [s for s in scenes if not run_path(out, s, seed).is_file()]
    runs = float(len(pending))
    for fill in {s.fill_key(): s for s in pending}.values():  # one fill per fill key
        if not (reuse and packing_path(out, fill, seed).is_file()):
            runs += FILL_COST
    return runs * max(s.silo.grains / s.integration.dt for s in scenes)


def _one_seed(scenes: list[SiloScene], seed: int, out: str, threads: int, reuse: bool):
    """Every scene of one seed, in sequence (a dask task); returns EnsembleResults."""
    import numba

    from .runfile import RunBusy, exclusive

    results = []
    for scene in scenes:
        # threads only change the speed; more threads than chunks would wait
        usable = min(threads, scene.integration.chunks, numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(max(1, usable))
        path = run_path(Path(out), scene, seed)
        path.parent.mkdir(parents=True, exist_ok=True)
        packing = packing_path(Path(out), scene, seed) if reuse else None
        if packing is not None:
            packing.parent.mkdir(parents=True, exist_ok=True)
        try:
            with exclusive(path):  # read, kept, resumed or started anew by this process only
                results.append(_one_run(scene, seed, path, packing))
        except RunBusy as busy:  # another ensemble over this folder: its file, left alone
            results.append(EnsembleResult(scene.name, seed, str(path), "error", str(busy)))
    return results


def _one_run(scene: SiloScene, seed: int, path: Path, packing: Path | None) -> "EnsembleResult":
    """One scene's run of one seed: skipped if finished, resumed if it stopped, run otherwise;
    another version's or an unreadable file is kept beside it."""
    from .protocol import SiloRun
    from .runfile import FINISHED, RunBusy, read_summary

    status, summary, note, kept, unreadable = None, None, "", None, ""
    if path.is_file():
        try:
            summary = read_summary(path)
            status = summary.status
            # the same run whatever its run settings (they change no bit) and its
            # description (free text)
            settings = {key: scene.value(key) for _, key in RUN_SETTINGS}
            settings["description"] = scene.description
            if summary.scene.replace(**settings) != scene:
                return EnsembleResult(
                    scene.name, seed, str(path), "error",
                    f"{path} holds another scene named {scene.name!r}: not overwritten",
                )  # fmt: skip
            if summary.seed != seed:  # a file copied or renamed into this seed's place
                return EnsembleResult(
                    scene.name, seed, str(path), "error",
                    f"{path} holds seed {summary.seed}, not {seed}: not overwritten",
                )  # fmt: skip
        except (ValueError, KeyError, OSError) as error:
            status, unreadable = "unreadable", f"{type(error).__name__}: {error}"
        if status in FINISHED:
            return EnsembleResult(scene.name, seed, str(path), status, skipped=True)
        version = summary.library_version if summary is not None else _written_by(path)
        what = f"run file of silo-superstat {version} ({status})"
        if unreadable and (version is None or version == __version__):
            # damaged, or written by a later commit of this version (a scene field this
            # code lacks): not deleted either, but kept beside the seed's new run
            version, what = "unreadable", f"run file that cannot be read ({unreadable})"
        if version is not None and version != __version__:
            # not resumable here, and hours of another version's work: kept, not deleted
            try:
                kept = _kept_path(path, version)
                path.rename(kept)
            except OSError as error:
                return EnsembleResult(
                    scene.name, seed, str(path), "error",
                    f"{path}: a {what} that could not be renamed ({error}): not overwritten",
                )  # fmt: skip
            note = f"the {what} kept as {kept.name}; the seed was started anew"
            status = None
    message = ""
    for attempt in range(2):
        try:
            if attempt == 0 and status in ("running", "interrupted", "failed"):
                # a failed run resumes from its last checkpoint too (the same steps)
                run = SiloRun.resume(path)
            else:
                path.unlink(missing_ok=True)
                run = SiloRun(scene, seed, path, packing=packing)
            status = run.execute()
            message = run.record.attrs.get("message", "")
            break
        except DEMError as error:  # the same steps fail again: no retry
            status, message = "failed", f"{type(error).__name__}: {error}"
            break
        except RunBusy as busy:  # another process fills this seed's packing
            status, message = "error", str(busy)
            break
        except Exception as error:  # reported below, never dropped
            if attempt == 0 and status in ("running", "interrupted", "failed"):
                note = "; ".join(filter(None, [note, f"the {status} run could not be "
                                               f"resumed ({type(error).__name__}: {error}) "
                                               "and was started anew"]))  # fmt: skip
            status, message = "error", f"{type(error).__name__}: {error}"
    message = "; ".join(filter(None, [note, message]))
    return EnsembleResult(scene.name, seed, str(path), status, message, kept=str(kept or ""))


def _written_by(path: Path) -> str | None:
    """The library version a run file too damaged for :func:`dem.runfile.read_summary` names,
    or None where it names none or is no HDF5 file."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            version = f.attrs.get("library_version")
    except OSError:
        return None
    if isinstance(version, bytes):
        version = version.decode(errors="replace")
    return version if isinstance(version, str) else None


def _kept_path(path: Path, version: str) -> Path:
    """A free name beside ``path`` for another version's run file: ``seed_NNNN.h5.v<version>-kept``
    (then ``-kept2``, ...), which no ``*.h5`` pattern matches."""
    # the file's text, not trusted as a name: safe characters, at most 40 of them
    tag = re.sub(r"[^0-9A-Za-z.+!_-]", "_", version)[:40]
    kept, copy = path.with_name(f"{path.name}.v{tag}-kept"), 1
    while kept.exists():
        copy += 1
        kept = path.with_name(f"{path.name}.v{tag}-kept{copy}")
    return kept


def _run_counts(runs, scenes: int) -> list[int]:
    """Runs per scene from one count for all or one count per scene."""
    if isinstance(runs, Sequence) and not isinstance(runs, str):
        if len(runs) != scenes:
            raise InputError(f"ensemble: runs must be one count per scene ({scenes}), got "
                             f"{len(runs)}: {list(runs)!r}")  # fmt: skip
        return [integer("ensemble", f"runs[{k}]", n, 1) for k, n in enumerate(runs)]
    return [integer("ensemble", "runs", runs, 1)] * scenes


#: seconds to reach a scheduler: a live one answers within them, a wrong address fails fast
#: (dask's own default waits 30 s)
SCHEDULER_TIMEOUT = 10.0


def _connect(scheduler: str):
    """A client of the scheduler at ``scheduler``; a bad or unreachable address is an
    InputError naming it."""
    from dask.distributed import Client
    from distributed.comm import resolve_address

    try:
        # the form first, without a client: after a failed connect, dask's next Client can
        # trip over the first one's event loop still closing (an AssertionError, seen once
        # under load)
        resolve_address(scheduler)
        return Client(scheduler, timeout=SCHEDULER_TIMEOUT)
    except ValueError as error:  # dask's word on the address's form
        raise InputError(
            f"ensemble: scheduler = {scheduler!r} is not a dask scheduler address "
            f"(tcp://HOST:PORT): {error}"
        ) from None
    except OSError as error:  # refused or silent: dask's connect timed out
        raise InputError(
            f"ensemble: cannot reach the dask scheduler at {scheduler!r} within "
            f"{SCHEDULER_TIMEOUT:g} s: {error}"
        ) from None


def run_ensemble(
    scenes: list[SiloScene], runs: int | Sequence[int], *, seed0: int = 0,
    out: str | Path = "runs", workers: int | None = None, scheduler: str | None = None,
    threads: int | None = None, reuse_packing: bool = False, progress: bool = True,
) -> list[EnsembleResult]:  # fmt: skip
    """``runs`` seeds of every scene, or ``runs[i]`` seeds (``seed0`` on) of ``scenes[i]``;
    see the module docstring. ``threads``: numba threads per task (default: the machine's
    cores over the workers; 1 with a scheduler), at most the scene's ``chunks``: they change
    the speed, never the trajectory."""
    from dask.distributed import Client, LocalCluster, as_completed
    from tqdm.auto import tqdm

    if not scenes or not all(isinstance(s, SiloScene) for s in scenes):
        raise InputTypeError(
            f"ensemble: scenes must be a non-empty list of SiloScene, got {scenes!r}"
        )
    names = [s.name for s in scenes]
    if len(set(names)) != len(names):  # a scene's name is its folder
        raise InputError(f"ensemble: scene names must differ (each is a folder), got {names}")
    counts = _run_counts(runs, len(scenes))
    seed0 = integer("ensemble", "seed0", seed0, 0)
    if workers is not None and scheduler is not None:
        raise InputError("ensemble: give workers (a local cluster) or scheduler, not both")
    workers = None if workers is None else integer("ensemble", "workers", workers, 1)
    threads = None if threads is None else integer("ensemble", "threads", threads, 1)
    out = output_folder("ensemble", "out", out)  # before a worker starts
    cores = os.cpu_count() or 1
    if scheduler is None:
        workers = workers or max(1, min(cores, max(counts)))
        threads = threads or max(1, cores // workers)
        # a free port: None still asks for 8787, and warns where another cluster holds it
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0")  # fmt: skip
        client = Client(cluster)
    else:
        threads = threads or 1
        cluster, client = None, _connect(scheduler)
    groups: dict[str, list[SiloScene]] = {}
    for scene in scenes:  # scenes that share a fill share a task (and its packing)
        key = scene.fill_key() if reuse_packing else scene.name
        groups.setdefault(key, []).append(scene)
    try:
        count_of = dict(zip(names, counts, strict=True))
        tasks = [(seed, members) for seed in range(seed0, seed0 + max(counts))
                 for group in groups.values()
                 if (members := [s for s in group if seed < seed0 + count_of[s.name]])]  # fmt: skip
        # longest first (dask runs higher priorities first); the sort is stable: ties keep
        # the seed order
        ranked = sorted(((int(task_cost(group, seed, out, reuse_packing)), seed, group)
                         for seed, group in tasks), key=lambda task: -task[0])  # fmt: skip
        shared = (str(out), threads, reuse_packing)
        futures = [
            client.submit(_one_seed, group, seed, *shared, pure=False, retries=1, priority=cost)
            for cost, seed, group in ranked
        ]
        results = []
        bar = tqdm(total=len(futures), unit="task", desc="ensemble", disable=not progress)
        origin = {future.key: (seed, group)
                  for future, (_, seed, group) in zip(futures, ranked, strict=True)}  # fmt: skip
        for future in as_completed(futures):
            try:
                results.extend(future.result())
            except Exception as error:  # a worker died twice: reported, never dropped
                seed, group = origin[future.key]
                results.extend(
                    EnsembleResult(s.name, seed, str(run_path(Path(out), s, seed)), "error",
                                   f"{type(error).__name__}: {error}")
                    for s in group
                )  # fmt: skip
            bar.update(1)
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return sorted(results, key=lambda r: (r.scene, r.seed))
