"""dem analyze and dem reproduce on tiny scenes: the pipeline end to end (the physics of the
quick and paper scales is in the report, not asserted here)."""

import json
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
from scipy import stats

from dem import __version__
from dem import reproduce as reproduce_module
from dem.analysis.report import beverloo_rows
from dem.analysis.report.table import beverloo_constants, beverloo_jackknife
from dem.scenes.silo import load_scene

TINY = load_scene(str(Path(__file__).parent / "data" / "tiny_silo.toml"))


def test_beverloo_solve_recovers_known_constants():
    # two outlets obeying W = C rho (D - k)^(3/2) exactly: the solve returns C and k
    C, k, phi = 0.9, 1.4, 0.85
    rho = phi / (np.pi / 4)

    class Run:
        def __init__(self, D, seed=0):
            self.flow_rate, self.seed = C * rho * (D - k) ** 1.5, seed

    class Outlet:
        def __init__(self, D):
            self.outlet, self.number_density, self.label = D, rho, f"D = {D:g} d"
            self.runs, self.data = [Run(D)], SimpleNamespace(paper_case=None)

    rows = beverloo_rows([Outlet(3.8), Outlet(11.0)])
    assert (
        rows[-1].text == f"k = {k:.2f}, C = {C:.2f} (no interval: 1 seed(s), a jackknife needs 3)"
    )


def test_beverloo_intervals_are_the_delta_method_s_for_small_noise():
    # 12 seeds, 1 % noise per run, correlated between a seed's two outlets (one packing):
    # the jackknife of a smooth function of two means is the delta method with the sample
    # covariance, to first order in the noise
    C, k, rho, seeds = 0.9, 1.4, 1.08, range(12)
    rng = np.random.default_rng(8)
    common = rng.normal(0.0, 0.01, 12)
    rates = {
        D: {s: C * rho * (D - k) ** 1.5 * (1 + common[s] + rng.normal(0.0, 0.01)) for s in seeds}
        for D in (3.8, 11.0)
    }
    one = {0: rates[3.8][0]}
    assert beverloo_jackknife([(3.8, one, rho), (11.0, rates[11.0], rho)])[2] == (
        "no interval: an outlet has one run, which a jackknife leaves out"
    )
    (k_hat, c_hat), halves, note = beverloo_jackknife([(D, rates[D], rho) for D in rates])
    assert note == "jackknife over 12 seeds"
    samples = np.array([[rates[D][s] for D in rates] for s in seeds])  # (seeds, outlets)
    means = samples.mean(axis=0)

    def constants(w):
        return np.array(beverloo_constants((3.8, w[0], rho), (11.0, w[1], rho)))

    assert constants(means) == pytest.approx([k_hat, c_hat], rel=1e-12)
    gradient = np.empty((2, 2))  # d(k, C)/d(W1, W2), central differences
    for j in range(2):
        step = np.zeros(2)
        step[j] = 1e-6 * means[j]
        gradient[:, j] = (constants(means + step) - constants(means - step)) / (2 * step[j])
    covariance = np.cov(samples, rowvar=False) / len(seeds)
    delta = stats.t.ppf(0.975, 11) * np.sqrt(np.diag(gradient @ covariance @ gradient.T))
    assert halves == pytest.approx(delta, rel=0.02)
    # a seed's outlets move together: its packing is shared, so the pairing matters
    unpaired = np.sqrt(np.diag(gradient @ np.diag(np.diag(covariance)) @ gradient.T))
    assert not np.allclose(unpaired * stats.t.ppf(0.975, 11), halves, rtol=0.02)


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
    assert f"\n- made by silo-superstat {__version__} from run files of silo-superstat " \
        f"{__version__}\n\n" in sensitivity  # fmt: skip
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
    # the report names the library version that made it and the run files' versions; the
    # packings are this version's
    assert summary["library_version"] == __version__
    assert [s["library_versions"] for s in summary["scenes"]] == [{__version__: 2}] * 2
    assert f"- made by silo-superstat {__version__} from run files of silo-superstat " \
        f"{__version__}\n" in text  # fmt: skip
    packings = sorted(p.name for p in (out / "runs" / "packings").iterdir())
    assert packings and all(p.endswith(f"_v{__version__}.h5") for p in packings)
    # a finished run file of another version is kept and counted as that version's; an
    # interrupted one is kept beside and its seed run anew (the same trajectory: this one's)
    with h5py.File(out / "runs" / "tiny-4d" / "seed_0000.h5", "a") as f:
        f.attrs["library_version"] = "0.0.1"
    stopped = out / "runs" / "tiny-6d" / "seed_0001.h5"
    with h5py.File(stopped, "a") as f:
        f.attrs["status"], f.attrs["library_version"] = "interrupted", "0.0.1"
    # a second call reuses every run (only the analysis is redone), and on one process
    # (statistics in this one, no pool) gives the same numbers: one random stream per outlet.
    # Its figures and animations would be those drawn above (about 11 s of its 15, profiled):
    # not drawn again
    import dem.analysis.report as report_module

    monkeypatch.setattr(report_module, "_figures", lambda *args: [])
    monkeypatch.setattr(reproduce_module, "write_animations", lambda *args: [])
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("seed_*.h5")}
    reproduce_module.reproduce(scale="quick", runs=2, workers=1, out=out, progress=False)
    kept = stopped.with_name("seed_0001.h5.v0.0.1-kept")
    others = [p for p in before if p != stopped]
    assert [p.stat().st_mtime_ns for p in others] == [before[p] for p in others]
    assert stopped.stat().st_mtime_ns > kept.stat().st_mtime_ns == before[stopped]
    assert ("- tiny-6d seed 1: the run file of silo-superstat 0.0.1 (interrupted) kept as "
            "seed_0001.h5.v0.0.1-kept; the seed was started anew") in (
        out / "report.md").read_text()  # fmt: skip
    again = json.loads((out / "report.json").read_text())
    assert again["rows"] == summary["rows"]
    assert [s["library_versions"] for s in again["scenes"]] == [
        {"0.0.1": 1, __version__: 1},
        {__version__: 2},
    ]
    assert (
        f"from run files of silo-superstat 0.0.1 (1 run), {__version__} (3 runs)\n"
        in (out / "report.md").read_text()
    )
    assert (out / "sensitivity.md").read_text() == sensitivity


