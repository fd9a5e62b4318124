"""Tracks to and from a table of detections in trackpy's layout (pandas; the ``tracks`` extra).

trackpy (and most particle-tracking codes) keep one row per detection: the particle's
position in the image (``x``, ``y``), its frame (``frame``, an integer) and, once linked, its
track label (``particle``). A particle missed in a frame and found again is one track with a
gap (trackpy's ``memory``); :class:`~dem.analysis.Tracks` keeps it so (the frame label of
each sample).

Units and axes: the analysis works in grain diameters with z pointing up. A table in pixels
with image rows counting down (the usual camera convention) is read with ``length_unit`` =
the grain diameter in pixels and ``up=-1``: ``x_d = x / length_unit``, ``z_d = up * y /
length_unit``. The origin stays the table's (every statistic here uses displacements or
differences of positions).
"""

import numpy as np

from ..checks import InputError, InputTypeError, choice, positive
from .tracks import Tracks, build_tracks

EXTRA = 'pip install "silo-superstat[tracks]"'


class MissingExtra(InputError, ImportError):
    """An optional dependency is not installed: the message names the extra to install (an
    :class:`InputError`, so the command line reports it in one line, and an ImportError)."""


def pandas(where: str):
    """The pandas module, or :class:`MissingExtra` naming the ``tracks`` extra."""
    try:
        import pandas
    except ImportError:
        raise MissingExtra(f"{where} needs pandas: {EXTRA}") from None
    return pandas


def tracks_from_dataframe(df, *, x: str = "x", y: str = "y", frame: str = "frame",
                          particle: str = "particle", run: str | None = None,
                          time: str | None = None, length_unit: float = 1.0,
                          up: int = +1) -> Tracks:  # fmt: skip
    """See :meth:`Tracks.from_dataframe`."""
    where = "Tracks.from_dataframe"
    pd = pandas(where)
    if not isinstance(df, pd.DataFrame):
        raise InputTypeError(f"{where}: df must be a pandas DataFrame, got {type(df).__name__}")
    length_unit = positive(where, "length_unit", length_unit)
    up = choice(where, "up", up, (1, -1))
    names = {"x": x, "y": y, "frame": frame, "particle": particle, "run": run, "time": time}
    unnamed = [key for key in ("x", "y", "frame", "particle") if names[key] is None]
    if unnamed:
        raise InputError(f"{where}: {unnamed[0]} must name a column of the table, got None")
    missing = [f"{key}={name!r}" for key, name in names.items()
               if name is not None and name not in df.columns]  # fmt: skip
    if missing:
        raise InputError(
            f"{where}: the table has no column {', '.join(missing)}; its columns are "
            f"{[str(c) for c in df.columns]}"
        )
    twice = [f"{key}={name!r}" for key, name in names.items()
             if name is not None and int(np.sum(df.columns == name)) > 1]  # fmt: skip
    if twice:
        raise InputError(f"{where}: the table has more than one column {', '.join(twice)}: "
                         "rename or drop the others")  # fmt: skip
    if len(df) == 0:
        raise InputError(f"{where}: the table has no rows")
    position = np.column_stack([_real(df[x], where, x), _real(df[y], where, y)])
    bad = ~np.isfinite(position)
    if np.any(bad):
        rows = np.flatnonzero(bad.any(axis=1))
        raise InputError(
            f"{where}: {rows.size} rows have a NaN or infinite position (columns {x!r}, "
            f"{y!r}), the first is row {_plain(df.index[rows[0]])!r}: drop them or fill them in"
        )
    local_frame = _frames(df[frame], where, frame)
    particle_code = _codes(df[particle], where, particle)
    run_code = np.zeros(len(df), dtype=np.int64) if run is None else _codes(df[run], where, run)
    order = np.lexsort((local_frame, particle_code, run_code))
    local_frame, particle_code, run_code = (a[order] for a in (local_frame, particle_code,
                                                               run_code))  # fmt: skip
    position = position[order]
    new_track = np.ones(order.size, dtype=bool)
    new_track[1:] = (particle_code[1:] != particle_code[:-1]) | (run_code[1:] != run_code[:-1])
    repeated = np.flatnonzero(~new_track[1:] & (local_frame[1:] == local_frame[:-1]))
    if repeated.size:
        row, value = (_plain(v) for v in (df.index[order[repeated[0]]],
                                          df[particle].iloc[order[repeated[0]]]))  # fmt: skip
        raise InputError(
            f"{where}: particle {value!r} appears twice in frame {local_frame[repeated[0]]} "
            f"(column {frame!r}, first at row {row!r}; {repeated.size} repeats in all): a "
            f"{particle!r} label must be unique within a frame (link the detections first)"
        )
    if time is None:
        sample_time = local_frame.astype(np.float64)
    else:
        sample_time = _real(df[time], where, time)[order]
        if not np.all(np.isfinite(sample_time)):
            raise InputError(f"{where}: the {time!r} column holds NaN or infinite times")
        step = np.diff(sample_time)[~new_track[1:]]
        if np.any(step <= 0):
            raise InputError(f"{where}: times ({time!r}) must increase with the frame along "
                             "every track")  # fmt: skip
    bounds = np.append(np.flatnonzero(new_track), order.size)
    lengths = np.diff(bounds)
    keep = np.repeat(lengths >= 2, lengths)  # one detection has no displacement
    if not np.any(keep):
        raise InputError(f"{where}: no particle is seen in two frames: nothing to track")
    steps = np.diff(local_frame)[~new_track[1:]]
    if not np.any(steps == 1):
        # every step a gap: no one-frame displacement, which every reading needs
        every = int(np.gcd.reduce(steps))
        raise InputError(
            f"{where}: no particle is seen in two consecutive frames (column {frame!r} steps "
            f"by {every} or more along every track): renumber the frames (frame // {every}, "
            "and divide fps by it) if every frame of the video was not kept"
        )
    lengths = lengths[lengths >= 2]
    local_frame, run_code, sample_time = local_frame[keep], run_code[keep], sample_time[keep]
    position = position[keep] / length_unit
    position[:, 1] *= up
    reach = float(np.max(np.abs(position)))
    if reach >= _LARGEST_LENGTH:
        raise InputError(
            f"{where}: positions reach {reach:.3g} grain diameters (x / length_unit), at most "
            f"{_LARGEST_LENGTH:g}: their squares (the MSD) leave float64; give length_unit "
            "(--diameter) in the table's length unit"
        )
    # frame labels unique across runs (as Tracks.from_arrays makes them)
    span, runs = int(local_frame.max()) + 1, int(run_code.max()) + 1
    if span * runs > np.iinfo(np.int64).max:
        raise InputError(
            f"{where}: frames up to {span - 1} over {runs} runs: the frame labels (frame + "
            f"(largest frame + 1) x run) leave int64: number the frames from 0"
        )
    label = local_frame + span * run_code
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    return build_tracks(position, offsets, label, sample_time, run_code[offsets[:-1]])


