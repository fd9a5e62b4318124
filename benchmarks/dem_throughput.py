"""DEM throughput on a discharging silo: particle-steps per second.

    python benchmarks/dem_throughput.py [--threads N] [--chunks N] [--particles 5000]
        [--steps 4000] [--json]

Builds a settled packing like the paper's silo (grains on a lattice in a box 50 d wide with
walls and floor of fixed disks, settled for 2 tau), opens an 11 d outlet, warms up for
1000 steps of discharge and then times ``--steps`` steps. Prints particle-steps per second
(mobile grains only, summed over the timed steps) and ns per particle-step, by the wall
clock and by the process's CPU time (the figure to quote for one thread on a shared machine).
"""

import argparse
import json
import os
import platform
import time

import numba
import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--particles", type=int, default=5000)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--settle", type=float, default=2.0, help="settling time [tau]")
    parser.add_argument(
        "--chunks", type=int, default=None, help="force-loop chunks (default: the thread count)"
    )
    parser.add_argument("--frictionless", action="store_true", help="mu = 0 (no spins)")
    parser.add_argument("--skin", type=float, default=0.15, help="Verlet skin [d]")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    # dem first: it sets OpenMP's wait policy, which set_num_threads (starting OpenMP) reads
    from dem.contact import ContactLaw
    from dem.scenes.silo import open_outlet, settled_silo

    if args.threads:
        numba.set_num_threads(args.threads)

    law = ContactLaw(mu=0.0) if args.frictionless else ContactLaw()
    settled = settled_silo(args.particles, settle_time=args.settle, law=law)
    settled.skin = args.skin
    chunks = args.chunks or numba.get_num_threads()
    simulation = open_outlet(settled, 50.0, 11.0, chunks=chunks)
    simulation.run(1000)  # warm-up, and the outlet flow gets going
    mobile_before = int(np.sum(~simulation.state.fixed))
    counts = []
    start, cpu_start = time.perf_counter(), time.process_time()
    chunk = 100
    for _ in range(args.steps // chunk):
        simulation.run(chunk)
        counts.append(int(np.sum(~simulation.state.fixed)))
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    particle_steps = chunk * float(np.sum(counts))
    state = simulation.state
    contacts = 0
    start_, partners = simulation._start, simulation._partners
    for i in range(state.n):
        others = partners[start_[i] : start_[i + 1]]
        reach = 0.5 * (state.diameters[i] + state.diameters[others])
        distance = np.linalg.norm(state.positions[others] - state.positions[i], axis=1)
        touching = distance < reach
        contacts += int(np.sum(touching & ~state.fixed[others])) * (1 if state.fixed[i] else 2)
        contacts += int(np.sum(touching & state.fixed[others])) if not state.fixed[i] else 0
    result = {
        "particle_steps_per_s": particle_steps / elapsed,
        "ns_per_particle_step": 1e9 * elapsed / particle_steps,
        "particle_steps_per_cpu_s": particle_steps / cpu,
        "particles": mobile_before,
        "particles_at_end": counts[-1],
        "fixed": int(np.sum(simulation.state.fixed)),
        "steps": chunk * len(counts),
        "threads": numba.get_num_threads(),
        "chunks": simulation.chunks,
        "frictional": simulation.law.frictional,
        "seconds": elapsed,
        "cpu_seconds": cpu,
        "rebuilds": simulation.rebuilds,
        "skin": simulation.skin,
        "pairs_in_list": int(simulation._start[-1]),
        "contacts_per_grain": contacts / counts[-1],
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:22s} {value:.4g}" if isinstance(value, float) else f"{key:22s} {value}")


if __name__ == "__main__":
    main()
