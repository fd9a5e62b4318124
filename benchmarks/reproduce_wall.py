"""Wall time of the main job, ``dem reproduce``, end to end, against issue 16's targets.

    python benchmarks/reproduce_wall.py [--scale quick|paper] [--out DIR] [--workers N]

Runs the reproduction into an empty folder (a temporary one by default, removed after) and
prints the phase table (numba's kernels come from its on-disk cache: in a fresh checkout the
first call compiles them, minutes of it, so time the second):
the ensemble (all runs, the sensitivity's included at quick scale), the analysis (statistics,
figures and animations) and the sensitivity tables, the total against its target (3 min at
quick scale, 30 min at paper scale, on 2 idle cores), the CPU seconds of this process and its
children, and the load average before and after: a figure measured beside other jobs is not
the target's.
"""

import argparse
import os
import re
import resource
import shutil
import tempfile
import time
from pathlib import Path

TARGETS = {"quick": 180.0, "paper": 1800.0}  # s, issue 16, target 3


def _cpu_seconds() -> float:
    own, children = (
        resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
    )
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", choices=sorted(TARGETS), default="quick")
    parser.add_argument("--out", type=Path, default=None, help="an empty or new folder")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    from dem.reproduce import reproduce

    if args.out is not None and args.out.exists():
        if not args.out.is_dir():
            raise SystemExit(f"--out {args.out} is not a folder")
        if any(args.out.iterdir()):
            raise SystemExit(f"--out {args.out} is not empty: the job would reuse its runs")
    scratch = None if args.out else Path(tempfile.mkdtemp(prefix="reproduce-wall-"))
    out = args.out or scratch
    load_before = os.getloadavg()
    cpu_before = _cpu_seconds()
    started = time.perf_counter()
    try:
        report, failed = reproduce(scale=args.scale, out=out, workers=args.workers,
                                   progress=False)  # fmt: skip
        total = time.perf_counter() - started
        cpu = _cpu_seconds() - cpu_before
        text = report.read_text()
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    load_after = os.getloadavg()
    # the report's run section: "ensemble wall time E s ..., total so far T s"
    match = re.search(r"ensemble wall time (\d+) s.*?total so far (\d+) s", text)
    ensemble, so_far = (float(v) for v in match.groups()) if match else (float("nan"),) * 2
    target = TARGETS[args.scale]
    print(f"dem reproduce --scale {args.scale}: {failed} failed runs, {os.cpu_count()} cores, "
          f"load average before {load_before[0]:.1f}, after {load_after[0]:.1f}")  # fmt: skip
    print("| phase | wall (s) |")
    print("|---|---|")
    print(f"| ensemble | {ensemble:.0f} |")
    print(f"| analysis: statistics, figures, animations | {so_far - ensemble:.0f} |")
    print(f"| sensitivity tables | {total - so_far:.0f} |")
    print(f"| **end to end** | **{total:.0f}** (CPU {cpu:.0f}) |")
    verdict = "met" if total <= target else "not met"
    print(f"target {target:.0f} s: {verdict} (total / target {total / target:.2f})")


if __name__ == "__main__":
    main()
