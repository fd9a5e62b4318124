"""The public names of ``dem`` and ``dem.scenes``, and the user's scene of docs/dem.md run as
written there, against free fall and the static balance of a resting stack."""

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dem
import dem.scenes

ROOT = Path(__file__).parents[1]
HEAVY = ("numba", "h5py", "matplotlib", "dask", "distributed", "scipy")


def test_import_dem_loads_no_heavy_module():
    code = f"import sys, dem; print([m for m in {HEAVY!r} if m in sys.modules])"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"


def test_every_exported_name_resolves_to_its_defining_module():
    assert set(dem.__all__) == {
        "State", "disks", "ContactLaw", "Simulation", "Writer", "DEMError", "SiloScene",
        "SiloRun", "open_run", "read_run", "read_summary", "InputError",
    }  # fmt: skip
    for name in dem.__all__:
        value = getattr(dem, name)
        assert value.__module__ == dem._EXPORTS[name], name
        assert value.__name__ == name
        assert name in dir(dem)
    namespace = {}
    exec("from dem import *", namespace)
    assert {name for name in namespace if not name.startswith("__")} == set(dem.__all__)


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'Simulaton'"):
        dem.Simulaton  # noqa: B018


def test_scenes_exports_the_silo_scene_api():
    from dem.scenes import silo

    assert dem.scenes.__all__ == ["PRESETS", "SiloScene", "load_scene"]
    assert dem.scenes.SiloScene is silo.SiloScene is dem.SiloScene
    assert dem.scenes.PRESETS is silo.PRESETS
    assert dem.scenes.load_scene("paper-3.8d").silo.outlet_width == 3.8


def _docs_scene() -> str:
    text = (ROOT / "docs" / "dem.md").read_text()
    match = re.search(r"## A scene of your own\n.*?```python\n(.*?)```", text, re.DOTALL)
    assert match, "docs/dem.md has no python block under '## A scene of your own'"
    return match.group(1)


def test_the_docs_scene_falls_freely_then_rests_on_the_floor(one_numba_thread):
    namespace = {}
    exec(compile(_docs_scene(), "docs/dem.md", "exec"), namespace)
    simulation, heights = namespace["simulation"], np.array(namespace["heights"])
    state = simulation.state
    mobile = ~state.fixed
    n = int(mobile.sum())
    assert n == 10 and state.time == pytest.approx(5.0)

    # Free fall until the lowest row (centres at z = 2) meets the floor's hollows at
    # sqrt(3)/2: velocity Verlet is exact for a constant force, so z(t) = z0 - t^2/2.
    t, z = heights[:, 0], heights[:, 1]
    np.testing.assert_array_equal(t, 100 * np.arange(401) * 1.25e-4)  # steps 0, 100 .. 40 000
    free = t < math.sqrt(2.0 * (2.0 - math.sqrt(3.0) / 2.0))
    assert free.sum() > 100
    z0 = np.mean([2.0 + 1.5 * k for k in range(4) for _ in range(4 - k)])
    np.testing.assert_allclose(z[free], z0 - t[free] ** 2 / 2, rtol=0, atol=1e-12)

    # At rest (no kinetic energy left to speak of) the floor carries the stack's weight, and
    # the stack is the triangular lattice on the floor's hollows, less the Hertz compression
    # of Eq. 2.1 (xi = (F/k_n)^(2/3) < 0.006 d for the largest load, 4 m g).
    assert state.kinetic_energy() < 1e-6
    floor_force = state.forces[state.fixed].sum(axis=0)
    np.testing.assert_allclose(floor_force, [0.0, -n], rtol=0, atol=1e-4 * n)
    lattice = np.array(
        [[j - 1.5 + k / 2, (k + 1) * math.sqrt(3.0) / 2] for k in range(4) for j in range(4 - k)]
    )
    order = np.argsort(state.ids[mobile])  # ids are the stack's order; rows are re-sorted
    np.testing.assert_allclose(state.positions[mobile][order], lattice, rtol=0, atol=0.02)
