"""A numba DEM of 2D disks with the contact law of the paper (Eqs. 2.1-2.3; docs/model.md).

The engine, in HOOMD-blue's shape: a :class:`State` of disks (built with :func:`disks`), a
:class:`ContactLaw`, a :class:`Simulation` that integrates them under gravity and calls its
:class:`Writer` objects on schedule, and :class:`DEMError` when a run leaves the range where
the integration can be trusted. The paper's silo: a :class:`SiloScene`, run by
:class:`SiloRun` into a run file that :func:`read_run` reads (:func:`read_summary`: its
summary only; :func:`open_run`: the raw HDF5 file; docs/dem.md, docs/silo.md).

Each name is imported on first use, so ``import dem`` alone loads neither numba nor h5py.

Shared cores: OpenMP's wait policy (spinning or sleeping between the chunked step's two
parallel regions) is chosen from the machine's load when :mod:`superstat` is imported, which
every dem module does first (superstat's docstring, docs/performance.md).
"""

import importlib

# Each public name and the module that defines it: the one place to change when a name moves.
_EXPORTS = {
    "State": "dem.state",
    "disks": "dem.state",
    "ContactLaw": "dem.contact",
    "Simulation": "dem.simulation",
    "Writer": "dem.simulation",
    "DEMError": "dem.simulation",
    "SiloScene": "dem.scenes.silo",
    "SiloRun": "dem.protocol",
    "open_run": "dem.runfile",
    "read_run": "dem.runfile",
    "read_summary": "dem.runfile",
    "InputError": "superstat._checks",
}

__all__ = list(_EXPORTS)


def _version() -> str:
    # looked up on first use: importlib.metadata costs a Ctrl-C-able moment at every start
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("silo-superstat")
    except PackageNotFoundError:  # running from a source tree that was not installed
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'dem' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
