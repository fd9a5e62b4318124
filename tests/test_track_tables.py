"""Tracks in trackpy's layout: DataFrames in and out (gaps, units, the vertical axis), the
tables on disk (CSV, Parquet), ``dem analyze-tracks``, ``dem tracks`` and the ``--json``
report on stdout."""

import dataclasses
import json
import os
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from dem.analysis import Tracks, increments
from dem.analysis.dataframes import MissingExtra
from dem.analysis.synthetic import fractional_brownian_tracks
from dem.checks import InputError
from dem.cli import main
from dem.scenes.silo import load_scene
from dem.track_tables import join_runs, read_table, write_table

TINY = load_scene(str(Path(__file__).parent / "data" / "tiny_silo.toml"))


def _detections() -> pd.DataFrame:
    """Three particles in pixels, image y pointing down; particle "b" misses frames 2 and 3,
    particle "c" is seen once. Rows shuffled (a table need not be sorted)."""
    rows = [
        ("a", 0, 10.0, 100.0), ("a", 1, 12.0, 104.0), ("a", 2, 14.0, 108.0),
        ("b", 0, 50.0, 40.0), ("b", 1, 52.0, 38.0), ("b", 4, 58.0, 32.0),
        ("c", 3, 70.0, 70.0),
    ]  # fmt: skip
    table = pd.DataFrame(rows, columns=["particle", "frame", "x", "y"])
    return table.iloc[[5, 0, 3, 6, 2, 1, 4]].reset_index(drop=True)


def test_from_dataframe_converts_pixels_and_the_axis_and_keeps_gaps():
    tracks = Tracks.from_dataframe(_detections(), length_unit=2.0, up=-1)
    assert tracks.count == 2  # "c" has no displacement
    np.testing.assert_array_equal(tracks.lengths, [3, 3])
    np.testing.assert_array_equal(tracks.spans, [3, 5])  # "b": frames 0, 1, 4
    np.testing.assert_array_equal(tracks.frame, [0, 1, 2, 0, 1, 4])
    np.testing.assert_array_equal(tracks.time, [0, 1, 2, 0, 1, 4])
    # x / 2 and z = -y / 2: "a" moves down the image, so z falls
    expected = [[5, -50], [6, -52], [7, -54], [25, -20], [26, -19], [29, -16]]
    np.testing.assert_array_equal(tracks.positions, expected)
    # the gap is no one-frame increment: "b" has one (frames 0 -> 1)
    np.testing.assert_array_equal(increments(tracks).track, [0, 0, 1])


def test_runs_and_times_from_columns():
    table = pd.concat([_detections().assign(take=7), _detections().assign(take=3)])
    table["seconds"] = 0.5 * table["frame"] + 10.0
    tracks = Tracks.from_dataframe(table, run="take", time="seconds")
    np.testing.assert_array_equal(tracks.run, [0, 0, 1, 1])  # take 3 sorts first
    np.testing.assert_array_equal(tracks.time, np.tile([10, 10.5, 11, 10, 10.5, 12], 2))
    # 5 frames (0..4) per run: the second run's labels are shifted by 5
    np.testing.assert_array_equal(tracks.frame[6:], [5, 6, 7, 5, 6, 9])


def test_to_dataframe_round_trip():
    rng = np.random.default_rng(3)
    positions = [rng.normal(size=(n, 2)) for n in (6, 4, 9)]
    frames = [np.array([0, 1, 3, 4, 5, 8]), np.arange(2, 6), np.arange(9)]
    times = np.cumsum(rng.uniform(0.1, 1.0, 10))
    single = Tracks.from_arrays(positions, frames=frames, frame_times=times)
    back = Tracks.from_dataframe(single.to_dataframe(), time="time")
    for name in ("positions", "offsets", "frame", "time", "run"):
        np.testing.assert_array_equal(getattr(back, name), getattr(single, name), name)
    several = Tracks.from_arrays(positions, frames=frames, frame_times=times, runs=[0, 1, 1])
    back = Tracks.from_dataframe(several.to_dataframe(), run="run", time="time")
    for name in ("positions", "offsets", "time", "run"):
        np.testing.assert_array_equal(getattr(back, name), getattr(several, name), name)
    # labels stay unique across runs, and every track keeps its frame steps (gaps)
    inside = np.diff(np.repeat(np.arange(several.count), several.lengths)) == 0
    np.testing.assert_array_equal(np.diff(back.frame)[inside], np.diff(several.frame)[inside])
    first_run = back.frame[: back.offsets[1]]  # track 0, the only one of run 0
    assert not set(first_run) & set(back.frame[back.offsets[1] :])


