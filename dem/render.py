"""``dem render``: a run's snapshots drawn as disks at true size (matplotlib), one frame as a
PNG or all of them as an animation (matplotlib's movie writers): MP4 through ffmpeg, GIF through
Pillow. Mobile grains are coloured by speed, v_z, id or contact count with a colour bar in
units of the model (d = m = g = 1: velocities in sqrt(g d)); fixed disks (walls, floor) are
grey; the tracking window is outlined; the title gives the time since the opening and the
top's drop. The output is written under a temporary name and renamed (no partial file).
"""

import os
import shutil
import time
from dataclasses import dataclass
from numbers import Integral
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from .analysis.report.figures import disk_axes, draw_disks
from .checks import InputError, integer
from .export import atomic_output, require_folder, require_other_file
from .runfile import Snapshots, read_snapshots

#: --colour: the label of the colour bar (with units) and the colour map
COLOURS = {
    "speed": ("speed |v| (sqrt(g d))", "viridis"),
    "vz": ("v_z (sqrt(g d))", "viridis"),
    "id": ("grain id", "turbo"),
    "contacts": ("contacts", "viridis"),
}
SUFFIXES = (".png", ".gif", ".mp4")
FPS = 10  # animation frames per second
DPI = 100


@dataclass(frozen=True)
class Rendered:
    """What :func:`render` wrote: the file, its frames, the writer, seconds (wall clock and
    this process's CPU), bytes."""

    path: Path
    frames: int
    writer: str  # "png", "pillow" or "ffmpeg"
    seconds: float
    size: int
    cpu_seconds: float


def _values(snapshots: Snapshots, rows: slice, colour: str) -> np.ndarray:
    if colour == "speed":
        return np.hypot(*snapshots.velocity[rows].T)
    if colour == "vz":
        return snapshots.velocity[rows, 1]
    if colour == "id":
        return snapshots.id[rows]
    return snapshots.contacts[rows]


def _norm(snapshots: Snapshots, colour: str, frames: range):
    """One colour scale for every frame drawn (so colours compare across an animation)."""
    from matplotlib.colors import Normalize

    rows = [snapshots.frame(k) for k in frames]
    # the scale is set by the grains still in the silo: those that left fall freely
    inside = np.concatenate([~snapshots.fixed[r] & (snapshots.position[r, 1] > -0.5)
                             for r in rows])  # fmt: skip
    values = np.concatenate([_values(snapshots, r, colour) for r in rows])[inside]
    if colour == "id":
        return Normalize(0, max(1, int(snapshots.id.max()))), "neither"
    if colour == "contacts":
        return Normalize(0, 6), "max" if values.size and values.max() > 6 else "neither"
    # the outlet's jet would wash out the rest: the scale ends at the 99th percentile
    limit = float(np.percentile(np.abs(values), 99)) if values.size else 1.0
    limit = limit if limit > 0 else 1.0
    if colour == "speed":
        return Normalize(0.0, limit), "max"
    return Normalize(-limit, 0.0), "both"  # the grains fall: v_z <= 0 but for a few bounces


def writer_for(out: Path) -> str:
    """``png``, ``pillow`` (GIF) or ``ffmpeg`` (MP4) for the output's suffix;
    :class:`InputError` for another suffix or an MP4 without ffmpeg on PATH."""
    suffix = out.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"render: --out must end in {', '.join(SUFFIXES)}, got {str(out)!r}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise InputError(
            "render: .mp4 needs ffmpeg, which is not on PATH: install it, or write a .gif "
            "(Pillow) instead"
        )
    return {".png": "png", ".gif": "pillow", ".mp4": "ffmpeg"}[suffix]


