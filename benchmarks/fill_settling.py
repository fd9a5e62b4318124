"""What the fill's settle criterion costs and buys: packings at several energy thresholds.

    python benchmarks/fill_settling.py [--scene paper-11d] [--seeds 0 1 2 3 4 5]
                                       [--thresholds 1e-3 3e-4 1e-4] [--json]

The fill ends when every grain is below the hopper mouth and the kinetic energy per grain is
below ``[fill] settle_energy`` (the paper: "until most kinetic energy is dissipated"). This
runs each seed's fill once, exactly as ``SiloRun`` does (same blocks, same checkpoint
re-sorts, so the trajectory is the protocol's bit for bit), down to the lowest threshold, and
measures the packing (the opening's ``packing_report``: packing fraction, fill height, psi_6,
contacts) the first time each threshold is met. Because the packings of one seed at two
thresholds are the same pile at two times, the paired difference isolates what the longer
settling changes; it is printed beside the spread between seeds and the simulated and wall
time each threshold costs.
"""

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

MEASURES = ("packing_fraction", "fill_height", "psi6_local", "psi6_global", "mean_contacts")


def settle(scene, seed: int, thresholds: list[float]) -> dict[float, dict]:
    """Per threshold: the time it was first met, the wall time to get there, the packing."""
    from dem.measure.structure import packing_report
    from dem.protocol import FILL_BLOCK, SiloRun
    from dem.scenes.silo import filling_silo, hopper_bottom, select
    from dem.simulation import Simulation

    with tempfile.TemporaryDirectory() as folder:
        run = SiloRun(scene, seed, Path(folder) / "unused.h5")
    simulation = Simulation(filling_silo(scene, run.rng), **run._settings("fill"))
    clock = run._clock(FILL_BLOCK)
    below = hopper_bottom(scene) - 0.5
    pending = sorted(thresholds, reverse=True)
    found, started = {}, time.perf_counter()
    while pending:
        simulation.run(clock.block)
        s = simulation.state
        mobile = ~s.fixed
        in_hopper = int(np.count_nonzero(s.positions[mobile, 1] > below))
        energy = s.kinetic_energy() / np.count_nonzero(mobile)
        while pending and in_hopper == 0 and energy < pending[0]:
            silo = s.positions[:, 1] < scene.wall_height + 1.0  # the hopper goes, as at the opening
            report = packing_report(select(s, silo | mobile), scene.silo.silo_width)
            found[pending.pop(0)] = {"time": s.time, "wall": time.perf_counter() - started,
                                     **{k: report[k] for k in MEASURES}}  # fmt: skip
        if s.time >= scene.fill.max_fill_time:
            raise RuntimeError(f"seed {seed}: not settled to {pending} in max_fill_time")
        if clock.checkpoint_due(simulation.steps):
            simulation.checkpoint()  # the protocol re-sorts here: same trajectory
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="paper-11d")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(6)))
    parser.add_argument("--thresholds", type=float, nargs="+", default=[1e-3, 3e-4, 1e-4])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    import numba

    from dem.scenes.silo import PRESETS

    numba.set_num_threads(1)

    scene = PRESETS[args.scene]
    reference = min(args.thresholds)
    results = {}
    for seed in args.seeds:
        results[seed] = settle(scene, seed, args.thresholds)
        row = results[seed]
        print(f"seed {seed}: " + ", ".join(
            f"{t:g}: {row[t]['time']:.1f} tau / {row[t]['wall']:.0f} s, "
            f"phi {row[t]['packing_fraction']:.4f}" for t in sorted(row, reverse=True)
        ), flush=True)  # fmt: skip
    print(f"\n{args.scene}, seeds {args.seeds}: mean +- sd over seeds; paired: this threshold "
          f"minus {reference:g} for the same seed (mean +- sd)")  # fmt: skip
    header = " ".join(f"{m:>27s}" for m in MEASURES)
    print(f"{'threshold':>9s} {'tau':>12s} {'wall s':>10s} {header}")
    for threshold in sorted(args.thresholds, reverse=True):
        rows = [results[seed][threshold] for seed in args.seeds]
        cells = []
        for measure in MEASURES:
            values = np.array([r[measure] for r in rows])
            paired = values - np.array([results[seed][reference][measure] for seed in args.seeds])
            cells.append(f"{values.mean():.4f}+-{values.std(ddof=1):.4f} "
                         f"({paired.mean():+.4f}+-{paired.std(ddof=1):.4f})")  # fmt: skip
        times = np.array([r["time"] for r in rows])
        walls = np.array([r["wall"] for r in rows])
        print(f"{threshold:9.0e} {times.mean():6.1f}+-{times.std(ddof=1):4.1f} "
              f"{walls.mean():6.0f}+-{walls.std(ddof=1):3.0f} "
              + " ".join(f"{c:>27s}" for c in cells))  # fmt: skip
    if args.json:
        print(json.dumps({"scene": args.scene, "machine": platform.machine(),
                          "results": {str(k): {str(t): v for t, v in r.items()}
                                      for k, r in results.items()}}))  # fmt: skip


if __name__ == "__main__":
    main()
