"""The reproduction's parallel parts: the statistics of several outlets on a process pool (one
random stream per outlet) and the ensemble's longest-first task order."""

from pathlib import Path

import numpy as np
import pytest

from dem.analysis import Tracks
from dem.analysis.report import OutletData, outlet_statistics, statistics_of
from dem.checks import InputError
from dem.ensemble import FILL_COST, packing_path, run_ensemble, run_path, task_cost
from dem.runfile import read_summary
from dem.scenes.silo import PRESETS, load_scene

TINY = load_scene(str(Path(__file__).parent / "data" / "tiny_silo.toml"))


def _outlet(seed: int, tracks: int) -> OutletData:
    """Tracks of one run with Student-t steps, the q = 3/2 q-Gaussian; from 135 tracks on
    they hold more than the Eq. 3.1 test's 20000 increments, and its subsample draws from
    the outlet's generator."""
    rng = np.random.default_rng(seed)
    positions = [np.cumsum(np.column_stack([rng.standard_t(3, 150), rng.standard_t(3, 150)]),
                           axis=0) for _ in range(tracks)]  # fmt: skip
    return OutletData(label=f"outlet {seed}", outlet_width=None, scene_name=None,
                      scene_key=None, paper_case=None, summaries=None,
                      tracks=Tracks.from_arrays(positions), resolution=None,
                      time_unit=None)  # fmt: skip


def _numbers(result) -> list:
    """What the outlet's generator moves (the Eq. 3.1 p-values of a subsample) and what it
    does not (q, the MSD fit)."""
    fit = result.msd_fit
    return [list(fit.exponent), [list(i) for i in fit.interval],
            *[(r.q, r.q_interval, r.pvalue) for r in result.readings.values()]]  # fmt: skip


def test_each_outlet_draws_its_own_stream_whatever_the_workers(one_numba_thread):
    outlets = [_outlet(1, 30), _outlet(2, 140), _outlet(3, 35)]
    streams = np.random.SeedSequence(7).spawn(3)
    # the reference: each outlet alone, on the stream of its place
    expected = [_numbers(outlet_statistics(o, rng=np.random.default_rng(s)))
                for o, s in zip(outlets, streams, strict=True)]  # fmt: skip
    serial = statistics_of(outlets, seed=7, workers=1)
    pooled = statistics_of(outlets, seed=7, workers=2)
    assert [_numbers(r) for r in serial] == expected
    assert [_numbers(r) for r in pooled] == expected
    assert all(r.data is o for r, o in zip(pooled, outlets, strict=True))
    # another first outlet that draws too (other sizes, so other draws) leaves the second
    # one's numbers
    other = statistics_of([_outlet(4, 150), outlets[1]], seed=7, workers=1)
    assert _numbers(other[1]) == expected[1]
    # the subsample does move with the stream: the test above can fail
    assert _numbers(outlet_statistics(outlets[1], rng=np.random.default_rng(7))) != expected[1]


def test_statistics_workers_must_be_a_positive_integer():
    with pytest.raises(InputError, match="statistics: workers must be an integer >= 1, got 0"):
        statistics_of([_outlet(1, 5)], workers=0)


def test_task_cost_counts_runs_to_do_and_fills_to_make(tmp_path):
    base = PRESETS["quick-11d"]
    half = base.replace(name="half", dt=0.5 * base.integration.dt)
    other = base.replace(name="other", outlet_width=3.8)
    unit = base.silo.grains / base.integration.dt  # one run of the preset
    # two runs and the one fill they share
    assert task_cost([base, other], 0, tmp_path, reuse=True) == pytest.approx(
        (2 + FILL_COST) * unit)  # fmt: skip
    # half the time step: twice the steps
    assert task_cost([half], 0, tmp_path, reuse=True) == pytest.approx((1 + FILL_COST) * 2 * unit)
    packing = packing_path(tmp_path, base, 0)
    packing.parent.mkdir(parents=True)
    packing.touch()
    # a packing on disk spares the fill, unless packings are not reused
    assert task_cost([base, other], 0, tmp_path, reuse=True) == pytest.approx(2 * unit)
    assert task_cost([base], 0, tmp_path, reuse=False) == pytest.approx((1 + FILL_COST) * unit)
    # a run file on disk is a run done (or resumed: little left); another seed's is not
    done = run_path(tmp_path, base, 0)
    done.parent.mkdir(parents=True)
    done.touch()
    assert task_cost([base, other], 0, tmp_path, reuse=True) == pytest.approx(unit)
    assert task_cost([base], 1, tmp_path, reuse=True) == pytest.approx((1 + FILL_COST) * unit)