@pytest.mark.parametrize(
    ("change", "options", "words"),
    [
        (lambda t: t.drop(columns="frame"), {}, "no column frame='frame'"),
        (lambda t: t, {"x": "x_px"}, "no column x='x_px'"),
        (lambda t: t.assign(frame=t["frame"] + 0.5), {}, "(column 'frame') must be integers"),
        (lambda t: t.assign(frame=-t["frame"]), {}, "must be >= 0"),
        (lambda t: t.assign(frame=t["frame"].where(t.index != 3)), {}, "values such as nan"),
        (lambda t: t.assign(frame="one"), {}, "(column 'frame') must be integers"),
        (lambda t: t.assign(x=t["x"].astype("Float64").where(t.index != 4, pd.NA)), {},
         "1 rows have a NaN or infinite position (columns 'x', 'y'), the first is row 4"),
        (lambda t: t.assign(particle="a"), {}, "particle 'a' appears twice in frame 0"),
        (lambda t: t.assign(y=t["y"].where(t.index != 2)), {}, "1 rows have a NaN or infinite"),
        (lambda t: t.assign(x="left"), {}, "column 'x' must hold real numbers"),
        (lambda t: t.assign(x=t["x"] + 0j), {}, "column 'x' must hold real numbers"),
        (lambda t: pd.concat([t, t[["x"]]], axis=1), {},
         "the table has more than one column x='x': rename or drop the others"),
        (lambda t: t.assign(particle=t["particle"].where(t.index != 1)), {}, "missing labels"),
        (lambda t: t.assign(s=-t["frame"]), {"time": "s"}, "must increase with the frame"),
        (lambda t: t.iloc[:0], {}, "the table has no rows"),
        (lambda t: t[t["particle"] == "c"], {}, "no particle is seen in two frames"),
        # every other video frame kept: every step a gap, no one-frame displacement
        (lambda t: t.assign(frame=2 * t["frame"]), {},
         "no particle is seen in two consecutive frames (column 'frame' steps by 2 or more"),
        (lambda t: t, {"up": 0}, "up must be 1 or -1"),
        (lambda t: t, {"x": None}, "x must name a column of the table, got None"),
        # squared displacements beyond float64: it read "the displacements have zero spread"
        (lambda t: t.assign(x=1e160 * t["x"]), {},
         "positions reach 5.8e+161 grain diameters (x / length_unit), at most 1e+150"),
        # float32 counts by one only below 2**24: frames 2**24 and 2**24 + 1 were one frame,
        # "particle 'a' appears twice"
        (lambda t: t.assign(frame=(t["frame"] + 2**24).astype(np.float32)), {},
         "held as floats (float32) must be below 2**24"),
        (lambda t: t.assign(frame=(t["frame"] + 2.0**24).astype("float32[pyarrow]")), {},
         "held as floats (float[pyarrow]) must be below 2**24"),
        (lambda t: t.assign(frame=t["frame"] + 2**62, run=(t["particle"] == "a").astype(int)),
         {"run": "run"},
         "the frame labels (frame + (largest frame + 1) x run) leave int64"),
        (lambda t: t, {"length_unit": 0.0}, "length_unit must be finite and > 0"),
    ],
)  # fmt: skip
def test_bad_tables_are_named(change, options, words):
    with pytest.raises(InputError) as error:
        Tracks.from_dataframe(change(_detections()), **options)
    assert words in str(error.value)
    assert str(error.value).startswith("Tracks.from_dataframe: ")


@pytest.mark.parametrize(
    "frame_times",
    [[0.0, 1.0, np.nan, 3.0, 4.0], [0.0, 1.0, 1.0, 2.0, 3.0], [4.0, 3.0, 2.0, 1.0, 0.0],
     [0.0, 1.0, 2.0, np.inf, 5.0]],
)  # fmt: skip
def test_from_arrays_refuses_nan_or_non_increasing_frame_times(frame_times):
    with pytest.raises(InputError, match=r"^Tracks\.from_arrays: frame_times must be finite "
                                         "and strictly increasing"):  # fmt: skip
        Tracks.from_arrays([np.zeros((5, 2))], frame_times=frame_times)


def test_integer_frames_stay_exact_and_huge_float_frames_are_refused():
    start = 2**53  # float64 counts by 2 from here: 2**53 + 1 is 2**53 as a float
    table = pd.DataFrame({"x": [0.0, 1.0, 3.0], "y": 0.0, "particle": 1,
                          "frame": np.array([0, 1, 2], dtype=np.int64) + start})  # fmt: skip
    tracks = Tracks.from_dataframe(table)
    np.testing.assert_array_equal(tracks.frame - start, [0, 1, 2])
    np.testing.assert_array_equal(tracks.positions[:, 0], [0.0, 1.0, 3.0])
    for frames in ([1e19, 1e19 + 2**12], [0.0, 2.0**53]):
        with pytest.raises(InputError) as error:
            Tracks.from_dataframe(table.iloc[:2].assign(frame=frames))
        message = str(error.value)
        assert "frames (column 'frame') held as floats (float64) must be below 2**53" in message
        assert "-9223372036854775808" not in message


