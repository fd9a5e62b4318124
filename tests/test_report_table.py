"""The report's judge: verdict() on the cases that used to flatter, and the rows' numbers."""

import math

import numpy as np
import pytest
from scipy import stats

from dem.analysis.report import Row, mean_over_runs, verdict


@pytest.mark.parametrize(
    ("paper", "value", "interval", "word"),
    [
        # inside, but the interval is wider than 10 % of the paper's value either side
        (1.33, 1.809, (1.302, 2.086), "inconclusive"),
        (1.37, 1.765, (1.180, 2.110), "inconclusive"),
        # outside its interval: a difference, however small
        (1.5, 1.352, (1.313, 1.392), "differs"),
        (1.5, 1.49, (1.485, 1.495), "differs"),
        # inside and precise enough to have disagreed
        (1.5, 1.52, (1.45, 1.59), "agrees"),
        # "at most": an interval reaching exactly 10 % of 2.5 (0.25, exact in binary) agrees
        (2.5, 2.5, (2.25, 2.75), "agrees"),
        (2.0, 2.0, (1.75, 2.25), "inconclusive"),
        (2.0, 2.0, (1.8125, 2.1875), "agrees"),
        # narrow enough, but reaching beyond the band on one side: every value up to 1.78
        # (infinite variance beyond 5/3) is allowed, so it does not agree with 3/2
        (1.5, 1.64, (1.50, 1.78), "inconclusive"),
        (1.51, 1.486, (1.348, 1.624), "inconclusive"),
        (1.5, 1.44, (1.31, 1.571), "inconclusive"),
        (1.5, 1.453, (1.364, 1.543), "agrees"),
        # an estimate outside its own interval is not judged where the interval holds the
        # paper's value; an interval that excludes it still differs
        (1.5, 3.0, (1.45, 1.55), "inconclusive"),
        (1.5, 0.30, (0.31, 0.63), "differs"),
        (1.5, 1.45, (1.52, 1.7), "differs"),
    ],
)
def test_verdict_words(paper, value, interval, word):
    assert verdict(paper, value, interval).split(" ", 1)[0] == word


def test_an_estimate_outside_its_interval_takes_the_interval_s_side():
    assert verdict(1.5, 1.45, (1.52, 1.7)) == (
        "differs (the interval lies above; the estimate 1.45 outside it)"
    )
    assert verdict(1.5, 1.60, (1.2, 1.45)).startswith("differs (the interval lies below")


def test_verdict_gives_the_signed_relative_difference():
    assert verdict(1.5, 1.352, (1.313, 1.392)) == "differs (-9.9 %)"
    assert verdict(1.33, 1.809, (1.7, 1.9)) == "differs (+36.0 %)"
    # the farther a value sits inside a wide interval, the more it reads inconclusive
    assert verdict(1.5, 1.9, (1.2, 2.6)).startswith("inconclusive")
    assert verdict(1.5, 1.5, (1.2, 1.8), tolerance=0.2).startswith("agrees")


def test_verdict_without_a_finite_estimate_and_bad_input():
    assert verdict(1.5, math.nan, (1.0, 2.0)).startswith("inconclusive")
    assert verdict(1.5, 1.5, (1.0, math.inf)).startswith("inconclusive")
    # an interval open on one side (a profile that never closed) can still exclude the
    # paper's value; open on both sides, or with a NaN bound, it says nothing
    assert verdict(1.5, 0.7, (-math.inf, 1.2)) == "differs (-53.3 %)"
    assert verdict(1.5, 0.7, (-math.inf, 2.09)).startswith("inconclusive (half-width inf")
    assert verdict(1.5, 1.5, (-math.inf, math.inf)).startswith("inconclusive (no finite")
    assert verdict(1.5, 1.5, (math.nan, 2.0)).startswith("inconclusive (no finite")
    with pytest.raises(ValueError, match="low <= high"):
        verdict(1.5, 1.5, (2.0, 1.0))
    with pytest.raises(ValueError, match="tolerance"):
        verdict(1.5, 1.5, (1.4, 1.6), tolerance=0.0)