def test_the_made_by_line_lists_run_file_versions_in_release_order():
    from collections import Counter

    from dem.analysis.report.writers import made_by_line

    line = made_by_line(Counter({"0.10.0": 1, "0.9.1": 2, "0.9.1+local": 1}))
    assert line == (f"- made by silo-superstat {__version__} from run files of silo-superstat "
                    "0.9.1 (2 runs), 0.9.1+local (1 run), 0.10.0 (1 run)")  # fmt: skip
    assert made_by_line(Counter()) == f"- made by silo-superstat {__version__}"
    # any text a file holds is ordered, none raises ("²" is a digit to str.isdigit, not to int)
    assert made_by_line(Counter({"test": 1, "1..2": 1, "0.²": 1})).endswith(
        "0.² (1 run), 1..2 (1 run), test (1 run)")  # fmt: skip


def test_the_report_names_failed_runs_and_kept_files_once():
    from dem.ensemble import EnsembleResult

    def result(scene, seed, status, message="", kept=""):
        return EnsembleResult(scene, seed, f"{scene}/{seed}.h5", status, message, kept=kept)

    results = [
        result("paper", 0, "complete"),
        result("paper", 1, "error", "DEMError: x"),
        result("paper", 2, "error", "kept as k2; DEMError: y", kept="k2"),
        result("paper", 3, "complete", "kept as k3", kept="k3"),
        result("variant", 0, "error", "DEMError: z"),
        result("variant", 1, "failed", "kept as k5; a failure", kept="k5"),
        result("variant", 2, "clogged", "kept as k6", kept="k6"),
    ]
    assert reproduce_module.run_lines(results, {"paper"}) == [
        "- FAILED: paper seed 1: DEMError: x",
        "- FAILED: paper seed 2: kept as k2; DEMError: y",
        "- paper seed 3: kept as k3",
        "- FAILED: variant seed 1: kept as k5; a failure",
        "- variant seed 2: kept as k6",
    ]


def test_reproduce_rejects_an_unknown_scale():
    with pytest.raises(ValueError, match="scale must be one of quick, paper"):
        reproduce_module.reproduce(scale="huge")


def _numbers(std=1.0, q=1.4, alpha=1.9, flow_rate=30.0, velocity=(1.0, 2.0, 3.0)):
    fit = SimpleNamespace(exponent=[1.0, alpha], interval=[[0.0, 2.0], [alpha - 0.1, alpha + 0.1]])
    return reproduce_module.SensitivityNumbers(std, q, [q - 0.01, q + 0.01], fit, flow_rate,
                                               np.array(velocity))  # fmt: skip


def test_seed_noise_is_a_95_percent_prediction_interval():
    # the interval from k groups holds one more group's value 95 % of the time for normal
    # values, also for k = 3: the normal quantile would hold 81 %, Student's t without the
    # factor sqrt(1 + 1/k) 93.5 %
    rng = np.random.default_rng(7)
    trials, k = 8000, 3
    held = 0
    for values in rng.normal(1.4, 0.1, size=(trials, k + 1)):
        noise = reproduce_module.seed_noise([_numbers(q=v) for v in values[:k]])
        low, high = noise.intervals["q z"]
        held += low <= values[k] <= high
    assert abs(held / trials - 0.95) < 0.01  # 4 standard errors of the Monte Carlo
    # the field change is measured from the first group, whose own is 0: the interval comes
    # from the others, and a smaller change than seed noise gives is no effect (no lower end)
    fields = [(1.0, 2.0, 3.0), (1.0, 2.0, 3.3), (1.0, 2.0, 3.6), (1.0, 2.0, 3.9)]
    noise = reproduce_module.seed_noise([_numbers(velocity=v) for v in fields])
    changes = [0.3 * s / np.linalg.norm([1.0, 2.0, 3.0]) for s in (1, 2, 3)]
    half = stats.t.ppf(0.95, 2) * np.std(changes, ddof=1) * np.sqrt(1 + 1 / 3)  # one-sided
    assert noise.intervals["field change"] == pytest.approx((-np.inf, np.mean(changes) + half))
    assert noise.groups == 4 and np.isnan(reproduce_module.seed_noise(
        [_numbers(), _numbers(q=np.nan), _numbers(q=np.nan)]).intervals["q z"][0])  # fmt: skip


