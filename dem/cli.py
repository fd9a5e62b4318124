"""The ``dem`` command line: a thin layer over functions a user can also call.

dem verify collision --speed V [--no-clip] [--tangential VT] [--json] [--threads N]
dem verify table [--json] [--threads N]   every verification scene against its reference
dem presets [--toml NAME]      the silo presets; the full TOML of one (units, ranges)
dem run PRESET|SCENE.toml [--seed N] [--out FILE] [--threads N]   one silo run
dem run --resume FILE          continue an interrupted run, bit for bit
dem info FILE [--json]         summary of a run file
dem ensemble PRESET... --runs N [--seed0 N] [--workers N | --scheduler ADDRESS] [--threads N]
             [--out DIR]
dem analyze RUNFILES... [--out DIR] [--json]   Figs. 1-3 and report.md from run files
dem analyze-tracks FILE... --diameter D [--fps F | --time COL] [--run COL] [--up +1|-1] [--out DIR]
                   [--json]
                               the same report from CSV/Parquet tracks in trackpy's layout
dem tracks RUNFILE --csv|--parquet --out FILE   a run's window tracks in trackpy's layout
dem reproduce [--scale quick|paper] [--runs N] [--workers N | --scheduler ADDRESS] [--threads N]
              [--out DIR]
dem fidelity [--scale quick|paper] [--factor NAME]... [--runs N] [--threads N] [--out DIR]
                               what moves the exponents and tails (docs/fidelity.md)
dem export RUNFILE --format xyz|gsd --out FILE [--every N]   snapshots for OVITO, ASE, HOOMD
dem render RUNFILE --out FILE.png|.gif|.mp4 [--colour speed|vz|id|contacts] [--every N]
"""

import argparse
import json
import math
import os
import signal
import sys
import traceback
from pathlib import Path

from . import __version__, verify
from .checks import InputError
from .contact import ContactLaw
from .simulation import DEMError


class BadInput(InputError):
    """A bad argument or input file: ``main`` prints ``dem: <message>`` and exits with 2."""


def _fail(message: str) -> int:
    """Print ``dem: <message>`` (one line) on stderr; the exit status of bad input, 2."""
    print(f"dem: {message}", file=sys.stderr)
    return 2


def finite_float(text: str) -> float:
    """argparse type: a finite real number (no nan, no inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite real number > 0."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _integer_at_least(low: int):
    """An argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
        return value

    return parse


non_negative_int = _integer_at_least(0)
positive_int = _integer_at_least(1)

THREADS_HELP = (
    "numba threads (speed only, never a bit of the result; at most one a chunk of the "
    "scene's [integration] chunks and the cores, and a chunked run drops to one, the serial "
    "kernel, while it measures that faster, as beside a busy core; default {default})"
)


def _add_threads(parser, default: str) -> None:
    """The one ``--threads`` of every command that simulates: same type, same help."""
    parser.add_argument("--threads", type=positive_int, metavar="N",
                        help=THREADS_HELP.format(default=default))  # fmt: skip


def _use_threads(requested: int | None, chunks: int) -> None:
    """numba's thread count for a simulation of ``chunks`` chunks: ``requested`` (default
    one a chunk), at most the chunks (more would wait) and the cores numba was started with,
    so a busy machine is not oversubscribed further."""
    import numba

    cores = numba.config.NUMBA_NUM_THREADS
    used = max(1, min(requested or chunks, cores, chunks))
    if requested is not None and used < requested:  # said, not done silently
        print(f"dem: --threads {requested}: {used} thread{'s' * (used > 1)}, at most one a "
              f"chunk ({chunks}) and one a core ({cores})", file=sys.stderr)  # fmt: skip
    numba.set_num_threads(used)


def _kernel_cache(law: ContactLaw, chunks: int) -> str:
    """The state of numba's on-disk cache for this variant's step kernels (a chunked run
    loads the serial one too): ``missing`` (the first step compiles it, 1-2 minutes),
    ``older`` than :mod:`dem.integrator` (numba compares a hash of the source: recompiled if
    the code changed, else reused) or ``current``; of two kernels, the worse. Only the cache
    index's presence and age are looked at, never its contents; a layout numba does not
    expose as today counts as ``missing``."""
    from . import integrator

    source = Path(integrator.__file__).stat().st_mtime
    states = []
    for chunked in {False, chunks > 1}:
        _, advance = integrator.kernels(law.frictional, law.clip_attractive, chunked)
        try:
            index = Path(advance._cache._cache_file._index_path)
        except AttributeError:
            return "missing"
        if not index.is_file():
            return "missing"
        states.append("current" if index.stat().st_mtime >= source else "older")
    return "older" if "older" in states else "current"


