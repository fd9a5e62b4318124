"""The report's judge: verdict() on the cases that used to flatter, and the rows' numbers."""

import math

import pytest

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
        # "at most": a half-width of exactly 10 % of 2.5 (0.25, exact in binary) agrees
        (2.5, 2.5, (2.25, 2.75), "agrees"),
        (2.0, 2.0, (1.75, 2.25), "inconclusive"),
        (2.0, 2.0, (1.8125, 2.1875), "agrees"),
    ],
)
def test_verdict_words(paper, value, interval, word):
    assert verdict(paper, value, interval).split(" ", 1)[0] == word


def test_verdict_gives_the_signed_relative_difference():
    assert verdict(1.5, 1.352, (1.313, 1.392)) == "differs (-9.9 %)"
    assert verdict(1.33, 1.809, (1.7, 1.9)) == "differs (+36.0 %)"
    # the farther a value sits inside a wide interval, the more it reads inconclusive
    assert verdict(1.5, 1.9, (1.2, 2.6)).startswith("inconclusive")
    assert verdict(1.5, 1.5, (1.2, 1.8), tolerance=0.2).startswith("agrees")


def test_verdict_without_a_finite_estimate_and_bad_input():
    assert verdict(1.5, math.nan, (1.0, 2.0)).startswith("inconclusive")
    assert verdict(1.5, 1.5, (1.0, math.inf)).startswith("inconclusive")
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