def test_row_numbers_beside_text():
    row = Row("D = 11 d", "q", "1.5", "1.352 [1.313, 1.392]", verdict(1.5, 1.352, (1.313, 1.392)),
              1.352, (1.313, 1.392), 1.5, 0.004, 5000)  # fmt: skip
    data = row.as_dict()
    assert data["verdict"] == "differs" and data["interval"] == [1.313, 1.392]
    assert data["pvalue"] == 0.004 and data["n"] == 5000 and data["paper"] == 1.5
    assert Row("", "flow", "-", "10", "-").verdict is None


def test_mean_over_runs_t_interval():
    from scipy import stats

    values = [5.0, 5.5, 6.0, 5.2]
    m = mean_over_runs(values)
    half = stats.t.ppf(0.975, 3) * stats.tstd(values) / 2
    assert m.mean == pytest.approx(5.425) and m.runs == 4
    assert m.interval == pytest.approx((5.425 - half, 5.425 + half), rel=1e-12)
    assert math.isnan(mean_over_runs([5.0]).interval[0])


def test_pvalue_text_at_the_floor_is_a_bound():
    from dem.analysis.report.table import pvalue_text

    assert pvalue_text(1 / 2001, 0.0005, 1 / 2001) == "< 0.0005 (beyond all 2000 null draws)"
    assert pvalue_text(0.0512, 0.0049, 1 / 2001) == "= 0.0512 +- 0.005"


def test_a_shared_fill_is_split_among_the_runs_that_used_it():
    # issue 18: "run wall time 859 s" for 3.8 d against 80 s for 11 d: the fills that both
    # outlets took from one packing were charged to the outlet that made them
    from types import SimpleNamespace

    from dem.analysis.report.writers import wall_times
    from dem.scenes.silo import PRESETS

    def run(scene, seed, fill, discharge, reused=False, packing_fill=None, chunks=1,
            version="0.1.0"):  # fmt: skip
        return SimpleNamespace(scene=PRESETS[scene].replace(chunks=chunks), seed=seed,
                               chunks=chunks, packing_reused=reused,
                               wall_time_phases={"fill": fill, "discharge": discharge},
                               packing_fill_wall_time=packing_fill,
                               library_version=version)  # fmt: skip

    narrow = SimpleNamespace(runs=[run("quick-3.8d", 0, 100.0, 10.0),
                                   run("quick-3.8d", 1, 120.0, 10.0)])  # fmt: skip
    wide = SimpleNamespace(
        runs=[
            run("quick-11d", 0, 0.0, 5.0, True, 100.0),
            run("quick-11d", 1, 0.0, 5.0, True, 120.0, chunks=2),  # a packing serves any
            run("quick-11d", 2, 50.0, 5.0),
        ]
    )  # a fill of its own
    a, b = wall_times([narrow, wide])
    assert a == {"fill": 110.0, "discharge": 20.0, "runs_sharing_a_fill": 2}
    assert b == {"fill": 110.0 + 50.0, "discharge": 15.0, "runs_sharing_a_fill": 2}
    assert a["fill"] + b["fill"] == 100.0 + 120.0 + 50.0  # every fill made counted once
    # analysed alone, the reusing outlet carries the whole of the fills it used
    (alone,) = wall_times([wide])
    assert alone == {"fill": 270.0, "discharge": 15.0, "runs_sharing_a_fill": 0}
    # runs of two versions never share a packing (a run refuses another version's): a kept
    # old run that reused its own version's fill is charged that fill, not the new one's
    old = run("quick-11d", 3, 0.0, 5.0, True, 80.0, version="0.0.1")
    new = run("quick-3.8d", 3, 60.0, 10.0)
    c, d = wall_times([SimpleNamespace(runs=[new]), SimpleNamespace(runs=[old])])
    assert (c["fill"], d["fill"]) == (60.0, 80.0)
    # the header line says both parts and that fills were shared
    from dem.analysis.report.writers import PRIMARY_READING, _outlet_line

    for s in narrow.runs:
        s.status, s.exits = "complete", 100
    narrow.label, narrow.data = "D = 3.8 d", SimpleNamespace(scene_name="quick-3.8d")
    narrow.readings = {PRIMARY_READING: SimpleNamespace(increments=7)}
    line = _outlet_line(narrow, a)
    assert line.startswith("- D = 3.8 d (quick-3.8d): 2 runs (2 complete), 200 exits, 7 window")
    assert "run wall time 130 s (fill 110 s, discharge 20 s; 2 runs share their fill" in line


