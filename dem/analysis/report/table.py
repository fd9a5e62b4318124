"""The report's table: each quantity of the paper, the paper's value, ours with its interval,
and one :func:`verdict` (the judge of every row that compares with a paper's number), or for
the relation rows, which test section 4's alpha = 2/(3-q) on our own data, one
:func:`relation_verdict`."""

import math
from dataclasses import asdict, dataclass

import numpy as np

from superstat import maps

from ...checks import InputError
from ..intervals import jackknife_half_width
from .statistics import LATE_FALL, PRIMARY_READING, OutletResult

#: the paper's numbers for its two outlets (section 3 of the paper; ``docs/model.md``)
PAPER = {
    "3.8 d": {"alpha_x": 1.33, "alpha_z": 1.37,
              "clogging": "intermittent flow, tends to jam"},
    "11 d": {"alpha_x": 1.5, "alpha_z": 1.51, "clogging": None},  # the paper says nothing
}  # fmt: skip
PAPER_Q = 1.5  # Eq. 3.1 is the q-Gaussian of q = 3/2
PAPER_C = 1.5  # Beck's c for q = 3/2: c = 1/(q-1) - 1/2
PAPER_NEIGHBOURS = 5.6
TOLERANCE = 0.1


def verdict(paper: float, value: float, interval, tolerance: float = TOLERANCE) -> str:
    """How ``value`` with its ``interval`` stands against the paper's value ``paper``.

    The label starts with one of three words:

    * ``agrees``: the interval contains ``paper`` and lies wholly within ``paper +-
      tolerance * |paper|``: every value it allows is within the tolerance of the paper's,
      and it is precise enough that it could have disagreed;
    * ``inconclusive``: the interval contains ``paper`` but reaches beyond that band (wider
      than it, or off-centre: an interval (1.50, 1.78) around 1.64 reaches 1.78 > 5/3 and
      does not agree with 1.5), or is open on one side (a profile that never closed), or
      there is no finite estimate or interval, or the estimate lies outside its own interval
      (a biased bootstrap) while the interval holds ``paper``;
    * ``differs``: the interval excludes ``paper``, even one open on its other side; the
      label gives the signed relative difference of ``value`` from it, e.g.
      ``differs (-9.9 %)``. An interval that excludes ``paper`` is no less evidence where the
      estimate lies outside it; the label then names the interval's side instead, which the
      estimate's sign could contradict.

    Not an equivalence test in the strict sense: an interval inside the band that misses
    ``paper`` (1.53 [1.51, 1.55] against 1.5) differs; the tolerance says when an interval
    holding the paper's value is precise enough to count as agreement.
    """
    low, high = (float(v) for v in interval)
    value = float(value)
    # one infinite bound is an open interval, which can still exclude the paper's value
    bounded = not (math.isnan(low) or math.isnan(high)) and (
        math.isfinite(low) or math.isfinite(high)
    )
    if not (math.isfinite(value) and bounded):
        return "inconclusive (no finite estimate or interval)"
    if low > high:
        raise InputError(f"verdict: interval must have low <= high, got ({low}, {high})")
    if not (math.isfinite(paper) and math.isfinite(tolerance) and tolerance > 0):
        raise InputError(
            f"verdict: paper and tolerance must be finite (tolerance > 0), got {paper}, {tolerance}"
        )
    if not low <= paper <= high:
        if low <= value <= high:
            return f"differs ({100 * (value - paper) / abs(paper):+.1f} %)"
        side = "above" if low > paper else "below"  # the estimate's sign could say otherwise
        return f"differs (the interval lies {side}; the estimate {value:.3g} outside it)"
    if not low <= value <= high:  # a bootstrap percentile interval of a biased estimate
        return f"inconclusive (the estimate {value:.3g} lies outside its own interval)"
    half_width = 0.5 * (high - low)
    share = f"{100 * tolerance:g} % of the paper's"
    band = tolerance * abs(paper)
    if half_width > band:
        return f"inconclusive (half-width {half_width:.3g} > {share})"
    reach = max(paper - low, high - paper)  # the farthest value the interval allows
    if reach <= band:
        return f"agrees (within {100 * reach / abs(paper):.1f} % <= {share})"
    return f"inconclusive (reaches {100 * reach / abs(paper):.1f} % > {share})"