_LARGEST_LENGTH = 1e150  # grain diameters: squared displacements summed stay in float64


def _plain(value):
    """A numpy scalar as the Python value (its repr is what a user typed: 3, not np.int64(3))."""
    return value.item() if isinstance(value, np.generic) else value


def _real(column, where: str, name: str) -> np.ndarray:
    """A numeric column as float64, missing values (NaN, pandas' NA) as NaN."""
    pd = pandas(where)
    if (not pd.api.types.is_numeric_dtype(column) or pd.api.types.is_bool_dtype(column)
            or pd.api.types.is_complex_dtype(column)):  # fmt: skip
        raise InputError(f"{where}: column {name!r} must hold real numbers, got {column.dtype}")
    return column.to_numpy(dtype=np.float64, na_value=np.nan)


def _frames(column, where: str, name: str) -> np.ndarray:
    """Frame numbers as int64: integers (kept as they are), or floats with integer values
    below 2**53, where floats still count by one (a CSV column with a missing value is read
    as floats)."""
    pd = pandas(where)
    if pd.api.types.is_integer_dtype(column) and not column.isna().any():
        frames = column.to_numpy()
        if frames.dtype.kind == "u" and frames.max() > np.iinfo(np.int64).max:
            raise InputError(f"{where}: frames (column {name!r}) must be below 2**63, got "
                             f"{_plain(frames.max())}")  # fmt: skip
        frames = frames.astype(np.int64)
    else:
        integral = np.zeros(len(column), dtype=bool)  # a column of text: no frame is an integer
        if pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column):
            values = column.to_numpy(dtype=np.float64, na_value=np.nan)
            with np.errstate(invalid="ignore"):  # inf % 1: nan, and not an integer
                integral = np.isfinite(values) & (values % 1 == 0)
        if not np.all(integral):
            shown = _plain(column.iloc[int(np.argmin(integral))])
            raise InputError(f"{where}: frames (column {name!r}) must be integers, got "
                             f"{column.dtype} values such as {shown!r}")  # fmt: skip
        # the float's own precision: float32 counts by one only below 2**24 (pandas' and
        # pyarrow's extension types name their numpy dtype)
        bits = np.finfo(getattr(column.dtype, "numpy_dtype", column.dtype)).nmant + 1
        large = np.abs(values) >= 2.0**bits
        if np.any(large):
            raise InputError(
                f"{where}: frames (column {name!r}) held as floats ({column.dtype}) must be "
                f"below 2**{bits} in magnitude (where floats still count by one), got "
                f"{values[np.argmax(large)]:g}: store them as integers"
            )
        frames = values.astype(np.int64)
    if frames.min() < 0:
        raise InputError(f"{where}: frames (column {name!r}) must be >= 0, got {frames.min()}")
    return frames


def _codes(column, where: str, name: str) -> np.ndarray:
    """Labels (particles, runs: any comparable values) as integer codes in sorted order."""
    if column.isna().any():
        raise InputError(f"{where}: column {name!r} has missing labels (NaN): every row "
                         "needs one")  # fmt: skip
    try:
        _, codes = np.unique(column.to_numpy(), return_inverse=True)
    except TypeError:
        raise InputError(f"{where}: the labels of column {name!r} cannot be ordered "
                         "(mixed types?)") from None  # fmt: skip
    return codes.astype(np.int64).ravel()


def tracks_to_dataframe(tracks: Tracks):
    """See :meth:`Tracks.to_dataframe`."""
    pd = pandas("Tracks.to_dataframe")
    track = np.repeat(np.arange(tracks.count), tracks.lengths)
    return pd.DataFrame({
        "x": tracks.positions[:, 0], "y": tracks.positions[:, 1], "frame": tracks.frame,
        "particle": track, "time": tracks.time, "run": tracks.run[track],
    })  # fmt: skip