def test_intervals_over_dependent_units_give_no_verdict(one_numba_thread):
    # one run: q has only its profile interval (82 % "differs" at the true q = 3/2, by a
    # review's count) and the MSD a jackknife over tracks sharing one flow (80 % coverage
    # under a shared, changing diffusivity): shown, not judged. Over 3 runs both are judged.
    from dem.analysis.report import OutletData, outlet_statistics, table_rows
    from dem.analysis.report.table import NOT_JUDGED_PROFILE, NOT_JUDGED_TRACKS
    from dem.analysis.synthetic import fractional_brownian_tracks
    from dem.analysis.tracks import Tracks

    rng = np.random.default_rng(5)
    positions = np.cumsum(0.01 * rng.standard_t(3, size=(60, 120, 2)), axis=1)
    # x superdiffusive (alpha 1.4: q = 1.57, so a c row), z Student-t steps (q = 3/2)
    positions[:, :, 0] = np.array(fractional_brownian_tracks([120] * 60, 1.4, rng))[:, :, 0]

    def rows(runs):
        tracks = Tracks.from_arrays(list(positions), runs=runs)
        data = OutletData(label="tracks", outlet_width=None, scene_name=None, scene_key=None,
                          paper_case="3.8 d", summaries=None, tracks=tracks, resolution=None,
                          time_unit=None)  # fmt: skip
        return table_rows([outlet_statistics(data, rng=np.random.default_rng(0))])

    def kinds(table):
        pdf = [r for r in table if " PDF, reading " in r.quantity]
        msd = [r for r in table if r.quantity.startswith(("MSD exponent", "q from alpha", "c ="))]
        return pdf, msd

    one, three = rows(None), rows(np.arange(60) % 3)
    pdf, msd = kinds(one)
    assert len(pdf) >= 6 and all(r.label == NOT_JUDGED_PROFILE for r in pdf)
    assert len(msd) >= 4 and all(r.label.startswith(NOT_JUDGED_TRACKS) for r in msd)
    assert all(r.verdict is None and r.interval is not None for r in pdf + msd)
    # Beck's c: its bootstrap over windows of one run's tracks is no verdict either; over 3
    # runs it is jackknifed, and judged where c means superstatistics (here it does not)
    (beck,) = [r for r in one if r.quantity.startswith("Gamma shape c")]
    assert beck.verdict is None and beck.label.startswith("- (not judged: ")
    assert beck.text.endswith("; block bootstrap)")
    (beck,) = [r for r in three if r.quantity.startswith("Gamma shape c")]
    assert beck.text.endswith("; jackknife over 3 runs)")
    assert beck.verdict is None and beck.label.startswith("- (not judged: NOT superstatistics")
    pdf, msd = kinds(three)
    assert all(r.verdict is not None for r in pdf + msd)
    # c is judged against Eq. 3.1's 1.5; the paper's own exponent's c is given beside it
    (c_x,) = [r for r in msd if r.quantity.startswith("c = 1/(q-1) - 1/2 from alpha_x")]
    assert c_x.paper_text == "1.5 (n = 3, from q = 3/2; the paper's alpha_x = 1.33 gives 1.52)"
    # alpha = 2/(3 - q) with the data's own q: x is Gaussian (q of its PDF 1) but alpha 1.4
    # gives q 1.57, which no row said before; one run gives no interval over runs
    relation = [r for r in one if r.quantity.startswith("relation alpha = 2/(3-q)")]
    assert len(relation) == 2 and all(r.label.startswith("- (not judged: ") for r in relation)
    x_relation = next(r for r in three if r.quantity.startswith("relation alpha = 2/(3-q), x"))
    assert x_relation.verdict == "differs" and x_relation.interval[0] > 0.3