@dataclass(frozen=True)
class Row:
    """One row of the table, as text and as numbers (``report.json``).

    ``value``/``interval``/``pvalue``/``n`` are ours (None where not measured); ``paper`` is
    the paper's number (None where it gives none); ``verdict``: the word (agrees,
    inconclusive, differs) where :func:`verdict` judged the row, else None, with ``label``
    the full text of the verdict column.
    """

    outlet: str
    quantity: str
    paper_text: str
    text: str
    label: str
    value: float | None = None
    interval: tuple[float, float] | None = None
    paper: float | None = None
    pvalue: float | None = None
    n: int | None = None
    pvalue_n: int | None = None  # the Eq. 3.1 test's subsample, where smaller than n

    @property
    def verdict(self) -> str | None:
        word = self.label.split(" ", 1)[0]
        return word if word in ("agrees", "inconclusive", "differs") else None

    @property
    def cells(self) -> tuple[str, str, str, str]:
        """The markdown cells: quantity, paper, ours, verdict."""
        name = f"{self.outlet}: {self.quantity}" if self.outlet else self.quantity
        return name, self.paper_text, self.text, self.label

    def as_dict(self) -> dict:
        out = asdict(self)
        out["verdict"] = self.verdict
        out["interval"] = None if self.interval is None else list(self.interval)
        return out


def _number(value) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


#: why a row is not judged where its interval's units are not independent
NOT_JUDGED_PROFILE = (
    "- (not judged: with fewer than 3 runs q has only the profile interval, which treats "
    "every increment as independent and is far too narrow)"
)
NOT_JUDGED_TRACKS = (
    "- (not judged: the interval is a jackknife over one run's tracks, which share its "
    "flow and are not independent)"
)

NOT_JUDGED_BECK = (
    "- (not judged: with fewer than 3 runs c has only the block bootstrap over windows of "
    "tracks, which share their run's flow and are not independent)"
)


def _not_judged(fit) -> str:
    return NOT_JUDGED_TRACKS if fit.unit == "tracks" else ""


def _fmt_interval(value, interval) -> str:
    return f"{value:.3f} [{interval[0]:.3f}, {interval[1]:.3f}]"


def compared(outlet: str, quantity: str, paper: float | None, value: float, interval, *,
             paper_text: str | None = None, text: str | None = None, pvalue=None, n=None,
             pvalue_n=None, note: str = "", not_judged: str = "") -> Row:  # fmt: skip
    """A row judged by :func:`verdict` (``paper`` None: no paper value, no verdict).

    ``not_judged``: why the interval, shown, gives no verdict (:data:`NOT_JUDGED_PROFILE`,
    :data:`NOT_JUDGED_TRACKS`): its units are not independent, so it covers less than its
    nominal 95 % (docs/analysis.md)."""
    interval = (float(interval[0]), float(interval[1]))
    if paper is None:
        label = "-"
    elif not_judged and math.isfinite(value) and not any(math.isnan(v) for v in interval):
        label = not_judged  # an open side (a profile that never closed) is no better
    else:
        label = verdict(paper, value, interval)
    return Row(
        outlet, quantity, paper_text or ("-" if paper is None else f"{paper:g}"),
        text or _fmt_interval(value, interval), label + note, _number(value),
        interval, paper, _number(pvalue), n, pvalue_n,
    )  # fmt: skip


def pvalue_text(p: float, error: float, floor: float) -> str:
    """A Monte Carlo p-value as text after "p": "= p +- its standard error", or a bound
    "< floor" at 1/(draws + 1), where the data lie beyond every null draw."""
    if p <= floor * (1 + 1e-9):
        return f"< {floor:.1g} (beyond all {round(1 / floor) - 1} null draws)"
    return f"= {p:.3g} +- {error:.1g}"


def _paper(result: OutletResult, key: str):
    case = result.data.paper_case
    return None if case is None else PAPER[case][key]