def test_sensitivity_rows_are_told_from_seed_noise(tmp_path, monkeypatch):
    base = TINY.replace(name="tiny-6d")
    variants = reproduce_module.sensitivity_variants(base)
    # the preset's seeds 0-7 in 4 groups of 2 (the reproduction asks for 6: 3 groups);
    # each variant's first 2 seeds
    made = {base.name: range(8), **{s.name: range(2) for g in variants.values() for s in g}}
    for name, seeds in made.items():
        for seed in seeds:
            path = tmp_path / name / f"seed_{seed:04d}.h5"
            path.parent.mkdir(exist_ok=True)
            path.touch()
    q_of = {(base.name, 0): 1.40, (base.name, 2): 1.30, (base.name, 4): 1.50, (base.name, 6): 1.40}
    q_of.update({(s.name, 0): 1.45 for g in variants.values() for s in g})
    q_of[("tiny-6d-dt0.5", 0)] = 2.5  # far beyond the groups' 1.3-1.5

    def fake_data(paths):  # as _outlet_data, the runs on disk (all finished)
        present = [p for p in paths if p.is_file()]
        scene, seed = paths[0].parent.name, int(paths[0].stem.split("_")[1])
        # the unclipped variant's runs were left by another version
        version = "0.0.1" if scene == "tiny-6d-noclip" else __version__
        return SimpleNamespace(summaries=[SimpleNamespace(library_version=version)] * len(present),
                               key=(scene, seed))  # fmt: skip

    monkeypatch.setattr(reproduce_module, "_outlet_data", fake_data)
    monkeypatch.setattr(reproduce_module, "sensitivity_numbers",
                        lambda data: _numbers(q=q_of[data.key]))  # fmt: skip
    reproduce_module.write_sensitivity(tmp_path, tmp_path, base, 2, 6)
    text = (tmp_path / "sensitivity.md").read_text()
    assert text.count("| seed noise (3 groups) |") == len(variants)
    rows = {line.split(" | ")[0]: line for line in text.splitlines() if line.startswith("| ")}
    assert rows["| 6.25e-05"].endswith("| *beyond*: q z |")
    assert rows["| 0.5"].endswith("| within |")  # q 1.45 inside [1.4 -+ t(2) 0.1 sqrt(4/3)]
    # k and the chance count come from what was judged: 5 numbers in each of 6 variants
    assert "from k = 3 disjoint groups of 2" in text and "of the 30 judged, at most 1.5" in text
    # the versions of the run files read: the preset's 6 and 5 variants' 2 of this one
    assert (f"- made by silo-superstat {__version__} from run files of silo-superstat 0.0.1 "
            f"(2 runs), {__version__} (16 runs)\n- the rows mix run files of several versions"
            in text)  # fmt: skip
    # a number that could not be made (no q-Gaussian fits: NaN) is not judged
    noise = reproduce_module.seed_noise([_numbers(q=q) for q in (1.4, 1.3, 1.5)])
    row, judged = reproduce_module._sensitivity_row(1, _numbers(q=np.nan), _numbers(), noise)
    assert "| nan [" in row and row.endswith("| within (q z not judged) |") and judged == 4
    # a seed missing in the middle leaves out its group only, the later ones still count
    (tmp_path / base.name / "seed_0003.h5").unlink()
    reproduce_module.write_sensitivity(tmp_path, tmp_path, base, 2, 8)
    assert "| seed noise (3 groups) |" in (tmp_path / "sensitivity.md").read_text()
    # with 2 groups left there is no row and no verdict, and the table says why
    reproduce_module.write_sensitivity(tmp_path, tmp_path, base, 2, 6)
    text = (tmp_path / "sensitivity.md").read_text()
    assert ("it needs 3 groups of 2 finished runs of the preset's seeds, and its 6 seeds "
            "here give 2." in text)  # fmt: skip
    assert "seed noise (" not in text and "beyond" not in text
    # nor with a preset row of fewer runs than the groups: its noise would be another's
    (tmp_path / base.name / "seed_0001.h5").unlink()
    reproduce_module.write_sensitivity(tmp_path, tmp_path, base, 2, 8)
    text = (tmp_path / "sensitivity.md").read_text()
    assert "No seed-noise row: 1 of the preset row's 2 runs finished" in text
    assert "seed noise (" not in text