def test_an_unjudged_row_without_an_interval_says_so():
    from dem.analysis.report.table import NOT_JUDGED_PROFILE, compared

    missing = compared("D", "q", 1.5, 1.4, (math.nan, math.nan), not_judged=NOT_JUDGED_PROFILE)
    assert missing.label == "inconclusive (no finite estimate or interval)"
    open_side = compared("D", "q", 1.5, 1.4, (-math.inf, 1.45), not_judged=NOT_JUDGED_PROFILE)
    assert open_side.label == NOT_JUDGED_PROFILE  # open, and still over dependent units


def test_the_relation_row_pairs_q_from_alpha_with_the_pdf_s_q_run_by_run():
    from types import SimpleNamespace

    from dem.analysis.report.table import relation_rows

    # the exponent and q refitted without each of 4 runs, labelled in another order
    alpha_left, q_left = np.array([1.30, 1.36, 1.33, 1.35]), np.array([1.47, 1.52, 1.49, 1.50])
    fit = SimpleNamespace(exponent=np.array([1.335, 0.9]), unit="runs",
                          unit_labels=np.array([0, 1, 2, 3]),
                          replicates=np.column_stack([alpha_left, alpha_left]))  # fmt: skip
    order = [2, 0, 3, 1]
    reading = SimpleNamespace(q=[1.495, 1.5], q_runs=np.array(order),
                              q_replicates=np.column_stack([q_left[order]] * 2))  # fmt: skip
    result = SimpleNamespace(msd_fit_time_late=None, msd_fit_time=fit, msd_fit=None,
                             label="D", readings={"b": reading},
                             data=SimpleNamespace(resolution=0.01, paper_case=None))  # fmt: skip
    x, z = relation_rows(result)
    d = (3 - 2 / alpha_left) - q_left  # the replicates of the difference
    half = stats.t.ppf(0.975, 3) * math.sqrt(3 / 4 * np.sum((d - d.mean()) ** 2))
    difference = (3 - 2 / 1.335) - 1.495
    assert x.value == pytest.approx(difference, rel=1e-12)
    assert x.interval == pytest.approx((difference - half, difference + half), rel=1e-12)
    assert x.verdict == "agrees" and x.paper == 0.0  # 0.004 +- 0.018: within 0.15
    assert z.verdict == "differs"  # alpha 0.9: q 0.78, against the PDF's 1.5
    # a wider spread over runs: the interval holds 0 but reaches beyond the band
    fit.replicates[:, 0] = [1.10, 1.60, 1.20, 1.45]
    assert relation_rows(result)[0].verdict == "inconclusive"
    reading.q_runs = np.array([0, 1, 2, 4])  # not the MSD fit's runs: no pairing
    assert relation_rows(result)[0].label.startswith("- (not judged: the MSD fit's runs")


def test_a_q_from_alpha_row_without_a_usable_interval_holds_q_not_alpha():
    from types import SimpleNamespace

    from dem.analysis.report.table import theory_rows

    fit = SimpleNamespace(exponent=np.array([1.9, 0.62]), unit="runs",
                          interval=np.array([[1.2, 3.4], [math.nan, math.nan]]))  # fmt: skip
    result = SimpleNamespace(msd_fit_time_late=None, msd_fit_time=fit, msd_fit=None,
                             label="D = 3.8 d",
                             data=SimpleNamespace(resolution=0.01, paper_case="3.8 d"))  # fmt: skip
    x, z = (r for r in theory_rows(result) if r.quantity.startswith("q from"))
    assert x.value == pytest.approx(3 - 2 / 1.9) and z.value == pytest.approx(3 - 2 / 0.62)
    assert x.paper == pytest.approx(3 - 2 / 1.33) and z.paper == pytest.approx(3 - 2 / 1.37)
    assert x.text == "alpha = 1.900 [1.200, 3.400], q = 1.947"
    assert z.text == "alpha = 0.620 (no interval), q = -0.226" and "nan" not in z.text
    assert x.verdict is None and z.verdict is None


