"""The HDF5 run file: one file per run, the unit of data (layout: ``docs/data-format.md``).

A run keeps its record in memory (a few MB even at the paper's scale) and writes the whole
file anew at every flush: into ``NAME.partial`` first, then ``os.replace`` onto ``NAME``.
HDF5 itself is not safe against a process killed in the middle of a write (its metadata can
be left inconsistent, the file unreadable); a rename is atomic, so at any moment the file on
disk is the complete record of the last flush, its checkpoint included. Nothing is pickled:
datasets are numeric arrays, the scene is TOML text, small state is JSON text.
"""

import json
import os
from pathlib import Path

import h5py
import numpy as np

from .checks import InputError

FORMAT = "silo-superstat run"
FORMAT_VERSION = 1


class RunRecord:
    """Attributes, appendable series and fixed arrays of one run, plus its checkpoint.

    ``series`` are datasets that grow along their first axis (exits, frames, observables);
    ``arrays`` are written once (the velocity-field grid); names are HDF5 paths such as
    ``"tracking/time"``. ``group_attrs`` holds attributes of groups (``"packing"``, ...).
    """

    def __init__(self, attrs: dict | None = None):
        self.attrs: dict = dict(attrs or {})
        self.series: dict[str, list[np.ndarray]] = {}
        self.arrays: dict[str, np.ndarray] = {}
        self.group_attrs: dict[str, dict] = {}
        self.checkpoint: dict[str, np.ndarray] | None = None
        self.checkpoint_attrs: dict = {}

    # -- building ---------------------------------------------------------------------
    def append(self, name: str, values) -> None:
        values = np.asarray(values)
        self.series.setdefault(name, []).append(values)

    def declare(self, name: str, shape_tail: tuple[int, ...] = (), dtype=np.float64) -> None:
        """An empty series, so that the file has the dataset even if nothing is appended."""
        if name not in self.series:
            self.series[name] = [np.empty((0, *shape_tail), dtype=dtype)]

    def column(self, name: str) -> np.ndarray:
        parts = self.series.get(name)
        if not parts:
            raise KeyError(f"run record: no series {name!r}")
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def lengths(self) -> dict[str, int]:
        return {name: sum(len(part) for part in parts) for name, parts in self.series.items()}

    def truncate(self, lengths: dict[str, int]) -> None:
        """Cut every series back to ``lengths`` (a checkpoint's); later series go."""
        for name in list(self.series):
            if name not in lengths:
                del self.series[name]
                continue
            self.series[name] = [self.column(name)[: lengths[name]]]

    # -- files ------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write the whole record to ``path`` atomically (see the module docstring)."""
        path = Path(path)
        partial = path.with_name(path.name + ".partial")
        with h5py.File(partial, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            for key, value in self.attrs.items():
                f.attrs[key] = _attr(value)
            for name, parts in self.series.items():
                data = np.concatenate(parts) if len(parts) > 1 else parts[0]
                f.create_dataset(name, data=data, maxshape=(None, *data.shape[1:]), chunks=True)
            for name, data in self.arrays.items():
                f.create_dataset(name, data=data)
            for group, attrs in self.group_attrs.items():
                g = f.require_group(group)
                for key, value in attrs.items():
                    g.attrs[key] = _attr(value)
            if self.checkpoint is not None:
                g = f.create_group("checkpoint")
                for name, data in self.checkpoint.items():
                    g.create_dataset(name, data=data)
                g.attrs["state"] = json.dumps(self.checkpoint_attrs)
            f.flush()
            os.fsync(f.id.get_vfd_handle())
        os.replace(partial, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "RunRecord":
        """The record of a run file (to resume it or to add to it)."""
        record = cls()
        with open_run(path) as f:
            record.attrs = {key: _python(value) for key, value in f.attrs.items()}
            record.attrs.pop("format"), record.attrs.pop("format_version")

            def visit(name, item):
                if name.startswith("checkpoint"):
                    return
                if isinstance(item, h5py.Dataset):
                    if item.maxshape and item.maxshape[0] is None:
                        record.series[name] = [item[()]]
                    else:
                        record.arrays[name] = item[()]
                elif item.attrs:
                    record.group_attrs[name] = {k: _python(v) for k, v in item.attrs.items()}

            f.visititems(visit)
            if "checkpoint" in f:
                g = f["checkpoint"]
                record.checkpoint = {name: g[name][()] for name in g}
                record.checkpoint_attrs = json.loads(g.attrs["state"])
        return record


def open_run(path: str | os.PathLike) -> h5py.File:
    """Open a run file read-only, checking that it is one (a clear error otherwise)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"run file {str(path)!r} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as error:
        raise InputError(f"run file {str(path)!r} is not an HDF5 file: {error}") from None
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise InputError(f"{str(path)!r} is not a silo run file (no format = {FORMAT!r})")
    if int(f.attrs.get("format_version", -1)) > FORMAT_VERSION:
        f.close()
        raise InputError(f"{str(path)!r} has a newer format version than this library reads")
    return f


def _attr(value):
    if value is None:
        return "null"
    if isinstance(value, dict | list | tuple) and not isinstance(value, np.ndarray):
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in value) and (
            not isinstance(value, dict)
        ):
            return np.asarray(value, dtype=float)
        return json.dumps(value)
    return value


def _python(value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if value == "null":
        return None
    return value
