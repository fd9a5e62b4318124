"""Wall time of each phase of the silo protocol (fill and settle, discharge) at paper scale.

    python benchmarks/silo_protocol.py [--threads N] [--seed S] [--out DIR] [--quick]

Runs ``paper-11d`` and ``paper-3.8d`` for one seed, both outlets from one settled packing
(as ``dem ensemble --reuse-packing`` does), and prints for each run the simulated times
(fill, settle, discharge) beside the wall times of its phases, plus the throughput of each
phase in mobile particle-steps per second (compilation included: one process, as a worker).
``--quick`` does the same with the quick presets.
"""

import argparse
import json
import platform
import time
from pathlib import Path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    import numba

    numba.set_num_threads(args.threads)
    from dem.protocol import SiloRun
    from dem.runfile import read_summary
    from dem.scenes.silo import PRESETS

    scale = "quick" if args.quick else "paper"
    args.out.mkdir(parents=True, exist_ok=True)
    packing = args.out / f"{scale}_packing_seed_{args.seed}_chunks_{args.threads}.h5"
    packing.unlink(missing_ok=True)
    rows = []
    for outlet in ("11d", "3.8d"):
        scene = PRESETS[f"{scale}-{outlet}"]
        path = args.out / f"{scene.name}_seed_{args.seed}_threads_{args.threads}.h5"
        path.unlink(missing_ok=True)
        start = time.perf_counter()
        SiloRun(scene, args.seed, path, chunks=args.threads, packing=packing).execute()
        total = time.perf_counter() - start
        s = read_summary(path).as_dict()
        steps = 1.0 / scene.integration.dt
        rows.append({
            "scene": scene.name, "status": s["status"], "fill_tau": s["fill_time"],
            "settle_tau": s["settle_time"], "discharge_tau": s["duration"],
            "fill_wall_s": s["wall_time_phases"]["fill"],
            "discharge_wall_s": s["wall_time_phases"]["discharge"], "process_wall_s": total,
            "fill_particle_steps_per_s": scene.silo.grains * s["settle_time"] * steps
            / max(s["wall_time_phases"]["fill"], 1e-9),
            "discharge_particle_steps_per_s": s["mobile_grains"] * s["duration"] * steps
            / max(s["wall_time_phases"]["discharge"], 1e-9),
            "exits": s["exits"], "flow_rate": s["flow_rate"], "drop_time": s["drop_time"],
            "packing": s["packing"],
        })  # fmt: skip
    machine = {"threads": args.threads, "cpus": numba.config.NUMBA_NUM_THREADS,
               "machine": platform.machine(), "python": platform.python_version()}  # fmt: skip
    print(json.dumps({"machine": machine, "runs": rows}, indent=1))
    print(f"{'scene':12s} {'fill+settle tau':>15s} {'wall s':>8s} {'discharge tau':>14s} "
          f"{'wall s':>8s} {'Mps/s fill':>10s} {'Mps/s dis.':>10s}")  # fmt: skip
    for r in rows:
        print(f"{r['scene']:12s} {r['settle_tau'] or 0:15.1f} {r['fill_wall_s']:8.1f} "
              f"{r['discharge_tau'] or 0:14.2f} {r['discharge_wall_s']:8.1f} "
              f"{r['fill_particle_steps_per_s'] / 1e6:10.2f} "
              f"{r['discharge_particle_steps_per_s'] / 1e6:10.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
