"""Tables of tracks in trackpy's layout, in and out (``dem analyze-tracks``, ``dem tracks``).

In: CSV or Parquet files of detections (one row per particle per frame), each file one run
(or each value of a run column), through :meth:`Tracks.from_dataframe` into the report of
``dem analyze``, without the rows that need a silo. Out: the window tracks of a finished run
file as such a table. pandas (and pyarrow for Parquet) are the ``tracks`` extra.
"""

import contextlib
import dataclasses
import hashlib
import os
from pathlib import Path

import numpy as np

from .analysis import Tracks
from .analysis.dataframes import EXTRA, MissingExtra, _plain, pandas
from .analysis.report import OutletData, write_report
from .analysis.tracks import build_tracks
from .checks import InputError, choice, integer, positive, report_folder, same_file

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
        what = "is a folder, not a file" if path.is_dir() else "does not exist"
        raise InputError(f"table of tracks {str(path)!r} {what}")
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
    except BaseException as error:
        with contextlib.suppress(OSError):  # a name too long to make is too long to remove
            Path(temporary).unlink(missing_ok=True)
        if isinstance(error, OSError):  # a folder not writable, a full disk, /proc
            raise InputError(f"{path}: cannot write the table: {error}") from None
        raise
    return path


def join_runs(runs: list[Tracks]) -> Tracks:
    """One :class:`Tracks` of several tables (one or more runs each): runs numbered in the
    order of ``runs`` (a table's own runs kept apart), frame labels shifted so that they stay
    unique across tables."""
    shift, first, frames, run = 0, 0, [], []
    for tracks in runs:
        frames.append(tracks.frame - tracks.frame.min() + shift)
        shift = int(frames[-1].max()) + 1
        run.append(tracks.run + first)
        first = int(run[-1].max()) + 1
    lengths = np.concatenate([t.lengths for t in runs])
    return build_tracks(
        np.concatenate([t.positions for t in runs]),
        np.concatenate([[0], np.cumsum(lengths)]),
        np.concatenate(frames),
        np.concatenate([t.time for t in runs]),
        np.concatenate(run),
    )