def test_an_ensemble_with_a_count_per_scene(tmp_path):
    wide = TINY.replace(name="wide", outlet_width=6.0)
    with pytest.raises(InputError, match=r"ensemble: runs must be one count per scene \(2\)"):
        run_ensemble([TINY, wide], [2], out=tmp_path)
    with pytest.raises(InputError, match=r"ensemble: runs\[1\] must be an integer >= 1, got 0"):
        run_ensemble([TINY, wide], [2, 0], out=tmp_path)
    # checked before a cluster starts (-1 workers once waited for ever)
    for keyword, value in (("workers", -1), ("workers", 1.5), ("threads", 0), ("threads", "2")):
        with pytest.raises(InputError, match=rf"ensemble: {keyword} must be an integer >= 1"):
            run_ensemble([TINY, wide], [2, 1], out=tmp_path, **{keyword: value})
    results = run_ensemble([TINY, wide], [2, 1], out=tmp_path, workers=1, reuse_packing=True,
                           progress=False)  # fmt: skip
    assert [(r.scene, r.seed, r.status) for r in results] == [
        ("tiny", 0, "complete"), ("tiny", 1, "complete"), ("wide", 0, "complete")]  # fmt: skip
    assert not run_path(tmp_path, wide, 1).exists()
    # seed 0's two scenes were one task: the second discharged the first one's packing
    assert read_summary(run_path(tmp_path, wide, 0)).packing_reused
    # the same scenes on 2 chunks are the same runs (a chunk count changes no bit): reused,
    # not refused as files of another scene
    again = run_ensemble([TINY.replace(chunks=2), wide.replace(chunks=2)], [2, 1], out=tmp_path,
                         workers=1, reuse_packing=True, progress=False)  # fmt: skip
    assert [(r.status, r.skipped) for r in again] == [("complete", True)] * 3


def test_the_longest_task_runs_first(tmp_path):
    # listed first, but half the steps of the half-dt scene: on one worker it runs second
    short = TINY.replace(name="short")
    long = TINY.replace(name="long", dt=0.5 * TINY.integration.dt)
    assert task_cost([long], 0, tmp_path, reuse=False) > task_cost([short], 0, tmp_path,
                                                                    reuse=False)  # fmt: skip
    run_ensemble([short, long], 1, out=tmp_path, workers=1, progress=False)
    finished = {s.name: run_path(tmp_path, s, 0).stat().st_mtime_ns for s in (short, long)}
    assert finished["long"] < finished["short"]