def theory_rows(result: OutletResult) -> list[Row]:
    """q from each MSD exponent on the time clock (the NLDE's; the late range where there is
    one; for frames at a fixed rate without times, the frame clock), the NLDE solved at that
    q (a check of the solver: q comes from alpha), c and n = 2c."""
    from nldiffusion import scaling_check

    rows, D = [], result.label
    fit = _theory_fit(result)
    if fit is None:
        return rows
    for component, axis in enumerate("xz"):
        alpha = float(fit.exponent[component])
        low_alpha, high_alpha = (float(a) for a in fit.interval[component])
        paper_alpha = _paper(result, f"alpha_{axis}")
        q_paper = None if paper_alpha is None else maps.q_from_msd_exponent(paper_alpha)
        if not 0 < low_alpha <= alpha <= high_alpha < 3:
            open_interval = math.isnan(low_alpha) or math.isnan(high_alpha)
            reason = (
                "- (no interval)"
                if open_interval
                else "- (the interval leaves 0 < alpha < 3, where q is defined)"
            )
            shown = (
                f"{alpha:.3f} (no interval)"
                if open_interval
                else _fmt_interval(alpha, (low_alpha, high_alpha))
            )
            # the row's number is q, as its name says (alpha is in its text)
            q = 3.0 - 2.0 / alpha if 1e-300 < alpha < math.inf else None
            rows.append(Row(D, f"q from alpha_{axis} = 2/(3-q)",
                            "-" if q_paper is None else f"{q_paper:.3f}",
                            f"alpha = {shown}" + ("" if q is None else f", q = {q:.3f}"),
                            reason, _number(q), paper=q_paper))  # fmt: skip
            continue
        q = maps.q_from_msd_exponent(alpha)
        low, high = (maps.q_from_msd_exponent(a) for a in (low_alpha, high_alpha))
        note = ""
        if q >= 5 / 3:
            note = "; q >= 5/3: infinite variance, the MSD law itself does not hold"
        elif high >= 5 / 3:
            note = "; the interval reaches q = 5/3, where the variance stops being finite"
        rows.append(compared(D, f"q from alpha_{axis} = 2/(3-q)", q_paper, q, (low, high),
                             paper_text=None if q_paper is None else f"{q_paper:.3f}",
                             note=note, not_judged=_not_judged(fit)))  # fmt: skip
        if q >= 5 / 3:
            continue
        check = scaling_check(2.0 - q)
        error = abs(check.alpha_relative_error)
        label = (f"solver check: t^{check.alpha:.4f}, relative error {error:.1e}"
                 if error < 1e-3 else
                 f"solver exponent off by {error:.1e}: nu = {2 - q:.3f} is near 1/3, where "
                 "no float64 domain holds <x^2> (docs/nldiffusion.md)")  # fmt: skip
        rows.append(Row(D, f"NLDE exponent at nu = 2 - q ({axis})", f"{alpha:.3f} (ours)",
                        f"{check.alpha:.5f} (exact {check.alpha_exact:.5f})", label,
                        _number(check.alpha)))  # fmt: skip
        if low > 1:  # c = 1/(q-1) - 1/2 falls with q: the interval's ends swap
            c = maps.c_from_q(q)
            c_interval = (maps.c_from_q(high), maps.c_from_q(low))
            # judged against Eq. 3.1's c; the paper's own exponent gives another (1.00 at 11 d)
            own = ""
            if q_paper is not None and 1 < q_paper < 3:
                c_paper = maps.c_from_q(q_paper)
                own = f"; the paper's alpha_{axis} = {paper_alpha:g} gives {c_paper:.2f}"
            paper_text = f"1.5 (n = 3, from q = 3/2{own})"
            rows.append(compared(
                D, f"c = 1/(q-1) - 1/2 from alpha_{axis} (n = 2c)", PAPER_C, c, c_interval,
                paper_text=paper_text,
                text=f"{_fmt_interval(c, c_interval)} (n = {2 * c:.2f})",
                not_judged=_not_judged(fit),
            ))  # fmt: skip
    return rows