def render(runfile: str | os.PathLike, out: str | os.PathLike, *, colour: str = "speed",
           every: int = 1, frame: int | None = None, progress: bool = False,
           max_frames: int | None = None, dpi: int = DPI) -> Rendered:  # fmt: skip
    """Draw the snapshots of ``runfile`` into ``out`` (.png: one frame, ``frame``, default
    the middle one; .gif/.mp4: every ``every``-th snapshot, at most ``max_frames`` of them
    evenly spaced when given); ``dpi`` sets the size in pixels. ``progress``: a bar over the
    frames."""
    out = require_folder(out, "render")
    writer = writer_for(out)
    require_other_file(out, runfile, "render")
    if writer == "png" and every != 1:
        raise InputError("render: every applies to animations (.gif, .mp4), not to a .png")
    if writer != "png" and frame is not None:
        raise InputError("render: frame applies to a .png, not to an animation (.gif, .mp4)")
    if colour not in COLOURS:
        raise InputError(f"render: colour must be one of {', '.join(COLOURS)}, got {colour!r}")
    every = integer("render", "every", every, 1)  # numpy integers too
    snapshots = read_snapshots(runfile)
    if writer == "png":
        k = snapshots.frames // 2 if frame is None else frame
        if isinstance(k, bool) or not isinstance(k, Integral) or not 0 <= k < snapshots.frames:
            raise InputError(f"render: frame must be in [0, {snapshots.frames - 1}], got {k!r}")
        frames = range(int(k), int(k) + 1)
    else:
        frames = range(0, snapshots.frames, every)
        if max_frames is not None and len(frames) > max_frames:
            frames = range(0, snapshots.frames, -(-snapshots.frames // max_frames))
    started, cpu_started = time.perf_counter(), time.process_time()
    plt = _pyplot()
    fig, ax, bar_ax = _figure(plt, snapshots)
    norm, extend = _norm(snapshots, colour, frames)
    label, cmap = COLOURS[colour]
    from matplotlib.cm import ScalarMappable

    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=bar_ax, label=label, extend=extend)
    scene = snapshots.scene

    def draw(k: int) -> None:
        for artist in [*ax.collections]:
            artist.remove()
        rows = snapshots.frame(k)
        draw_disks(ax, snapshots.position[rows], snapshots.diameter[rows],
                   snapshots.fixed[rows], _values(snapshots, rows, colour), cmap, norm)  # fmt: skip
        ax.set_title(f"{scene.name}, D = {scene.silo.outlet_width:g} d: t = "
                     f"{snapshots.time[k]:.2f} tau, top drop {snapshots.top_drop[k]:.2f} d",
                     fontsize=8)  # fmt: skip

    with atomic_output(out, "render") as partial:
        if writer == "png":
            draw(frames[0])
            fig.savefig(partial, dpi=dpi)
        else:
            import matplotlib
            from matplotlib.animation import FFMpegWriter, PillowWriter
            from matplotlib.colors import to_rgba

            movie = FFMpegWriter(fps=FPS) if writer == "ffmpeg" else PillowWriter(fps=FPS)
            grab = {}
            if writer == "ffmpeg":  # an MP4 has no alpha: over white, as Animation.save does
                face = matplotlib.rcParams["savefig.facecolor"]
                *rgb, alpha = to_rgba(fig.get_facecolor() if face == "auto" else face)
                grab = {"facecolor": tuple(1.0 - alpha + alpha * c for c in rgb),
                        "transparent": False}  # fmt: skip
            # the writer's own loop: FuncAnimation.save draws every frame twice (once to
            # show it, once to grab it), half of an animation's time
            with movie.saving(fig, partial, dpi):
                for k in tqdm(frames, unit="frame", desc=f"render ({writer})",
                              disable=not progress):  # fmt: skip
                    draw(k)
                    movie.grab_frame(**grab)
    plt.close(fig)
    seconds, cpu_seconds = time.perf_counter() - started, time.process_time() - cpu_started
    return Rendered(out, len(frames), writer, seconds, out.stat().st_size, cpu_seconds)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure(plt, snapshots: Snapshots):
    """A figure framing the silo from below the floor (falling grains) to above the pile."""
    scene = snapshots.scene
    first = snapshots.frame(0)
    mobile = ~snapshots.fixed[first]
    top = float(snapshots.position[first][mobile, 1].max()) + 2.0 if mobile.any() else 10.0
    return disk_axes(plt, scene.silo.silo_width, top, snapshots.window, bottom=-6.0)


def add_parser(commands) -> None:
    """The ``dem render`` subcommand (its own parser, handler and help)."""
    from .cli import non_negative_int, positive_int

    parser = commands.add_parser(
        "render", help="a run drawn as disks: one frame (.png) or an animation (.gif, .mp4)"
    )
    parser.add_argument("runfile", help="a run file with snapshots")
    parser.add_argument("--out", required=True, help="FILE.png, FILE.gif (Pillow) or "
                        "FILE.mp4 (ffmpeg)")  # fmt: skip
    parser.add_argument("--colour", default="speed",
                        help=f"colour of the mobile grains: {', '.join(COLOURS)} "
                             "(default speed)")  # fmt: skip
    parser.add_argument("--every", type=positive_int, default=1,
                        help="animations: every N-th snapshot (default 1)")  # fmt: skip
    parser.add_argument(
        "--frame", type=non_negative_int, help=".png: the snapshot to draw (default the middle one)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=_command)


def _command(args) -> int:
    result = render(args.runfile, args.out, colour=args.colour, every=args.every,
                    frame=args.frame, progress=not args.quiet)  # fmt: skip
    print(f"{result.path}: {result.frames} frames, {result.writer}, {result.seconds:.1f} s, "
          f"{result.size} bytes")  # fmt: skip
    return 0
