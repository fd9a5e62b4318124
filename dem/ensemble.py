"""Ensembles of independent silo runs on dask.distributed (the paper: 20 runs per outlet).

Runs with seeds ``seed0 .. seed0 + runs - 1`` go to a ``LocalCluster`` (one single-threaded
process per worker by default) or to an existing scheduler. Each task sets numba's thread
count to its share of the cores, so workers x threads never oversubscribes the machine.
A finished run file is skipped, an interrupted one resumed; a run that fails is retried once
from scratch and then reported, never dropped.

With ``reuse_packing`` one settled packing per seed serves every scene of the ensemble that
has the same fill (all fill fields equal, e.g. ``paper-3.8d`` and ``paper-11d``): the fill,
most of the cost, is done once per seed and fill. Runs of one outlet stay independent of each other.
"""

import os
from dataclasses import dataclass
from pathlib import Path

from .checks import InputError, InputTypeError, integer, output_folder
from .scenes.silo import SiloScene


@dataclass(frozen=True)
class EnsembleResult:
    scene: str
    seed: int
    path: str
    status: str  # a run status, or "error" when it failed twice
    message: str = ""
    skipped: bool = False


def run_path(out: Path, scene: SiloScene, seed: int) -> Path:
    return Path(out) / scene.name / f"seed_{seed:04d}.h5"


def packing_path(out: Path, scene: SiloScene, seed: int) -> Path:
    """Where the settled packing of ``seed`` for every scene with this fill is kept (the fill
    key holds the scene's chunk count, on which the trajectory depends)."""
    name = f"{scene.fill_key()}_seed_{seed:04d}_chunks_{scene.integration.chunks}.h5"
    return Path(out) / "packings" / name


def _one_seed(scenes: list[SiloScene], seed: int, out: str, threads: int, reuse: bool):
    """Every scene of one seed, in sequence (a dask task); returns EnsembleResults."""
    import numba

    from .protocol import SiloRun
    from .runfile import FINISHED, read_summary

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
        status = None
        if path.is_file():
            try:
                summary = read_summary(path)
                status = summary.status
                if summary.scene != scene:
                    results.append(EnsembleResult(
                        scene.name, seed, str(path), "error",
                        f"{path} holds another scene named {scene.name!r}: not overwritten",
                    ))  # fmt: skip
                    continue
            except (ValueError, KeyError, OSError):
                status = "unreadable"
            if status in FINISHED:
                results.append(EnsembleResult(scene.name, seed, str(path), status, skipped=True))
                continue
        message = ""
        for attempt in range(2):
            try:
                if attempt == 0 and status in ("running", "interrupted"):
                    run = SiloRun.resume(path)
                else:
                    path.unlink(missing_ok=True)
                    run = SiloRun(scene, seed, path, packing=packing)
                status = run.execute()
                message = run.record.attrs.get("message", "")
                break
            except Exception as error:  # reported below, never dropped
                status, message = "error", f"{type(error).__name__}: {error}"
        results.append(EnsembleResult(scene.name, seed, str(path), status, message))
    return results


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
    scenes: list[SiloScene], runs: int, *, seed0: int = 0, out: str | Path = "runs",
    workers: int | None = None, scheduler: str | None = None, threads: int | None = None,
    reuse_packing: bool = False, progress: bool = True,
) -> list[EnsembleResult]:  # fmt: skip
    """``runs`` seeds of every scene; see the module docstring. ``threads``: numba threads
    per task (default: the machine's cores over the workers; 1 with a scheduler), at most the
    scene's ``chunks``: they change the speed, never the trajectory."""
    from dask.distributed import Client, LocalCluster, as_completed
    from tqdm.auto import tqdm

    if not scenes or not all(isinstance(s, SiloScene) for s in scenes):
        raise InputTypeError(
            f"ensemble: scenes must be a non-empty list of SiloScene, got {scenes!r}"
        )
    names = [s.name for s in scenes]
    if len(set(names)) != len(names):  # a scene's name is its folder
        raise InputError(f"ensemble: scene names must differ (each is a folder), got {names}")
    runs, seed0 = integer("ensemble", "runs", runs, 1), integer("ensemble", "seed0", seed0, 0)
    if workers is not None and scheduler is not None:
        raise InputError("ensemble: give workers (a local cluster) or scheduler, not both")
    out = output_folder("ensemble", "out", out)  # before a worker starts
    cores = os.cpu_count() or 1
    if scheduler is None:
        workers = workers or max(1, min(cores, runs))
        threads = threads or max(1, cores // workers)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)  # fmt: skip
        client = Client(cluster)
    else:
        threads = threads or 1
        cluster, client = None, _connect(scheduler)
    groups: dict[str, list[SiloScene]] = {}
    for scene in scenes:  # scenes that share a fill share a task (and its packing)
        key = scene.fill_key() if reuse_packing else scene.name
        groups.setdefault(key, []).append(scene)
    try:
        tasks = [(seed, group) for seed in range(seed0, seed0 + runs) for group in groups.values()]
        futures = [
            client.submit(
                _one_seed, group, seed, str(out), threads, reuse_packing, pure=False, retries=1
            )
            for seed, group in tasks
        ]
        results = []
        bar = tqdm(total=len(futures), unit="task", desc="ensemble", disable=not progress)
        origin = {future.key: task for future, task in zip(futures, tasks, strict=True)}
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