def _say_if_compiling(law: ContactLaw, chunks: int) -> None:
    """One line on stderr before what may be a minute or two of silent compilation."""
    state = _kernel_cache(law, chunks)
    if state == "missing":
        print("compiling the simulation kernels (a first run: about 1-2 min; cached on disk "
              "after)...", file=sys.stderr, flush=True)  # fmt: skip
    elif state == "older":
        print("checking the cached simulation kernels against the code (recompiled if it "
              "changed: about 1-2 min)...", file=sys.stderr, flush=True)  # fmt: skip


class _Parser(argparse.ArgumentParser):
    """Usage errors become :class:`BadInput` (one line, exit 2) instead of usage + exit."""

    def error(self, message: str):
        command = self.prog.removeprefix("dem").strip()  # "verify collision", or ""
        raise BadInput(f"{command}: {message}" if command else message)


def _collision(args) -> int:
    law = ContactLaw(clip_attractive=not args.no_clip)
    _use_threads(args.threads, 1)  # the verification scenes are serial: one chunk each
    _say_if_compiling(law, 1)
    try:
        result = verify.collision(args.speed, law, tangential_speed=args.tangential)
    except DEMError as error:  # the arguments' fault: bad input, naming them
        raise BadInput(
            f"verify collision: --speed {args.speed:g} and --tangential {args.tangential:g} "
            f"take the two disks beyond the engine's trustworthy range at the paper's dt "
            f"({error}): take smaller speeds"
        ) from None
    reference = verify.collision_ode(args.speed, law, tangential_speed=args.tangential)
    if args.json:  # the reference beside the engine, as the text gives it
        compared = {}
        for name in ("restitution", "contact_duration", "max_overlap", "tangential_impulse"):
            ours, theirs = getattr(result, name), getattr(reference, name)
            if ours is not None and theirs is not None:
                compared[name] = abs(ours - theirs) / abs(theirs) if theirs else abs(ours)
        print(json.dumps({**result.as_dict(), "contact_law": law.as_dict(),
                          "dt": verify.PAPER_TIME_STEP, "reference": reference.as_dict(),
                          "relative_difference": compared}))  # fmt: skip
        return 0
    print(
        f"two-disk collision at impact speed {args.speed:g} (clip_attractive={law.clip_attractive})"
    )
    print(f"{'quantity':20s} {'engine':>14s} {'ODE (DOP853)':>14s} {'rel. diff':>10s}")
    for name in ("restitution", "contact_duration", "max_overlap", "tangential_impulse"):
        ours, theirs = getattr(result, name), getattr(reference, name)
        if ours is None or theirs is None:
            print(f"{name:20s} {ours!s:>14s} {theirs!s:>14s}")
            continue
        diff = abs(ours - theirs) / abs(theirs) if theirs else abs(ours)
        print(f"{name:20s} {ours:14.8g} {theirs:14.8g} {diff:10.1e}")
    if result.contact_duration is None:
        print(
            f"(never separated within {verify.SEPARATION_WINDOW:g} tau: restitution reported as 0)"
        )
    return 0


