"""Snapshots in the run file, dem export (read back by ASE and gsd.hoomd), dem render (PNG,
GIF through Pillow, MP4 through ffmpeg), their bad input, and the report's new figures."""

import math
import os
import shutil
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem import export as export_module
from dem.checks import InputError
from dem.cli import main
from dem.measure.structure import local_psi6
from dem.protocol import SiloRun
from dem.runfile import read_run, read_snapshots
from dem.scenes.silo import SiloScene, load_scene

TINY = Path(__file__).parent / "data" / "tiny_silo.toml"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("frames") / "run.h5"
    assert SiloRun(load_scene(str(TINY)), 3, path, chunks=1).execute() == "complete"
    return path


@pytest.fixture
def old_run(tiny_run, tmp_path):
    """The tiny run as a file written before snapshots were recorded."""
    path = tmp_path / "old.h5"
    path.write_bytes(tiny_run.read_bytes())
    with h5py.File(path, "a") as f:
        del f["snapshots"]
    return path


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# -- snapshots ----------------------------------------------------------------------------------
def test_snapshots_are_the_state_the_observables_saw(tiny_run):
    s = read_snapshots(tiny_run)
    run = read_run(tiny_run)
    interval = s.scene.measure.snapshot_interval
    assert s.frames >= 5
    # one snapshot at the opening, then one per interval at the observations' clock
    np.testing.assert_allclose(s.time - s.time[0], interval * np.arange(s.frames), atol=1e-9)
    obs = run.observables
    at = np.searchsorted(obs["time"], s.time)
    np.testing.assert_array_equal(obs["time"][at], s.time)
    np.testing.assert_array_equal(obs["top_drop"][at], s.top_drop)
    for k, row in enumerate(at):
        rows = s.frame(k)
        fixed, d = s.fixed[rows], s.diameter[rows].astype(float)
        assert s.position.dtype == np.float32 and np.unique(s.id[rows]).size == d.size
        # the kinetic energy recomputed from the float32 state: m = d^2, I = m d^2 / 8
        v, w = s.velocity[rows].astype(float), s.spin[rows].astype(float)
        m = d**2
        energy = 0.5 * (m * np.sum(v**2, axis=1) + m * d**2 / 8 * w**2)[~fixed].sum()
        assert energy / np.count_nonzero(~fixed) == pytest.approx(
            obs["kinetic_energy"][row], rel=1e-5, abs=1e-12
        )
        inside = ~fixed & (s.position[rows, 1] > -0.5)
        assert np.count_nonzero(inside) == obs["mobile_grains"][row]
    # the fixed disks never move
    first, last = s.frame(0), s.frame(s.frames - 1)
    walls = dict(zip(s.id[first][s.fixed[first]], s.position[first][s.fixed[first]],
                     strict=True))  # fmt: skip
    for i, p in zip(s.id[last][s.fixed[last]], s.position[last][s.fixed[last]], strict=True):
        np.testing.assert_array_equal(p, walls[i])


def test_snapshot_datasets_are_compressed_float32(tiny_run):
    with h5py.File(tiny_run, "r") as f:
        for name in ("position", "velocity", "spin", "diameter"):
            assert f[f"snapshots/{name}"].dtype == np.float32
            assert f[f"snapshots/{name}"].compression == "gzip"
        assert f["tracking/position"].compression is None  # only the snapshots


def test_snapshot_interval_is_validated():
    scene = load_scene(str(TINY))
    with pytest.raises(InputError, match=r"snapshot_interval = 0.01 must be >= observe_interval"):
        scene.replace(snapshot_interval=0.01)
    with pytest.raises(InputError, match=r"\[measure\] snapshot_interval = 0.0 outside"):
        scene.replace(snapshot_interval=0.0)
    text = scene.to_toml().replace("snapshot_interval = 0.25", "snapshot_interval = -1")
    with pytest.raises(InputError, match="snapshot_interval"):
        SiloScene.from_toml(text)


def test_a_file_without_snapshots_says_so(old_run, tmp_path, capsys):
    with pytest.raises(InputError, match="holds no snapshots"):
        read_snapshots(old_run)
    assert read_run(old_run).settled is None  # the analysis still reads it
    for command in (["export", str(old_run), "--format", "xyz", "--out", str(tmp_path / "a.xyz")],
                    ["render", str(old_run), "--out", str(tmp_path / "a.png")]):  # fmt: skip
        capsys.readouterr()
        assert main(command) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "holds no snapshots" in err


