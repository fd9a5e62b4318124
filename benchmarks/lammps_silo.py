"""The same discharging silo in LAMMPS, for the throughput comparison in docs/performance.md.

    python benchmarks/lammps_silo.py --compare --lammps-python PATH [--repeats 3]
    python benchmarks/lammps_silo.py --export silo.data     (in the project's environment)
    python benchmarks/lammps_silo.py --run silo.data        (in an environment with the
                                                             `lammps[mpi]` wheel)

``--export`` builds the settled 5000-grain silo of ``dem_throughput.py``, opens the 11 d
outlet and writes a LAMMPS data file (atom_style sphere; fixed disks in type 2). ``--run``
runs the contact law of Eqs. 2.1-2.3 as ``pair_style granular`` (hertz, velocity damping,
linear_nohistory tangential), 1000 warm-up steps and 4000 timed ones, and prints atom-steps
per second. LAMMPS treats the disks as spheres (I = 2/5 m r^2 instead of 1/2 m r^2), which
does not change the cost of a step.

``--compare`` does both side by side on one machine: it exports the state, then alternates
``dem_throughput.py --threads 1 --chunks 1`` (this environment) and ``--run`` (under
``--lammps-python``, an interpreter with the wheel: keep LAMMPS out of the project's
environment), each in its own process, swapping which goes first every repeat. Both are
single-threaded; the ratio is of mobile-grain-steps per CPU second (the timed steps only),
each side's median over the repeats.
"""

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time


def export(path: str) -> None:
    from dem.scenes.silo import open_outlet, settled_silo

    simulation = open_outlet(settled_silo(5000, settle_time=2.0), 50.0, 11.0)
    s = simulation.state
    density = 1.0 / (math.pi * 0.25)  # 2D LAMMPS: mass = density * pi r^2 = 1 for d = 1
    x_low, x_high = s.positions[:, 0].min() - 2, s.positions[:, 0].max() + 2
    y_low, y_high = -20.0, s.positions[:, 1].max() + 5
    with open(path, "w") as out:
        out.write("silo for the dem throughput comparison\n\n")
        out.write(f"{s.n} atoms\n2 atom types\n\n")
        out.write(f"{x_low} {x_high} xlo xhi\n{y_low} {y_high} ylo yhi\n-0.5 0.5 zlo zhi\n\n")
        out.write("Atoms # sphere\n\n")
        for k in range(s.n):
            kind = 2 if s.fixed[k] else 1
            x, y = s.positions[k]
            out.write(f"{k + 1} {kind} {s.diameters[k]} {density} {x} {y} 0.0\n")
        out.write("\nVelocities\n\n")
        for k in range(s.n):
            vx, vy = s.velocities[k]
            out.write(f"{k + 1} {vx} {vy} 0.0 0.0 0.0 {s.spins[k]}\n")


def run(path: str, steps: int = 4000) -> dict:
    from lammps import lammps

    lmp = lammps(cmdargs=["-log", "none", "-screen", "none"])
    lmp.commands_string(f"""
        dimension 2
        units lj
        atom_style sphere
        boundary f f p
        comm_modify vel yes
        read_data {path}
        group mobile type 1
        group frozen type 2
        pair_style granular
        pair_coeff * * hertz 2.0e4 100.0 damping velocity tangential linear_nohistory 3.0 0.5
        neighbor 0.15 bin
        neigh_modify delay 0 every 1 check yes exclude group frozen frozen
        fix integrate mobile nve/sphere disc
        fix plane mobile enforce2d
        fix fall mobile gravity 1.0 vector 0 -1 0
        timestep 1.25e-4
        thermo_modify lost ignore
        run 1000
    """)
    atoms = lmp.get_natoms()
    lmp.command("variable mobile equal count(mobile)")
    mobile = int(lmp.extract_variable("mobile"))
    start, cpu_start = time.perf_counter(), time.process_time()
    lmp.command(f"run {steps}")
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    return {"atom_steps_per_s": atoms * steps / elapsed, "mobile_steps_per_cpu_s":
            mobile * steps / cpu, "atoms": atoms, "mobile": mobile, "steps": steps,
            "seconds": elapsed, "cpu_seconds": cpu}  # fmt: skip


def compare(lammps_python: str, repeats: int) -> None:
    here = os.path.dirname(os.path.abspath(__file__))
    single = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    dem_command = [sys.executable, os.path.join(here, "dem_throughput.py"), "--threads", "1",
                   "--chunks", "1", "--json"]  # fmt: skip
    with tempfile.TemporaryDirectory() as folder:
        data = os.path.join(folder, "silo.data")
        export(data)
        lammps_command = [lammps_python, os.path.abspath(__file__), "--run", data]
        # the mpich wheel puts libmpi.so.12 in the environment's lib/, off the loader's path
        venv_lib = os.path.join(os.path.dirname(os.path.dirname(lammps_python)), "lib")
        search = [venv_lib] + [p for p in [single.get("LD_LIBRARY_PATH")] if p]
        lammps_env = dict(single, LD_LIBRARY_PATH=os.pathsep.join(search))
        ours, theirs = [], []
        for repeat in range(repeats):
            order = [("dem", dem_command), ("lammps", lammps_command)]
            for name, command in order if repeat % 2 == 0 else order[::-1]:
                env = single if name == "dem" else lammps_env
                output = subprocess.run(command, env=env, check=True, capture_output=True,
                                        text=True).stdout  # fmt: skip
                result = json.loads(output.strip().splitlines()[-1])
                if name == "dem":
                    ours.append(result["particle_steps_per_cpu_s"])
                else:
                    theirs.append(result["mobile_steps_per_cpu_s"])
                print(f"repeat {repeat} {name:6s} {json.dumps(result)}", flush=True)
    dem, lmp = statistics.median(ours), statistics.median(theirs)
    print(json.dumps({"dem_mobile_steps_per_cpu_s": dem, "lammps_mobile_steps_per_cpu_s": lmp,
                      "ratio": dem / lmp, "repeats": repeats,
                      "load_average": os.getloadavg()}))  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--export")
    parser.add_argument("--run")
    parser.add_argument("--compare", action="store_true")
    parser.add_argument("--lammps-python", help="an interpreter with the lammps[mpi] wheel")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.compare:
        if not args.lammps_python:
            parser.error("--compare needs --lammps-python")
        compare(args.lammps_python, args.repeats)
    if args.export:
        export(args.export)
    if args.run:
        print(json.dumps(run(args.run)))


if __name__ == "__main__":
    main()
