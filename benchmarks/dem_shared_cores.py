"""The chunked kernel beside a busy core, and the neighbour-list rebuild's share of a fill.

    python benchmarks/dem_shared_cores.py [--busy-core 1] [--steps 2000] [--repeats 3]
    python benchmarks/dem_shared_cores.py --ceiling [--steps 2000] [--repeats 3]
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

``--ceiling``: what two cores give two independent processes, the anchor of "2 threads >=
1.8x one" on a machine whose second core may be worth less (a shared or virtual one): two
processes each build the scene and run the serial kernel, each repeat first one alone, then
the other alone, then both at once (a barrier starts them together, and the pair's time ends
when the first is done). Prints their ns per particle-step and the ceiling, the pair's summed
speed over one process's alone (2.0 on two free cores), then the four configurations above
in this process, so the two-thread speed-up and the ceiling come from one run.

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


#: steps between a pair's checks of whether the other process is done
PAIR_BLOCK = 100


def _serial_worker(steps, repeats, barrier, done, times):
    """One of :func:`ceiling`'s processes: the serial kernel, timed alone and in the pair. A
    pair's time counts only while both run: the first done stops the other at its next
    block of :data:`PAIR_BLOCK` steps."""
    import numba

    from dem.scenes.silo import open_outlet, settled_silo

    numba.set_num_threads(1)
    simulation = open_outlet(settled_silo(5000, settle_time=2.0), 50.0, 11.0)
    simulation.run(300)
    me = barrier.wait()  # 0 or 1: which of the two this is
    for _ in range(repeats):
        for turn in ("alone 0", "alone 1", "pair"):
            barrier.wait()
            if turn in ("pair", f"alone {me}"):
                mobile = int(np.sum(~simulation.state.fixed))
                done_steps, start = 0, time.perf_counter()
                while done_steps < steps and not (turn == "pair" and done.is_set()):
                    simulation.run(PAIR_BLOCK)
                    done_steps += PAIR_BLOCK
                done.set()
                seconds = time.perf_counter() - start
                times.put((turn, me, 1e9 * seconds / (mobile * done_steps)))
            barrier.wait()
            if me == 0:  # both are past the turn: the flag is free for the next
                done.clear()


def ceiling(steps: int, repeats: int) -> dict:
    """:func:`_serial_worker` in two spawned processes; medians in ns per particle-step."""
    import multiprocessing
    import queue

    context = multiprocessing.get_context("spawn")
    barrier, done, times = context.Barrier(2, timeout=600), context.Event(), context.Queue()
    workers = [context.Process(target=_serial_worker,
                               args=(steps, repeats, barrier, done, times))
               for _ in range(2)]  # fmt: skip
    for worker in workers:
        worker.start()
    try:  # each repeat: one record alone from each, one from each in the pair
        records = [times.get(timeout=600) for _ in range(4 * repeats)]
    except queue.Empty:
        codes = [worker.exitcode for worker in workers]
        raise RuntimeError(f"ceiling: a worker stopped (exit codes {codes})") from None
    finally:
        for worker in workers:
            worker.join(timeout=10)
            worker.kill()
    alone = np.median([ns for turn, _, ns in records if turn != "pair"])
    pair = [float(np.median([ns for turn, me, ns in records if turn == "pair" and me == k]))
            for k in (0, 1)]  # fmt: skip
    return {"serial alone: ns wall (median)": float(alone),
            "serial pair: ns wall (medians)": pair,
            "ceiling: pair / alone speed": float(sum(alone / ns for ns in pair))}  # fmt: skip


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
    parser.add_argument("--ceiling", action="store_true",
                        help="first two serial processes, alone and at once")  # fmt: skip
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
        bound = ceiling(args.steps, args.repeats) if args.ceiling else {}
        print(json.dumps({**bound, **shared_cores(args.steps, args.repeats)}))
    finally:
        if busy is not None:
            busy.kill()


if __name__ == "__main__":
    main()
