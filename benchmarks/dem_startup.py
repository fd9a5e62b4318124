"""DEM start-up: time from process launch to the first simulated step, cold and warm cache.

    python benchmarks/dem_startup.py [--chunks 1 2] [--no-cli] [--json]

For each chunk count, two fresh processes share one empty ``NUMBA_CACHE_DIR`` (a temporary
folder): the first compiles every kernel (cold cache), the second loads them from disk (warm
cache). Each builds one grain on a floor of fixed disks and runs one step; it reports the
seconds from its launch (taken by this process just before starting it, so the interpreter's
start-up is included) to ``import dem`` done and to the first step done, and whether the
stepping kernel was loaded from the cache.

The same is measured for ``dem run quick-11d --quiet --threads CHUNKS`` in a fresh process
per run (a new cache folder for the cold one): the command line's own code up to the first
step of its fill (the first call of the stepping kernel, limited to one step; the process
then exits), by calling ``dem.cli.main`` with the kernel lookup wrapped.
"""

import argparse
import importlib.util
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# The stepping kernel's argument that bounds the steps of one call (see dem.integrator).
_MAX_STEPS_ARGUMENT = 20


def _report(launch: float, imported: float, advance) -> None:
    """Seconds from launch to ``import dem`` and to the first step; whether the stepping
    kernel came from the on-disk cache (numba's hit count)."""
    first_step = time.time() - launch
    from_disk = sum(advance.stats.cache_hits.values()) > 0
    print(json.dumps({"imported": imported - launch, "first_step": first_step,
                      "from_disk": from_disk}), flush=True)  # fmt: skip


def _child_kernels(chunks: int, launch: float) -> None:
    from dem.simulation import Simulation
    from dem.state import State, disks, wall_of_disks

    imported = time.time()
    floor = wall_of_disks((-2.0, 0.0), (3.0, 0.0))
    simulation = Simulation(State.concatenate(disks([[0.5, 0.9]]), floor), chunks=chunks)
    simulation.run(1)
    _report(launch, imported, getattr(simulation, "_advance_chunked", simulation._advance))


def _child_cli(chunks: int, launch: float, out: str) -> None:
    from dem import cli, integrator

    imported = time.time()
    lookup = integrator.kernels

    def kernels(*variant, **options):
        compute_forces, advance = lookup(*variant, **options)
        if options.get("chunked", len(variant) > 2 and variant[2]) != (chunks > 1):
            return compute_forces, advance  # a chunked run also loads the serial kernel

        def first_step(*arguments):
            arguments = list(arguments)
            arguments[_MAX_STEPS_ARGUMENT] = 1
            advance(*arguments)
            _report(launch, imported, advance)
            os._exit(0)  # the measurement ends at the first step: no fill, no run file

        return compute_forces, first_step

    integrator.kernels = kernels
    argv = ["run", "quick-11d", "--quiet", "--threads", str(chunks), "--out", out]
    sys.exit(f"dem run ended without a step (exit status {cli.main(argv)})")


def _launch(mode: str, chunks: int, cache: str, scratch: str) -> dict:
    environment = dict(os.environ, NUMBA_CACHE_DIR=cache)
    package = Path(importlib.util.find_spec("dem").origin).parent.parent
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(package)] + ([environment["PYTHONPATH"]] if environment.get("PYTHONPATH") else [])
    )
    launch = time.time()
    command = [sys.executable, __file__, "--child", mode, str(chunks), repr(launch)]
    if mode == "cli":
        command.append(str(Path(scratch) / f"run_{chunks}_{launch:.0f}.h5"))
    completed = subprocess.run(command, env=environment, capture_output=True, text=True)
    if completed.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{completed.stderr}")
    return json.loads(completed.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chunks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--no-cli", action="store_true", help="skip dem run quick-11d")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        mode, chunks, launch = args.child[0], int(args.child[1]), float(args.child[2])
        if mode == "kernels":
            _child_kernels(chunks, launch)
        else:
            _child_cli(chunks, launch, args.child[3])
        return
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for chunks in args.chunks:
            for mode in ("kernels",) + (() if args.no_cli else ("cli",)):
                cache = tempfile.mkdtemp(dir=scratch)
                cold = _launch(mode, chunks, cache, scratch)
                warm = _launch(mode, chunks, cache, scratch)
                rows.append({"what": "one grain" if mode == "kernels" else "dem run quick-11d",
                             "chunks": chunks, "cold": cold, "warm": warm})  # fmt: skip
    if args.json:
        print(json.dumps({"rows": rows, "cpus": os.cpu_count(), "machine": platform.machine()}))
        return
    print(f"{'scene':18s} {'chunks':>6s} {'cold: import':>13s} {'first step':>11s} "
          f"{'warm: import':>13s} {'first step':>11s} {'from disk':>10s}"
          "   [s from launch]")  # fmt: skip
    for row in rows:
        cold, warm = row["cold"], row["warm"]
        print(f"{row['what']:18s} {row['chunks']:6d} {cold['imported']:13.2f} "
              f"{cold['first_step']:11.2f} {warm['imported']:13.2f} "
              f"{warm['first_step']:11.2f} {warm['from_disk']!s:>10s}")  # fmt: skip


if __name__ == "__main__":
    main()
