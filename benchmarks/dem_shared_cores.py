"""The chunked kernel beside a busy core, and the neighbour-list rebuild's share of a fill.

    python benchmarks/dem_shared_cores.py [--busy-core 1] [--steps 2000] [--repeats 3]
    python benchmarks/dem_shared_cores.py --fill [--scene quick-11d]

Default mode: the 5000-grain discharging silo of ``dem_throughput.py``, four configurations
in one process, timed in turn each repeat (wall clock): the serial kernel (chunks 1, 1 thread),
2 chunks on 2 threads, 2 chunks on 1 thread (which runs the serial kernel: a chunked step is the
serial one bit for bit), and 2 chunks with ``adaptive_threads`` (1 or 2
threads, whichever its own probes measure faster; the other three run with it off: steps of
2000 or more let its probes and holds average out). ``--busy-core N`` starts a busy loop pinned to
core N (``taskset``) for the duration, the competing load of issue 16. Prints the OpenMP wait
policy in force (chosen from the load when superstat is imported, unless the environment
sets it), the load average
and ns per mobile particle-step.

``--fill``: a hopper fill of the scene, 40000 steps (5 tau) to get the grains falling, then
16000 timed steps on one thread: CPU time per particle-step, rebuilds and their share.
"""

import argparse
import copy
import json
import os
import subprocess
import sys
import time

import numpy as np


def shared_cores(steps: int, repeats: int) -> dict:
    import numba

    from dem.scenes.silo import open_outlet, settled_silo

    configurations = [(1, 1), (2, 2), (2, 1), (2, "adaptive")]  # (chunks, threads)
    settled = settled_silo(5000, settle_time=2.0)
    simulations = {}
    for chunks, threads in configurations:
        numba.set_num_threads(2 if threads == "adaptive" else threads)
        simulation = open_outlet(copy.deepcopy(settled), 50.0, 11.0, chunks=chunks)
        simulation.adaptive_threads = threads == "adaptive"
        simulation.run(300)  # compiled, and the flow going
        simulations[chunks, threads] = simulation
    ns = {c: [] for c in configurations}
    for _ in range(repeats):
        for chunks, threads in configurations:
            numba.set_num_threads(2 if threads == "adaptive" else threads)
            simulation = simulations[chunks, threads]
            mobile = int(np.sum(~simulation.state.fixed))
            start = time.perf_counter()
            simulation.run(steps)
            ns[chunks, threads].append(1e9 * (time.perf_counter() - start) / (mobile * steps))
    serial = np.median(ns[1, 1])
    return {
        "wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "threading_layer": numba.threading_layer(),
        "load_average": os.getloadavg()[0],
        **{f"chunks {c} threads {t}: ns wall": values for (c, t), values in ns.items()},
        "2 threads / serial speed (medians)": float(serial / np.median(ns[2, 2])),
        "adaptive / serial speed (medians)": float(serial / np.median(ns[2, "adaptive"])),
    }


def fill(scene_name: str) -> dict:
    from dem.scenes.silo import filling_silo, load_scene
    from dem.simulation import Simulation

    scene = load_scene(scene_name)
    simulation = Simulation(filling_silo(scene, np.random.default_rng(0)),
                            dt=scene.integration.dt, skin=scene.integration.skin)  # fmt: skip
    simulation.run(40000)
    rebuild = simulation._rebuild
    spent = []

    def timed_rebuild():
        start = time.process_time()
        rebuild()
        spent.append(time.process_time() - start)

    simulation._rebuild = timed_rebuild
    steps = 16000
    start = time.process_time()
    simulation.run(steps)
    cpu = time.process_time() - start
    mobile = int(np.sum(~simulation.state.fixed))
    return {"scene": scene_name, "disks": simulation.state.n, "ns_per_particle_step_cpu":
            1e9 * cpu / (steps * mobile), "rebuilds": len(spent), "rebuild_us":
            1e6 * float(np.median(spent)), "rebuild_share": sum(spent) / cpu,
            "load_average": os.getloadavg()[0]}  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--busy-core", type=int, help="pin a busy loop to this core")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--fill", action="store_true")
    parser.add_argument("--scene", default="quick-11d")
    args = parser.parse_args()
    import dem  # noqa: F401  (sets the wait policy before anything starts OpenMP)

    if args.fill:
        import numba

        numba.set_num_threads(1)
        print(json.dumps(fill(args.scene)))
        return
    busy = None
    if args.busy_core is not None:
        loop = [sys.executable, "-c", "while 1: pass"]
        busy = subprocess.Popen(["taskset", "-c", str(args.busy_core), *loop])
    try:
        print(json.dumps(shared_cores(args.steps, args.repeats)))
    finally:
        if busy is not None:
            busy.kill()


if __name__ == "__main__":
    main()
