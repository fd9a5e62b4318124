"""A numba DEM of 2D disks with the contact law of the silo paper (Eqs. 2.1-2.3)."""

from importlib.metadata import PackageNotFoundError, version

from .checks import InputError

try:
    __version__ = version("silo-superstat")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0+unknown"

__all__ = ["InputError"]
