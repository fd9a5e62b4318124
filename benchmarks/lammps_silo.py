"""The same discharging silo in LAMMPS, for the throughput comparison in docs/performance.md.

    python benchmarks/lammps_silo.py --export silo.data     (in the project's environment)
    python benchmarks/lammps_silo.py --run silo.data        (in an environment with the
                                                             `lammps[mpi]` wheel)

Step 1 builds the settled 5000-grain silo of ``dem_throughput.py``, opens the 11 d outlet
and writes a LAMMPS data file (atom_style sphere; fixed disks in type 2). Step 2 runs the
contact law of Eqs. 2.1-2.3 as ``pair_style granular`` (hertz, velocity damping,
linear_nohistory tangential), 1000 warm-up steps and 4000 timed ones, and prints atom-steps
per second. LAMMPS treats the disks as spheres (I = 2/5 m r^2 instead of 1/2 m r^2), which
does not change the cost of a step.
"""

import argparse
import json
import math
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


def run(path: str, steps: int = 4000) -> None:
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
    start = time.perf_counter()
    lmp.command(f"run {steps}")
    elapsed = time.perf_counter() - start
    print(json.dumps({"atom_steps_per_s": atoms * steps / elapsed, "atoms": atoms,
                      "steps": steps, "seconds": elapsed}))  # fmt: skip


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--export")
    parser.add_argument("--run")
    args = parser.parse_args()
    if args.export:
        export(args.export)
    if args.run:
        run(args.run)


if __name__ == "__main__":
    main()