def _theory_fit(result: OutletResult):
    """The MSD fit the theory rows read alpha from: the time clock's (the NLDE's clock), over
    the late range where there is one; for a camera's frames without times (taken to come at
    a fixed rate), the frame clock's; None where there is none (tracks with times whose
    time-clock fit could not be made: their frames need not come at a fixed rate)."""
    fit = result.msd_fit_time_late or result.msd_fit_time
    if fit is None and result.data.resolution is None and result.data.time_unit is None:
        fit = result.msd_fit  # the frame is the only clock: its lag is the time lag
    return fit


#: how far q from alpha may differ from the PDF's q and still agree: 10 % of Eq. 3.1's q, the
#: band of the q rows' verdicts
RELATION_BAND = TOLERANCE * PAPER_Q


def relation_rows(result: OutletResult) -> list[Row]:
    """Section 4's relation alpha = 2/(3 - q) on the data themselves: q from each MSD exponent
    of :func:`_theory_fit` minus the q of the same component's PDF (reading
    ``PRIMARY_READING``), paired run by run (the difference refitted without each run: the
    delete-one-run jackknife, t on runs - 1). The paper reads q = 3/2 from <x^2> ~ t^(4/3),
    the same as its PDF fit; the rows that judge q from alpha against the paper's alpha only
    restate the MSD rows, and a Gaussian process with alpha = 4/3 passes them."""
    fit = _theory_fit(result)
    reading = result.readings.get(PRIMARY_READING)
    if fit is None or reading is None:
        return []
    rows = []
    for component, axis in enumerate("xz"):
        alpha, q_pdf = float(fit.exponent[component]), float(reading.q[component])
        quantity = (f"relation alpha = 2/(3-q), {axis}: q from alpha_{axis} minus q of the PDF "
                    f"(reading {PRIMARY_READING})")  # fmt: skip
        paper_text = "0 (q = 3/2 from both, section 4)"
        if not (0 < alpha < math.inf and math.isfinite(q_pdf)):  # q = 3 - 2/alpha < 3
            shown = f"{q_pdf:.3f}" if math.isfinite(q_pdf) else "none fitted"
            rows.append(Row(result.label, quantity, paper_text,
                            f"alpha = {alpha:.3f}, q of the PDF: {shown}",
                            "- (no q from alpha, or no q of the PDF)", paper=0.0))  # fmt: skip
            continue
        q_alpha = maps.q_from_msd_exponent(alpha)
        difference = q_alpha - q_pdf
        text = f"{q_alpha:.3f} - {q_pdf:.3f} = {difference:+.3f}"
        paired, why = _paired_relation(fit, reading, component)
        if paired is None:
            rows.append(Row(result.label, quantity, paper_text, text, f"- (not judged: {why})",
                            difference, paper=0.0))  # fmt: skip
            continue
        interval = (difference - paired, difference + paired)
        text += f" [{interval[0]:+.3f}, {interval[1]:+.3f}] ({why})"
        rows.append(Row(result.label, quantity, paper_text, text,
                        relation_verdict(difference, interval), difference, interval,
                        0.0))  # fmt: skip
    return rows


def _paired_relation(fit, reading, component: int) -> tuple[float | None, str]:
    """The half-width of q(alpha) - q(PDF) from the runs' paired replicates, or None and why."""
    if fit.unit != "runs" or not reading.q_runs.size:
        return None, "q and alpha need a jackknife over at least 3 runs each"
    alphas = dict(zip(fit.unit_labels.tolist(), fit.replicates[:, component], strict=True))
    qs = dict(zip(reading.q_runs.tolist(), reading.q_replicates[:, component], strict=True))
    if alphas.keys() != qs.keys():
        return None, "the MSD fit's runs and the PDF's are not the same"
    runs = sorted(qs)
    alpha_left = np.array([alphas[r] for r in runs], dtype=float)
    q_left = np.array([qs[r] for r in runs], dtype=float)
    if not (np.all(np.isfinite(q_left)) and np.all((alpha_left > 0) & (alpha_left < math.inf))):
        return None, "a run left out leaves no exponent or no q"
    left = (3.0 - 2.0 / alpha_left) - q_left
    return float(jackknife_half_width(left)), f"paired over {len(runs)} runs"


