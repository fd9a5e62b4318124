"""Polydisperse grains (a scene option for the fidelity study): the scene's checks, the fill's
random stream, the packing measures with unequal disks, and a polydisperse run."""

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem.checks import InputError
from dem.measure.structure import packing_report
from dem.protocol import SiloRun
from dem.scenes.silo import PRESETS, SiloScene, lattice_grains, load_scene
from dem.state import State

TINY = Path(__file__).parent / "data" / "tiny_silo.toml"


@pytest.mark.parametrize("value", [-0.01, 0.5, 0.7, math.nan])
def test_polydispersity_outside_its_range_is_refused(value):
    with pytest.raises(InputError, match=r"polydispersity .*\[0, 0\.5\)"):
        PRESETS["quick-11d"].replace(polydispersity=value)


def test_the_lattice_must_hold_the_largest_grain():
    with pytest.raises(InputError, match=r"lattice_spacing = 1.2 must be >= 1 \+ polydispersity"):
        PRESETS["quick-11d"].replace(polydispersity=0.3)
    scene = PRESETS["quick-11d"].replace(polydispersity=0.3, lattice_spacing=1.3)
    assert SiloScene.from_toml(scene.to_toml()) == scene


def test_the_time_step_is_checked_at_the_smallest_grain():
    # Hertz: the contact period grows with the diameter, so a dt stable for unit disks can be
    # unstable for the smallest grain of a polydisperse scene
    base = PRESETS["quick-11d"]
    from dem.simulation import stability_estimate

    unit = stability_estimate(base.law, 1.0, base.integration.overlap_limit).limit
    small = stability_estimate(base.law, 0.6, base.integration.overlap_limit).limit
    assert small < unit
    dt = 0.5 * (small + unit)
    base.replace(dt=dt)  # unit disks: accepted
    with pytest.raises(InputError, match=r"smallest diameter 0\.6"):
        base.replace(dt=dt, polydispersity=0.4, lattice_spacing=1.4)


def test_monodisperse_fill_leaves_the_random_stream_as_it_was():
    one, two = np.random.default_rng(5), np.random.default_rng(5)
    grains = lattice_grains(50, 20.0, one, spacing=1.2)
    two.normal(scale=0.1, size=(50, 2))
    assert one.random() == two.random()
    assert np.all(grains.diameters == 1.0)


def test_polydisperse_fill_draws_uniform_diameters_with_mass_by_area():
    grains = lattice_grains(4000, 60.0, np.random.default_rng(1), spacing=1.2, polydispersity=0.2)
    d = grains.diameters
    assert d.min() >= 0.8 and d.max() < 1.2
    # uniform on [0.8, 1.2]: mean 1, variance 0.4^2 / 12 (5 standard errors)
    assert abs(d.mean() - 1.0) < 5 * 0.4 / math.sqrt(12 * 4000)
    assert abs(d.var() - 0.4**2 / 12) < 5 * 0.4**2 / 12 * math.sqrt(0.8 / 4000)
    np.testing.assert_array_equal(grains.masses, d**2)
    np.testing.assert_allclose(grains.inertias, d**4 / 8, rtol=1e-15)  # m d^2 / 8


def test_packing_measures_with_two_sizes_on_a_square_lattice():
    """Columns 1.25 d apart alternate 1.25 d and 0.75 d disks (every number exact in binary):
    only a 1.25 d disk's vertical neighbours touch (and bond), so in the bulk half the grains
    have 2 contacts and psi_6 = exp(6i pi/2) = -1, the other half none."""
    columns, rows = 16, 40
    k, r = np.meshgrid(np.arange(columns), np.arange(rows), indexing="ij")
    positions = np.column_stack([0.625 + 1.25 * k.ravel(), 0.625 + 1.25 * r.ravel()])
    diameters = np.where(k.ravel() % 2 == 0, 1.25, 0.75)
    n = len(positions)
    state = State(positions, np.zeros((n, 2)), np.zeros(n), diameters, np.zeros(n, bool))
    report = packing_report(state, 20.0)
    # tops: 8 columns at 49.375 + 0.625, 8 at 49.375 + 0.375
    assert report["fill_height"] == 49.875
    # bulk x in (2, 18): columns 2..13 (6 of each size); z in (2, 44.875): rows 2..35
    area = (20.0 - 4.0) * (49.875 - 7.0)
    expected_phi = 6 * 34 * (math.pi / 4) * (1.25**2 + 0.75**2) / area
    assert report["packing_fraction"] == pytest.approx(expected_phi, rel=1e-14)
    assert report["mean_contacts"] == 1.0
    assert report["psi6_local"] == pytest.approx(0.5, abs=1e-14)
    assert report["psi6_global"] == pytest.approx(0.5, abs=1e-14)


def test_a_polydisperse_run_records_its_diameters(tmp_path):
    scene = load_scene(str(TINY)).replace(polydispersity=0.2)
    path = tmp_path / "poly.h5"
    status = SiloRun(scene, 2, path, chunks=1).execute()
    assert status in ("complete", "clogged")
    with h5py.File(path) as f:
        assert SiloScene.from_toml(f.attrs["scene"]).silo.polydispersity == 0.2
        d, fixed = f["checkpoint/diameters"][:], f["checkpoint/fixed"][:]
    grains = d[~fixed]
    assert grains.min() >= 0.8 and grains.max() < 1.2 and grains.std() > 0.05
    np.testing.assert_array_equal(d[fixed], 1.0)


def test_the_mean_grain_area_is_the_drawn_diameters_mean_area():
    # Beverloo's rho counts grains: packing fraction / mean grain area (1.3 % from pi/4 at
    # p = 0.2); the reference: the integral of pi a^2/4 over the uniform law of a
    from scipy import integrate

    for p in (0.0, 0.2, 0.45):
        scene = PRESETS["quick-11d"].replace(polydispersity=p, lattice_spacing=1.1 + p,
                                             dt=6.25e-5)  # fmt: skip
        if p == 0.0:
            expected = math.pi / 4
        else:
            expected = integrate.quad(lambda a: math.pi * a * a / 4, 1 - p, 1 + p)[0] / (2 * p)
        assert scene.mean_grain_area == pytest.approx(expected, rel=1e-14)