# -- export -------------------------------------------------------------------------------------
@pytest.mark.parametrize("every", [1, 3])
def test_extended_xyz_reads_back_in_ase_bit_for_bit(tiny_run, tmp_path, every):
    ase_io = pytest.importorskip("ase.io")
    out = tmp_path / "frames.xyz"
    assert main(["export", str(tiny_run), "--format", "xyz", "--out", str(out),
                 "--every", str(every)]) == 0  # fmt: skip
    s = read_snapshots(tiny_run)
    frames = ase_io.read(out, index=":", format="extxyz")
    assert len(frames) == math.ceil(s.frames / every)
    for atoms, k in zip(frames, range(0, s.frames, every), strict=True):
        rows = s.frame(k)
        np.testing.assert_array_equal(atoms.positions[:, :2].astype(np.float32), s.position[rows])
        assert np.all(atoms.positions[:, 2] == 0)
        np.testing.assert_array_equal(atoms.arrays["velo"][:, :2].astype(np.float32),
                                      s.velocity[rows])  # fmt: skip
        np.testing.assert_array_equal(atoms.arrays["radius"].astype(np.float32),
                                      0.5 * s.diameter[rows])  # fmt: skip
        np.testing.assert_array_equal(atoms.arrays["id"], s.id[rows])
        np.testing.assert_array_equal(atoms.arrays["fixed"].astype(bool), s.fixed[rows])
        assert atoms.info["Time"] == s.time[k]
    assert _listing(tmp_path) == ["frames.xyz"]