def relation_verdict(difference: float, interval) -> str:
    """The relation's verdict: *differs* where the interval excludes 0, *agrees* where it
    holds 0 and lies within +-:data:`RELATION_BAND`, else *inconclusive*."""
    low, high = (float(v) for v in interval)
    band = f"{RELATION_BAND:.2f}, {100 * TOLERANCE:g} % of q = 3/2"
    if not (math.isfinite(difference) and math.isfinite(low) and math.isfinite(high)):
        return "inconclusive (no finite difference or interval)"
    if not low <= 0.0 <= high:
        return f"differs (by {difference:+.3f}: the interval excludes 0)"
    reach = max(-low, high)
    if reach <= RELATION_BAND:
        return f"agrees (within +-{reach:.3f} <= {band})"
    return f"inconclusive (reaches {reach:.3f} > {band})"


def _msd_rows(result: OutletResult) -> list[Row]:
    rows = []
    late = f"{LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen"
    # our frames are a fixed mean fall (a distance clock), a camera's a fixed interval
    frames = "distance clock" if result.data.resolution is not None else "frame clock"
    fits = (
        (result.msd_fit_time, f"time clock, reading {PRIMARY_READING}, default lags' stretch"),
        (result.msd_fit, f"{frames}, reading {PRIMARY_READING}, default lags"),
        (result.msd_fit_local, f"{frames}, local drift d, default lags"),
        (result.msd_fit_time_late, f"time clock, reading {PRIMARY_READING}, {late}"),
        (result.msd_fit_late, f"{frames}, reading {PRIMARY_READING}, {late}"),
    )  # fmt: skip
    for fit, label in fits:
        if fit is None:
            continue
        for component, axis in enumerate("xz"):
            rows.append(compared(
                result.label, f"MSD exponent alpha_{axis} ({label})",
                _paper(result, f"alpha_{axis}"), float(fit.exponent[component]),
                fit.interval[component], not_judged=_not_judged(fit),
            ))  # fmt: skip
    return rows


def table_rows(results: list[OutletResult]) -> list[Row]:
    """Every row of the report, outlet by outlet, then the flow-rate rows."""
    rows = []
    for r in results:
        D = r.label
        primary = r.readings[PRIMARY_READING]
        scales = (
            "the frame interval"
            if r.data.resolution is None
            else f"the sampling resolution {r.data.resolution:g} d, ours as the paper's"
        )
        for component, axis in enumerate("xz"):
            std = primary.std[component]
            rows.append(Row(
                D, f"std of {axis} displacements per frame (d), reading {PRIMARY_READING}",
                "~1e-3", f"{std:.2e}", f"- (scales with {scales}: compare orders only)", std,
                n=primary.increments,
            ))  # fmt: skip
        for key, reading in r.readings.items():
            for component, axis in enumerate("xz"):
                q, interval = reading.q[component], reading.q_interval[component]
                p_text = pvalue_text(reading.pvalue[component], reading.pvalue_error[component],
                                     reading.pvalue_floor[component])  # fmt: skip
                p = reading.pvalue[component]
                if not math.isfinite(q):  # no q-Gaussian fits: say why, rather than "nan"
                    rows.append(Row(D, f"q of {axis} PDF, reading {key}", "1.5 (Eq. 3.1)",
                                    f"no q fitted; Eq. 3.1 p {p_text}",
                                    f"- (no q: {reading.q_note[component]})", paper=PAPER_Q,
                                    pvalue=_number(p), n=reading.increments,
                                    pvalue_n=reading.sample_size[component]))  # fmt: skip
                    continue
                rows.append(compared(
                    D, f"q of {axis} PDF, reading {key}", PAPER_Q, q, interval,
                    paper_text="1.5 (Eq. 3.1)",
                    text=f"{_fmt_interval(q, interval)} ({reading.q_interval_method}; "
                         f"profile [{reading.q_profile_interval[component][0]:.3f}, "
                         f"{reading.q_profile_interval[component][1]:.3f}]);"
                         f" Eq. 3.1 p {p_text}", pvalue=p,
                    n=reading.increments, pvalue_n=reading.sample_size[component],
                    not_judged=NOT_JUDGED_PROFILE
                    if reading.q_interval_method == "profile likelihood" else "",
                ))  # fmt: skip
        rows += _msd_rows(r)
        rows += theory_rows(r)
        rows += relation_rows(r)
        if r.superstatistics is not None:
            rows.append(beck_row(D, r.superstatistics))
        for name, measured, words in (
            ("neighbours", r.neighbours_early, "gap < 0.1 d"),
            ("contacts", r.contacts_early, "overlap > 0"),
        ):
            if measured is None or measured.runs < 2:
                continue
            rows.append(compared(
                D, f"{name} per window grain early ({words}; mean over runs, t interval)",
                PAPER_NEIGHBOURS, measured.mean, measured.interval, paper_text="~5.6",
                text=f"{measured.mean:.2f} [{measured.interval[0]:.2f}, "
                     f"{measured.interval[1]:.2f}] (spread {measured.spread:.2f}, "
                     f"{measured.runs} runs)", n=measured.runs,
            ))  # fmt: skip
        if r.runs is None:  # tracks without a silo: no packing, no clogs
            continue
        rows.append(omega_row(r))
        clogged = sum(s.clogged for s in r.runs)
        words = _paper(r, "clogging")
        rows.append(Row(D, "runs clogged", words or "- (not stated)",
                        f"{clogged} of {len(r.runs)}", "-", float(clogged),
                        n=len(r.runs)))  # fmt: skip
    rows.extend(beverloo_rows(results))
    return rows