def test_a_folder_given_as_a_table_and_an_unwritable_table_are_named(tmp_path):
    (tmp_path / "dir.csv").mkdir()
    with pytest.raises(InputError, match=r"table of tracks '.*dir.csv' is a folder, not a file"):
        read_table(tmp_path / "dir.csv")
    # a name the file system refuses: pandas' own traceback before
    too_long = tmp_path / ("t" * 300 + ".csv")
    with pytest.raises(InputError, match=r"cannot write the table: "):
        write_table(_detections(), too_long, "csv")
    assert list(tmp_path.iterdir()) == [tmp_path / "dir.csv"]  # no partial file left


def test_one_table_given_as_a_string_is_one_table(tmp_path):
    from dem.track_tables import analyze_tracks

    # it was split into its characters: "m: a table of tracks must be .csv, ..."
    missing = str(tmp_path / "missing.csv")
    with pytest.raises(InputError, match=f"table of tracks '{missing}' does not exist"):
        analyze_tracks(missing, tmp_path / "out", diameter=1.0)


def test_without_pandas_the_extra_is_named(monkeypatch):
    tracks = Tracks.from_arrays([np.zeros((3, 2))])
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas raises ImportError
    for call in (lambda: tracks.to_dataframe(), lambda: Tracks.from_dataframe(object())):
        with pytest.raises(ImportError, match=r'pip install "silo-superstat\[tracks\]"'):
            call()
    with pytest.raises(MissingExtra, match="needs pandas"):  # an InputError: dem exits 2
        read_table("tracks.csv")


def test_a_dataframe_linked_by_trackpy_goes_through():
    trackpy = pytest.importorskip("trackpy")
    trackpy.quiet()
    rng = np.random.default_rng(11)
    start = np.stack(np.meshgrid(np.arange(6.0), np.arange(4.0)), -1).reshape(-1, 2) * 20.0
    steps = rng.normal(0.0, 0.5, size=(30, *start.shape))
    truth = start + np.cumsum(steps, axis=0)  # (frame, particle, xy), in pixels
    missed = (12, 5)  # particle 5 is not detected in frame 12
    rows = [(x, y, f) for f in range(30) for p, (x, y) in enumerate(truth[f])
            if (f, p) != missed]  # fmt: skip
    linked = trackpy.link(pd.DataFrame(rows, columns=["x", "y", "frame"]), search_range=3,
                          memory=2)  # fmt: skip
    tracks = Tracks.from_dataframe(linked, length_unit=20.0, up=-1)
    assert tracks.count == start.shape[0]
    assert sorted(tracks.lengths) == [29] + [30] * (start.shape[0] - 1)
    assert np.all(tracks.spans == 30)  # the missed frame is a gap, not a new track
    for k in range(tracks.count):  # each track is one particle's truth, converted
        first = tracks.track(k)[0] * [20.0, -20.0]
        p = int(np.argmin(np.linalg.norm(truth[0] - first, axis=1)))
        frames = tracks.frame[tracks.offsets[k] : tracks.offsets[k + 1]]
        np.testing.assert_allclose(tracks.track(k), truth[frames, p] / [20.0, -20.0])


def test_tables_on_disk(tmp_path):
    table = _detections().assign(mass=np.linspace(1, 2, 7))
    for name, kind in (("t.csv", "csv"), ("t.parquet", "parquet")):
        if kind == "parquet":
            pytest.importorskip("pyarrow")
        write_table(table, tmp_path / name, kind)
        pd.testing.assert_frame_equal(read_table(tmp_path / name), table)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.parquet"]  # no temp
    (tmp_path / "plain").write_text("")  # the mode any new file gets (the umask's)
    assert (tmp_path / "t.csv").stat().st_mode == (tmp_path / "plain").stat().st_mode
    (tmp_path / "plain").unlink()
    with pytest.raises(InputError, match=r"its folder .* does not exist"):
        write_table(table, tmp_path / "missing" / "t.csv", "csv")
    with pytest.raises(InputError, match=r"must be \.csv, \.parquet or \.pq"):
        read_table(tmp_path / "t.txt")


# -- dem analyze-tracks on a synthetic experiment ---------------------------------------------
PIXELS = 20.0  # per grain diameter
ALPHA_X = 1.5  # fractional Brownian x
SIGMA_Z = 0.05  # d: z steps are SIGMA_Z * t(3 dof) - the flow's fall: q = 3/2, alpha_z = 1


def _experiment(rng, particles=60, frames=160) -> pd.DataFrame:
    """One run as a camera and trackpy would give it: pixels, y down, a few missed frames.

    A Student t with 3 degrees of freedom is the q-Gaussian of q = 1 + 2/(3 + 1) = 3/2
    (Eq. 3.1's law); iid steps of finite variance give an MSD linear in the lag."""
    x = fractional_brownian_tracks(np.full(particles, frames), ALPHA_X, rng, scale=0.05)
    parts = []
    for p, track in enumerate(x):
        z = np.concatenate([[0.0], np.cumsum(SIGMA_Z * rng.standard_t(3, frames - 1) - 0.02)])
        seen = np.ones(frames, dtype=bool)
        seen[1:-1] = rng.random(frames - 2) > 0.02
        f = np.flatnonzero(seen)
        parts.append(pd.DataFrame({
            "y": 800.0 - PIXELS * (z[f] + rng.uniform(10, 30)),
            "x": PIXELS * (track[f, 0] + rng.uniform(0, 30)), "mass": 1.0, "frame": f,
            "particle": p,
        }))  # fmt: skip
    return pd.concat(parts, ignore_index=True)