def test_another_versions_run_that_cannot_be_reused_is_kept_and_the_seed_runs_anew(
    tmp_path, monkeypatch
):
    # a run file holds one version's trajectory (SiloRun.resume refuses another's): an
    # ensemble neither continues nor deletes it, but renames it and runs the seed anew
    import h5py

    from dem import __version__
    from dem.ensemble import _kept_path, _one_seed

    def tracks(path):
        with h5py.File(path) as f:
            return f["tracking/position"][()]

    path = run_path(tmp_path, TINY, 0)
    [first] = _one_seed([TINY], 0, str(tmp_path), 1, False)
    assert first.status == "complete" and not first.kept
    reference = tracks(path)
    with h5py.File(path, "a") as f:  # stopped by version 0.0.1
        f.attrs["status"], f.attrs["library_version"] = "interrupted", "0.0.1"
    stopped = path.read_bytes()
    [again] = _one_seed([TINY], 0, str(tmp_path), 1, False)
    kept = path.with_name("seed_0000.h5.v0.0.1-kept")
    assert (again.status, again.kept) == ("complete", str(kept))
    assert again.message.startswith(
        "the run file of silo-superstat 0.0.1 (interrupted) kept as seed_0000.h5.v0.0.1-kept; "
        "the seed was started anew"
    )
    assert kept.read_bytes() == stopped
    assert read_summary(path).library_version == __version__
    np.testing.assert_array_equal(tracks(path), reference)

    def unreadable(version):  # a scene field this version does not know
        with h5py.File(path, "a") as f:
            f.attrs["scene"] = f.attrs["scene"] + "\nfield_of_a_later_version = 1\n"
            f.attrs["library_version"] = version
        return path.read_bytes()

    # a finished file this version cannot read: kept too, under a free name
    damaged = unreadable("0.0.1")
    [third] = _one_seed([TINY], 0, str(tmp_path), 1, False)
    assert third.status == "complete" and third.kept == str(kept) + "2"
    assert third.message.startswith("the run file of silo-superstat 0.0.1 (unreadable) kept as ")
    assert Path(third.kept).read_bytes() == damaged and kept.read_bytes() == stopped
    np.testing.assert_array_equal(tracks(path), reference)
    # a file that cannot be renamed is left as it was, and the seed is not run
    damaged = unreadable("0.0.1")

    def refuse(self, target):
        raise PermissionError(13, "Permission denied")

    with monkeypatch.context() as patch:
        patch.setattr(Path, "rename", refuse)
        [refused] = _one_seed([TINY], 0, str(tmp_path), 1, False)
    assert refused.status == "error" and not refused.kept
    assert refused.message == (f"{path}: a run file of silo-superstat 0.0.1 (unreadable) that "
                               "could not be renamed ([Errno 13] Permission denied): not "
                               "overwritten")  # fmt: skip
    assert path.read_bytes() == damaged
    # this version's own unreadable file (damage, or a later commit's scene field under the
    # same version string): kept as well, never deleted, and the seed runs anew
    damaged = unreadable(__version__)
    [fourth] = _one_seed([TINY], 0, str(tmp_path), 1, False)
    assert fourth.status == "complete"
    assert fourth.kept == str(path.with_name("seed_0000.h5.vunreadable-kept"))
    assert fourth.message.startswith("the run file that cannot be read (InputError: ")
    assert Path(fourth.kept).read_bytes() == damaged
    assert sorted(p.name for p in path.parent.iterdir()) == [
        "seed_0000.h5", "seed_0000.h5.v0.0.1-kept", "seed_0000.h5.v0.0.1-kept2",
        "seed_0000.h5.vunreadable-kept"]  # fmt: skip
    np.testing.assert_array_equal(tracks(path), reference)
    # a description is free text: changed alone, the finished run is still this scene's
    [described] = _one_seed([TINY.replace(description="other words")], 0, str(tmp_path), 1,
                            False)  # fmt: skip
    assert described.status == "complete" and described.skipped
    # a file of another seed copied into this seed's place is neither used nor overwritten
    other = path.with_name("seed_0001.h5")
    other.write_bytes(path.read_bytes())
    [copied] = _one_seed([TINY], 1, str(tmp_path), 1, False)
    assert (
        copied.status == "error"
        and copied.message == f"{other} holds seed 0, not 1: not overwritten"
    )
    # the version is the file's text, not trusted as a file name
    assert _kept_path(path, "../9 x").name == "seed_0000.h5.v.._9_x-kept"
    assert _kept_path(path, "1" * 300).name == f"seed_0000.h5.v{'1' * 40}-kept"


def test_a_run_that_leaves_the_trustworthy_range_is_reported_failed_at_once(tmp_path):
    # a DEMError is the run's own (the same steps fail again): not rerun from scratch twice;
    # the failed file is resumed next time (here it failed before its first checkpoint)
    from dem.ensemble import _one_seed

    fragile = TINY.replace(name="fragile", overlap_limit=0.002)
    [first] = _one_seed([fragile], 0, str(tmp_path), 1, False)
    assert first.status == "failed" and first.message.startswith("DEMError: grains ")
    assert read_summary(first.path).status == "failed"
    [second] = _one_seed([fragile], 0, str(tmp_path), 1, False)
    assert second.status == "failed"
    assert (
        second.message.startswith("the failed run could not be resumed (InputError: ")
        and "no checkpoint to resume from" in second.message
    )


def test_an_ensemble_leaves_a_seed_another_process_runs_alone(tmp_path):
    # a second ensemble over one folder: the first one's files are neither resumed, nor
    # deleted, nor started anew, and the seed is reported
    import subprocess
    import sys

    from dem.ensemble import _one_seed

    path = run_path(tmp_path, TINY, 0)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"a run file another process is writing")
    code = ("import sys, time\nfrom dem.runfile import exclusive\n"
            "with exclusive(sys.argv[1]):\n    print('held', flush=True)\n"
            "    time.sleep(600)\n")  # fmt: skip
    holder = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE,
                              text=True)  # fmt: skip
    try:
        assert holder.stdout.readline() == "held\n"
        [busy] = _one_seed([TINY], 0, str(tmp_path), 1, False)
        listed = sorted(p.name for p in path.parent.iterdir())
        assert listed == ["seed_0000.h5", "seed_0000.h5.lock"]
    finally:
        holder.kill()
        holder.wait()
    assert busy.status == "error"
    assert busy.message.startswith(f"{path}: another process (pid {holder.pid}) is running")
    assert path.read_bytes() == b"a run file another process is writing"
