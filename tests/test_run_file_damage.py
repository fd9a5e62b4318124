"""Damaged and corrupt run files, and outputs that cannot be written: every error names the
file and the dataset or attribute (or the output), in one line, before any compute."""

import dataclasses
import json
import math
import os
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem.checks import InputError
from dem.cli import main
from dem.protocol import RunInterrupted, SiloRun
from dem.runfile import (
    DISCHARGE_DATASETS,
    OBSERVABLES,
    RunRecord,
    read_run,
    read_snapshots,
    read_summary,
    read_tracks,
    read_velocity_stages,
)
from dem.scenes.silo import load_scene

TINY = Path(__file__).parent / "data" / "tiny_silo.toml"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The tiny scene interrupted (an injected Ctrl-C) inside the discharge, and the same run
    resumed to its end: ``(interrupted, finished)`` paths."""
    folder = tmp_path_factory.mktemp("damage")
    interrupted, finished = folder / "interrupted.h5", folder / "finished.h5"
    original, calls = SiloRun._observe, []

    def ctrl_c(self):
        calls.append(1)
        if len(calls) == 40:  # inside the discharge, after a checkpoint
            raise KeyboardInterrupt
        return original(self)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(SiloRun, "_observe", ctrl_c)
        with pytest.raises(RunInterrupted):
            SiloRun(load_scene(str(TINY)), 3, interrupted, chunks=1).execute()
    finished.write_bytes(interrupted.read_bytes())
    assert SiloRun.resume(finished).execute() == "complete"
    return interrupted, finished


def _copy(source: Path, folder: Path, name: str = "damaged.h5") -> Path:
    target = folder / name
    target.write_bytes(source.read_bytes())
    return target


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("dem: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return err


# -- item 6: checksums ------------------------------------------------------------------------
def test_every_dataset_is_checksummed(runs):
    _, finished = runs
    datasets = []
    with h5py.File(finished, "r") as f:
        f.visititems(lambda n, o: datasets.append(o) if isinstance(o, h5py.Dataset) else None)
        assert len(datasets) > 30
        for dataset in datasets:  # HDF5's own record of the dataset's filters
            assert dataset.fletcher32 and dataset.chunks is not None, dataset.name
        assert f["tracking/position"].maxshape == (None, 2)  # series stay appendable
        # the readers' list of what an opened run holds is what the protocol writes
        assert set(DISCHARGE_DATASETS) <= {d.name.lstrip("/") for d in datasets}
        assert set(f["observables"]) == set(OBSERVABLES)


def _flip_in_data(path: Path, name: str) -> None:
    """Invert 16 bytes in the middle of the first stored chunk of dataset ``name``."""
    with h5py.File(path, "r") as f:
        chunk = f[name].id.get_chunk_info(0)
    data = bytearray(path.read_bytes())
    middle = chunk.byte_offset + chunk.size // 2 - 8
    data[middle : middle + 16] = bytes(b ^ 0xFF for b in data[middle : middle + 16])
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("name", ["tracking/position", "observables/top_drop", "exits/time"])
def test_flipped_bytes_in_a_dataset_are_an_error_naming_file_and_dataset(runs, tmp_path, name):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    _flip_in_data(damaged, name)
    with pytest.raises(ValueError, match=f"{damaged}: damaged run file: dataset {name} fails"):
        read_run(damaged)


def test_flipped_bytes_in_a_snapshot_are_an_error_naming_file_and_dataset(runs, tmp_path):
    # read_run reads the first snapshot's rows (the settled disks), read_snapshots all of them:
    # both through the checksum check, not a raw OSError from h5py
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    _flip_in_data(damaged, "snapshots/position")
    message = f"{damaged}: damaged run file: dataset snapshots/position fails its checksum"
    with pytest.raises(ValueError, match=message):
        read_run(damaged)
    with pytest.raises(ValueError, match=message):
        read_snapshots(damaged)


def test_a_snapshot_file_without_its_scene_names_the_attribute(runs, tmp_path):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        del f.attrs["scene"]
    with pytest.raises(ValueError, match=f"{damaged}: damaged run file, missing attribute 'scene'"):
        read_snapshots(damaged)


# the statuses and phases docs/data-format.md lists: every one reads, anything else is damage
@pytest.mark.parametrize(
    "status", ["running", "complete", "clogged", "timeout", "failed", "interrupted"]
)
def test_every_documented_status_reads(runs, tmp_path, status):
    _, finished = runs
    path = _copy(finished, tmp_path)
    with h5py.File(path, "a") as f:
        f.attrs["status"] = status
    assert read_summary(path).status == status


@pytest.mark.parametrize(("attribute", "value"), [("status", "bogus"), ("phase", "later")])
def test_a_status_or_phase_no_writer_leaves_is_damage(runs, tmp_path, attribute, value, capsys):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        f.attrs[attribute] = value
    assert main(["info", str(damaged)]) == 2
    err = _one_line_error(capsys)
    expected = f"{damaged}: damaged run file: attribute {attribute!r} = {value!r}, expected one of"
    assert expected in err


def test_no_run_files_is_an_error_naming_the_argument():
    with pytest.raises(ValueError, match="read_tracks: paths must name at least one run file"):
        read_tracks([])
    with pytest.raises(ValueError, match="read_velocity_stages: paths must name at least one"):
        read_velocity_stages([])


def test_the_same_flip_without_checksums_goes_unnoticed(tmp_path):
    # the reference: the filter is what catches it (an unchecked file reads other numbers)
    values = np.arange(4096.0)
    for fletcher32 in (False, True):
        path = tmp_path / f"f{fletcher32}.h5"
        with h5py.File(path, "w") as f:
            f.create_dataset("x", data=values, chunks=True, fletcher32=fletcher32)
        _flip_in_data(path, "x")
        with h5py.File(path, "r") as f:
            if fletcher32:
                with pytest.raises(OSError, match="filter returned failure"):
                    f["x"][()]
            else:
                assert np.count_nonzero(f["x"][()] != values) > 0


def test_a_corrupt_checkpoint_refuses_the_resume(runs, tmp_path):
    interrupted, _ = runs
    damaged = _copy(interrupted, tmp_path)
    _flip_in_data(damaged, "checkpoint/positions")
    before = damaged.read_bytes()
    with pytest.raises(ValueError, match="dataset checkpoint/positions fails its checksum"):
        SiloRun.resume(damaged)
    assert damaged.read_bytes() == before


def test_a_resized_and_appended_checksummed_series_reads_back(runs, tmp_path):
    _, finished = runs
    path = _copy(finished, tmp_path)
    with h5py.File(path, "a") as f:
        exits = f["exits/time"]
        old = exits[()]
        exits.resize(old.size + 3, axis=0)
        exits[old.size :] = [100.0, 101.0, 102.0]
    run = read_run(path)
    np.testing.assert_array_equal(run.exit_times, [*old, 100.0, 101.0, 102.0])
    assert run.summary.exits == old.size + 3


def test_a_file_written_without_checksums_reads_the_same(runs, tmp_path):
    # format version 1 before the checksums: the same layout, contiguous unfiltered datasets
    _, finished = runs
    plain = tmp_path / "plain.h5"
    with h5py.File(finished, "r") as source, h5py.File(plain, "w") as target:
        target.attrs.update(source.attrs)

        def copy(name, item):
            if isinstance(item, h5py.Dataset):
                target.create_dataset(name, data=item[()], maxshape=item.maxshape)
            else:
                target.require_group(name)
            target[name].attrs.update(item.attrs)

        source.visititems(copy)
    with h5py.File(plain, "r") as f:
        assert not f["exits/time"].fletcher32 and f.attrs["format_version"] == 1
    ours, theirs = read_run(plain), read_run(finished)
    assert ours.summary == dataclasses.replace(theirs.summary, path=str(plain))
    np.testing.assert_array_equal(ours.tracking.position, theirs.tracking.position)
    np.testing.assert_array_equal(ours.stages.momentum, theirs.stages.momentum)
    assert RunRecord.load(plain).checkpoint.keys() == RunRecord.load(finished).checkpoint.keys()


def test_a_deleted_exits_time_is_a_missing_dataset_not_no_exits(runs, tmp_path, capsys):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        del f["exits/time"]
    assert main(["info", str(damaged)]) == 2
    assert f"{damaged}: damaged run file, missing dataset exits/time" in _one_line_error(capsys)


def test_observables_of_different_lengths_are_named(runs, tmp_path, capsys):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        f["observables/time"].resize(f["observables/time"].shape[0] - 1, axis=0)
    assert main(["analyze", str(damaged), "--out", str(tmp_path / "report")]) == 2
    assert f"{damaged}: damaged run file: the /observables series differ in length" in (
        _one_line_error(capsys)
    )


def test_an_interrupted_run_with_ragged_observables_is_skipped_not_refused(runs, tmp_path, capsys):
    # a Ctrl-C can land between two series' appends: the interrupted file is left ragged,
    # and dem analyze skips it (saying so) beside a finished run, as any unfinished run
    interrupted, finished = runs
    ragged = tmp_path / "ragged.h5"
    ragged.write_bytes(interrupted.read_bytes())
    with h5py.File(ragged, "a") as f:
        f["observables/time"].resize(f["observables/time"].shape[0] - 1, axis=0)
    other = tmp_path / "finished.h5"
    other.write_bytes(finished.read_bytes())
    with h5py.File(other, "a") as f:  # another seed: the same run twice is refused
        f.attrs["seed"] = 4
    assert main(["analyze", str(other), str(ragged), "--out", str(tmp_path / "report")]) == 0
    assert (
        f"{ragged} (interrupted: no finished discharge)"
        in (tmp_path / "report" / "report.md").read_text()
    )  # and on the terminal, not only in the report
    skipped = f"analyze: skipped {ragged} (interrupted: no finished discharge)\n"
    assert skipped in capsys.readouterr().err


@pytest.mark.parametrize("item", ["velocity_field/x", "velocity_field/stage_time"])
def test_a_rewritten_velocity_grid_that_does_not_match_its_fields_is_named(
    runs, tmp_path, item, capsys
):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        shorter = f[item][:-1]
        del f[item]
        f[item] = shorter
    assert main(["analyze", str(damaged), "--out", str(tmp_path / "report")]) == 2
    err = _one_line_error(capsys)
    assert f"{damaged}: damaged run file: /velocity_field shapes do not match its grid" in err
    with pytest.raises(InputError, match="velocity_field shapes"):
        read_velocity_stages([damaged])


def test_rewritten_tracking_offsets_out_of_order_are_named(runs, tmp_path, capsys):
    # the length and the last value were checked, not the order: a bare numpy ValueError
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        offset = f["tracking/offset"][()]
        offset[1], offset[2] = offset[2], offset[1] - 1
        del f["tracking/offset"]
        f["tracking/offset"] = offset
    assert main(["analyze", str(damaged), "--out", str(tmp_path / "report")]) == 2
    assert f"{damaged}: /tracking offsets do not match id and position" in _one_line_error(capsys)


def test_a_rewritten_exits_time_with_a_nan_is_named_not_a_linear_algebra_crash(
    runs, tmp_path, capsys
):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        times = f["exits/time"][()]
        times[len(times) // 2] = np.nan
        del f["exits/time"]
        f["exits/time"] = times
    assert main(["info", str(damaged)]) == 2
    assert f"{damaged}: damaged run file: exits/time holds non-finite times" in _one_line_error(
        capsys
    )


# -- item 11: damaged files in info, analyze, resume --------------------------------------------
@pytest.mark.parametrize(
    ("item", "words"),
    [
        ("tracking/position", "missing dataset tracking/position"),
        ("velocity_field", "missing dataset velocity_field/x"),
        ("observables/neighbours_window", "missing dataset observables/neighbours_window"),
        ("packing", "missing group packing"),  # not "not measured"
    ],
)
def test_a_deleted_dataset_names_file_and_dataset_in_info_and_analyze(
    runs, tmp_path, item, words, capsys
):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        del f[item]
    for command in (["info", str(damaged)], ["info", str(damaged), "--json"],
                    ["analyze", str(damaged), "--out", str(tmp_path / "report")]):  # fmt: skip
        assert main(command) == 2, command
        assert f"{damaged}: damaged run file, {words}" in _one_line_error(capsys)
    assert not (tmp_path / "report" / "report.md").exists()


@pytest.mark.parametrize(
    ("item", "words"),
    [
        ("tracking/position", "missing dataset tracking/position"),
        ("velocity_field", "missing dataset velocity_field/"),
        ("observables/neighbours_window", "missing dataset observables/neighbours_window"),
        ("checkpoint/positions", "missing dataset checkpoint/positions"),
        ("tracking.window", "missing attribute 'window' of tracking"),
        ("packing", "missing group packing"),
    ],
)
def test_deleted_data_refuses_the_resume(runs, tmp_path, item, words, capsys):
    interrupted, _ = runs
    damaged = _copy(interrupted, tmp_path)
    with h5py.File(damaged, "a") as f:
        group, _, key = item.partition(".")
        if key:
            del f[group].attrs[key]
        else:
            del f[group]
    before = damaged.read_bytes()
    assert main(["run", "--resume", str(damaged), "--quiet"]) == 2
    assert f"{damaged}: damaged run file, {words}" in _one_line_error(capsys)
    assert damaged.read_bytes() == before  # a refused resume leaves the file as it was


@pytest.mark.parametrize(
    ("state", "words"),
    [
        ("{}", "attribute 'state' lacks phase, rng, lengths"),
        ('{"phase": "discharge"', "attribute 'state' of checkpoint = "),
        ("[1, 2]", "expected a JSON object"),
        ('{"phase": "fly", "rng": {}, "lengths": {}}', "has phase 'fly'"),
        ("RNG", "holds no valid generator state (rng)"),
    ],
)
def test_a_damaged_checkpoint_state_refuses_the_resume(runs, tmp_path, state, words, capsys):
    interrupted, _ = runs
    damaged = _copy(interrupted, tmp_path)
    with h5py.File(damaged, "a") as f:
        if state == "RNG":  # the checkpoint's own state with its generator's spoiled
            good = json.loads(f["checkpoint"].attrs["state"])
            state = json.dumps({**good, "rng": {"bit_generator": "PCG64", "state": 3}})
        f["checkpoint"].attrs["state"] = state
    assert main(["run", "--resume", str(damaged), "--quiet"]) == 2
    err = _one_line_error(capsys)
    assert f"{damaged}: damaged run file" in err and words in err


@pytest.mark.parametrize(
    ("attribute", "value", "words"),
    [
        ("seed", "abc", "attribute 'seed' = 'abc', expected an integer"),
        ("chunks", 2.5, "attribute 'chunks' = 2.5, expected an integer"),
        ("drop_time", "soon", "attribute 'drop_time' = 'soon', expected a number or null"),
        ("wall_time", '{"fill": 1', "attribute 'wall_time' = '{\"fill\": 1', expected a JSON"),
        ("wall_time", '{"fill": "long"}', """attribute 'wall_time' = '{"fill": "long"}', expec"""),
        ("packing_reused", "yes", "attribute 'packing_reused' = 'yes', expected true or false"),
    ],
)
def test_a_bad_attribute_value_names_file_and_attribute(
    runs, tmp_path, attribute, value, words, capsys
):
    interrupted, _ = runs
    damaged = _copy(interrupted, tmp_path)
    with h5py.File(damaged, "a") as f:
        f.attrs[attribute] = value
    for command in (["info", str(damaged)], ["info", str(damaged), "--json"],
                    ["run", "--resume", str(damaged), "--quiet"]):  # fmt: skip
        assert main(command) == 2, command
        err = _one_line_error(capsys)
        assert f"{damaged}: damaged run file: {words}" in err, (command, err)


def test_a_bad_group_attribute_names_its_group(runs, tmp_path):
    _, finished = runs
    damaged = _copy(finished, tmp_path)
    with h5py.File(damaged, "a") as f:
        f["tracking"].attrs["resolution"] = "fine"
        del f["velocity_field"].attrs["kernel_width"]
    with pytest.raises(ValueError, match="attribute 'resolution' of tracking = 'fine'"):
        read_tracks(damaged)
    with h5py.File(damaged, "a") as f:
        f["tracking"].attrs["resolution"] = 0.01
    with pytest.raises(ValueError, match="missing attribute 'kernel_width' of velocity_field"):
        read_run(damaged)


def test_tracks_of_a_run_still_filling(runs, tmp_path):
    interrupted, _ = runs
    filling = _copy(interrupted, tmp_path)
    with h5py.File(filling, "a") as f:
        f.attrs["phase"] = "fill"
    with pytest.raises(ValueError, match="no tracks: the run has not reached its opening"):
        read_tracks(filling)


@pytest.mark.parametrize("content", [b"plain text, not HDF5", b""])
def test_read_tracks_of_a_file_that_is_not_hdf5(tmp_path, content):
    path = tmp_path / "notes.h5"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=f"run file '{path}' is not an HDF5 file"):
        read_tracks(path)
    with pytest.raises(ValueError, match=f"run file '{tmp_path}' is a folder"):
        read_tracks(tmp_path)


# -- item 12: a packing report over an empty bulk ----------------------------------------------
def test_packing_report_over_an_empty_bulk_is_null_with_a_note(runs, tmp_path, capsys):
    from dem.measure import packing_report
    from dem.state import disks

    # one layer of grains: fill height 1 d, no bulk [2, W-2] x [2, fill_height - 5]
    layer = packing_report(disks([[x + 0.5, 0.5] for x in range(12)]), 12.0)
    assert layer["fill_height"] == 1.0
    for key in ("packing_fraction", "psi6_local", "psi6_global", "mean_contacts"):
        assert layer[key] is None, key
    assert "no grain in the bulk" in layer["note"]
    # in a run file: null on disk, None on reading, null in dem info --json, '-' in dem info
    _, finished = runs
    record = RunRecord.load(finished)
    record.group_attrs["packing"] = layer
    path = tmp_path / "layer.h5"
    record.save(path)
    assert read_summary(path).packing == layer
    capsys.readouterr()
    assert main(["info", str(path), "--json"]) == 0
    packing = json.loads(capsys.readouterr().out)["packing"]
    assert packing["packing_fraction"] is None and packing["note"] == layer["note"]
    assert main(["info", str(path)]) == 0
    assert "phi -" in capsys.readouterr().out
    # the closed form where the bulk is full: a square lattice of unit disks, phi = pi/4,
    # psi_6 = |mean of e^{6i theta}| over bonds at 0, 90, 180, 270 degrees = 0
    width, height = 12, 20
    square = [[x + 0.5, z + 0.5] for x in range(width) for z in range(height)]
    full = packing_report(disks(square), float(width))
    assert full["fill_height"] == height and "note" not in full
    assert full["packing_fraction"] == pytest.approx(math.pi / 4, rel=1e-12)
    assert full["psi6_local"] == pytest.approx(0.0, abs=1e-12)


# -- item 10: outputs that cannot be written fail first, in one line ----------------------------
def test_run_out_that_cannot_be_written(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("afile.txt").write_text("a file")
    assert main(["run", str(TINY), "--out", "afile.txt/x.h5", "--quiet"]) == 2
    assert "cannot make the folder of --out afile.txt/x.h5" in _one_line_error(capsys)
    Path("folder").mkdir()
    assert main(["run", str(TINY), "--out", "folder", "--overwrite", "--quiet"]) == 2
    assert "path = 'folder' is a folder, not a run file" in _one_line_error(capsys)
    if Path("/proc/self").is_dir():  # Linux: no file can be made in /proc, not even by root
        started = time.perf_counter()
        assert main(["run", str(TINY), "--out", "/proc/x.h5", "--quiet"]) == 2
        assert "path = '/proc/x.h5' cannot be written" in _one_line_error(capsys)
        assert main(["run", str(TINY), "--packing", "/proc/p.h5", "--quiet"]) == 2
        assert "packing = '/proc/p.h5' cannot be written" in _one_line_error(capsys)
        assert time.perf_counter() - started < 10  # before the fill, not after it
    assert not any(Path("runs").rglob("*.partial"))  # the probe leaves nothing behind


def test_analyze_out_that_is_a_file(runs, tmp_path, capsys, monkeypatch):
    import dem.analyze

    _, finished = runs
    (tmp_path / "afile.txt").write_text("a file")
    monkeypatch.setattr(dem.analyze, "read_run", _never)
    assert main(["analyze", str(finished), "--out", str(tmp_path / "afile.txt")]) == 2
    assert "analyze: out = " in _one_line_error(capsys)
    assert main(["analyze", str(finished), "--out", str(tmp_path / "afile.txt" / "sub")]) == 2
    assert "cannot be an output folder: Not a directory" in _one_line_error(capsys)
    if Path("/proc/self").is_dir():  # Linux: a folder no one can write into, not even root
        assert main(["analyze", str(finished), "--out", "/proc/report"]) == 2
        assert "out = '/proc/report' cannot be an output folder" in _one_line_error(capsys)


@pytest.mark.parametrize(
    ("seed", "words"),
    [(-1, "analyze: seed must be an integer >= 0, got -1"),
     (1.5, r"analyze: seed must be an integer >= 0, got float 1\.5")],
)  # fmt: skip
def test_analyze_seed_is_checked_before_any_file_is_read(runs, tmp_path, seed, words, monkeypatch):
    # it was numpy's "expected non-negative integer" after every file was read and fitted
    import dem.analyze

    _, finished = runs
    monkeypatch.setattr(dem.analyze, "read_run", _never)
    with pytest.raises(ValueError, match=words):
        dem.analyze.analyze([finished], tmp_path / "out", seed=seed)


def _never(*args, **kwargs):
    raise AssertionError("the output should have been refused before this")


def test_ensemble_and_reproduce_out_that_is_a_file(tmp_path, capsys, monkeypatch):
    import dask.distributed

    import dem.reproduce

    monkeypatch.chdir(tmp_path)
    Path("afile.txt").write_text("a file")
    monkeypatch.setattr(dask.distributed, "LocalCluster", _never)
    assert main(["ensemble", str(TINY), "--runs", "1", "--out", "afile.txt"]) == 2
    assert "ensemble: out = 'afile.txt' is a file, not a folder" in _one_line_error(capsys)
    monkeypatch.setattr(dem.reproduce, "run_ensemble", _never)
    assert main(["reproduce", "--out", "afile.txt", "--runs", "1"]) == 2
    assert "reproduce: out = 'afile.txt' is a file, not a folder" in _one_line_error(capsys)
    assert Path("afile.txt").read_text() == "a file"


@pytest.mark.parametrize("command", ["ensemble", "reproduce"])
def test_an_unreachable_scheduler_fails_fast_in_one_line(tmp_path, capsys, monkeypatch, command):
    import dem.ensemble

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(dem.ensemble, "SCHEDULER_TIMEOUT", 1.0)
    args = [str(TINY), "--runs", "1"] if command == "ensemble" else ["--runs", "1"]
    started = time.perf_counter()
    assert main([command, *args, "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert time.perf_counter() - started < 10  # dask's default is 30 s
    err = capsys.readouterr().err.splitlines()[-1]
    assert err.startswith("dem: ensemble: cannot reach the dask scheduler at 'tcp://127.0.0.1:1'")
    assert main([command, *args, "--scheduler", "x"]) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert "scheduler = 'x' is not a dask scheduler address" in err


# -- two processes, one run file ---------------------------------------------------------------
@pytest.fixture
def held(tmp_path):
    """A function that makes another process hold the lock of a file until the test ends."""
    import subprocess
    import sys

    holders = []

    def hold(path: Path) -> subprocess.Popen:
        code = ("import sys, time\nfrom dem.runfile import exclusive\n"
                "with exclusive(sys.argv[1]):\n    print('held', flush=True)\n"
                "    time.sleep(600)\n")  # fmt: skip
        holder = subprocess.Popen([sys.executable, "-c", code, str(path)],
                                  stdout=subprocess.PIPE, text=True)  # fmt: skip
        holders.append(holder)
        assert holder.stdout.readline() == "held\n"
        return holder

    yield hold
    for holder in holders:
        holder.kill()
        holder.wait()


def test_a_file_another_process_runs_is_busy_until_that_process_dies(tmp_path, held):
    from dem.runfile import RunBusy, exclusive

    path = tmp_path / "run.h5"
    holder = held(path)
    with pytest.raises(RunBusy, match=rf"{path}: another process \(pid {holder.pid}\) is "
                                      r"running this run \(it holds run.h5.lock\)"):  # fmt: skip
        with exclusive(path):
            pass
    holder.kill()  # killed, not released: the system drops its lock, which is never stale
    holder.wait()
    with exclusive(path), exclusive(path):  # re-entrant within a process
        assert (tmp_path / "run.h5.lock").read_text() == f"pid {os.getpid()}"
    assert not (tmp_path / "run.h5.lock").exists()


def test_a_resume_of_a_run_another_process_runs_is_refused_untouched(runs, tmp_path, held,
                                                                      capsys):  # fmt: skip
    interrupted, _ = runs
    copy = _copy(interrupted, tmp_path)
    before = copy.read_bytes()
    held(copy)
    # the holder's save in flight: the refused process must not touch it (its probe of the
    # folder truncated and removed NAME.partial, and the holder's save then failed)
    partial = copy.with_name(copy.name + ".partial")
    partial.write_bytes(b"the holder's save, half written")
    for command in (["run", "--resume", str(copy), "--quiet"],
                    ["run", str(TINY), "--out", str(copy), "--overwrite", "--quiet"]):  # fmt: skip
        assert main(command) == 2
        assert f"{copy}: another process (pid " in _one_line_error(capsys)
        assert copy.read_bytes() == before
        assert partial.read_bytes() == b"the holder's save, half written"


def test_another_thread_is_refused_as_another_process_is(tmp_path):
    import threading

    from dem.runfile import RunBusy, exclusive

    path, holding, done, refused = tmp_path / "run.h5", threading.Event(), threading.Event(), []

    def hold():
        with exclusive(path):
            holding.set()
            done.wait(30)

    holder = threading.Thread(target=hold)
    holder.start()
    try:
        assert holding.wait(30)
        with pytest.raises(RunBusy, match="another thread of this process is running this run"):
            with exclusive(path):
                refused.append("entered")
    finally:
        done.set()
        holder.join()
    assert not refused and not (tmp_path / "run.h5.lock").exists()
    with exclusive(path):  # free again
        pass
