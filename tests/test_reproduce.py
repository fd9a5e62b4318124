"""dem analyze and dem reproduce on tiny scenes: the pipeline end to end (the physics of the
quick and paper scales is in the report, not asserted here)."""

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem import reproduce as reproduce_module
from dem.analysis.report import beverloo_rows
from dem.scenes.silo import load_scene

TINY = load_scene(str(Path(__file__).parent / "data" / "tiny_silo.toml"))


def test_beverloo_solve_recovers_known_constants():
    # two outlets obeying W = C rho (D - k)^(3/2) exactly: the solve returns C and k
    C, k, phi = 0.9, 1.4, 0.85
    rho = phi / (np.pi / 4)

    class Run:
        def __init__(self, D):
            self.flow_rate = C * rho * (D - k) ** 1.5

    class Outlet:
        def __init__(self, D):
            self.outlet, self.packing_fraction, self.label = D, phi, f"D = {D:g} d"
            self.runs = [Run(D)]

    rows = beverloo_rows([Outlet(3.8), Outlet(11.0)])
    assert rows[-1].text == f"k = {k:.2f}, C = {C:.2f}"


def test_reproduce_end_to_end_on_tiny_scenes(tmp_path, monkeypatch):
    presets = {
        "quick-3.8d": TINY.replace(name="tiny-4d"),
        "quick-11d": TINY.replace(name="tiny-6d", outlet_width=6.0),
    }
    monkeypatch.setattr(reproduce_module, "PRESETS", presets)
    out = tmp_path / "reproduction"
    report, failed = reproduce_module.reproduce(scale="quick", runs=2, workers=2, out=out,
                                                progress=False)  # fmt: skip
    assert failed == 0
    text = report.read_text()
    assert "| quantity | paper | ours | verdict |" in text
    for name in ("fig1_velocity_D4.png", "fig1_velocity_D6.png", "fig2_pdfs.png", "fig3_msd.png",
                 "fig4_discharge.png", "fig5_beverloo.png", "packing_psi6.png"):  # fmt: skip
        assert (out / name).stat().st_size > 10_000, name
        assert f"]({name})" in text
    from PIL import Image

    # one short animation per outlet, linked from the report, at most a few MB
    for case in ("4", "6"):
        name = f"discharge_D{case}.gif"
        assert f"]({name})" in text and (out / name).stat().st_size < 5e6
        with Image.open(out / name) as gif:
            assert 2 <= gif.n_frames <= reproduce_module.ANIMATION_FRAMES
    summary = json.loads((out / "report.json").read_text())
    assert summary["outlets"] == [4.0, 6.0]
    quantities = [(row["outlet"], row["quantity"]) for row in summary["rows"]]
    for reading in "abcd":  # every drift reading side by side
        assert ("D = 6 d", f"q of z PDF, reading {reading}") in quantities
    # every verdict came from verdict(): its word and its numbers
    judged = [row for row in summary["rows"] if row["verdict"] is not None]
    assert judged and all(row["label"].startswith(row["verdict"]) for row in judged)
    assert all(row["interval"] is not None and row["paper"] is not None for row in judged)
    assert any("flow rate" in q for _, q in quantities)
    sensitivity = (out / "sensitivity.md").read_text()
    for field in ("clip_attractive", "kernel_width", "resolution", "dt"):
        assert f"## {field}" in sensitivity
    # the kernel width only coarse-grains the field: the same trajectory, so the same std, q,
    # alpha and flow rate as the preset's runs, and another field
    section = sensitivity.split("## kernel_width")[1].split("##")[0]
    preset, *others = [line.split(" | ") for line in section.splitlines()[4:] if line]
    assert [row[0] for row in [preset, *others]] == ["| 0.75", "| 0.5", "| 1.0"]
    for row in others:
        assert row[1:5] == preset[1:5] and float(row[5].strip(" |")) > 0
    # a row's numbers are the report's own for the same runs (computed apart, for speed)
    from dem.analysis.report import outlet_statistics

    data = reproduce_module._outlet_data(
        reproduce_module._paths(out / "runs", presets["quick-11d"], 2)
    )
    numbers = reproduce_module.sensitivity_numbers(data)
    full = outlet_statistics(data, rng=np.random.default_rng(0))
    b = full.readings["b"]
    assert (numbers.std, numbers.q, list(numbers.q_interval)) == (
        b.std[1],
        b.q[1],
        list(b.q_interval[1]),
    )
    assert list(numbers.msd_fit.exponent) == list(full.msd_fit.exponent)
    assert numbers.flow_rate == np.mean([r.flow_rate for r in full.runs])
    np.testing.assert_array_equal(numbers.velocity, full.velocity[-1, ..., 1])
    # both outlets of a seed came from one packing: the second outlet's run reused it
    with (
        h5py.File(out / "runs" / "tiny-6d" / "seed_0001.h5") as f,
        h5py.File(out / "runs" / "tiny-4d" / "seed_0001.h5") as g,
    ):
        # tiny-4d (first in the task) filled and wrote the packing, tiny-6d reused it
        assert f.attrs["packing_reused"] and not g.attrs["packing_reused"]
        np.testing.assert_array_equal(f["fill/kinetic_energy"][()], g["fill/kinetic_energy"][()])
    # a second call reuses every run (only the analysis is redone), and on one process
    # (statistics in this one, no pool) gives the same numbers: one random stream per outlet
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("seed_*.h5")}
    reproduce_module.reproduce(scale="quick", runs=2, workers=1, out=out, progress=False)
    assert {p: p.stat().st_mtime_ns for p in before} == before
    assert json.loads((out / "report.json").read_text())["rows"] == summary["rows"]
    assert (out / "sensitivity.md").read_text() == sensitivity


def test_reproduce_rejects_an_unknown_scale():
    with pytest.raises(ValueError, match="scale must be one of quick, paper"):
        reproduce_module.reproduce(scale="huge")
