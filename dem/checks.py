"""Argument checks of the public entry points: those of :mod:`superstat._checks`, shared by
the three packages. Each error names the parameter (``where: name ...``), what it accepts and
what it got; wrong types raise :class:`InputTypeError` (a TypeError), wrong values
:class:`InputError` (a ValueError); both are InputError. :func:`output_folder` checks where
results will go, before any compute; :func:`report_folder` also takes back the folders it
made when the work fails; :func:`same_file` tells whether two paths name one file."""

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from superstat._checks import (
    InputError,
    InputTypeError,
    bool_array,
    choice,
    finite,
    flag,
    in_range,
    integer,
    non_negative,
    positive,
    real,
    real_array,
    real_values,
)

__all__ = [
    "InputError",
    "InputTypeError",
    "bool_array",
    "choice",
    "finite",
    "flag",
    "in_range",
    "integer",
    "non_negative",
    "output_folder",
    "positive",
    "real",
    "real_array",
    "real_values",
    "report_folder",
    "same_file",
]


def output_folder(where: str, name: str, value: str | os.PathLike) -> Path:
    """The folder ``value``, made if missing, into which a file can be written: checked
    before the work whose results go there (:class:`InputError` naming ``name`` and the
    operating system's reason otherwise)."""
    folder = Path(value)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{where}: {name} = {str(folder)!r} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise InputError(
            f"{where}: {name} = {str(folder)!r} cannot be an output folder: "
            f"{error.strerror or error}"
        ) from None
    return folder


@contextmanager
def report_folder(where: str, name: str, value: str | os.PathLike) -> Iterator[Path]:
    """:func:`output_folder` for work that writes its results only at its end (a report):
    if the block fails, the folders made for it are removed again while they are empty, so
    a refused input leaves nothing behind; a folder that holds anything is kept."""
    # absolute and normalised: "x/../out" makes no x, and a block that changes the working
    # folder does not move what is taken back
    folder = Path(os.path.abspath(value))
    missing = [p for p in (folder, *folder.parents) if not os.path.exists(p)]  # leaf first
    try:
        yield output_folder(where, name, folder)
    except BaseException:
        for made in missing:
            if not os.path.isdir(made):  # never made (the failure came first)
                continue
            try:
                made.rmdir()
            except OSError:  # not empty (or not ours to remove): kept, and its parents too
                break
        raise


def same_file(first: str | os.PathLike, second: str | os.PathLike) -> bool:
    """Whether two paths name one file: the same path, or a symbolic or hard link to it.
    A path that does not exist is the other only if both resolve to the same place."""
    first, second = Path(first), Path(second)
    if first.resolve() == second.resolve():
        return True
    try:
        return os.path.samefile(first, second)
    except OSError:  # one of them does not exist
        return False