@pytest.mark.parametrize(
    ("superstatistical", "method", "interval", "label"),
    [
        (True, "jackknife over 6 groups", (1.45, 1.6), "agrees"),
        (True, "jackknife over 6 groups", (0.6, 0.9), "differs"),
        (True, "block bootstrap", (0.6, 0.9), "- (not judged: with fewer than 3 runs"),
        (False, "jackknife over 6 groups", (0.6, 0.9), "- (not judged: NOT superstatistics: "),
    ],
)
def test_becks_c_is_judged_only_as_superstatistics_over_independent_runs(
    superstatistical, method, interval, label
):
    from types import SimpleNamespace

    from dem.analysis.report.table import beck_row

    s = SimpleNamespace(c=float(np.mean(interval)), c_interval=interval, window=40,
                        interval_method=method, superstatistical=superstatistical,
                        caveat="the window variances spread no more than noise")  # fmt: skip
    row = beck_row("D = 11 d", s)
    assert row.label.startswith(label)
    assert row.text.endswith(f"(T = 40; {method.replace('groups', 'runs')})")


@pytest.mark.parametrize("cases", [("3.8 d", None, "11 d"), (None, None, None)])
def test_beverloo_is_solved_through_the_same_two_outlets_in_the_table_and_the_figure(
    tmp_path, monkeypatch, cases
):
    from types import SimpleNamespace

    from dem.analysis.report import figures, table
    from dem.analysis.report.table import beverloo_constants, beverloo_rows

    def outlet(width, rates, case):
        return SimpleNamespace(label=f"D = {width} d", outlet=width, number_density=1.05,
                               runs=[SimpleNamespace(seed=s, flow_rate=w)
                                     for s, w in enumerate(rates)],
                               data=SimpleNamespace(paper_case=case))  # fmt: skip

    results = [outlet(3.8, [4.7, 4.9, 4.6], cases[0]), outlet(7.0, [15.1, 15.6, 14.9], cases[1]),
               outlet(11.0, [31.0, 32.5, 30.8], cases[2])]  # fmt: skip
    # the two outlets' own means through the closed form, as the figure's legend gives them
    k, c = beverloo_constants((3.8, np.mean([4.7, 4.9, 4.6]), 1.05),
                              (11.0, np.mean([31.0, 32.5, 30.8]), 1.05))  # fmt: skip
    *rates, beverloo = beverloo_rows(results)
    assert [r.quantity for r in rates] == ["flow rate W (grains/tau)"] * 3
    assert beverloo.text.startswith(f"k = {k:.2f} [") and f"C = {c:.2f} [" in beverloo.text
    assert beverloo.text.endswith("; through D = 3.8 d and D = 11.0 d")
    assert rates[0].text == f"4.73 +- {np.std([4.7, 4.9, 4.6], ddof=1):.2f} (3 runs)"
    drawn = []

    def solve(*points):
        drawn.append(points)
        return beverloo_constants(*points)

    monkeypatch.setattr(table, "beverloo_constants", solve)
    assert figures.figure_beverloo(results, tmp_path / "beverloo.png")
    assert [p[0] for p in drawn[0]] == [3.8, 11.0]


def test_an_omega_without_a_bulk_is_a_dash_not_nan():
    from types import SimpleNamespace

    from dem.analysis.report.table import omega_row

    low = SimpleNamespace(label="D = 4 d", packing_fraction_start=math.nan,
                          packing_fraction_end=math.nan, packing_fraction=math.nan)  # fmt: skip
    row = omega_row(low)
    assert row.text == "- (no bulk to measure phi in: the pile too low)" and row.value is None
    pile = SimpleNamespace(label="D = 4 d", packing_fraction_start=0.80,
                           packing_fraction_end=0.79, packing_fraction=0.85)  # fmt: skip
    row = omega_row(pile)
    assert row.value == pytest.approx(0.01 / 0.64) and row.text.startswith("1.56e-02 (phi 0.800")
