"""``dem export``: a run file's snapshots (:func:`dem.runfile.read_snapshots`) as frames for
the tools granular people use: extended XYZ (text; OVITO, ASE) and GSD (HOOMD's binary
format; OVITO, freud, ``gsd.hoomd``; the optional extra ``pip install ".[frames]"``).

Both carry every disk of every exported snapshot with the run's float32 values unchanged:
position (z = 0 in the plane), velocity, spin, diameter, the fixed flag, the grain id and its
contact count; lengths in d, velocities in sqrt(g d), time in tau. A file is written under a
temporary name beside the target and renamed onto it, so a failure leaves no partial file.
"""

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .checks import InputError, integer, same_file
from .runfile import Snapshots, read_snapshots

FORMATS = ("xyz", "gsd")
#: the file names each format takes (OVITO and ASE pick the reader by the suffix)
SUFFIXES = {"xyz": (".xyz", ".extxyz"), "gsd": (".gsd",)}
#: GSD particle types, by the fixed flag
GSD_TYPES = ["grain", "fixed"]


def _frames(snapshots: Snapshots, every: int) -> range:
    return range(0, snapshots.frames, integer("export", "every", every, 1))


def require_folder(out: str | os.PathLike, what: str) -> Path:
    """``out`` as a Path; :class:`InputError` if its folder does not exist or it is a
    folder itself."""
    out = Path(out)
    if not out.parent.is_dir():
        raise InputError(f"{what}: the folder of --out {str(out)!r} does not exist")
    if out.is_dir():
        raise InputError(f"{what}: --out {str(out)!r} is a folder, not a file")
    return out


def require_other_file(out: str | os.PathLike, source: str | os.PathLike, what: str) -> None:
    """:class:`InputError` if ``out`` is the input file ``source`` (the same path, or a link
    to the same file), or any other run file: the output would replace a simulation."""
    if same_file(out, source):
        raise InputError(f"{what}: --out {str(out)!r} is the input file {str(source)!r}: "
                         "writing it would replace the run file")  # fmt: skip
    if _is_run_file(out):
        raise InputError(f"{what}: --out {str(out)!r} is a run file: writing it would replace "
                         "that simulation (name another file)")  # fmt: skip


def _is_run_file(path: str | os.PathLike) -> bool:
    import h5py

    from .runfile import FORMAT

    if not Path(path).is_file():
        return False
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == FORMAT
    except OSError:  # not HDF5
        return False


@contextmanager
def atomic_output(out: str | os.PathLike, what: str) -> Iterator[Path]:
    """A temporary path beside ``out`` (same suffix, so writers that go by the name pick the
    right format); renamed onto ``out`` when the block succeeds, removed when it fails.
    :class:`InputError` if ``out``'s folder does not exist."""
    out = require_folder(out, what)
    partial = out.with_name(f".{out.stem}.partial{out.suffix}")
    try:
        yield partial
        os.replace(partial, out)
    finally:
        partial.unlink(missing_ok=True)


def _f32(values: np.ndarray) -> list[str]:
    """float32 values as text that reads back to the same float32 (9 significant digits
    identify every float32)."""
    return [f"{v:.9g}" for v in np.asarray(values, dtype=np.float32).astype(np.float64)]


def write_xyz(snapshots: Snapshots, path: str | os.PathLike, every: int = 1) -> int:
    """Extended XYZ, one block per exported snapshot; returns the number of frames.

    Columns (the comment line's ``Properties``): ``pos:R:3`` (x, z, 0), ``velo:R:3``,
    ``spin:R:1``, ``radius:R:1`` (half the diameter: OVITO's name), ``fixed:I:1``, ``id:I:1``,
    ``contacts:I:1``; ``Time`` (tau) and ``top_drop`` (d) per frame. No species column:
    grains are not atoms (ASE reads them as element X)."""
    frames = _frames(snapshots, every)
    properties = "pos:R:3:velo:R:3:spin:R:1:radius:R:1:fixed:I:1:id:I:1:contacts:I:1"
    with open(path, "w", encoding="ascii") as f:
        for k in frames:
            rows = snapshots.frame(k)
            p, v = snapshots.position[rows], snapshots.velocity[rows]
            columns = [
                _f32(p[:, 0]), _f32(p[:, 1]), ["0"] * p.shape[0], _f32(v[:, 0]), _f32(v[:, 1]),
                ["0"] * p.shape[0], _f32(snapshots.spin[rows]),
                _f32(0.5 * snapshots.diameter[rows]),
                [str(int(b)) for b in snapshots.fixed[rows]],
                [str(int(i)) for i in snapshots.id[rows]],
                [str(int(c)) for c in snapshots.contacts[rows]],
            ]  # fmt: skip
            f.write(f"{p.shape[0]}\n")
            f.write(
                f"Properties={properties} Time={snapshots.time[k]:.17g} "
                f'top_drop={snapshots.top_drop[k]:.17g} pbc="F F F"\n'
            )
            f.writelines(" ".join(row) + "\n" for row in zip(*columns, strict=True))
    return len(frames)


