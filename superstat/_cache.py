"""A per-user disk cache of float arrays (.npy, never pickled), safe with concurrent writers.

The directory is ``$SUPERSTAT_CACHE_DIR`` when set (tests point it at a temporary folder),
else the platform's user cache folder: ``%LOCALAPPDATA%\\superstat\\Cache`` on Windows,
``~/Library/Caches/superstat`` on macOS, ``$XDG_CACHE_HOME/superstat`` (default
``~/.cache/superstat``) elsewhere. A file is written to a temporary name in the same folder and
moved into place with ``os.replace`` (atomic), so a reader sees a whole file or none; two
processes computing the same entry both write the same content and the last move wins.
"""

import os
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

ENVIRONMENT_VARIABLE = "SUPERSTAT_CACHE_DIR"


def cache_directory() -> Path:
    """Where cached arrays live (module docstring); not created here."""
    override = os.environ.get(ENVIRONMENT_VARIABLE)
    if override:
        return Path(override)
    home = Path.home()
    if sys.platform == "win32":
        return (
            Path(os.environ.get("LOCALAPPDATA") or home / "AppData" / "Local")
            / "superstat"
            / "Cache"
        )
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "superstat"
    return Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache") / "superstat"


def load(name: str) -> np.ndarray | None:
    """The float64 array stored under ``name``, or None when absent or unreadable.

    ``allow_pickle=False``: a file holding Python objects is refused, never executed.
    """
    path = cache_directory() / name
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    return array if array.dtype == np.float64 else None


def store(name: str, array: np.ndarray) -> None:
    """Write ``array`` under ``name`` atomically; a cache that cannot be written only warns."""
    folder = cache_directory()
    temporary = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
        with os.fdopen(handle, "wb") as file:
            np.save(file, np.ascontiguousarray(array, dtype=np.float64), allow_pickle=False)
        os.replace(temporary, folder / name)
        temporary = None
    except OSError as error:
        warnings.warn(
            f"superstat: could not write the cache file {folder / name} ({error}); set "
            f"{ENVIRONMENT_VARIABLE} to a writable folder to keep results between sessions",
            RuntimeWarning,
            stacklevel=3,
        )
    finally:
        if temporary is not None:
            Path(temporary).unlink(missing_ok=True)