def omega_row(r: OutletResult) -> Row:
    """The spot model's omega = dphi/phi^2 from the bulk's packing fraction at the first and
    the last velocity stage; "-" where there is no bulk to measure phi in."""
    phi, dphi = r.packing_fraction_start, r.packing_fraction_start - r.packing_fraction_end
    omega = abs(dphi) / phi**2 if math.isfinite(dphi) else math.nan
    measured = "- (no bulk to measure phi in: the pile too low)"
    if math.isfinite(omega):
        measured = (f"{omega:.2e} (phi {phi:.3f} -> {r.packing_fraction_end:.3f}; packing "
                    f"{r.packing_fraction:.3f})")  # fmt: skip
    return Row(
        r.label, "spot omega = dphi/phi^2 (bulk, first to last stage)",
        "~1e-3 as stated (its inputs phi 0.8, dphi/phi 1 % give 1.25e-2)", measured,
        "- (orders compared: no interval)", _number(omega),
    )  # fmt: skip


def beck_row(outlet: str, s) -> Row:
    """Beck's c (a :class:`superstat.SuperstatisticsEstimate`) against Eq. 3.1's 1.5: judged
    only where c means superstatistics and its interval's units (runs) are independent."""
    not_judged = ""
    if not s.superstatistical:
        not_judged = f"- (not judged: NOT superstatistics: {s.caveat})"
    elif not s.interval_method.startswith("jackknife"):
        not_judged = NOT_JUDGED_BECK
    return compared(
        outlet, f"Gamma shape c from Beck's method (z, reading {PRIMARY_READING})", PAPER_C,
        s.c, s.c_interval,
        text=f"{s.c:.2f} [{s.c_interval[0]:.2f}, {s.c_interval[1]:.2f}] "
             f"(T = {s.window}; {s.interval_method.replace('groups', 'runs')})",
        not_judged=not_judged,
    )  # fmt: skip


