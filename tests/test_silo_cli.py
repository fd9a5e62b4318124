"""The dem command line for the silo: bad input, dem info, and the quick presets end to end
in a 2-run dask LocalCluster ensemble (both outlets, one packing per seed)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from dem.cli import main
from dem.scenes.silo import PRESETS

TINY = str(Path(__file__).parent / "data" / "tiny_silo.toml")


def _dem(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "dem.cli", *args], capture_output=True, text=True, cwd=cwd
    )


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["run", "no-such-preset"], "neither a preset"),
        (["run", TINY, "--seed", "-1"], "--seed: expected an integer >= 0"),
        (["run", TINY, "--threads", "0"], "--threads: expected an integer >= 1"),
        (["run"], "give a preset or a scene file"),
        (["run", TINY, "--resume", "x.h5"], "--resume FILE takes no scene"),
        (["run", "--resume", "missing.h5"], "does not exist"),
        (["info", "missing.h5"], "does not exist"),
        (["ensemble", TINY, "--runs", "0"], "--runs: expected an integer >= 1"),
        (["ensemble", TINY, "--runs", "1", "--workers", "1", "--scheduler", "x"], "not allowed"),
        (["ensemble", TINY, TINY, "--runs", "1"], "scene names must differ"),
        (["analyze", "missing.h5", "--out", "analysis"], "does not exist"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("dem: ") and err.count("\n") == 1 and words in err


def test_bad_input_from_the_library_exits_2_without_a_traceback(capsys, tmp_path):
    # a library InputError (here from reading a run file that is not HDF5) is bad input
    not_hdf5 = tmp_path / "notes.h5"
    not_hdf5.write_text("not a run file")
    assert main(["info", str(not_hdf5)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dem: ") and err.count("\n") == 1 and "not an HDF5 file" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "bug", [ZeroDivisionError("float division by zero"), ValueError("bug deep in the code")]
)
def test_an_internal_error_shows_its_traceback_and_exits_1(bug, capsys, monkeypatch, tmp_path):
    # a ValueError that is not an InputError is a bug, not the user's input: no exit 2
    import dem.runfile

    def broken(path):
        raise bug

    monkeypatch.setattr(dem.runfile, "read_summary", broken)
    assert main(["info", str(tmp_path / "run.h5")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):")
    assert f"{type(bug).__name__}: {bug}" in err and "in broken" in err
    assert (
        err.splitlines()[-1]
        == f"dem: unexpected {type(bug).__name__} (the traceback above shows where)"
    )


def test_bad_scene_file_exit_2(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text("[silo]\noutlet_width = 49.0\n")
    completed = _dem("run", str(scene), "--out", str(tmp_path / "r.h5"))
    assert completed.returncode == 2
    assert completed.stderr.strip().count("\n") == 0 and "outlet_width = 49" in completed.stderr


def test_info_of_something_that_is_not_a_run_file(tmp_path):
    with h5py.File(tmp_path / "other.h5", "w"):
        pass
    completed = _dem("info", str(tmp_path / "other.h5"))
    assert completed.returncode == 2 and "not a silo run file" in completed.stderr


@pytest.mark.slow  # two quick-scale runs of each outlet on a dask cluster: over a minute idle
def test_quick_presets_end_to_end_in_a_two_run_ensemble(tmp_path):
    out = tmp_path / "runs"
    args = ["ensemble", "quick-3.8d", "quick-11d", "--runs", "2", "--workers", "2",
            "--threads", "1", "--reuse-packing", "--out", str(out)]  # fmt: skip
    completed = _dem(*args)
    assert completed.returncode == 0, completed.stderr[-2000:]
    summaries = {}
    for preset in ("quick-3.8d", "quick-11d"):
        for seed in (0, 1):
            path = out / preset / f"seed_{seed:04d}.h5"
            info = _dem("info", str(path), "--json")
            assert info.returncode == 0, info.stderr
            summary = json.loads(info.stdout)
            keys = {"status", "seed", "outlet_width", "outlet_gap", "mobile_grains",
                    "duration", "exits", "flow_rate", "drop_time", "clogged", "wall_time",
                    "scene_key"}  # fmt: skip
            assert keys <= set(summary)
            assert summary["status"] in ("complete", "clogged") and summary["seed"] == seed
            scene = PRESETS[preset]
            assert summary["scene_key"] == scene.key()
            assert summary["outlet_width"] == scene.silo.outlet_width
            # the measured gap of the placed edge disks: the scene's width up to rounding
            assert summary["outlet_gap"] == pytest.approx(scene.silo.outlet_width, abs=1e-12)
            if summary["status"] == "complete":
                assert summary["drop_time"] == pytest.approx(summary["duration"])
            summaries[preset, seed] = summary
    # one packing per seed: both outlets start from the same fill, bit for bit
    for seed in (0, 1):
        with (
            h5py.File(out / "quick-3.8d" / f"seed_{seed:04d}.h5") as a,
            h5py.File(out / "quick-11d" / f"seed_{seed:04d}.h5") as b,
        ):
            np.testing.assert_array_equal(
                a["fill/kinetic_energy"][()], b["fill/kinetic_energy"][()]
            )
    assert summaries["quick-11d", 0]["exits"] > 0
    # the seeds are independent runs: their lattices' random velocities differ from the start
    with (
        h5py.File(out / "quick-11d" / "seed_0000.h5") as a,
        h5py.File(out / "quick-11d" / "seed_0001.h5") as b,
    ):
        assert not np.array_equal(a["fill/kinetic_energy"][:4], b["fill/kinetic_energy"][:4])
    again = _dem(*args)  # finished runs are skipped
    assert again.returncode == 0 and again.stdout.count("(already done)") == 4


def _datasets(f: h5py.File) -> dict:
    names = []
    f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    return {name: f[name][()] for name in names}


def test_the_same_scene_and_seed_give_the_same_file_on_any_chunks_and_threads(tmp_path):
    # threads and chunks change the speed only (an issue once: 128 vs 133 exits)
    scene = tmp_path / "tiny2.toml"
    scene.write_text(Path(TINY).read_text().replace("[measure]", "[integration]\nchunks = 2\n\n"
                                                    "[measure]"))  # fmt: skip
    files = {}
    for chunks, threads, path in ((2, 1, scene), (2, 2, scene), (1, 1, Path(TINY))):
        files[chunks, threads] = tmp_path / f"c{chunks}t{threads}.h5"
        completed = _dem("run", str(path), "--seed", "5", "--threads", str(threads), "--out",
                         str(files[chunks, threads]), "--quiet")  # fmt: skip
        assert completed.returncode == 0, completed.stderr[-2000:]
    data = []
    for (chunks, _), path in files.items():
        with h5py.File(path) as f:
            assert f.attrs["chunks"] == chunks
            data.append(_datasets(f))
    assert set(data[0]) == set(data[1]) == set(data[2]) and "exits/time" in data[0]
    for name in data[0]:
        for other in data[1:]:
            np.testing.assert_array_equal(data[0][name], other[name], err_msg=name)
    # so the chunked run and the serial one are one run to the analysis, counted once
    from dem.analyze import analyze

    with pytest.raises(ValueError, match="hold the same scene and seed"):
        analyze([files[2, 1], files[1, 1]], tmp_path / "report")


# -- a scene of one's own -------------------------------------------------------------------
def test_presets_toml_prints_a_preset_that_loads_back(capsys):
    from dem.scenes.silo import SiloScene

    for name, scene in PRESETS.items():
        assert main(["presets", "--toml", name]) == 0
        text = capsys.readouterr().out
        assert SiloScene.from_toml(text) == scene
        assert "outlet_width = " in text and "# d, (0, inf)" in text
    assert main(["presets", "--toml", "quick-6d"]) == 2
    err = capsys.readouterr().err
    assert err == ("dem: presets: no preset 'quick-6d'; presets: paper-11d, paper-3.8d, "
                   "quick-11d, quick-3.8d\n")  # fmt: skip


def _toml(document: dict) -> str:
    """A scene document (top-level scalars, then one level of tables of scalars) as TOML."""

    def value(v):
        return json.dumps(v) if isinstance(v, str | bool) else repr(v)

    top = [f"{k} = {value(v)}" for k, v in document.items() if not isinstance(v, dict)]
    tables = [
        f"[{name}]\n" + "".join(f"{k} = {value(v)}\n" for k, v in table.items())
        for name, table in document.items()
        if isinstance(table, dict)
    ]
    return "\n".join(top) + "\n\n" + "\n".join(tables)


def test_the_docs_example_scene_loads_and_runs(tmp_path):
    import re
    import tomllib

    from dem.runfile import read_summary
    from dem.scenes.silo import load_scene

    docs = (Path(__file__).parents[1] / "docs" / "silo.md").read_text()
    (example,) = re.findall(r"```toml\n(extends = .*?)```", docs, flags=re.S)
    path = tmp_path / "quick-6d.toml"
    path.write_text(example)
    scene = load_scene(str(path))
    expected = PRESETS["quick-11d"].replace(
        name="quick-6d", description=scene.description, outlet_width=6.0,
        max_duration=250.0, unclog=True,
    )  # fmt: skip
    assert scene == expected and scene.description.startswith("quick-11d with a 6 d outlet")
    # run it shrunk to the tiny scene's size (seconds): the same file plus those keys
    document = tomllib.loads(example)
    tiny = tomllib.loads(Path(TINY).read_text())
    for section, table in tiny.items():
        if section not in ("scene", "silo"):
            document.setdefault(section, {}).update(table)
    document["silo"].update(grains=200, silo_width=12.0)
    document["discharge"]["max_duration"] = 20.0
    small = tmp_path / "small.toml"
    small.write_text(_toml(document))
    completed = _dem("run", str(small), "--out", str(tmp_path / "r.h5"), "--threads", "1",
                     "--quiet")  # fmt: skip
    assert completed.returncode == 0, completed.stderr[-2000:]
    summary = read_summary(tmp_path / "r.h5")
    assert summary.status in ("complete", "clogged", "timeout") and summary.exits > 0
    # the run file holds the resolved scene: the preset's keys the file did not state
    assert summary.scene == load_scene(str(small))
    assert summary.scene.contact == PRESETS["quick-11d"].contact
    assert summary.scene.silo.outlet_width == 6.0 and summary.scene.discharge.unclog
    with h5py.File(tmp_path / "r.h5") as f:
        assert "extends" not in f.attrs["scene"]


# -- progress and Ctrl-C --------------------------------------------------------------------
def test_ctrl_c_in_verify_is_one_line_and_exit_130():
    import signal

    code = (  # a shell's background jobs ignore SIGINT: restore Python's Ctrl-C handler
        "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler);"
        "from dem.cli import main; sys.exit(main(['verify', 'table']))"
    )
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)  # fmt: skip
    seen = ""
    while "verification" not in seen:  # the bar is up: the scenes are running
        seen += process.stderr.read(1) or pytest.fail(f"verify ended early: {seen}")
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    err = seen + err
    assert process.returncode == 130, err[-2000:]
    assert err.rstrip().splitlines()[-1].endswith("dem: interrupted (Ctrl-C)")
    assert "Traceback" not in err and out == ""


def test_a_cold_kernel_cache_is_announced_before_the_first_step(tmp_path, one_numba_thread):
    # issue 18: the first ~1.5 min (compilation) were silent
    from dem.cli import _kernel_cache
    from dem.contact import ContactLaw
    from dem.verify import collision

    code = ("from dem.cli import _say_if_compiling; from dem.contact import ContactLaw;"
            "_say_if_compiling(ContactLaw(), 1)")  # fmt: skip
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "empty")}  # a cache never written
    cold = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert cold.returncode == 0 and cold.stderr.startswith("compiling the simulation kernels")
    collision(1.0)  # compiles or loads the serial kernel: its cache index is on disk now
    assert _kernel_cache(ContactLaw(), 1) in ("current", "older")


# -- --threads: every command that simulates ------------------------------------------------
_SIMULATING = (["verify", "collision"], ["verify", "table"], ["run"], ["ensemble"],
               ["reproduce"], ["fidelity"])  # fmt: skip


@pytest.mark.parametrize("command", _SIMULATING, ids=" ".join)
def test_every_simulating_command_shows_the_same_threads_flag(command):
    from dem.cli import THREADS_HELP

    completed = _dem(*command, "--help")
    assert completed.returncode == 0, completed.stderr
    usage = " ".join(completed.stdout.split())  # argparse wraps the help
    assert "--threads N" in usage
    assert " ".join(THREADS_HELP.split("{default}")[0].split()) in usage
    assert main([*command, "--threads", "0"]) == 2


_PROBE = """
import sys, numba
import dem.verify, dem.protocol
from dem.cli import main