def write_gsd(snapshots: Snapshots, path: str | os.PathLike, every: int = 1) -> int:
    """GSD (HOOMD schema), one frame per exported snapshot; returns the number of frames.

    ``particles/position`` and ``velocity`` (z = 0), ``diameter``, ``typeid`` (0 grain,
    1 fixed; types ``grain``, ``fixed``); ``configuration/step`` the step count
    (time / dt), ``dimensions`` 2, a box centred on the origin wide enough to hold every
    position unshifted (so positions are the run's to the bit). The rest under ``log/``:
    ``particles/id``, ``particles/spin``, ``particles/contacts``, ``time``, ``top_drop``."""
    gsd_hoomd = _gsd()
    frames = _frames(snapshots, every)
    dt = snapshots.scene.integration.dt
    # HOOMD's box is centred on the origin: wide enough that every stored position is inside
    box = [2.0 * float(np.max(np.abs(snapshots.position[:, c]))) + 2.0 for c in (0, 1)]
    with gsd_hoomd.open(str(path), mode="w") as f:
        for k in frames:
            rows = snapshots.frame(k)
            n = rows.stop - rows.start
            frame = gsd_hoomd.Frame()
            frame.configuration.step = round(float(snapshots.time[k]) / dt)
            frame.configuration.dimensions = 2
            frame.configuration.box = [box[0], box[1], 0.0, 0.0, 0.0, 0.0]
            frame.particles.N = n
            frame.particles.types = GSD_TYPES
            frame.particles.typeid = snapshots.fixed[rows].astype(np.uint32)
            frame.particles.position = _plane(snapshots.position[rows])
            frame.particles.velocity = _plane(snapshots.velocity[rows])
            frame.particles.diameter = snapshots.diameter[rows]
            frame.log = {
                "particles/id": snapshots.id[rows], "particles/spin": snapshots.spin[rows],
                "particles/contacts": snapshots.contacts[rows],
                "time": np.array([snapshots.time[k]]),
                "top_drop": np.array([snapshots.top_drop[k]]),
            }  # fmt: skip
            f.append(frame)
    return len(frames)


def _plane(values: np.ndarray) -> np.ndarray:
    out = np.zeros((values.shape[0], 3), dtype=np.float32)
    out[:, :2] = values
    return out


def _gsd():
    try:
        import gsd.hoomd
    except ImportError:
        raise InputError(
            'export: GSD needs the gsd package: pip install ".[frames]" (or use --format xyz)'
        ) from None
    return gsd.hoomd


WRITERS: dict[str, Callable[[Snapshots, Path, int], int]] = {"xyz": write_xyz, "gsd": write_gsd}


def export(runfile: str | os.PathLike, out: str | os.PathLike, fmt: str, every: int = 1) -> int:
    """Write the snapshots of ``runfile`` to ``out`` in ``fmt`` (:data:`FORMATS`), every
    ``every``-th one; returns the number of frames written."""
    if fmt not in WRITERS:
        raise InputError(f"export: format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt == "gsd":
        _gsd()  # the missing extra is named before any work
    require_other_file(out, runfile, "export")
    suffixes = SUFFIXES[fmt]
    if Path(out).suffix.lower() not in suffixes:
        raise InputError(f"export: --out {str(out)!r} must end in {' or '.join(suffixes)} for "
                         f"format {fmt} (its readers go by the name)")  # fmt: skip
    require_folder(out, "export")
    snapshots = read_snapshots(runfile)
    _frames(snapshots, every)
    with atomic_output(out, "export") as partial:
        return WRITERS[fmt](snapshots, partial, every)


def add_parser(commands) -> None:
    """The ``dem export`` subcommand (its own parser, handler and help)."""
    from .cli import positive_int

    parser = commands.add_parser(
        "export", help="a run's snapshots as extended XYZ or GSD frames (OVITO, ASE, HOOMD)"
    )
    parser.add_argument("runfile", help="a run file with snapshots")
    parser.add_argument("--format", dest="fmt", required=True,
                        help=f"one of {', '.join(FORMATS)}")  # fmt: skip
    parser.add_argument("--out", required=True,
                        help="output file: .xyz or .extxyz, .gsd; not a run file")  # fmt: skip
    parser.add_argument("--every", type=positive_int, default=1,
                        help="every N-th snapshot (default 1: all)")  # fmt: skip
    parser.set_defaults(handler=_command)


def _command(args) -> int:
    frames = export(args.runfile, args.out, args.fmt, args.every)
    print(f"{args.out}: {frames} frames ({args.fmt}, {Path(args.out).stat().st_size} bytes)")
    return 0
