"""Wall time of each phase of the silo protocol (fill and settle, discharge), and the
discharge's throughput against the engine benchmark's, measured in one run.

    python benchmarks/silo_protocol.py [--threads N] [--seed S] [--out DIR] [--quick]
                                       [--no-engine]

Runs ``paper-11d`` and ``paper-3.8d`` for one seed, both outlets from one settled packing
(as ``dem ensemble --reuse-packing`` does), and prints for each run the simulated times
(fill, settle, discharge) beside the wall times of its phases and their throughput in
mobile particle-steps per second. ``--quick`` does the same with the quick presets.

First, a 200-grain scene runs the whole protocol once in the same process, timed apart: it
loads (or, in a fresh checkout, compiles) every kernel the protocol uses, so the phase
times measure the simulation, not numba. Last (unless ``--no-engine``), the engine benchmark
``dem_throughput.py`` runs at the same thread and chunk count in a subprocess, and the
protocol's discharge throughput is printed as a fraction of it (issue: within 10 %).
"bare": the same number of steps of the same opened packing with no writer, observation or
checkpoint, the engine alone on the protocol's scene; "overhead": how much longer the
protocol's discharge took than that.
"""

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WARM_UP_SCENE = """
[scene]
name = "warm-up"
[silo]
grains = 200
silo_width = 12.0
outlet_width = 4.0
[fill]
hopper_mouth = 8.0
settle_energy = 1e-3
[discharge]
target_drop = 0.5
[measure]
window_size = 6.0
"""


def warm_up(chunks: int) -> float:
    """Seconds for the whole protocol of a 200-grain scene (kernels loaded or compiled)."""
    from dem.protocol import SiloRun
    from dem.scenes.silo import SiloScene

    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        SiloRun(SiloScene.from_toml(WARM_UP_SCENE), 0, Path(folder) / "warm.h5",
                chunks=chunks).execute()  # fmt: skip
    return time.perf_counter() - start


def bare_discharge(scene, seed: int, packing: Path, steps: int, chunks: int) -> float:
    """Seconds for ``steps`` steps of the opened packing with no writer, no observation and
    no file: the engine alone on the protocol's own scene. The list is re-sorted where the
    protocol checkpoints, so the trajectory is the protocol's bit for bit (a diverged 3.8 d
    trajectory may clog, and a resting pile costs less)."""
    from dem.protocol import SiloRun

    with tempfile.TemporaryDirectory() as folder:
        run = SiloRun(scene, seed, Path(folder) / "bare.h5", chunks=chunks, packing=packing)
        run.fill()  # takes the settled packing
        run.open()
        simulation, clock = run.simulation, run._clock(scene.measure.observe_interval)
        start = time.perf_counter()
        while simulation.steps < steps:
            simulation.run(min(clock.block, steps - simulation.steps))
            if clock.checkpoint_due(simulation.steps):
                simulation.checkpoint()
        return time.perf_counter() - start


def engine(threads: int) -> dict:
    """The engine benchmark at ``threads`` threads and as many chunks, in its own process."""
    script = Path(__file__).with_name("dem_throughput.py")
    out = subprocess.run(
        [sys.executable, str(script), "--threads", str(threads), "--chunks", str(threads),
         "--json"], capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/benchmark"))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-engine", action="store_true", help="skip the engine benchmark")
    args = parser.parse_args()
    import numba

    # dem first: it chooses OpenMP's wait policy, read when the threads start
    from dem.protocol import SiloRun
    from dem.runfile import read_run
    from dem.scenes.silo import PRESETS

    numba.set_num_threads(args.threads)

    warm = warm_up(args.threads)
    scale = "quick" if args.quick else "paper"
    args.out.mkdir(parents=True, exist_ok=True)
    packing = args.out / f"{scale}_packing_seed_{args.seed}_threads_{args.threads}.h5"
    packing.unlink(missing_ok=True)
    rows = []
    for outlet in ("11d", "3.8d"):
        scene = PRESETS[f"{scale}-{outlet}"]
        path = args.out / f"{scene.name}_seed_{args.seed}_threads_{args.threads}.h5"
        path.unlink(missing_ok=True)
        start = time.perf_counter()
        SiloRun(scene, args.seed, path, chunks=args.threads, packing=packing).execute()
        total = time.perf_counter() - start
        run = read_run(path)
        s = run.summary.as_dict()
        steps = 1.0 / scene.integration.dt
        fill_wall = s["wall_time_phases"]["fill"]
        # the grains above the floor, summed over the discharge: a grain stops counting when
        # it leaves (the opening's count times the steps was 3.5 % high at quick-11d; the
        # engine benchmark counts a grain until a rebuild removes it 5 d below, a little more)
        present = s["mobile_grains"] * s["duration"] - float((s["duration"] - run.exit_times).sum())
        rows.append({
            "scene": scene.name, "status": s["status"], "fill_tau": s["fill_time"],
            "settle_tau": s["settle_time"], "discharge_tau": s["duration"],
            "fill_wall_s": fill_wall, "discharge_wall_s": s["wall_time_phases"]["discharge"],
            "process_wall_s": total,
            "fill_particle_steps_per_s": scene.silo.grains * s["settle_time"] * steps / fill_wall
            if fill_wall > 0 else None,
            "discharge_particle_steps_per_s": present * steps
            / max(s["wall_time_phases"]["discharge"], 1e-9),
            "exits": s["exits"], "flow_rate": s["flow_rate"], "drop_time": s["drop_time"],
            "packing": s["packing"],
        })  # fmt: skip
        steps = round(s["duration"] / scene.integration.dt)
        rows[-1]["bare_discharge_wall_s"] = bare_discharge(scene, args.seed, packing, steps,
                                                           args.threads)  # fmt: skip
    reference = None if args.no_engine else engine(args.threads)
    machine = {"threads": args.threads, "cpus": numba.config.NUMBA_NUM_THREADS,
               "machine": platform.machine(), "python": platform.python_version()}  # fmt: skip
    print(json.dumps({"machine": machine, "warm_up_s": warm, "runs": rows, "engine": reference},
                     indent=1))  # fmt: skip
    print(f"warm-up (200 grains, every kernel loaded or compiled): {warm:.1f} s")
    print(f"{'scene':12s} {'fill+settle tau':>15s} {'wall s':>8s} {'discharge tau':>14s} "
          f"{'wall s':>8s} {'Mps/s fill':>10s} {'Mps/s dis.':>10s} {'bare s':>7s} "
          f"{'overhead':>8s}")  # fmt: skip
    for r in rows:
        fill_rate = r["fill_particle_steps_per_s"]
        print(f"{r['scene']:12s} {r['settle_tau'] or 0:15.1f} {r['fill_wall_s']:8.1f} "
              f"{r['discharge_tau'] or 0:14.2f} {r['discharge_wall_s']:8.1f} "
              f"{'shared' if fill_rate is None else f'{fill_rate / 1e6:.2f}':>10s} "
              f"{r['discharge_particle_steps_per_s'] / 1e6:10.2f} "
              f"{r['bare_discharge_wall_s']:7.1f} "
              f"{r['discharge_wall_s'] / r['bare_discharge_wall_s'] - 1:8.1%}")  # fmt: skip
    if reference:
        rate = reference["particle_steps_per_s"]
        print(f"engine benchmark ({args.threads} thread(s), {reference['chunks']} chunk(s)): "
              f"{rate / 1e6:.2f} M particle-steps/s; protocol discharge / engine: "
              + ", ".join(f"{r['scene']} {r['discharge_particle_steps_per_s'] / rate:.2f}"
                          for r in rows))  # fmt: skip


if __name__ == "__main__":
    main()