def test_gsd_reads_back_in_gsd_hoomd_bit_for_bit(tiny_run, tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    out = tmp_path / "frames.gsd"
    assert main(["export", str(tiny_run), "--format", "gsd", "--out", str(out)]) == 0
    s = read_snapshots(tiny_run)
    with gsd_hoomd.open(str(out), "r") as f:
        assert len(f) == s.frames
        for k, frame in enumerate(f):
            rows = s.frame(k)
            assert frame.particles.position.dtype == np.float32
            np.testing.assert_array_equal(frame.particles.position[:, :2], s.position[rows])
            np.testing.assert_array_equal(frame.particles.velocity[:, :2], s.velocity[rows])
            np.testing.assert_array_equal(frame.particles.diameter, s.diameter[rows])
            np.testing.assert_array_equal(frame.particles.typeid, s.fixed[rows].astype(int))
            np.testing.assert_array_equal(frame.log["particles/id"], s.id[rows])
            assert frame.configuration.dimensions == 2
            half = np.asarray(frame.configuration.box[:2]) / 2
            assert np.all(np.abs(frame.particles.position[:, :2]) < half)  # inside the box
            assert frame.configuration.step == round(s.time[k] / s.scene.integration.dt)


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        (["--format", "pdb", "--out", "OUT/a.pdb"], "format must be one of xyz, gsd, got 'pdb'"),
        (["--format", "xyz", "--out", "OUT/missing/a.xyz"], "folder of --out"),
        (["--format", "xyz", "--out", "OUT/a.xyz", "--every", "0"], "expected an integer >= 1"),
    ],
)
def test_export_bad_input_is_one_line_and_leaves_nothing(tiny_run, tmp_path, capsys, arguments,
                                                         words):  # fmt: skip
    arguments = [a.replace("OUT", str(tmp_path)) for a in arguments]
    assert main(["export", str(tiny_run), *arguments]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert _listing(tmp_path) == []


def test_gsd_without_the_package_names_the_extra(tiny_run, tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "gsd", None)  # import gsd.hoomd now fails
    monkeypatch.setitem(sys.modules, "gsd.hoomd", None)
    assert main(["export", str(tiny_run), "--format", "gsd", "--out", str(tmp_path / "a.gsd")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install ".[frames]"' in err
    assert _listing(tmp_path) == []


def test_a_failing_export_leaves_no_partial_file(tiny_run, tmp_path, monkeypatch):
    def half_then_fail(snapshots, path, every):
        Path(path).write_text("1\n")
        raise OSError("disk full")

    monkeypatch.setitem(export_module.WRITERS, "xyz", half_then_fail)
    (tmp_path / "a.xyz").write_text("an older export")
    with pytest.raises(OSError, match="disk full"):
        export_module.export(tiny_run, tmp_path / "a.xyz", "xyz")
    assert _listing(tmp_path) == ["a.xyz"]
    assert (tmp_path / "a.xyz").read_text() == "an older export"


def test_export_refuses_to_overwrite_its_run_file(tiny_run, tmp_path, capsys):
    run = tmp_path / "run.h5"
    shutil.copy(tiny_run, run)
    before = run.read_bytes()
    (tmp_path / "link.h5").symlink_to(run)
    os.link(run, tmp_path / "hard.h5")
    for out in (run, tmp_path / "link.h5", tmp_path / "hard.h5"):
        assert main(["export", str(run), "--format", "xyz", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"--out {str(out)!r} is the input file" in err
        assert run.read_bytes() == before
    assert _listing(tmp_path) == ["hard.h5", "link.h5", "run.h5"]
    # nor any other run file (a typo in --out destroyed a simulation), nor a file whose name
    # says another format; render and tracks keep run files as export does
    other, disguised = tmp_path / "other.h5", tmp_path / "other.png"  # a run file named .png
    shutil.copy(tiny_run, other)
    shutil.copy(tiny_run, disguised)
    kept = other.read_bytes()
    for command, words in (
        (["export", str(run), "--format", "xyz", "--out", str(other)], "is a run file"),
        (["render", str(run), "--out", str(other)], "must end in"),
        (["render", str(run), "--out", str(disguised)], "is a run file"),
        (["tracks", str(run), "--csv", "--out", str(other)], "is a run file"),
        (["export", str(run), "--format", "xyz", "--out", str(tmp_path / "a.gsd")],
         "must end in .xyz or .extxyz for format xyz"),
        (["render", str(run), "--out", str(tmp_path / "a.gif"), "--frame", "1"],
         "frame applies to a .png"),
        (["render", str(run), "--out", str(tmp_path / "a.png"), "--every", "2"],
         "every applies to animations"),
    ):  # fmt: skip
        assert main(command) == 2, command
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err, err
    assert other.read_bytes() == kept and disguised.read_bytes() == kept
    assert _listing(tmp_path) == ["hard.h5", "link.h5", "other.h5", "other.png", "run.h5"]


# -- render -------------------------------------------------------------------------------------
def test_render_png_of_one_frame(tiny_run, tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "frame.png"
    assert main(["render", str(tiny_run), "--out", str(out), "--colour", "vz", "--frame",
                 "2"]) == 0  # fmt: skip
    assert "1 frames, png" in capsys.readouterr().out
    with Image.open(out) as image:
        assert image.format == "PNG" and image.size[0] > 300 and image.size[1] > 300
        # the disks are drawn in colour, the fixed ones grey: more than a handful of colours
        assert len(image.convert("RGB").getcolors(maxcolors=1 << 20)) > 50


def test_render_gif_through_pillow(tiny_run, tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "run.gif"
    assert main(["render", str(tiny_run), "--out", str(out), "--every", "4", "--colour",
                 "contacts", "--quiet"]) == 0  # fmt: skip
    frames = math.ceil(read_snapshots(tiny_run).frames / 4)
    assert f"{frames} frames, pillow" in capsys.readouterr().out
    with Image.open(out) as image:
        assert image.format == "GIF" and image.n_frames == frames
    assert _listing(tmp_path) == ["run.gif"]


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not on PATH (the MP4 "
                    "writer needs it; the GIF path is tested without it)")  # fmt: skip
def test_render_mp4_through_ffmpeg(tiny_run, tmp_path, capsys):
    out = tmp_path / "run.mp4"
    assert main(["render", str(tiny_run), "--out", str(out), "--every", "5", "--quiet"]) == 0
    frames = math.ceil(read_snapshots(tiny_run).frames / 5)
    assert f"{frames} frames, ffmpeg" in capsys.readouterr().out
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
         "stream=nb_read_frames,codec_type", "-of", "csv=p=0", str(out)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert probe.stdout.strip().split(",") == ["video", str(frames)]


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        (["--out", "OUT/a.avi"], "--out must end in .png, .gif, .mp4"),
        (["--out", "OUT/a.png", "--colour", "heat"], "colour must be one of speed, vz, id"),
        (["--out", "OUT/missing/a.gif"], "folder of --out"),
        (["--out", "OUT/a.png", "--frame", "999"], "frame must be in [0, "),
        (["--out", "OUT/a.mp4", "NO_FFMPEG"], ".mp4 needs ffmpeg, which is not on PATH"),
    ],
)
def test_render_bad_input_is_one_line_and_leaves_nothing(
    tiny_run, tmp_path, capsys, monkeypatch, arguments, words
):
    if "NO_FFMPEG" in arguments:
        arguments.remove("NO_FFMPEG")
        monkeypatch.setattr(shutil, "which", lambda name: None)
    arguments = [a.replace("OUT", str(tmp_path)) for a in arguments]
    assert main(["render", str(tiny_run), *arguments]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert _listing(tmp_path) == []


# -- the report's pieces ------------------------------------------------------------------------
def test_local_psi6_of_lattices():
    rows, columns = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    triangular = np.column_stack([(columns + 0.5 * (rows % 2)).ravel(),
                                  (rows * math.sqrt(3) / 2).ravel()])  # fmt: skip
    square = np.column_stack([columns.ravel(), rows.ravel()]).astype(float)
    interior = (rows.ravel() > 0) & (rows.ravel() < 11) & (columns.ravel() > 0) & (
        columns.ravel() < 11)  # fmt: skip
    np.testing.assert_allclose(np.abs(local_psi6(triangular, np.ones(144)))[interior], 1.0,
                               atol=1e-12)  # fmt: skip
    # four bonds at right angles: exp(6i * k pi/2) = (+1, -1, +1, -1) averages to zero
    np.testing.assert_allclose(np.abs(local_psi6(square, np.ones(144)))[interior], 0.0, atol=1e-12)
    assert local_psi6(np.array([[0.0, 0.0], [5.0, 5.0]]), np.ones(2)).tolist() == [0, 0]


def test_ensemble_series_pads_ended_runs():
    from dem.analysis.report.figures import ensemble_series

    mean, std, count = ensemble_series([np.array([1.0, 2.0, 3.0]), np.array([3.0, 4.0])])
    np.testing.assert_array_equal(mean, [2.0, 3.0, 3.0])
    np.testing.assert_array_equal(std, [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(count, [2, 2, 1])


def test_beverloo_figure_marks_an_out_of_sample_outlet(tmp_path):
    from dem.analysis.report.figures import beverloo_points, figure_beverloo
    from dem.analysis.report.table import beverloo_constants

    C, k, phi = 0.9, 1.4, 0.85
    rho = phi / (math.pi / 4)

    class Run:
        def __init__(self, D):
            self.flow_rate, self.seed = C * rho * (D - k) ** 1.5, 0

    class Data:
        def __init__(self, case):
            self.paper_case = case

    class Outlet:
        def __init__(self, D, case):
            self.outlet, self.number_density, self.label = D, rho, f"D = {D:g} d"
            self.runs, self.data = [Run(D)], Data(case)

    outlets = [Outlet(3.8, "3.8 d"), Outlet(6.0, None), Outlet(11.0, "11 d")]
    points = beverloo_points(outlets)
    assert [p[1] for p in points] == [3.8, 6.0, 11.0]
    solved = beverloo_constants(*[(d, w, r) for _, d, w, _, r in (points[0], points[2])])
    assert solved == pytest.approx((k, C))
    assert figure_beverloo(outlets, tmp_path / "w.png")
    assert (tmp_path / "w.png").stat().st_size > 10_000
    assert not figure_beverloo(outlets[:1], tmp_path / "one.png")


# -- numpy integers are integers -----------------------------------------------------------------
def test_numpy_integers_export_and_render_as_python_ones(tiny_run, tmp_path):
    from dem.export import export
    from dem.render import render

    # the reference: the same call with Python ints writes the same bytes
    assert export(tiny_run, tmp_path / "a.xyz", "xyz", every=np.int64(3)) == export(
        tiny_run, tmp_path / "b.xyz", "xyz", every=3
    )
    assert (tmp_path / "a.xyz").read_bytes() == (tmp_path / "b.xyz").read_bytes()
    spent = time.process_time()
    drawn = render(tiny_run, tmp_path / "a.png", frame=np.int64(0))
    spent = time.process_time() - spent
    render(tiny_run, tmp_path / "b.png", frame=0)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    # the CPU time dem reproduce reports is this process's, spent inside the call
    assert 0 < drawn.cpu_seconds <= spent
    with pytest.raises(InputError, match="render: every must be an integer >= 1, got 0"):
        render(tiny_run, tmp_path / "c.gif", every=np.int64(0))
    with pytest.raises(InputError, match=r"export: every must be an integer >= 1, got float 2\.0"):
        export(tiny_run, tmp_path / "c.xyz", "xyz", every=2.0)
