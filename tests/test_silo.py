"""The silo protocol: scene files, the exact outlet, run files, resume bit for bit, the CLI."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem import __version__
from dem.protocol import SiloRun
from dem.runfile import RunRecord, open_run
from dem.scenes.silo import (
    PRESETS,
    SECTIONS,
    SiloScene,
    load_scene,
    outlet_floor,
    outlet_gap,
    silo_walls,
)  # fmt: skip
from dem.state import State, disks

TINY = Path(__file__).parent / "data" / "tiny_silo.toml"
# attributes that differ between two runs of the same data
VOLATILE = {"wall_time", "created"}


def _run_tiny(path, seed=3, packing=None):
    run = SiloRun(load_scene(str(TINY)), seed, path, chunks=1, packing=packing)
    return run.execute()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "run.h5"
    status = _run_tiny(path)
    return path, status


# -- scenes ----------------------------------------------------------------------------------
def test_scene_toml_round_trip_and_presets():
    for scene in PRESETS.values():
        assert SiloScene.from_toml(scene.to_toml()) == scene
    assert (
        PRESETS["paper-3.8d"].silo.outlet_width == 3.8 and PRESETS["paper-11d"].silo.grains == 5000
    )


@pytest.mark.parametrize("name", list(PRESETS))
def test_a_commented_preset_loads_back_as_the_preset_with_the_loaders_ranges(name):
    # what dem presets --toml prints: the same scene, and each comment's range is the one
    # the loader enforces (checked at both ends against the loader itself)
    text = PRESETS[name].to_toml(commented=True)
    assert SiloScene.from_toml(text) == PRESETS[name]
    noted = re.findall(r"^(\w+) = (\S+) +# (?:.*, )?(true or false|[\[(]\S+, \S+[\])])$",
                       text, flags=re.M)  # fmt: skip
    sections = {key: section for section, cls in SECTIONS.items() for key in
                (f.name for f in fields(cls))}  # fmt: skip
    assert sorted(key for key, _, _ in noted) == sorted(sections)
    for key, _, allowed in noted:
        if allowed == "true or false":
            continue
        integer = isinstance(PRESETS[name].value(key), int)
        low, high = (float(v) for v in allowed[1:-1].split(", "))

        def loads(value, key=key, integer=integer):
            literal = str(int(value)) if integer else repr(float(value))
            try:
                SiloScene.from_toml(f'extends = "{name}"\n[{sections[key]}]\n{key} = {literal}')
            except ValueError as error:
                return "outside the allowed range" not in str(error)  # another rule refused it
            return True

        below = low - 1 if integer else (low - max(abs(low), 1.0) * 1e-9)
        assert loads(low) == (allowed[0] == "["), key
        assert not loads(below), key
        if math.isfinite(high):
            assert loads(high) == (allowed[-1] == "]"), key
            assert not loads(high + 1 if integer else high * (1 + 1e-9)), key


def test_a_scene_file_extends_a_preset_and_states_only_what_it_changes():
    scene = SiloScene.from_toml('extends = "quick-11d"\n[silo]\noutlet_width = 6.0\n'
                                '[discharge]\nunclog = true\n')  # fmt: skip
    base = PRESETS["quick-11d"]
    assert scene == base.replace(name="custom", description="", outlet_width=6.0, unclog=True)
    assert scene.silo.grains == 1500 and scene.fill.hopper_mouth == 20.0  # from the preset
    # the full scene is what a run file records: no extends in it
    assert "extends" not in scene.to_toml() and SiloScene.from_toml(scene.to_toml()) == scene


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('extends = "quick-6d"', "extends = 'quick-6d' is not a preset; allowed: paper-11d, "
         "paper-3.8d, quick-11d, quick-3.8d"),
        ("extends = 3", "extends = 3 is not a preset"),
        ('[scene]\nextends = "quick-11d"', "extends goes at the top of the file"),
        ('extends = "quick-11d"\n[silo]\noutlet_width = 29.0', "must be < silo_width - 2 = 28"),
    ],
)  # fmt: skip
def test_bad_extends_is_a_clear_error(text, words):
    with pytest.raises(ValueError, match=None) as caught:
        SiloScene.from_toml(text, source="my.toml")
    assert words in str(caught.value) and str(caught.value).startswith(("my.toml", "scene:"))


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[silo]\noutlet_width = 60.0", "outlet_width = 60 must be < silo_width - 2"),
        ("[contact]\nk_n = -1.0", "k_n = -1.0 outside the allowed range"),
        ("[integration]\ndt = 0.01", "dt = 0.01 exceeds the stability estimate"),
        ("[silo]\ngrains = 1.5", "grains must be an integer"),
        ("[silo]\nwidth = 3", "unknown key 'width' in [silo]"),
        ("[hopper]\nangle = 3", "unknown section [hopper]"),
        ("[fill]\nhopper_angle = 90.0", "hopper_angle = 90.0 outside the allowed range"),
        ("[discharge]\nunclog = 1", "unclog must be true or false"),
        ("[silo\n", "not valid TOML"),
    ],
)
def test_bad_scene_files_name_the_field(text, words):
    with pytest.raises(ValueError, match=None) as caught:
        SiloScene.from_toml(text)
    assert words in str(caught.value)


def test_a_scene_file_with_a_byte_order_mark_reads_as_without(tmp_path):
    # "not valid TOML: Invalid statement (at line 1, column 1)" for a mark no editor shows
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + TINY.read_bytes())
    assert load_scene(str(path)) == load_scene(str(TINY))


def test_missing_scene_file_is_a_clear_error():
    with pytest.raises(ValueError, match="neither a preset"):
        load_scene("no/such/scene.toml")


@pytest.mark.parametrize("outlet", [3.8, 4.0, 6.3, 11.0, 12.5])
def test_outlet_clear_width_is_exact(outlet):
    walls = silo_walls(50.0, 10.0)
    resting = [[x, 0.5 - 2e-3] for x in np.arange(2.0, 9.0)]  # floor overlap 2e-3
    # a grain in the floor's notch nearest the left edge disk, touching the floor by 1e-3
    edge = 25.0 - 0.5 * outlet - 0.5
    notch = round(edge)
    height = np.sqrt(0.999**2 - 0.25) - 0.5
    grains = disks([*resting, [notch, height]])
    opened, removed = outlet_floor(State.concatenate(grains, walls), 25.0, outlet)
    assert outlet_gap(opened, 25.0) == pytest.approx(outlet, abs=1e-12)
    # the edge disk overlaps it by 1 - sqrt(dx^2 + h^2): removed iff more than 2e-3
    overlap = 1.0 - np.hypot(edge - notch, height + 0.5)
    expected = [grains.n - 1] if overlap > 2e-3 else []
    assert list(removed) == expected
    assert np.count_nonzero(~opened.fixed) == grains.n - len(expected)
    assert (outlet == 4.0) == (expected == [])  # 4 d puts the edge disk on a floor disk


# -- a run end to end --------------------------------------------------------------------------
def test_run_file_holds_the_protocol(tiny_run):
    path, status = tiny_run
    assert status == "complete"
    with open_run(path) as f:
        assert f.attrs["status"] == "complete"
        assert SiloScene.from_toml(f.attrs["scene"]) == load_scene(str(TINY))
        assert f.attrs["seed"] == 3 and f.attrs["library_version"]
        assert f.attrs["outlet_gap"] == pytest.approx(4.0, abs=1e-12)
        top_drop = f["observables/top_drop"][()]
        assert top_drop[-1] >= 1.0 > top_drop[-2]  # ended at the first block past the drop
        assert f.attrs["drop_time"] == pytest.approx(f["observables/time"][-1])
        # exits: each grain once, in time order, and gone from the silo
        exit_ids = f["exits/id"][()]
        assert len(np.unique(exit_ids)) == len(exit_ids) > 0
        assert np.all(np.diff(f["exits/time"][()]) >= 0)
        # frames: CSR offsets consistent; window grains only; mean fall per frame ~ resolution
        offset, position = f["tracking/offset"][()], f["tracking/position"][()]
        assert offset[0] == 0 and offset[-1] == len(position) == len(f["tracking/id"])
        x0, x1, z0, z1 = f["tracking"].attrs["window"]
        assert np.all((position[:, 0] >= x0) & (position[:, 0] <= x1))
        assert np.all((position[:, 1] >= z0) & (position[:, 1] <= z1))
        falls = _mean_falls(f)
        resolution = f["tracking"].attrs["resolution"]
        assert np.all(falls[1:] >= resolution)  # sampled once the mean fall reached it
        assert np.median(falls[1:]) < 1.5 * resolution
        stages = f["velocity_field/stage_drop"][()]
        np.testing.assert_allclose(stages, [0.25, 0.5, 0.75, 1.0])
        assert f["velocity_field/density"].shape[0] == 4


def _mean_falls(f):
    """Mean fall of the grains common to consecutive frames, from the stored frames."""
    offset, ids, z = f["tracking/offset"][()], f["tracking/id"][()], f["tracking/position"][:, 1]
    falls = [np.nan]
    for k in range(1, len(offset) - 1):
        a, b = slice(offset[k - 1], offset[k]), slice(offset[k], offset[k + 1])
        _, ia, ib = np.intersect1d(ids[a], ids[b], return_indices=True)
        falls.append(np.mean(z[a][ia] - z[b][ib]))
    return np.array(falls)


def _datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None
        )
        attrs = {k: v for k, v in f.attrs.items() if k not in VOLATILE}
    return out, attrs


def _start_and_stop_in_the_discharge(path, stop_signal, packing=None):
    """Run the tiny scene in a subprocess (making ``packing``, if given) and send it
    ``stop_signal`` once its file holds a checkpoint inside the discharge."""
    code = (  # a shell's background jobs ignore SIGINT: restore Python's Ctrl-C handler
        "import signal, sys, numba; signal.signal(signal.SIGINT, signal.default_int_handler);"
        "numba.set_num_threads(1); sys.path.insert(0, 'tests');"
        "from test_silo import _run_tiny; _run_tiny(sys.argv[1], packing=sys.argv[2] or None)"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", code, str(path), str(packing or "")],
        cwd=Path(__file__).parents[1], stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline, reached = time.monotonic() + 300, False  # minutes on a loaded machine
    while not reached and time.monotonic() < deadline and process.poll() is None:
        if path.is_file():
            with h5py.File(path, "r") as f:  # written by rename: always a whole file
                # a checkpoint with window frames in it (the damage tests cut them in half)
                lengths = json.loads(f["checkpoint"].attrs["state"]).get("lengths", {})
                reached = f.attrs["phase"] == "discharge" and lengths.get("tracking/id", 0) > 1
        time.sleep(0.02)
    if process.poll() is not None:
        pytest.skip("the run ended before it could be stopped (machine too fast for the test)")
    if not reached:  # stopped anyway, the tests would damage a file of another phase
        process.kill()
        process.wait(timeout=60)
        pytest.fail("the tiny run held no discharge checkpoint after 300 s")
    os.kill(process.pid, stop_signal)
    process.wait(timeout=60)


@pytest.mark.parametrize(
    ("stop_signal", "status"), [(signal.SIGKILL, "running"), (signal.SIGINT, "interrupted")]
)
def test_resume_after_a_stop_gives_the_same_data_bit_for_bit(
    tiny_run, tmp_path, stop_signal, status, capsys
):
    reference, _ = tiny_run
    path = tmp_path / "stopped.h5"
    _start_and_stop_in_the_discharge(path, stop_signal)
    with h5py.File(path, "r") as f:
        # SIGKILL leaves no chance to say anything else
        assert f.attrs["status"] == status, f.attrs.get("message")
    _readers_take_an_unfinished_run(path, status, capsys)
    assert SiloRun.resume(path).execute() == "complete"
    ours, our_attrs = _datasets(path)
    theirs, their_attrs = _datasets(reference)
    assert set(ours) == set(theirs)
    for name in theirs:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)
    assert {k: str(v) for k, v in our_attrs.items()} == {k: str(v) for k, v in their_attrs.items()}
    with pytest.raises(ValueError, match="the run is finished"):
        SiloRun.resume(path)


def test_the_packing_is_recorded_absolute_and_a_discharge_resumes_without_it(
    tiny_run, tmp_path, monkeypatch
):
    # resumed from another working folder, a relative packing path named another file; past
    # the fill the packing is neither read nor written, so a resume there needs none
    monkeypatch.chdir(tmp_path)
    run = SiloRun(load_scene(str(TINY)), 3, "relative.h5", chunks=1, packing="packing.h5")
    assert run.record.attrs["packing_file"] == str(tmp_path / "packing.h5")
    reference, _ = tiny_run
    path, packing = tmp_path / "stopped.h5", tmp_path / "gone" / "packing.h5"
    packing.parent.mkdir()
    _start_and_stop_in_the_discharge(path, signal.SIGINT, packing)
    for item in packing.parent.iterdir():
        item.unlink()
    packing.parent.rmdir()
    assert SiloRun.resume(path).execute() == "complete"
    ours, _ = _datasets(path)
    theirs, _ = _datasets(reference)
    for name in theirs:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)


def test_a_run_file_records_the_digest_of_the_code_that_made_it(tiny_run, tmp_path, monkeypatch):
    # the version string stays 0.1.0 between releases; the digest of the sources does not
    import dem.protocol
    from dem.runfile import digest_of_sources, read_summary, source_digest

    reference, _ = tiny_run
    assert read_summary(reference).source_digest == source_digest()
    tree = tmp_path / "tree" / "pkg"
    tree.mkdir(parents=True)
    (tree / "a.py").write_text("x = 1\n")
    before = digest_of_sources([tree])
    assert digest_of_sources([tree]) == before and len(before) == 16
    (tree / "a.py").write_text("x = 2\n")
    assert digest_of_sources([tree]) != before
    # resumed by other code: the file names both
    path = tmp_path / "stopped.h5"
    _start_and_stop_in_the_discharge(path, signal.SIGINT)
    monkeypatch.setattr(dem.protocol, "source_digest", lambda: "0123456789abcdef")
    assert SiloRun.resume(path).execute() == "complete"
    assert read_summary(path).source_digest == f"{source_digest()}+0123456789abcdef"


def _readers_take_an_unfinished_run(path, status, capsys):
    """dem info (plain and JSON) reads a file of any status; dem analyze skips it, saying so."""
    from dem.analyze import analyze
    from dem.cli import main

    capsys.readouterr()
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == status
    assert main(["info", str(path)]) == 0
    assert f"status     {status}" in capsys.readouterr().out
    with pytest.raises(ValueError, match="none of the run files holds a finished discharge"):
        analyze([path], path.parent / "report")


def test_a_failure_in_the_discharge_keeps_the_data_and_resumes(tiny_run, tmp_path, capsys,
                                                                monkeypatch):  # fmt: skip
    from dem.protocol import RunFailed

    reference, _ = tiny_run
    path = tmp_path / "failed.h5"
    original, calls = SiloRun._observe, []

    def failing(self):
        calls.append(1)
        if len(calls) == 40:  # well inside the discharge, after a checkpoint
            raise ZeroDivisionError("injected")
        return original(self)

    monkeypatch.setattr(SiloRun, "_observe", failing)
    with pytest.raises(RunFailed, match="ZeroDivisionError: injected"):
        _run_tiny(path)
    monkeypatch.undo()
    with h5py.File(path, "r") as f:
        assert f.attrs["status"] == "failed" and "injected" in f.attrs["message"]
    _readers_take_an_unfinished_run(path, "failed", capsys)
    assert SiloRun.resume(path).execute() == "complete"
    ours, _ = _datasets(path)
    theirs, _ = _datasets(reference)
    for name in theirs:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)


def test_packing_reuse_gives_the_same_discharge(tiny_run, tmp_path):
    reference, _ = tiny_run
    packing = tmp_path / "packing.h5"
    scene = load_scene(str(TINY))
    SiloRun(scene, 3, tmp_path / "first.h5", chunks=1, packing=packing).execute()
    assert packing.is_file()
    # a packing serves every chunk count: a chunked step is the serial one
    second = SiloRun(scene, 3, tmp_path / "second.h5", chunks=2, packing=packing)
    assert second.execute() == "complete"
    assert second.record.attrs["packing_reused"]
    # the fill's cost stays with the run that made it, and the reuser says what it took
    from dem.runfile import read_summary

    made, took = read_summary(tmp_path / "first.h5"), read_summary(tmp_path / "second.h5")
    assert made.packing_fill_wall_time is None and took.wall_time_phases["fill"] == 0.0
    assert took.packing_fill_wall_time == made.wall_time_phases["fill"] > 0
    ours, _ = _datasets(tmp_path / "second.h5")
    theirs, _ = _datasets(reference)
    for name in theirs:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)
    with pytest.raises(ValueError, match=r"another scene or seed \(differs in seed: 3, not 4\)"):
        SiloRun(scene, 4, tmp_path / "third.h5", chunks=1, packing=packing)
    other = scene.replace(grains=190)  # the seed is named beside a scene's field too
    with pytest.raises(ValueError, match=r"\(differs in grains, seed: 3, not 4\)"):
        SiloRun(other, 4, tmp_path / "third.h5", chunks=1, packing=packing)
    # a packing that is no HDF5 file is named as the packing, not as a run file
    text = tmp_path / "text.h5"
    text.write_text("not a packing")
    with pytest.raises(ValueError, match=rf"^packing {re.escape(str(text))}: run file .* is not "
                                         r"an HDF5 file"):  # fmt: skip
        SiloRun(scene, 3, tmp_path / "third.h5", chunks=1, packing=text)
    # a finished run of the seed is no settled packing: its state is the discharge's end
    with pytest.raises(ValueError, match="not a settled packing"):
        SiloRun(scene, 3, tmp_path / "third.h5", chunks=1, packing=tmp_path / "first.h5")
    # a damaged packing is named with what it lacks (it was a bare KeyError)
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(packing.read_bytes())
    with h5py.File(damaged, "a") as f:
        del f["checkpoint/positions"]
    with pytest.raises(ValueError, match=rf"{re.escape(str(damaged))}: damaged run file, "
                       r"missing dataset checkpoint/positions"):  # fmt: skip
        SiloRun(scene, 3, tmp_path / "third.h5", chunks=1, packing=damaged)
    # another library version's packing is not discharged by this one
    with h5py.File(packing, "a") as f:
        f.attrs["library_version"] = "0.0.1"
    words = (f"packing {packing} was written by silo-superstat 0.0.1, this is {__version__}: "
             "a run file holds the trajectory of one version; not used (delete it to fill it "
             "anew, or name another packing file)")  # fmt: skip
    with pytest.raises(ValueError, match=f"^{re.escape(words)}$"):
        SiloRun(scene, 3, tmp_path / "third.h5", chunks=1, packing=packing)
    assert not (tmp_path / "third.h5").exists()


def test_resume_refuses_a_run_file_of_another_library_version(tiny_run, tmp_path, capsys):
    # a run file holds one version's trajectory: continuing it with other code would mix two
    # (the version is checked first, so a finished run shows it as well as a stopped one)
    from dem.cli import main

    path = tmp_path / "other.h5"
    path.write_bytes(tiny_run[0].read_bytes())
    with h5py.File(path, "a") as f:
        f.attrs["library_version"] = "0.0.1"
    before = path.read_bytes()
    assert main(["run", "--resume", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"{path}: the run was written by silo-superstat 0.0.1, this is {__version__}" in err
    assert err.endswith("not resumed (run the seed anew)\n"), err
    assert path.read_bytes() == before


@pytest.mark.parametrize("chunks", [1, 2])
def test_the_scan_in_the_kernel_records_what_a_scan_every_4_steps_in_python_does(
    tiny_run, tmp_path, monkeypatch, chunks
):
    # the reference: the exit and window scan called from Python on every 4th step, the
    # writer's function deciding itself (as before the kernel took the test over)
    import numba

    import dem.protocol
    from dem.simulation import Writer

    scene = load_scene(str(TINY))
    seed = 3
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # the chunked kernel's scan, not its speed on shared cores
    try:
        SiloRun(scene, seed, tmp_path / "kernel.h5", chunks=chunks).execute()
        monkeypatch.setattr(dem.protocol, "Writer",
                            lambda every, function, due: Writer(every, function))  # fmt: skip
        SiloRun(scene, seed, tmp_path / "python.h5", chunks=chunks).execute()
    finally:
        numba.set_num_threads(threads)
    ours, _ = _datasets(tmp_path / "kernel.h5")
    theirs, _ = _datasets(tmp_path / "python.h5")
    assert ours.keys() == theirs.keys()
    assert ours["exits/id"].size > 10 and ours["tracking/time"].size > 50  # both at work
    for name in theirs:
        np.testing.assert_array_equal(ours[name], theirs[name], err_msg=name)
    # and the run is the one every other test knows, on any chunk count
    reference, _ = _datasets(tiny_run[0])
    np.testing.assert_array_equal(ours["tracking/position"], reference["tracking/position"])


def test_a_failed_save_leaves_no_partial_file_and_the_old_file_whole(tmp_path, monkeypatch):
    # a full disk mid-save: the partial file went on holding the space, the run file stays
    import dem.runfile

    record = RunRecord({"seed": 1})
    record.append("a/b", [1.0, 2.0])
    record.save(tmp_path / "r.h5")
    before = (tmp_path / "r.h5").read_bytes()
    record.append("a/b", [3.0])

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(dem.runfile, "create_dataset", full_disk)
    with pytest.raises(OSError, match="No space left"):
        record.save(tmp_path / "r.h5")
    assert not (tmp_path / "r.h5.partial").exists()
    assert (tmp_path / "r.h5").read_bytes() == before


def test_run_record_round_trip(tmp_path):
    record = RunRecord({"seed": 1, "wall_time": {"fill": 1.5}})
    record.append("a/b", [1.0, 2.0])
    record.append("a/b", [3.0])
    record.arrays["grid"] = np.arange(3.0)
    record.group_attrs["a"] = {"window": [1.0, 2.0]}
    record.save(tmp_path / "r.h5")
    back = RunRecord.load(tmp_path / "r.h5")
    np.testing.assert_array_equal(back.column("a/b"), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(back.arrays["grid"], np.arange(3.0))
    assert json.loads(back.attrs["wall_time"]) == {"fill": 1.5}
    assert not (tmp_path / "r.h5.partial").exists()
    with pytest.raises(ValueError, match="not a silo run file"):
        with h5py.File(tmp_path / "other.h5", "w"):
            pass
        open_run(tmp_path / "other.h5")


def test_scene_sections_round_trip_every_field_type():
    # strings TOML cannot hold unescaped (newlines, quotes, DEL), ints, floats, booleans
    scene = PRESETS["quick-11d"].replace(
        description='two\nlines "quoted" \\ and\ttab, a\x7fb', grains=123, dt=1e-4,
        unclog=True, stages=3,
    )  # fmt: skip
    back = SiloScene.from_toml(scene.to_toml())
    assert back == scene and back.description == 'two\nlines "quoted" \\ and\ttab, a\x7fb'
    for name in ("../escaped", "", ".hidden", "a/b", "a\x7fb"):  # a name is a folder
        with pytest.raises(ValueError, match="one safe path component"):
            scene.replace(name=name)
    assert (back.silo.grains, back.integration.dt, back.discharge.unclog) == (123, 1e-4, True)
    # numpy scalars are numbers; one table gives every range
    assert (
        SiloScene().replace(grains=np.int64(100), outlet_width=np.float32(6.0)).silo.grains == 100
    )
    with pytest.raises(ValueError, match=r"\[measure\] stages = 0 outside the allowed range"):
        SiloScene().replace(stages=0)
    with pytest.raises(ValueError, match="unknown field"):
        SiloScene().replace(outlet=3)


def test_fill_key_is_shared_by_outlets_and_moved_by_fill_fields():
    quick = PRESETS["quick-11d"]
    assert quick.fill_key() == PRESETS["quick-3.8d"].fill_key()
    assert quick.key() != PRESETS["quick-3.8d"].key()
    for change in ({"dt": 1e-4}, {"hopper_angle": 40.0}, {"checkpoint_interval": 2.0}):
        assert quick.replace(**change).fill_key() != quick.fill_key(), change
    # name and description are not the scene's identity, nor the chunk count (which
    # changes no bit): runs and packings of any chunk count are shared
    assert quick.replace(name="other", description="").key() == quick.key()
    assert quick.replace(chunks=4).key() == quick.key()
    assert quick.replace(chunks=4).fill_key() == quick.fill_key()
    assert "chunks = 4" in quick.replace(chunks=4).to_toml()  # still recorded
    assert quick.packing_differences(quick.replace(mu=0.3, window_size=10.0)) == ["mu"]


def test_progress_json_round_trip():
    from dem.protocol import Progress

    progress = Progress(phase="discharge", fill_time=1.5, top0=40.25, window=[1.0, 2.0, 3.0, 4.0],
                        stage=2, frames=17, unclogs=1, lengths={"exits/time": 5},
                        rng=np.random.default_rng(3).bit_generator.state)  # fmt: skip
    data = json.loads(json.dumps(progress.to_json()))
    assert Progress.from_json(data) == progress
    assert Progress.from_json({"phase": "fill"}) == Progress()
    with pytest.raises(ValueError, match="unknown checkpoint state"):
        Progress.from_json({"phase": "fill", "memo": 1})


def test_run_summary_is_read_once_typed(tiny_run):
    from dem.runfile import read_run, read_summary

    path, status = tiny_run
    run = read_run(path)
    summary = read_summary(path)
    assert run.summary == summary and summary.status == status
    assert summary.scene == load_scene(str(TINY))
    assert summary.outlet_gap == pytest.approx(summary.scene.silo.outlet_width, abs=1e-9)
    assert summary.exits == run.exit_times.size and summary.frames == run.tracking.time.size
    assert json.loads(json.dumps(summary.as_dict()))["outlet_gap"] == summary.outlet_gap


def test_a_recorded_scene_reads_back_under_a_stricter_time_step_check(tiny_run, tmp_path):
    # a run made when the stability estimate allowed its dt stays readable (its data are
    # what they are), while a new scene, or a simulation of it, is refused that dt
    from dem.runfile import read_summary
    from dem.simulation import Simulation, stability_estimate

    path, _ = tiny_run
    copy = tmp_path / "older.h5"
    copy.write_bytes(path.read_bytes())
    scene = read_summary(path).scene
    limit = stability_estimate(scene.law, scene.smallest_diameter,
                               scene.integration.overlap_limit).limit  # fmt: skip
    text = scene.to_toml().replace(f"dt = {scene.integration.dt!r}", f"dt = {2 * limit!r}")
    assert f"dt = {2 * limit!r}" in text
    with h5py.File(copy, "a") as f:
        f.attrs["scene"] = text
    assert read_summary(copy).scene.integration.dt == 2 * limit
    with pytest.raises(ValueError, match=r"scene: dt = .* exceeds the stability estimate"):
        SiloScene.from_toml(text)
    with pytest.raises(ValueError, match=r"Simulation: dt = .* exceeds the stability estimate"):
        Simulation(disks([[0.0, 0.0]]), scene.law, dt=2 * limit)


def test_reading_d_from_the_run_files_own_velocity_stages(tiny_run):
    # the stages begin after the opening: the increments before the first stage (and any
    # where the field has no material) are dropped, the others get the field's own value
    from dem.analysis import increments, local_drift
    from dem.runfile import read_local_velocity, read_tracks, read_velocity_stages

    path, _ = tiny_run
    tracks = read_tracks(path)
    field = read_local_velocity(path, min_density=0.2)
    reading = local_drift(tracks, velocity=field)
    steps = increments(tracks)
    first, last = read_velocity_stages(path).stage_time[0][[0, -1]]
    before = steps.mid_time < first
    assert before.any() and not reading.keep[before].any()
    assert np.all(steps.mid_time[reading.keep] <= last) and reading.keep.sum() > 100
    kept = reading.keep
    expected = field(steps.midpoint[kept], steps.mid_time[kept]) * steps.duration[kept, None]
    np.testing.assert_allclose(reading.drift, expected)


def test_analyze_counts_each_run_once(tiny_run, tmp_path):
    from dem.analyze import analyze

    path, _ = tiny_run
    with pytest.raises(ValueError, match="given twice"):
        analyze([path, path], tmp_path / "a")
    hard = tmp_path / "hard.h5"
    hard.hardlink_to(path)
    with pytest.raises(ValueError, match="given twice"):
        analyze([path, hard], tmp_path / "a")
    copy = tmp_path / "copy.h5"
    copy.write_bytes(path.read_bytes())
    out = tmp_path / "b" / "report"
    with pytest.raises(ValueError, match="hold the same scene and seed"):
        analyze([path, copy], out)
    assert not (tmp_path / "b").exists()  # the folders made for the report are taken back


@pytest.fixture(scope="module")
def stopped_in_the_discharge(tmp_path_factory):
    path = tmp_path_factory.mktemp("stopped") / "stopped.h5"
    _start_and_stop_in_the_discharge(path, signal.SIGINT)
    return path


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("frames", -1, "frames = -1, expected an integer >= 0"),
        ("window", None, "window = None, expected 4 finite numbers"),
        ("top0", "a", "top0 = 'a', expected a finite number"),
        ("last_exit", float("nan"), "last_exit = nan, expected a finite number"),
        ("lengths", {"tracking/id": 1.5}, "lengths = {'tracking/id': 1.5}, expected an object"),
    ],
)
def test_resume_refuses_a_checkpoint_state_of_the_wrong_values(
    stopped_in_the_discharge, tmp_path, key, value, words
):
    # the state is JSON text under no checksum: -1 frames was taken, a null window reached
    # numba as a TypingError
    path = tmp_path / "damaged.h5"
    path.write_bytes(stopped_in_the_discharge.read_bytes())
    with h5py.File(path, "a") as f:
        state = json.loads(f["checkpoint"].attrs["state"])
        state[key] = value
        f["checkpoint"].attrs["state"] = json.dumps(state)
    before = path.read_bytes()
    with pytest.raises(ValueError, match=re.escape(f"damaged run file: the checkpoint's "
                                                   f"attribute 'state' has {words}")):  # fmt: skip
        SiloRun.resume(path)
    assert path.read_bytes() == before


@pytest.mark.parametrize("series", ["tracking/id", "fill/kinetic_energy", "snapshots/id"])
def test_resume_refuses_a_damaged_file(tmp_path, series):
    path = tmp_path / "stopped.h5"
    _start_and_stop_in_the_discharge(path, signal.SIGINT)
    with h5py.File(path, "a") as f:  # cut a series below its checkpoint's length
        recorded = json.loads(f["checkpoint"].attrs["state"])["lengths"][series]
        f[series].resize(recorded // 2, axis=0)
    before = path.read_bytes()
    with pytest.raises(ValueError, match=f"damaged run file: series {series} has"):
        SiloRun.resume(path)
    assert path.read_bytes() == before  # a refused resume leaves the file as it was


@pytest.mark.parametrize("attribute", ["status", "seed", "chunks"])
def test_a_missing_attribute_names_the_file(tiny_run, tmp_path, attribute, capsys):
    from dem.cli import main

    path, _ = tiny_run
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(path.read_bytes())
    with h5py.File(damaged, "a") as f:
        del f.attrs[attribute]
    assert main(["info", str(damaged)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{damaged}: damaged run file, missing" in err
    assert attribute in err


def test_the_fill_bar_counts_toward_the_settle_criterion(capsys):
    # issue 18: the bar counted to max_fill_time (600 tau), an ETA in hours
    from dem.protocol import _FillBar

    fill = PRESETS["quick-11d"].fill.__class__(settle_energy=1e-3, max_fill_time=600.0)
    bar = _FillBar(200, fill, show=True)
    bar.update(3.0, 50, 5.0)
    assert (bar.bar.n, bar.bar.total, bar.bar.unit) == (150, 200, "grains")
    bar.update(20.0, 0, 1e-1)  # the last grain passed the mouth: settling starts from 1e-1
    assert (bar.bar.n, bar.bar.total, bar.bar.unit) == (0, 100, "%")
    bar.update(25.0, 0, 1e-2)  # half-way to 1e-3 in log
    assert bar.bar.n == 50
    bar.update(26.0, 0, 3e-2)  # the energy went up again: the bar does not go back
    assert bar.bar.n == 50
    bar.update(30.0, 0, 9e-4)  # settled
    assert bar.bar.n == 100
    bar.close()
    assert "settle: energy per grain down to 0.001" in capsys.readouterr().err


def test_analyze_says_what_it_is_doing_and_ctrl_c_is_one_line(tiny_run, tmp_path, capsys,
                                                               monkeypatch):  # fmt: skip
    # issue 18: dem analyze was silent for 73 s; stopped in the statistics (a minute an
    # outlet at quick scale), it says which outlet it was on and exits 130
    import dem.analysis.report.statistics
    from dem.cli import main

    def stopped(data, rng):
        raise KeyboardInterrupt

    # one outlet: its statistics run in this process (more go to a process pool)
    monkeypatch.setattr(dem.analysis.report.statistics, "outlet_statistics", stopped)
    path, _ = tiny_run
    assert main(["analyze", str(path), "--out", str(tmp_path / "a")]) == 130
    err = capsys.readouterr().err
    assert "statistics (fits, bootstrap)" in err and "D = 4 d, 1 runs" in err
    assert err.rstrip().splitlines()[-1] == "dem: interrupted (Ctrl-C)"


def test_a_window_reaching_outside_the_pile_is_said(tmp_path):
    # 200 grains fill ~15 d: a 12 d window at 0.75 H runs from below ~6 d to above the top
    # (a review's scene ran and was analysed without a word)
    scene = load_scene(str(TINY)).replace(window_size=12.0, target_drop=0.2)
    run = SiloRun(scene, 3, tmp_path / "wide.h5", chunks=1)
    with pytest.warns(UserWarning, match=r"wide.h5: the tracking window z = .* reaches outside "
                                         r"the pile \(floor at 0, top at "):  # fmt: skip
        run.execute()
