"""Argument checks of the public entry points: those of :mod:`superstat._checks`, shared by
the three packages. Each error names the parameter (``where: name ...``), what it accepts and
what it got; wrong types raise :class:`InputTypeError` (a TypeError), wrong values
:class:`InputError` (a ValueError); both are InputError. :func:`output_folder` checks where
results will go, before any compute."""

import os
import tempfile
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
