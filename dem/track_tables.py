"""Tables of tracks in trackpy's layout, in and out (``dem analyze-tracks``, ``dem tracks``).

In: CSV or Parquet files of detections (one row per particle per frame), each file one run,
through :meth:`Tracks.from_dataframe` into the report of ``dem analyze``, without the rows
that need a silo. Out: the window tracks of a run file as such a table. pandas (and pyarrow
for Parquet) are the ``tracks`` extra.
"""

import dataclasses
import os
from pathlib import Path

import numpy as np

from .analysis import Tracks
from .analysis.dataframes import EXTRA, MissingExtra, pandas
from .analysis.report import OutletData, write_report
from .analysis.tracks import build_tracks
from .checks import InputError, choice, positive

#: file suffixes read and written, and the format each means
SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}


def read_table(path: str | os.PathLike):
    """A CSV or Parquet file (by its suffix: .csv, .parquet, .pq) as a pandas DataFrame."""
    path = Path(path)
    pd = pandas("reading a table of tracks")
    kind = SUFFIXES.get(path.suffix.lower())
    if kind is None:
        raise InputError(f"{path}: a table of tracks must be .csv, .parquet or .pq, got "
                         f"{path.suffix or 'no suffix'!r}")  # fmt: skip
    if not path.is_file():
        raise InputError(f"table of tracks {str(path)!r} does not exist")
    try:
        if kind == "csv":
            return pd.read_csv(path)
        return pd.read_parquet(path)
    except ImportError:
        raise MissingExtra(f"{path}: reading Parquet needs pyarrow: {EXTRA}") from None
    except (ValueError, OSError, pd.errors.ParserError) as error:  # EmptyDataError too
        raise InputError(f"{path}: not a readable {kind} table: {error}") from None


def write_table(df, path: str | os.PathLike, kind: str) -> Path:
    """Write ``df`` as CSV or Parquet at ``path``, through a temporary file renamed onto it
    (a failed write leaves nothing); the folder must exist."""
    path = Path(path)
    kind = choice("write_table", "kind", kind, ("csv", "parquet"))
    if not path.parent.is_dir():
        raise InputError(f"{path}: its folder {str(path.parent)!r} does not exist")
    # a plain new file (mkstemp's would keep its owner-only mode after the rename)
    temporary = path.parent / f".{path.name}.{os.getpid()}.partial"
    try:
        if kind == "csv":
            df.to_csv(temporary, index=False)
        else:
            try:
                df.to_parquet(temporary, index=False)
            except ImportError:
                raise MissingExtra(f"{path}: writing Parquet needs pyarrow: {EXTRA}") from None
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def join_runs(runs: list[Tracks]) -> Tracks:
    """One :class:`Tracks` of several runs (one each): run index = position in ``runs``,
    frame labels shifted so that they stay unique across runs."""
    shift, frames = 0, []
    for tracks in runs:
        frames.append(tracks.frame - tracks.frame.min() + shift)
        shift = int(frames[-1].max()) + 1
    lengths = np.concatenate([t.lengths for t in runs])
    return build_tracks(
        np.concatenate([t.positions for t in runs]),
        np.concatenate([[0], np.cumsum(lengths)]),
        np.concatenate(frames),
        np.concatenate([t.time for t in runs]),
        np.concatenate([np.full(t.count, k) for k, t in enumerate(runs)]),
    )


def analyze_tracks(paths: list[str | os.PathLike], out: str | os.PathLike, *, diameter: float,
                   fps: float | None = None, time: str | None = None, x: str = "x",
                   y: str = "y", frame: str = "frame", particle: str = "particle",
                   up: int = +1, seed: int = 0, title: str = "") -> dict:  # fmt: skip
    """The report of ``dem analyze`` (figures, ``report.md``, ``report.json`` in ``out``)
    from tables of tracks in trackpy's layout, each file one run; returns the JSON.

    ``diameter``: the grain diameter in the table's length unit (pixels): lengths are
    divided by it. ``up``: +1 if the ``y`` column points up, -1 if down (image rows). Times:
    ``fps`` (frames per second: t = frame / fps, in s) or ``time`` (a column of times, in
    its own unit), or neither (the frame is the only clock: no time-clock MSD). Rows that
    need a silo (flow rate, velocity stages, clogs, packing, contacts) are not made.
    """
    where = "analyze-tracks"
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError(f"{where}: give at least one table of tracks")
    if len({p.resolve() for p in paths}) < len(paths):
        raise InputError(f"{where}: a file is given twice: each run must count once")
    diameter = positive(where, "diameter", diameter)
    if fps is not None and time is not None:
        raise InputError(f"{where}: give fps or a time column, not both")
    if fps is not None:
        fps = positive(where, "fps", fps)
    runs = []
    for path in paths:  # every file is read and checked before anything is written
        df = read_table(path)
        try:
            tracks = Tracks.from_dataframe(df, x=x, y=y, frame=frame, particle=particle,
                                           time=time, length_unit=diameter, up=up)  # fmt: skip
        except InputError as error:
            raise type(error)(f"{path}: {error}") from None
        if fps is not None:
            tracks = dataclasses.replace(tracks, time=tracks.time / fps)
        runs.append(tracks)
    tracks = join_runs(runs)
    time_unit = "s" if fps is not None else (None if time is None else f"unit of {time!r}")
    conversion = {"diameter": diameter, "up": up, "fps": fps, "time": time,
                  "columns": {"x": x, "y": y, "frame": frame, "particle": particle}}  # fmt: skip
    source = {"files": [str(p) for p in paths], "conversion": conversion}
    data = OutletData(
        label="tracks", outlet_width=None, scene_name=None, scene_key=None, paper_case=None,
        summaries=None, tracks=tracks, resolution=None, time_unit=time_unit, source=source,
    )  # fmt: skip
    return write_report([data], out, seed=seed,
                        title=title or "Tracks: the paper's statistics")  # fmt: skip


def export_tracks(run_file: str | os.PathLike, out: str | os.PathLike, kind: str) -> Path:
    """The window tracks of one run file as a table in trackpy's layout
    (:meth:`Tracks.to_dataframe`: x, y = z in d with y up, frame, particle, time in tau,
    run), CSV or Parquet; returns the path written."""
    from .runfile import read_run, tracks_from

    run = read_run(run_file)
    if run.tracking is None:
        raise InputError(f"{run_file}: no window tracks (status {run.summary.status}: the "
                         "discharge did not start)")  # fmt: skip
    return write_table(tracks_from([run.tracking]).to_dataframe(), out, kind)