def beverloo_rows(results: list[OutletResult]) -> list[Row]:
    """Flow rates and the 2D Beverloo form W = C rho sqrt(g) (D - k d)^(3/2) through them,
    with the 95 % intervals of :func:`beverloo_jackknife`."""
    rows = []
    for r in results:
        rates = _flow_rates(r)
        if rates:
            values = list(rates.values())
            mean, spread = float(np.mean(values)), _spread(values)
            rows.append(Row(r.label, "flow rate W (grains/tau)", "-",
                            f"{mean:.2f} +- {spread:.2f} ({len(values)} runs)", "-", mean,
                            n=len(values)))  # fmt: skip
    basis = beverloo_basis(results)
    if basis is None:
        return rows
    outlets = [(r.outlet, _flow_rates(r), r.number_density) for r in basis]
    solved, halves, note = beverloo_jackknife(outlets)
    if solved is None:
        return rows
    (k, c), (dk, dc) = solved, halves
    if math.isnan(dk):
        text = f"k = {k:.2f}, C = {c:.2f} ({note})"
    else:
        text = (f"k = {k:.2f} [{k - dk:.2f}, {k + dk:.2f}], C = {c:.2f} "
                f"[{c - dc:.2f}, {c + dc:.2f}] ({note})")  # fmt: skip
    if sum(1 for r in results if _flow_rates(r)) > 2:  # which two, as the figure's
        text += f"; through {' and '.join(r.label for r in basis)}"
    rows.append(Row("", "Beverloo (2 outlets: solved, not fitted)", "k ~ 1-2, C ~ 1", text,
                    "-"))  # fmt: skip
    return rows


def _flow_rates(result: OutletResult) -> dict:
    return {s.seed: s.flow_rate for s in result.runs or () if s.flow_rate is not None}


def _spread(values) -> float:
    """The standard deviation over runs (ddof 1, as every interval's); 0 for one run."""
    return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def beverloo_basis(results: list[OutletResult]) -> tuple | None:
    """The two outlets Beverloo's k and C are solved through, in the table and the figure:
    the paper's two where both ran, else the narrowest and the widest with flow rates; None
    with fewer than two."""
    flowing = [r for r in results if _flow_rates(r)]
    if len(flowing) < 2:
        return None
    paper = [r for r in flowing if r.data.paper_case is not None]
    if len(paper) == 2:
        return tuple(paper)
    return min(flowing, key=lambda r: r.outlet), max(flowing, key=lambda r: r.outlet)


def beverloo_jackknife(outlets: list) -> tuple:
    """k and C of :func:`beverloo_constants` from two outlets' mean flow rates, and the
    half-widths of their 95 % delete-one-seed jackknife t intervals (seeds - 1 degrees of
    freedom; NaN with fewer than 3 seeds, or where a replicate has no solution).

    ``outlets``: two (D, {seed: W}, rho). A seed's two outlets start from one packing, so a
    seed is left out of both; rho is held at its mean (measured to 0.1 %). Returns
    ((k, C) or None, (half_k, half_C), note)."""

    def solve(leave_out=None):
        points = []
        for outlet, rates, rho in outlets:
            kept = [w for seed, w in rates.items() if seed != leave_out]
            if not kept:
                return None
            points.append((outlet, float(np.mean(kept)), rho))
        return beverloo_constants(*points)

    solved, none = solve(), (math.nan, math.nan)
    seeds = sorted(set(outlets[0][1]) | set(outlets[1][1]))
    if solved is None:
        return None, none, "no k below both outlets"
    if len(seeds) < 3:
        return solved, none, f"no interval: {len(seeds)} seed(s), a jackknife needs 3"
    if min(len(rates) for _, rates, _ in outlets) < 2:
        return solved, none, "no interval: an outlet has one run, which a jackknife leaves out"
    replicates = [solve(seed) for seed in seeds]
    if any(r is None for r in replicates):
        return solved, none, "no interval: leaving a seed out leaves no k below both outlets"
    half = jackknife_half_width(replicates)
    return solved, (float(half[0]), float(half[1])), f"jackknife over {len(seeds)} seeds"


def beverloo_constants(first: tuple, second: tuple) -> tuple[float, float] | None:
    """k (d) and C of the 2D Beverloo form W = C rho sqrt(g) (D - k d)^(3/2) through two
    outlets' (D, W, rho) exactly (two equations, two unknowns); None if no k < both D fits."""
    (d1, w1, rho1), (d2, w2, rho2) = sorted([first, second])
    ratio = (w1 / rho1 / (w2 / rho2)) ** (2 / 3)  # (D1 - k)/(D2 - k)
    if ratio == 1:
        return None
    k = (d1 - ratio * d2) / (1 - ratio)
    if not k < d1:
        return None
    return k, w2 / (rho2 * (d2 - k) ** 1.5)