def _row(report: dict, quantity: str) -> dict:
    (row,) = [r for r in report["rows"] if r["quantity"] == quantity]
    return row


def test_analyze_tracks_recovers_the_exponents_and_q(tmp_path, capsys, one_numba_thread):
    rng = np.random.default_rng(7)
    files = [tmp_path / f"take{k}.csv" for k in range(3)]
    for path in files:
        _experiment(rng).to_csv(path, index=False)
    out = tmp_path / "report"
    args = ["analyze-tracks", *map(str, files), "--diameter", "20", "--up", "-1", "--fps",
            "100", "--out", str(out), "--json"]  # fmt: skip
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)  # --json: report.json on stdout
    assert report == json.loads((out / "report.json").read_text())
    (scene,) = report["scenes"]
    assert scene["runs"] == 3 and scene["outlet_width"] is None and scene["statuses"] is None
    assert scene["tracks"]["conversion"]["diameter"] == 20.0
    for fit in ("frame clock, reading b, default lags", "time clock, reading b, default "
                "lags' stretch"):  # fmt: skip
        for axis, alpha in (("x", ALPHA_X), ("z", 1.0)):
            row = _row(report, f"MSD exponent alpha_{axis} ({fit})")
            low, high = row["interval"]
            # within the 95 % interval, and near: 180 tracks cut by gaps into ~40 frames
            assert low < alpha < high and abs(row["value"] - alpha) < 0.1, row
    # q of the literal reading (one drift, one std): Gaussian x, Eq. 3.1's z
    for axis, q in (("x", 1.0), ("z", 1.5)):
        low, high = _row(report, f"q of {axis} PDF, reading a")["interval"]
        assert low < q < high
    # lengths in grain diameters: the z steps' std is SIGMA_Z sqrt(3) (t3's variance is 3)
    std = _row(report, "std of z displacements per frame (d), reading b")["value"]
    assert std == pytest.approx(SIGMA_Z * np.sqrt(3), rel=0.1)
    quantities = " ".join(r["quantity"] for r in report["rows"])
    for silo_only in ("flow rate", "clogged", "omega", "neighbours", "Beverloo"):
        assert silo_only not in quantities  # left out, not faked
    assert "Gamma shape c from Beck's method" in quantities
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["fig2_pdfs.png", "fig2s_pdfs_readings.png", "fig3_msd.png", "fig3s_msd_frame.png",
         "report.json", "report.md"])  # fmt: skip
    assert "y pointing down, t = frame / 100 s" in (out / "report.md").read_text()


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--diameter", "0"], "--diameter: expected a finite number > 0"),
        (["--diameter", "20", "--up", "2"], "--up: expected +1 (y points up) or -1"),
        (["--diameter", "20", "--fps", "10", "--time", "t"], "not allowed with argument"),
        (["--diameter", "20", "--x", "x_px"], "no column x='x_px'"),
        (["--diameter", "20", "--frame", "mass"], "frames (column 'mass') must be integers"),
    ],
)
def test_analyze_tracks_bad_input_exits_2_and_writes_nothing(extra, words, tmp_path, capsys):
    table = tmp_path / "take.csv"
    _detections().assign(mass=1.5).to_csv(table, index=False)
    out = tmp_path / "report"
    assert main(["analyze-tracks", str(table), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dem: ") and err.count("\n") == 1 and words in err
    assert not out.exists()


def test_analyze_tracks_names_the_file(tmp_path, capsys):
    good, bad = tmp_path / "good.csv", tmp_path / "bad.csv"
    _detections().to_csv(good, index=False)
    _detections().assign(particle="a").to_csv(bad, index=False)
    assert main(["analyze-tracks", str(good), str(bad), "--diameter", "1",
                 "--out", str(tmp_path / "r")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert f"dem: {bad}: Tracks.from_dataframe: particle 'a' appears twice" in err
    assert main(["analyze-tracks", str(tmp_path / "none.csv"), "--diameter", "1"]) == 2
    assert "does not exist" in capsys.readouterr().err


# -- our runs out: dem tracks; dem analyze --json ------------------------------------------------
def _run_file(path, rng, grains=50, frames=120, status="complete") -> np.ndarray:
    """A finished run file in the documented layout (docs/data-format.md) whose window holds
    random walks; grain 4 misses frame 30. Returns the (frame, grain, xz) positions."""
    steps = 0.01 * rng.standard_t(3, size=(frames, grains, 2)) - [0.0, 0.01]
    position = np.cumsum(steps, axis=0) + rng.uniform(1, 5, size=(grains, 2))
    seen = np.ones((frames, grains), dtype=bool)
    seen[30, 4] = False
    with h5py.File(path, "w") as f:
        f.attrs.update({"format": "silo-superstat run", "format_version": 1,
                        "library_version": "test", "seed": 1, "status": status,
                        "chunks": 1, "scene": TINY.to_toml()})  # fmt: skip
        tracking = f.create_group("tracking")
        tracking["time"] = np.cumsum(rng.uniform(0.05, 0.1, frames))
        tracking["offset"] = np.concatenate([[0], np.cumsum(seen.sum(axis=1))])
        tracking["id"] = np.nonzero(seen)[1]
        tracking["position"] = position[seen]
        tracking.attrs["window"] = [0.0, 6.0, 0.0, 6.0]
        tracking.attrs["resolution"] = 0.01
    return position


def test_dem_tracks_writes_trackpy_layout(tmp_path, capsys):
    position = _run_file(tmp_path / "run.h5", np.random.default_rng(5))
    for flag, name in (("--csv", "tracks.csv"), ("--parquet", "tracks.parquet")):
        if flag == "--parquet":
            pytest.importorskip("pyarrow")
        out = tmp_path / name
        assert main(["tracks", str(tmp_path / "run.h5"), flag, "--out", str(out)]) == 0
        assert capsys.readouterr().out.strip() == str(out)
        table = read_table(out)
        assert list(table.columns) == ["x", "y", "frame", "particle", "time", "run"]
        assert len(table) == position.shape[0] * position.shape[1] - 1
        # particle k is grain k (tracks in grain order); y is z, pointing up, in d
        np.testing.assert_array_equal(table[["x", "y"]], position[table["frame"],
                                                                   table["particle"]])  # fmt: skip
        with h5py.File(tmp_path / "run.h5") as f:
            np.testing.assert_array_equal(table["time"], f["tracking/time"][()][table["frame"]])
    assert 30 not in table[table["particle"] == 4]["frame"].to_list()
    assert main(["tracks", str(tmp_path / "run.h5"), "--csv", "--out",
                 str(tmp_path / "no" / "t.csv")]) == 2  # fmt: skip
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()
    with h5py.File(tmp_path / "filling.h5", "w") as f:  # stopped before the discharge
        f.attrs.update({"format": "silo-superstat run", "format_version": 1,
                        "library_version": "test", "seed": 1, "status": "interrupted",
                        "chunks": 1, "scene": TINY.to_toml()})  # fmt: skip
    assert main(["tracks", str(tmp_path / "filling.h5"), "--csv", "--out",
                 str(tmp_path / "f.csv")]) == 2  # fmt: skip
    assert "no window tracks (status interrupted" in capsys.readouterr().err
    assert not (tmp_path / "f.csv").exists()


def test_dem_tracks_refuses_to_overwrite_its_run_file(tmp_path, capsys):
    run = tmp_path / "run.h5"
    _run_file(run, np.random.default_rng(5))
    before = run.read_bytes()
    (tmp_path / "link.h5").symlink_to(run)
    os.link(run, tmp_path / "hard.h5")
    for out in (run, tmp_path / "link.h5", tmp_path / "hard.h5", tmp_path / "." / "run.h5"):
        assert main(["tracks", str(run), "--csv", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"--out {str(out)!r} is the input file" in err
        assert run.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.h5", "link.h5", "run.h5"]


@pytest.mark.parametrize("status", ["interrupted", "failed", "running"])
def test_dem_tracks_refuses_an_unfinished_run(status, tmp_path, capsys):
    _run_file(tmp_path / "run.h5", np.random.default_rng(5), status=status)
    out = tmp_path / "t.csv"
    assert main(["tracks", str(tmp_path / "run.h5"), "--csv", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"the run is not finished (status {status})" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("flag", "name", "words"),
    [
        ("--parquet", "t.csv", "--out 'OUT/t.csv' must end in .parquet or .pq for --parquet, "
                               "got '.csv'"),
        ("--csv", "t.parquet", "--out 'OUT/t.parquet' must end in .csv for --csv, got "
                               "'.parquet'"),
        ("--csv", "t", "must end in .csv for --csv, got 'no suffix'"),
        ("--csv", "folder", "--out 'OUT/folder' is a folder, not a file"),
    ],
)  # fmt: skip
def test_dem_tracks_out_must_be_a_file_of_its_format(flag, name, words, tmp_path, capsys):
    run = tmp_path / "run.h5"
    _run_file(run, np.random.default_rng(5))
    (tmp_path / "folder").mkdir()
    assert main(["tracks", str(run), flag, "--out", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words.replace("OUT", str(tmp_path)) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "run.h5"]
    assert list((tmp_path / "folder").iterdir()) == []


def test_analyze_json_and_our_tracks_through_analyze_tracks(tmp_path, capsys, one_numba_thread):
    _run_file(tmp_path / "run.h5", np.random.default_rng(9))
    assert main(["analyze", str(tmp_path / "run.h5"), "--out", str(tmp_path / "a"),
                 "--json"]) == 0  # fmt: skip
    ours = json.loads(capsys.readouterr().out)
    assert ours == json.loads((tmp_path / "a" / "report.json").read_text())
    assert ours["schema"] == "silo-superstat report" and ours["scenes"][0]["tracks"] is None
    # no observables (a run file made of tracks alone): no discharge figure of empty panels
    assert "fig4_discharge.png" not in ours["figures"]
    assert not (tmp_path / "a" / "fig4_discharge.png").exists()
    assert main(["tracks", str(tmp_path / "run.h5"), "--csv", "--out",
                 str(tmp_path / "t.csv")]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["analyze-tracks", str(tmp_path / "t.csv"), "--diameter", "1", "--time",
                 "time", "--out", str(tmp_path / "b"), "--json"]) == 0  # fmt: skip
    theirs = json.loads(capsys.readouterr().out)
    # the same increments through either door: every PDF row (q, p) is the same number (up
    # to the CSV's last digit: pandas before 3.1 may read a float one unit off in the last bit)
    pdf_rows = [r for r in ours["rows"] if " PDF, reading " in r["quantity"]]
    assert len(pdf_rows) == 8
    for row in pdf_rows:
        other = _row(theirs, row["quantity"])
        assert other["pvalue"] == row["pvalue"]
        assert [other["value"], *other["interval"]] == pytest.approx(
            [row["value"], *row["interval"]], rel=1e-9)  # fmt: skip


def test_tracks_without_a_clock_and_too_sparse_for_the_local_reading(one_numba_thread):
    from dem.analysis.report import OutletData, outlet_statistics, table_rows

    rng = np.random.default_rng(2)
    # lengths left in pixels: no other grain within the local drift's 1-unit kernel
    tracks = Tracks.from_dataframe(_experiment(rng, particles=40, frames=100), up=-1)
    data = OutletData(label="tracks", outlet_width=None, scene_name=None, scene_key=None,
                      paper_case=None, summaries=None, tracks=tracks, resolution=None,
                      time_unit=None)  # fmt: skip
    result = outlet_statistics(data, rng=np.random.default_rng(0))
    assert result.msd_time is None and result.msd_fit_time is None
    assert "MSD against time not computed: the tracks' only clock is the frame" in result.notes
    assert sorted(result.readings) == ["a", "b", "c"]
    assert any(note.startswith("reading (d) not made: ") for note in result.notes)
    rows = {row.quantity: row for row in table_rows([result])}
    assert not any("time clock" in q or "local drift" in q or "reading d" in q for q in rows)
    # the theory rows take the frame clock's exponent: q = 3 - 2 / alpha
    alpha = result.msd_fit.exponent[1]
    assert rows["q from alpha_z = 2/(3-q)"].value == pytest.approx(3 - 2 / alpha)


def test_a_report_that_fails_midway_leaves_nothing(tmp_path, monkeypatch, one_numba_thread):
    import dem.analysis.report as report

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(report, "figure_msd", broken)  # after Fig. 2 is written
    table = tmp_path / "take.csv"
    _experiment(np.random.default_rng(4), particles=30, frames=80).to_csv(table, index=False)
    out = tmp_path / "report"
    args = ["analyze-tracks", str(table), "--diameter", "20", "--out", str(out)]
    assert main(args) == 1  # not bad input: the environment's failure, with its traceback
    assert not out.exists()
    out.mkdir()
    (out / "report.md").write_text("the last report")
    assert main(args) == 1
    assert [p.name for p in out.iterdir()] == ["report.md"]  # no staging folder, no figure
    assert (out / "report.md").read_text() == "the last report"


def test_analyze_tracks_refuses_a_copy_a_link_or_the_same_tracks_twice(tmp_path, capsys):
    take = tmp_path / "take.csv"
    table = _experiment(np.random.default_rng(4), particles=30, frames=80)
    table.to_csv(take, index=False)
    shutil.copy(take, tmp_path / "copy.csv")
    os.link(take, tmp_path / "hard.csv")
    (tmp_path / "link.csv").symlink_to(take)
    # the same detections, rows shuffled and columns reordered: the same run
    table.sample(frac=1.0, random_state=1)[["particle", "frame", "y", "x"]].to_csv(
        tmp_path / "shuffled.csv", index=False)  # fmt: skip
    # ... and with the particles numbered the other way round (a re-linked copy)
    table.assign(particle=29 - table["particle"]).to_csv(tmp_path / "relabelled.csv",
                                                          index=False)  # fmt: skip
    out = tmp_path / "report"
    for other, words in (("copy.csv", "holds the same tracks as"),
                         ("hard.csv", "are the same file"), ("link.csv", "are the same file"),
                         ("shuffled.csv", "holds the same tracks as"),
                         ("relabelled.csv", "holds the same tracks as")):  # fmt: skip
        assert main(["analyze-tracks", str(take), str(tmp_path / other), "--diameter", "20",
                     "--out", str(out)]) == 2  # fmt: skip
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err and "each run must count once" in err
        assert str(take) in err and str(tmp_path / other) in err
        assert not out.exists()
    # within one table: two values of its run column holding the same detections
    twice = pd.concat([table.assign(take="a"), table.assign(take="b")])
    twice.to_csv(tmp_path / "twice.csv", index=False)
    assert main(["analyze-tracks", str(tmp_path / "twice.csv"), "--diameter", "20", "--run",
                 "take", "--out", str(out)]) == 2  # fmt: skip
    assert "(run 'b') holds the same tracks as " in capsys.readouterr().err
    assert not out.exists()


def test_join_runs_keeps_the_runs_within_each_table():
    rng = np.random.default_rng(3)
    tables = [Tracks.from_arrays([rng.normal(size=(5, 2)) for _ in range(4)], runs=runs)
              for runs in ([0, 0, 1, 2], [0, 1, 1, 1])]  # fmt: skip
    joined = join_runs(tables)
    # 3 runs, then 2: five independent runs, in order, each track with its own
    np.testing.assert_array_equal(joined.run, [0, 0, 1, 2, 3, 4, 4, 4])
    labels = [set(joined.frame[np.repeat(joined.run == r, joined.lengths)]) for r in range(5)]
    assert not any(a & b for k, a in enumerate(labels) for b in labels[k + 1 :])  # unique


def test_analyze_tracks_reads_a_run_column_with_the_run_option(tmp_path, capsys,
                                                               one_numba_thread):  # fmt: skip
    rng = np.random.default_rng(4)
    # as Tracks.to_dataframe writes several runs: particle labels unique across them
    takes = [_experiment(rng, particles=30, frames=80).assign(run=k) for k in (3, 5, 8)]
    for take in takes:
        take["particle"] += 100 * take["run"]
    table = tmp_path / "all.csv"
    pd.concat(takes).to_csv(table, index=False)
    out = tmp_path / "report"
    assert main(["analyze-tracks", str(table), "--diameter", "20", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "has a column 'run' with 3 values: give --run run" in err
    assert not out.exists()
    assert main(["analyze-tracks", str(table), "--diameter", "20", "--run", "run", "--out",
                 str(out), "--json"]) == 0  # fmt: skip
    (scene,) = json.loads(capsys.readouterr().out)["scenes"]
    assert scene["runs"] == len(takes)
    assert scene["tracks"]["conversion"]["columns"]["run"] == "run"


@pytest.mark.parametrize("seed", [-1, 1.5, "3"])
def test_a_bad_seed_is_named_before_any_table_is_read(tmp_path, monkeypatch, seed):
    import dem.track_tables
    from dem.analysis.report import write_report

    def unread(path):
        raise AssertionError(f"{path} read before the seed was checked")

    monkeypatch.setattr(dem.track_tables, "read_table", unread)
    with pytest.raises(InputError, match="analyze-tracks: seed must be an integer >= 0"):
        dem.track_tables.analyze_tracks([tmp_path / "t.csv"], tmp_path / "out", diameter=1.0,
                                        seed=seed)  # fmt: skip
    with pytest.raises(InputError, match="report: seed must be an integer >= 0"):
        write_report([], tmp_path / "out", seed=seed)
    assert not (tmp_path / "out").exists()


def test_analyze_tracks_checks_out_before_reading(tmp_path, capsys, monkeypatch):
    import dem.track_tables

    def unread(path):
        raise AssertionError(f"{path} read before --out was checked")

    monkeypatch.setattr(dem.track_tables, "read_table", unread)
    table = tmp_path / "take.csv"
    _detections().to_csv(table, index=False)
    (tmp_path / "report").write_text("a file")
    assert main(["analyze-tracks", str(table), "--diameter", "1", "--out",
                 str(tmp_path / "report")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a file, not a folder" in err
    assert (tmp_path / "report").read_text() == "a file"


def test_a_reused_out_folder_keeps_no_figure_of_an_earlier_report(tmp_path, capsys,
                                                                   one_numba_thread):  # fmt: skip
    table = tmp_path / "take.csv"
    _experiment(np.random.default_rng(4), particles=30, frames=80).to_csv(table, index=False)
    out = tmp_path / "report"
    out.mkdir()
    # an earlier report's files (with --fps: fig3_msd.png; of a silo: fig1, fig4) and the
    # user's own, which stay
    earlier = ["fig3_msd.png", "fig1_velocity_D3.png", "fig4_discharge.png", "report.md"]
    mine = ["notes.txt", "my_fig3_msd.png", "fig3_msd.png.bak"]
    for name in earlier + mine:
        (out / name).write_text("earlier")
    (out / "fig5_beverloo.png").mkdir()  # a folder is never removed
    assert main(["analyze-tracks", str(table), "--diameter", "20", "--out", str(out),
                 "--json"]) == 0  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    assert "fig3_msd.png" not in report["figures"]  # no clock: no time-clock MSD
    expected = [*report["figures"], "report.md", "report.json", *mine, "fig5_beverloo.png"]
    assert sorted(p.name for p in out.iterdir()) == sorted(expected)
    for name in mine:
        assert (out / name).read_text() == "earlier"
    assert (out / "report.md").read_text() != "earlier"


def test_a_runs_digest_is_its_detections_whatever_their_order_origin_or_labels():
    from dem.track_tables import _run_digests

    rng = np.random.default_rng(8)
    pieces = [rng.normal(size=(int(n), 2)) for n in rng.integers(2, 9, 40)]
    starts = rng.integers(0, 30, len(pieces))

    def tracks(pieces, starts, run=0):
        offsets = np.cumsum([0] + [len(p) for p in pieces])
        frames = np.concatenate([s + np.arange(len(p))
                                 for p, s in zip(pieces, starts, strict=True)])  # fmt: skip
        return Tracks(np.concatenate(pieces), offsets, frames, frames.astype(float),
                      np.full(len(pieces), run))  # fmt: skip

    [digest] = _run_digests(tracks(pieces, starts)).values()
    order = rng.permutation(len(pieces))
    assert _run_digests(tracks([pieces[k] for k in order], starts[order] + 1000)) == {0: digest}
    assert _run_digests(tracks(pieces, starts, run=7)) == {7: digest}
    moved = [p.copy() for p in pieces]
    moved[5][1, 0] = np.nextafter(moved[5][1, 0], np.inf)  # one ulp of one sample
    swapped = [p.copy() for p in pieces]
    swapped[5][[0, 1]] = swapped[5][[1, 0]]  # two samples of one track in the other order
    split = [*pieces[:5], pieces[5][:1], pieces[5][1:], *pieces[6:]]  # one track cut in two
    later = starts + np.eye(len(pieces), dtype=int)[3]  # one track a frame later
    for other, at in ((moved, starts), (swapped, starts), (pieces, later),
                      (split, np.insert(starts, 6, starts[5] + 1))):  # fmt: skip
        assert _run_digests(tracks(other, at))[0] != digest
    # runs apart within one set of tracks, each with its own digest
    both = tracks(pieces + pieces[:10], np.concatenate([starts, starts[:10]]))
    both = dataclasses.replace(both, run=np.repeat([0, 1], [len(pieces), 10]))
    digests = _run_digests(both)
    assert digests[0] == digest and digests[1] != digest


def test_a_report_is_moved_into_place_all_or_none(tmp_path, monkeypatch):
    from dem.analysis import report

    def folders(old: dict, new: dict):
        out, staging = tmp_path / "out", tmp_path / "out" / ".report-x"
        shutil.rmtree(out, ignore_errors=True)
        staging.mkdir(parents=True)
        for folder, files in ((out, old), (staging, new)):
            for name, text in files.items():
                (folder / name).write_text(text)
        return out, staging

    def contents(out):
        return {p.name: p.read_text() for p in out.iterdir() if p.is_file()}

    old = {"report.md": "old md", "fig2_pdfs.png": "old fig2"}
    new = {"fig2_pdfs.png": "new fig2", "fig3_msd.png": "new fig3", "report.md": "new md",
           "report.json": "new json"}  # fmt: skip
    names = list(new)
    # a folder in the place of a file: refused before anything moves
    out, staging = folders(old, new)
    (out / "report.json").mkdir()
    with pytest.raises(InputError, match=r"report: .*report.json is not a file"):
        report._move_into_place(staging, out, names)
    assert contents(out) == old
    # a move that fails midway: the earlier files are put back, the new ones taken out
    out, staging = folders(old, new)
    calls, replace = [], os.replace

    def failing(source, target):
        calls.append(1)
        if len(calls) == 4:  # after fig2 (set aside, placed) and fig3 (placed)
            raise OSError("disk trouble")
        replace(source, target)

    monkeypatch.setattr(report.os, "replace", failing)
    with pytest.raises(OSError, match="disk trouble"):
        report._move_into_place(staging, out, names)
    monkeypatch.undo()
    assert contents(out) == old
    out, staging = folders(old, new)
    report._move_into_place(staging, out, names)  # and without the trouble it goes through
    assert contents(out) == new


def test_a_paper_case_that_is_not_one_of_the_papers_outlets_is_named_before_reading(tmp_path):
    from dem.analyze import analyze

    words = r"analyze: paper_cases\['k'\] must be one of the paper's outlets \['3.8 d', '11 d'\]"
    with pytest.raises(InputError, match=words + ", got '3.8'"):
        analyze([tmp_path / "absent.h5"], tmp_path / "out", paper_cases={"k": "3.8"})
    assert not (tmp_path / "out").exists()


def test_two_column_options_naming_one_column_are_refused(tmp_path, capsys):
    table = tmp_path / "take.csv"
    _detections().to_csv(table, index=False)
    out = tmp_path / "report"
    cases = ((["--x", "y"], "x and y name the same column 'y'"),
             (["--time", "frame"], "frame and time name the same column 'frame'"))  # fmt: skip
    for options, words in cases:
        assert main(["analyze-tracks", str(table), "--diameter", "1", *options, "--out",
                     str(out)]) == 2  # fmt: skip
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err, err
    assert not out.exists()