def _mixed(values: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser, elementwise on uint64 (wrapping): every input bit moves about
    half the output bits, so that sums of mixed values tell multisets apart."""
    values = (values ^ (values >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    values = (values ^ (values >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return values ^ (values >> np.uint64(31))


def _run_digests(tracks: Tracks) -> dict[int, str]:
    """A digest of each run's tracks: of the sorted 64-bit hashes of its tracks (each of its
    length and its samples' positions, to the bit, and frames counted from the run's first,
    in order). Two copies of the same detections agree, whatever their file, row order,
    frame origin or particle labels; two different runs collide with odds of about one in
    2**64 per pair of tracks."""
    lengths = tracks.lengths
    codes, run_of_track = np.unique(tracks.run, return_inverse=True)
    first = np.full(codes.size, np.iinfo(np.int64).max)  # frames increase along a track
    np.minimum.at(first, run_of_track, tracks.frame[tracks.offsets[:-1]])
    frame = (tracks.frame - np.repeat(first[run_of_track], lengths)).astype(np.uint64)
    step = (np.arange(tracks.frame.size) - np.repeat(tracks.offsets[:-1], lengths)).astype(
        np.uint64
    )
    bits = np.ascontiguousarray(tracks.positions, dtype=np.float64).view(np.uint64)
    sample = _mixed(bits[:, 0] ^ _mixed(bits[:, 1] ^ _mixed(frame ^ _mixed(step))))
    summed = np.concatenate([[np.uint64(0)], np.cumsum(sample, dtype=np.uint64)])
    per_track = _mixed((summed[tracks.offsets[1:]] - summed[tracks.offsets[:-1]])
                       ^ _mixed(lengths.astype(np.uint64)))  # fmt: skip
    order = np.lexsort((per_track, run_of_track))
    bounds = np.searchsorted(run_of_track[order], np.arange(codes.size + 1))
    return {
        int(code): hashlib.sha256(per_track[order[bounds[k] : bounds[k + 1]]].tobytes()).hexdigest()
        for k, code in enumerate(codes.tolist())
    }


def analyze_tracks(paths: list[str | os.PathLike] | str | os.PathLike, out: str | os.PathLike,
                   *, diameter: float, fps: float | None = None, time: str | None = None,
                   x: str = "x", y: str = "y", frame: str = "frame", particle: str = "particle",
                   run: str | None = None, up: int = +1, seed: int = 0,
                   title: str = "", progress: bool = False) -> dict:  # fmt: skip
    """The report of ``dem analyze`` (figures, ``report.md``, ``report.json`` in ``out``)
    from tables of tracks in trackpy's layout, each file one run (``paths``: a list of
    files, or one); returns the JSON.

    ``diameter``: the grain diameter in the table's length unit (pixels): lengths are
    divided by it. ``up``: +1 if the ``y`` column points up, -1 if down (image rows). Times:
    ``fps`` (frames per second: t = frame / fps, in s) or ``time`` (a column of times, in
    its own unit), or neither (the frame is the only clock: no time-clock MSD). Rows that
    need a silo (flow rate, velocity stages, clogs, packing, contacts) are not made.
    ``run``: a column whose distinct values are separate runs (default: each file one run; a
    file with a column named ``run`` of more than one value is refused without it). A file
    that is another's (a copy, a link) or holds the same tracks as another run is refused:
    each run must count once, and so are two of ``x``, ``y``, ``frame``, ``particle``,
    ``time`` and ``run`` naming one column. ``progress``: the statistics' bar on stderr.
    """
    where = "analyze-tracks"
    if isinstance(paths, (str, os.PathLike)):  # one table, not its characters
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError(f"{where}: give at least one table of tracks")
    diameter = positive(where, "diameter", diameter)
    seed = integer(where, "seed", seed, 0)
    named = {"x": x, "y": y, "frame": frame, "particle": particle, "time": time, "run": run}
    given = [(option, column) for option, column in named.items() if column is not None]
    for k, (option, column) in enumerate(given):
        twice = [other for other, same in given[k + 1 :] if same == column]
        if twice:
            raise InputError(f"{where}: {option} and {twice[0]} name the same column "
                             f"{column!r}: each must be its own")  # fmt: skip
    if fps is not None and time is not None:
        raise InputError(f"{where}: give fps or a time column, not both")
    if fps is not None:
        fps = positive(where, "fps", fps)
    with report_folder(where, "out", out) as out:  # before reading and fitting
        tracks = _read_runs(paths, where, diameter=diameter, fps=fps, time=time, x=x, y=y,
                            frame=frame, particle=particle, run=run, up=up)  # fmt: skip
        time_unit = "s" if fps is not None else (None if time is None else f"unit of {time!r}")
        conversion = {"diameter": diameter, "up": up, "fps": fps, "time": time,
                      "columns": {"x": x, "y": y, "frame": frame, "particle": particle,
                                  "run": run}}  # fmt: skip
        source = {"files": [str(p) for p in paths], "conversion": conversion}
        data = OutletData(
            label="tracks", outlet_width=None, scene_name=None, scene_key=None,
            paper_case=None, summaries=None, tracks=tracks, resolution=None,
            time_unit=time_unit, source=source,
        )  # fmt: skip
        return write_report([data], out, seed=seed, progress=progress,
                            title=title or "Tracks: the paper's statistics")  # fmt: skip


def _read_runs(paths: list[Path], where: str, *, diameter: float, fps: float | None,
               run: str | None, **columns) -> Tracks:  # fmt: skip
    """Every table read and checked, as one :class:`Tracks` (:func:`join_runs`); a file
    given twice (or a link to it), a column ``run`` of several values without ``run``, or a
    run whose tracks are another's are refused."""
    runs, seen, digests = [], [], {}
    for path in paths:  # every file is read and checked before anything is written
        df = read_table(path)
        same = next((p for p in seen if same_file(p, path)), None)
        if same is not None:
            raise InputError(f"{where}: {same} and {path} are the same file: each run must "
                             "count once")  # fmt: skip
        seen.append(path)
        if run is None and "run" in df.columns and df["run"].nunique(dropna=False) > 1:
            raise InputError(
                f"{where}: {path} has a column 'run' with {df['run'].nunique(dropna=False)} "
                "values: give --run run to count each as a run (or drop the column if it "
                "is not one)"
            )
        try:
            tracks = Tracks.from_dataframe(df, length_unit=diameter, run=run, **columns)
        except InputError as error:
            raise type(error)(f"{path}: {error}") from None
        labels = None if run is None else np.unique(df[run].to_numpy())
        for code, digest in _run_digests(tracks).items():
            name = str(path) if labels is None else f"{path} (run {_plain(labels[code])!r})"
            if digest in digests:
                raise InputError(f"{where}: {name} holds the same tracks as {digests[digest]}: "
                                 "each run must count once")  # fmt: skip
            digests[digest] = name
        if fps is not None:
            tracks = dataclasses.replace(tracks, time=tracks.time / fps)
        runs.append(tracks)
    return join_runs(runs)


def export_tracks(run_file: str | os.PathLike, out: str | os.PathLike, kind: str) -> Path:
    """The window tracks of one finished run file as a table in trackpy's layout
    (:meth:`Tracks.to_dataframe`: x, y = z in d with y up, frame, particle, time in tau,
    run), CSV or Parquet; returns the path written. ``out`` must end in one of the
    :data:`SUFFIXES` of ``kind``, and must not be the run file."""
    from .export import require_folder, require_other_file
    from .runfile import read_run, tracks_from

    kind = choice("tracks", "kind", kind, ("csv", "parquet"))
    require_other_file(out, run_file, "tracks")
    out = require_folder(out, "tracks")
    if SUFFIXES.get(out.suffix.lower()) != kind:
        endings = " or ".join(s for s, k in SUFFIXES.items() if k == kind)
        raise InputError(f"tracks: --out {str(out)!r} must end in {endings} for --{kind}, got "
                         f"{out.suffix or 'no suffix'!r}")  # fmt: skip
    run = read_run(run_file)
    if run.tracking is None:
        raise InputError(f"{run_file}: no window tracks (status {run.summary.status}: the "
                         "discharge did not start)")  # fmt: skip
    if not run.summary.finished:
        raise InputError(
            f"{run_file}: the run is not finished (status {run.summary.status}): its tracks "
            "stop where it did, and dem analyze leaves such a run out (dem run --resume "
            "continues an interrupted one)"
        )
    return write_table(tracks_from([run.tracking]).to_dataframe(), out, kind)