def probe(*args, **kwargs):
    raise SystemExit(f"threads={numba.get_num_threads()}")

dem.verify.collision = probe
dem.verify.verification_table = probe
dem.protocol.SiloRun.execute = probe
main(sys.argv[1:])
"""


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["verify", "collision", "--speed", "1"], 1),
        (["verify", "collision", "--speed", "1", "--threads", "2"], 1),
        (["verify", "table", "--threads", "2"], 1),
        (["run", "SCENE2"], 2),
        (["run", "SCENE2", "--threads", "1"], 1),
        (["run", "SCENE2", "--threads", "5"], 2),
        (["run", TINY, "--threads", "2"], 1),
    ],
)
def test_threads_sets_numba_threads_to_at_most_one_a_chunk(args, expected, tmp_path):
    # numba started with 2 threads: the flag (default one a chunk) is what the simulation sees
    scene = tmp_path / "tiny2.toml"
    scene.write_text(Path(TINY).read_text().replace("[measure]", "[integration]\nchunks = 2\n\n"
                                                    "[measure]"))  # fmt: skip
    args = [str(scene) if a == "SCENE2" else a for a in args]
    if args[0] == "run":
        args += ["--out", str(tmp_path / "r.h5"), "--quiet"]
    completed = subprocess.run(
        [sys.executable, "-c", _PROBE, *args], capture_output=True, text=True, cwd=tmp_path,
        env={**os.environ, "NUMBA_NUM_THREADS": "2"},
    )  # fmt: skip
    assert completed.stderr.strip().splitlines()[-1] == f"threads={expected}", completed.stderr


def test_a_reader_that_goes_away_is_not_a_traceback():
    # dem presets | head: the pipe closes before dem writes; the shell's convention is 141
    process = subprocess.Popen([sys.executable, "-m", "dem.cli", "presets"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    process.stdout.close()
    stderr = process.stderr.read().decode()
    assert process.wait() == 141 and stderr == "", stderr


@pytest.mark.parametrize("phase", ["fill", "discharge"])
def test_ctrl_c_message_is_the_last_line_not_a_redrawn_bar(phase, tmp_path, capsys, monkeypatch):
    from dem.protocol import SiloRun, _FillBar

    target, name = (_FillBar, "update") if phase == "fill" else (SiloRun, "_observe")
    original, calls = getattr(target, name), []

    def ctrl_c(self, *args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return original(self, *args)

    monkeypatch.setattr(target, name, ctrl_c)
    out = tmp_path / "r.h5"
    assert main(["run", TINY, "--out", str(out), "--threads", "1"]) == 130  # resumable
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert lines[-1] == f"dem: {out}: interrupted; resume with: dem run --resume {out}", lines[-3:]


def test_ctrl_c_while_the_command_loads_is_one_line_and_130(monkeypatch, capsys):
    # `dem` (the console script, dem.__main__:main) spends seconds importing scipy and numba
    # before dem.cli.main runs; a Ctrl-C then was a 40-line import traceback and death by
    # SIGINT. The Ctrl-C is injected where it lands: in the import of dem.cli.
    import dem.__main__

    class CtrlC:
        def find_spec(self, name, path=None, target=None):
            if name == "dem.cli":
                raise KeyboardInterrupt

    monkeypatch.delitem(sys.modules, "dem.cli")
    monkeypatch.setattr(sys, "meta_path", [CtrlC(), *sys.meta_path])
    assert dem.__main__.main(["presets"]) == 130
    assert capsys.readouterr().err == "dem: interrupted (Ctrl-C)\n"


def test_sigterm_stops_dem_run_as_ctrl_c_does(tmp_path):
    # batch schedulers stop jobs with SIGTERM: the file said "running" and nothing else
    import signal
    import time

    out = tmp_path / "r.h5"
    process = subprocess.Popen(
        [sys.executable, "-m", "dem.cli", "run", TINY, "--seed", "3", "--threads", "1",
         "--quiet", "--out", str(out)],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        if out.is_file():
            with h5py.File(out, "r") as f:  # written by rename: always a whole file
                if "checkpoint/counters" in f and int(f["checkpoint/counters"][0]) > 0:
                    break
        time.sleep(0.02)
    if process.poll() is not None:
        pytest.skip("the run ended before it could be stopped (machine too fast for the test)")
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143 and f"interrupted; resume with: dem run --resume {out}" in err
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "interrupted"
        assert f.attrs["message"] == "stopped by SIGTERM; resume with --resume"


def test_a_sigterm_wrapped_by_a_library_is_still_named():
    # the signal can land inside h5py or numba, which wrap it: the run says SIGTERM anyway
    from dem.protocol import Terminated, _caused_by_ctrl_c

    try:
        try:
            raise Terminated
        except KeyboardInterrupt as stop:
            raise RuntimeError("a library's own error") from stop
    except RuntimeError as error:
        assert isinstance(_caused_by_ctrl_c(error), Terminated)
    assert _caused_by_ctrl_c(RuntimeError("no stop")) is None


def test_a_run_that_times_out_or_fails_says_why(tmp_path, capsys):
    # the reason was in the file only: "r.h5: failed" and rc 1, stderr empty
    text = Path(TINY).read_text()
    timeout = tmp_path / "short.toml"
    timeout.write_text(text.replace("max_duration = 30.0", "max_duration = 0.2"))
    out = tmp_path / "t.h5"
    assert main(["run", str(timeout), "--out", str(out), "--threads", "1", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"dem: {out}: timeout: max_duration = 0.2 tau reached before the "
                          "top dropped target_drop = 1 d (it dropped ")  # fmt: skip
    from dem.runfile import read_summary

    assert read_summary(out).message == err.split(": timeout: ", 1)[1]
    unsettled = tmp_path / "unsettled.toml"
    unsettled.write_text(text.replace("max_fill_time = 100.0", "max_fill_time = 0.5"))
    out = tmp_path / "f.h5"
    assert main(["run", str(unsettled), "--out", str(out), "--threads", "1", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"dem: {out}: failed: not settled after max_fill_time = 0.5 tau")


def test_threads_beyond_what_a_run_can_use_are_said_not_silently_capped(capsys):
    # the verification scenes are serial (one chunk): --threads 4 runs one thread, and says so
    assert main(["verify", "collision", "--speed", "1", "--threads", "4", "--json"]) == 0
    err = capsys.readouterr().err
    assert "dem: --threads 4: 1 thread, at most one a chunk (1) and one a core (" in err


def test_info_takes_json_or_scene_not_both(capsys):
    assert main(["info", "x.h5", "--json", "--scene"]) == 2  # --scene was ignored
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "argument --scene: not allowed with argument --json" in err


def test_verify_table_says_which_rows_fail_and_exits_1(monkeypatch, capsys):
    # the table had no verdict: rows at 1e-14 and at 0.27 looked alike, and it exited 0
    import dem.verify

    rows = [
        {"scene": "a collision", "engine": 1.0, "reference": 1.0, "relative_difference": 0.0,
         "criterion": "rel. diff <= 1e-03", "passed": True, "note": ""},
        {"scene": "a pile", "engine": 2.0, "reference": 1.0, "relative_difference": 1.0,
         "criterion": "1 <= engine/reference < 1.5", "passed": False, "note": "vs an estimate"},
    ]  # fmt: skip
    monkeypatch.setattr(dem.verify, "verification_table", lambda progress: rows)
    assert main(["verify", "table"]) == 1
    out, err = capsys.readouterr()
    assert "  pass    rel. diff <= 1e-03" in out and "  FAIL    1 <= engine/reference < 1.5" in out
    assert err.endswith("dem: verify table: 1 of 2 rows fail: a pile\n")
    assert main(["verify", "table", "--json"]) == 1
    assert [r["passed"] for r in json.loads(capsys.readouterr().out)] == [True, False]
    rows.pop()
    assert main(["verify", "table"]) == 0