def _table(args) -> int:
    _use_threads(args.threads, 1)  # the verification scenes are serial: one chunk each
    _say_if_compiling(ContactLaw(), 1)
    rows = verify.verification_table(progress=True)
    failed = [row["scene"] for row in rows if not row["passed"]]
    if args.json:
        print(json.dumps(rows))
    else:
        print(f"{'scene':44s} {'engine':>13s} {'reference':>13s} {'rel. diff':>10s}  "
              f"{'verdict':7s} criterion")  # fmt: skip
        for row in rows:
            print(
                f"{row['scene']:44s} {row['engine']:13.7g} {row['reference']:13.7g} "
                f"{row['relative_difference']:10.1e}  {'pass' if row['passed'] else 'FAIL':7s} "
                f"{row['criterion']}" + (f"; {row['note']}" if row.get("note") else "")
            )
    if failed:  # a verification that cannot fail is no verification: exit 1, and say which
        print(f"dem: verify table: {len(failed)} of {len(rows)} rows fail: {', '.join(failed)}",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


# -- the silo: presets, run, info, ensemble ---------------------------------------------------
def _presets(args) -> int:
    from .scenes.silo import PRESETS

    if args.toml is not None:
        if args.toml not in PRESETS:
            raise BadInput(f"presets: no preset {args.toml!r}; presets: {', '.join(PRESETS)}")
        print(PRESETS[args.toml].to_toml(commented=True), end="")
        return 0
    for name, scene in PRESETS.items():
        print(f"{name:12s} {scene.description}")
    return 0


def _run(args) -> int:
    from .ensemble import run_path
    from .protocol import RunFailed, RunInterrupted, SiloRun, Terminated
    from .scenes.silo import load_scene

    if args.resume:
        if args.scene or args.seed is not None or args.packing or args.out or args.overwrite:
            raise BadInput("run: --resume FILE takes no scene, --seed, --packing, --out or "
                           "--overwrite (the file holds them)")  # fmt: skip
        run = SiloRun.resume(args.resume, progress=not args.quiet)
    else:
        if not args.scene:
            raise BadInput("run: give a preset or a scene file (dem presets lists them)")
        scene = load_scene(args.scene)
        seed = 0 if args.seed is None else args.seed
        out = Path(args.out) if args.out else run_path(Path("runs"), scene, seed)
        if out.exists() and not args.overwrite:
            raise BadInput(f"run: {out} exists (--resume it, or --overwrite)")
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise BadInput(f"run: cannot make the folder of --out {out}: {error}") from None
        run = SiloRun(scene, seed, out, packing=args.packing,
                      progress=not args.quiet)  # fmt: skip
    _use_threads(args.threads, run.chunks)
    if not args.quiet:
        _say_if_compiling(run.scene.law, run.chunks)

    terminated = []

    def terminate(_signal, _frame):
        terminated.append(True)
        raise Terminated

    # a scheduler's SIGTERM stops the run as Ctrl-C does: saved, status "interrupted"
    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        status = run.execute()
    except RunInterrupted as error:  # resumable: the shell's codes of SIGINT and SIGTERM
        print(f"dem: {error}", file=sys.stderr)
        return 143 if terminated else 130
    except RunFailed as error:
        print(f"dem: {error}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"{run.path}: {status}")
    if status in ("complete", "clogged"):
        return 0
    message = run.record.attrs.get("message", "")  # a failed fill, a timeout: say why
    print(f"dem: {run.path}: {status}" + (f": {message}" if message else ""), file=sys.stderr)
    return 1


def _info(args) -> int:
    from .runfile import read_summary

    summary = read_summary(args.file)
    if args.json:
        print(json.dumps(summary.as_dict(), allow_nan=False))
        return 0
    if args.scene:
        print(summary.scene.to_toml())
        return 0
    for line in _info_lines(summary):
        print(line)
    return 0


def _info_lines(s) -> list[str]:
    """A short summary with units (``--json`` for everything, ``--scene`` for the TOML)."""

    def number(value, unit: str, digits: str = ".4g") -> str:
        return (
            "-"
            if value is None or not math.isfinite(value)
            else f"{value:{digits}} {unit}".rstrip()
        )

    scene = s.scene
    lines = [
        f"file       {s.path}",
        f"status     {s.status}" + (f" ({s.message})" if s.message else ""),
        f"scene      {scene.name} (key {scene.key()}): {scene.silo.grains} grains, silo "
        f"{scene.silo.silo_width:g} d wide, outlet {scene.silo.outlet_width:g} d",
        f"seed       {s.seed}, chunks {s.chunks}, library {s.library_version}"
        + (f" (source {s.source_digest})" if s.source_digest else ""),
        f"fill       settled at {number(s.settle_time, 'tau')}"
        + (" (packing reused)" if s.packing_reused else ""),
    ]
    packing = s.packing
    if packing:
        lines.append(
            f"packing    phi {number(packing.get('packing_fraction'), '', '.3f')}, fill height "
            f"{number(packing.get('fill_height'), 'd', '.1f')}, psi6 local "
            f"{number(packing.get('psi6_local'), '', '.2f')} / global "
            f"{number(packing.get('psi6_global'), '', '.2f')}, contacts "
            f"{number(packing.get('mean_contacts'), '', '.2f')}"
        )
    lines += [
        f"discharge  outlet gap {number(s.outlet_gap, 'd', '.6g')}, duration "
        f"{number(s.duration, 'tau')}, top drop reached at {number(s.drop_time, 'tau')}",
        f"exits      {s.exits}, flow rate {number(s.flow_rate, 'grains/tau')}, clogs "
        f"{s.clogs} (unclogged {s.unclogs})",
        f"window     {s.frames} frames",
        f"wall time  {s.wall_time:.0f} s ("
        + ", ".join(f"{k} {v:.0f} s" for k, v in s.wall_time_phases.items())
        + (
            f"; the reused packing's fill took {s.packing_fill_wall_time:.0f} s where it was made"
            if s.packing_fill_wall_time is not None
            else ""
        )
        + ")",
    ]
    return lines


def _ensemble(args) -> int:
    from .ensemble import run_ensemble
    from .scenes.silo import load_scene

    scenes = [load_scene(name) for name in args.scenes]
    _say_if_compiling(scenes[0].law, scenes[0].integration.chunks)
    results = run_ensemble(
        scenes, args.runs, seed0=args.seed0, out=args.out, workers=args.workers,
        scheduler=args.scheduler, threads=args.threads, reuse_packing=args.reuse_packing,
    )  # fmt: skip
    failed = [r for r in results if r.status in ("error", "failed")]
    for r in results:
        note = " (already done)" if r.skipped else (f": {r.message}" if r.message else "")
        print(f"{r.scene:12s} seed {r.seed:4d} {r.status:10s} {r.path}{note}")
    if failed:
        print(f"dem: {len(failed)} of {len(results)} runs failed", file=sys.stderr)
    return 1 if failed else 0


def _analyze(args) -> int:
    from .analyze import analyze

    summary = analyze(args.files, args.out, seed=args.seed, progress=True)
    _print_report(summary, args)
    return 0


def _print_report(summary: dict, args) -> None:
    """report.json on stdout with ``--json`` (for jq), else the report's path."""
    if args.json:
        print(json.dumps(summary, indent=1, allow_nan=False))
    else:
        print(f"{Path(args.out) / 'report.md'}")


# -- tables of tracks: dem analyze-tracks, dem tracks -----------------------------------------
def _analyze_tracks(args) -> int:
    from .track_tables import analyze_tracks

    summary = analyze_tracks(
        args.files, args.out, diameter=args.diameter, fps=args.fps, time=args.time, x=args.x,
        y=args.y, frame=args.frame, particle=args.particle, run=args.run, up=args.up,
        seed=args.seed, progress=True,
    )  # fmt: skip
    _print_report(summary, args)
    return 0


def _tracks(args) -> int:
    from .track_tables import export_tracks

    print(export_tracks(args.file, args.out, "csv" if args.csv else "parquet"))
    return 0


def _up(text: str) -> int:
    """argparse type of --up: +1 or -1."""
    if text.strip() not in ("+1", "1", "-1"):
        raise argparse.ArgumentTypeError(f"expected +1 (y points up) or -1 (down), got {text!r}")
    return -1 if text.strip() == "-1" else 1


def _add_track_commands(commands) -> None:
    """The subcommands for tables of tracks (trackpy's layout)."""
    analyze = commands.add_parser(
        "analyze-tracks", help="the report of dem analyze from CSV/Parquet tables of tracks"
    )
    analyze.add_argument("files", nargs="+", help="CSV or Parquet files, one run each")
    analyze.add_argument("--diameter", type=positive_float, required=True, metavar="D",
                         help="the grain diameter in the table's length unit (e.g. pixels): "
                              "lengths are divided by it")  # fmt: skip
    clock = analyze.add_mutually_exclusive_group()
    clock.add_argument(
        "--fps", type=positive_float, metavar="F", help="frames per second (t = frame/fps)"
    )
    clock.add_argument("--time", metavar="COL", help="a column of each detection's time")
    for name in ("x", "y", "frame", "particle"):
        analyze.add_argument(f"--{name}", default=name, metavar="COL",
                             help=f"the {name} column (default {name})")  # fmt: skip
    analyze.add_argument("--run", metavar="COL",
                         help="a column whose values are separate runs (default: each file "
                              "one run)")  # fmt: skip
    analyze.add_argument(
        "--up",
        type=_up,
        default=1,
        metavar="+1|-1",
        help="+1 if y points up, -1 if down (image rows; default +1)",
    )
    analyze.add_argument("--out", default="analysis", help="output folder (default analysis)")
    analyze.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the Eq. 3.1 test's subsamples"
    )
    analyze.add_argument("--json", action="store_true", help="print report.json to stdout")
    analyze.set_defaults(handler=_analyze_tracks)
    tracks = commands.add_parser("tracks", help="a run file's window tracks as a table")
    tracks.add_argument("file", help="a run file")
    kind = tracks.add_mutually_exclusive_group(required=True)
    kind.add_argument("--csv", action="store_true", help="write CSV")
    kind.add_argument("--parquet", action="store_true", help="write Parquet (pyarrow)")
    tracks.add_argument("--out", required=True, help="the file to write (its folder must exist)")
    tracks.set_defaults(handler=_tracks)


def _reproduce(args) -> int:
    from .reproduce import reproduce
    from .scenes.silo import PRESETS

    scene = PRESETS[f"{args.scale}-11d"]
    _say_if_compiling(scene.law, scene.integration.chunks)
    report, failed = reproduce(scale=args.scale, runs=args.runs, workers=args.workers,
                               scheduler=args.scheduler, threads=args.threads, out=args.out,
                               sensitivity=not args.no_sensitivity)  # fmt: skip
    if failed:
        print(f"dem: {failed} runs failed (listed in {report})", file=sys.stderr)
    return 1 if failed else 0


def _fidelity(args) -> int:
    from .fidelity import fidelity

    report = fidelity(scale=args.scale, runs=args.runs, workers=args.workers,
                      scheduler=args.scheduler, threads=args.threads, out=args.out,
                      only=args.factor)  # fmt: skip
    print(report)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="dem", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"dem {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    verify_parser = commands.add_parser("verify", help="verification scenes")
    scenes = verify_parser.add_subparsers(dest="scene", required=True)
    collision = scenes.add_parser("collision", help="two-disk head-on collision vs an ODE")
    collision.add_argument(
        "--speed", type=positive_float, required=True, help="impact speed, sqrt(g d) (>= 1e-6)"
    )
    collision.add_argument("--tangential", type=finite_float, default=0.0, help="tangential speed")
    collision.add_argument("--no-clip", action="store_true", help="keep attractive F_n")
    collision.add_argument("--json", action="store_true", help="one JSON object")
    _add_threads(collision, "1: the verification scenes are one chunk each")
    collision.set_defaults(handler=_collision)
    table = scenes.add_parser("table", help="all verification scenes and their references")
    table.add_argument("--json", action="store_true")
    _add_threads(table, "1: the verification scenes are one chunk each")
    table.set_defaults(handler=_table)

    presets = commands.add_parser("presets", help="the silo presets")
    presets.add_argument(
        "--toml", metavar="NAME",
        help='the full TOML of preset NAME, with units and allowed ranges (a scene of your own: '
             'extends = "NAME" and only the keys it changes; docs/silo.md)',
    )  # fmt: skip
    presets.set_defaults(handler=_presets)
    run = commands.add_parser("run", help="one silo run (fill, settle, discharge) to a run file")
    run.add_argument("scene", nargs="?", help="a preset (dem presets) or a scene TOML file")
    run.add_argument("--seed", type=non_negative_int, help="random seed (default 0)")
    run.add_argument("--out", help="run file (default runs/SCENE/seed_NNNN.h5)")
    _add_threads(run, "one a chunk")
    run.add_argument("--packing", help="settled packing file: used if present, else written")
    run.add_argument("--resume", metavar="FILE", help="continue the run in FILE")
    run.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(handler=_run)
    info = commands.add_parser("info", help="summary of a run file")
    info.add_argument("file")
    shown = info.add_mutually_exclusive_group()
    shown.add_argument("--json", action="store_true", help="one JSON object, every field")
    shown.add_argument("--scene", action="store_true", help="the run's scene as TOML")
    info.set_defaults(handler=_info)
    ensemble = commands.add_parser("ensemble", help="independent runs on dask.distributed")
    ensemble.add_argument("scenes", nargs="+", help="presets or scene files")
    ensemble.add_argument("--runs", type=positive_int, required=True, help="seeds per scene")
    ensemble.add_argument("--seed0", type=non_negative_int, default=0, help="first seed")
    where = ensemble.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, help="local worker processes")
    where.add_argument("--scheduler", help="address of a running dask scheduler")
    _add_threads(ensemble, "per run: the cores over the workers, 1 with --scheduler")
    ensemble.add_argument("--out", default="runs", help="output folder (default runs)")
    ensemble.add_argument(
        "--reuse-packing", action="store_true",
        help="one settled packing per seed for all the scenes (they must share the fill)",
    )  # fmt: skip
    ensemble.set_defaults(handler=_ensemble)
    analyze = commands.add_parser("analyze", help="the paper's figures and table from run files")
    analyze.add_argument("files", nargs="+", help="run files (any mix of outlets)")
    analyze.add_argument("--out", default="analysis", help="output folder (default analysis)")
    analyze.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the Eq. 3.1 test's subsamples"
    )
    analyze.add_argument("--json", action="store_true", help="print report.json to stdout")
    analyze.set_defaults(handler=_analyze)
    _add_track_commands(commands)
    reproduce = commands.add_parser("reproduce", help="the paper end to end: runs, report")
    reproduce.add_argument(
        "--scale",
        choices=("quick", "paper"),
        default="quick",
        help="quick (default, minutes) or paper (5000 grains, 20 runs)",
    )
    reproduce.add_argument("--runs", type=positive_int, help="runs per outlet (quick 10, paper 20)")
    where = reproduce.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, help="local worker processes")
    where.add_argument("--scheduler", help="address of a running dask scheduler")
    _add_threads(reproduce, "per run: the cores over the workers, 1 with --scheduler")
    reproduce.add_argument("--out", default="reproduction", help="output folder")
    reproduce.add_argument(
        "--no-sensitivity", action="store_true", help="skip the quick-scale sensitivity tables"
    )
    reproduce.set_defaults(handler=_reproduce)
    from .fidelity import FACTOR_NAMES

    study = commands.add_parser(
        "fidelity", help="what moves the exponents and the tails: factor by factor, paired runs"
    )
    study.add_argument("--scale", choices=("quick", "paper"), default="quick",
                       help="quick (default: 6 runs per level, outlet) or paper (20)")  # fmt: skip
    study.add_argument("--factor", action="append", choices=FACTOR_NAMES,
                       help="only this factor (repeatable; default: all)")  # fmt: skip
    study.add_argument("--runs", type=positive_int, help="runs per level and outlet")
    where = study.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, help="local worker processes")
    where.add_argument("--scheduler", help="address of a running dask scheduler")
    _add_threads(study, "per run: the cores over the workers, 1 with --scheduler")
    study.add_argument("--out", default="fidelity", help="output folder (default fidelity)")
    study.set_defaults(handler=_fidelity)
    from . import export, render  # their subcommands are theirs: parser, handler, help

    export.add_parser(commands)
    render.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Bad input (a usage error, :class:`BadInput`, any library :class:`InputError`) exits
    with 2, a run that left the trustworthy range (:class:`DEMError`) with 1; each with one
    line ``dem: <message>`` on stderr, no traceback. Any other exception is not bad input
    but a bug (or the environment's, e.g. a full disk): its traceback goes to stderr and the
    exit status is 1."""
    try:
        args = build_parser().parse_args(argv)
        status = args.handler(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return status
    except BrokenPipeError:  # the reader went away (dem info FILE | head): nothing to report
        # stdout's buffer would fail again at exit: point the descriptor at devnull
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a command the broken pipe had killed
    except InputError as error:
        return _fail(str(error))
    except DEMError as error:
        _fail(str(error))
        return 1
    except KeyboardInterrupt:  # a run saves its file and says so itself (RunInterrupted)
        _fail("interrupted (Ctrl-C)")
        return 130
    except Exception as error:  # a bug: show where, do not dress it up as bad input
        from .protocol import _caused_by_ctrl_c

        if _caused_by_ctrl_c(error):  # a library wrapped the KeyboardInterrupt
            _fail("interrupted (Ctrl-C)")
            return 130
        traceback.print_exc()
        _fail(f"unexpected {type(error).__name__} (the traceback above shows where)")
        return 1


if __name__ == "__main__":
    sys.exit(main())
