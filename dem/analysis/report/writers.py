"""The report's writers: ``report.md`` (the table and figures for a reader) and
``report.json`` (the same rows as numbers for a program; schema in docs/data-format.md)."""

import json
import re
from collections import Counter
from pathlib import Path

from ... import __version__
from ..._json import json_ready
from .statistics import LATE_FALL, PRIMARY_READING, READINGS, SUBSAMPLE
from .table import RELATION_BAND, Row

READING_TEXT = (
    'The paper subtracts "the mean downward velocity of the flow" and rescales the '
    'displacements "in each direction by their standard deviation". Read literally that is '
    "reading (a): one drift and one std over all increments. Reading (b) removes each "
    "frame's mean displacement and keeps one std: an interpretation, and the primary reading "
    "here, because the frame clock itself is defined by the window's mean drop (a frame is "
    "taken each time the window's grains have fallen the sampling resolution on average), so "
    "the mean velocity a frame's increments are measured against is that frame's own; during "
    "the accelerating start-up a single drift (a) folds the acceleration into the spread. "
    "(c) standardises each frame (drift and std per frame); (d) removes the local mean of the "
    "other window grains within a 1 d kernel in the same frame. For x the drift is ~0, but "
    "(b)-(d) still subtract per-frame or local means, so q_x moves between readings too. "
    "(a)-(c) leave the mean flow's profile across the window (faster on the axis) in the "
    "increments, which lowers q; (d) removes it but subtracts the neighbours' own motion, "
    "noise included: no reading is the fluctuations alone (docs/analysis.md)."
)


def wall_times(results) -> list[dict | None]:
    """Each outlet's run wall time (s), ``fill`` and ``discharge`` apart (None for tracks
    from a table: no runs of ours). A settled packing reused by other runs of the same fill
    and seed (``--reuse-packing``; any chunk count) is one fill: its cost is split evenly
    among the runs of this report that used it (the one that made it and those that reused
    it), so the outlets' fills add up to the fills made. Runs of two library versions never
    share one (a run discharges only its own version's packing)."""
    users: dict[tuple, list] = {}
    for r in results:
        for s in r.runs or ():
            users.setdefault((s.scene.fill_key(), s.seed, s.library_version), []).append(s)
    charged: dict[int, tuple[float, bool]] = {}  # id(summary) -> (fill s, shared)
    for members in users.values():
        reusers = [s for s in members if s.packing_reused]
        makers = [s for s in members if not s.packing_reused]
        for s in makers[1:] if reusers else makers:  # fills of their own
            charged[id(s)] = (s.wall_time_phases.get("fill", 0.0), False)
        if reusers:
            sharing = reusers + makers[:1]
            cost = (makers[0].wall_time_phases.get("fill", 0.0) if makers
                    else reusers[0].packing_fill_wall_time or 0.0)  # fmt: skip
            for s in sharing:
                charged[id(s)] = (cost / len(sharing), len(sharing) > 1)
    return [
        {"fill": sum(charged[id(s)][0] for s in r.runs),
         "discharge": sum(s.wall_time_phases.get("discharge", 0.0) for s in r.runs),
         "runs_sharing_a_fill": sum(charged[id(s)][1] for s in r.runs)}
        if r.runs is not None else None
        for r in results
    ]  # fmt: skip


def _outlet_line(result, wall: dict | None) -> str:
    if result.runs is None:
        return _tracks_line(result)
    statuses = Counter(s.status for s in result.runs)
    counted = ", ".join(f"{n} {status}" for status, n in sorted(statuses.items()))
    shared = wall["runs_sharing_a_fill"]
    note = (f"; {shared} runs share their fill with another scene's run of the same seed, its "
            "cost split evenly among the runs here that used it" if shared else "")  # fmt: skip
    return (
        f"- {result.label} ({result.data.scene_name}): {len(result.runs)} runs ({counted}), "
        f"{sum(s.exits for s in result.runs)} exits, "
        f"{result.readings[PRIMARY_READING].increments} window increments, run wall time "
        f"{wall['fill'] + wall['discharge']:.0f} s (fill {wall['fill']:.0f} s, discharge "
        f"{wall['discharge']:.0f} s{note})"
    )


def _release_order(version: str) -> tuple:
    """A version's place among releases: numeric parts as numbers (0.9 before 0.10; not PEP
    440's order of pre-releases, which no release of ours has had)."""
    return tuple((0, int(part), "") if part.isdecimal() else (1, 0, part)
                 for part in re.split(r"[.+-]", version))  # fmt: skip


def _run_versions(result) -> dict[str, int] | None:
    """How many of an outlet's run files each library version wrote (None for tracks)."""
    if result.runs is None:
        return None
    counts = Counter(s.library_version for s in result.runs)
    return {version: counts[version] for version in sorted(counts, key=_release_order)}


def made_by_line(versions: Counter) -> str:
    """The line naming the library version that writes a report and, from ``versions``
    (run files per version; empty for tracks), the versions of the run files it read."""
    runs = ", ".join(f"{version} ({versions[version]} run{'s' * (versions[version] > 1)})"
                     if len(versions) > 1 else version
                     for version in sorted(versions, key=_release_order))  # fmt: skip
    return f"- made by silo-superstat {__version__}" + (
        f" from run files of silo-superstat {runs}" if runs else ""
    )


def _versions_line(results) -> str:
    versions = Counter()
    for result in results:
        versions.update(_run_versions(result) or {})
    return made_by_line(versions)


def _tracks_line(result) -> str:
    """The outlet line of tracks from a table: where they came from and how they were read
    (``OutletData.source``: ``files`` and ``conversion``, as ``dem analyze-tracks`` makes)."""
    tracks, source = result.data.tracks, result.data.source or {}
    files, conversion = source.get("files", []), source.get("conversion", {})
    how = []
    if "diameter" in conversion:
        how.append(f"lengths / {conversion['diameter']:g} (the grain diameter in the table's "
                   "unit)")  # fmt: skip
    if "up" in conversion:
        how.append(f"y pointing {'up' if conversion['up'] == 1 else 'down'}")
    if conversion.get("fps") is not None:
        how.append(f"t = frame / {conversion['fps']:g} s")
    elif conversion.get("time") is not None:
        how.append(f"times from column {conversion['time']!r}")
    elif conversion:
        how.append("no clock but the frame")
    return (
        f"- {result.label}: {result.data.run_count} runs ({len(files)} files: "
        f"{', '.join(files)}), {tracks.count} tracks, "
        f"{result.readings[PRIMARY_READING].increments} one-frame increments"
        + (f"; {', '.join(how)}" if how else "")
    )


def _msd_note(results) -> str:
    """What the MSD rows and Fig. 3 measure, for our runs or for a camera's frames."""
    if results and results[0].data.resolution is None:
        return (
            f"- MSD: drift removed per frame (reading {PRIMARY_READING}). The frame clock "
            "(fig3s_msd_frame, its rows): lags in frames, a time lag where the frames come "
            "at a fixed rate (a note says where they do not); Fig. 3 and the time-clock rows "
            "(where the tracks have times): pairs of samples binned by their time difference. "
            "Default stretch: lags 10 to a quarter of the median track. No late range of "
            f"{LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen: frames at a fixed rate are no "
            "distance clock. The theory rows use the time clock, else the frame clock."
        )
    return (
        f"- MSD: drift removed per frame (reading {PRIMARY_READING}), on two clocks. "
        "Fig. 3 and the time-clock rows: against the time lag, as the paper plots it "
        "(pairs of samples binned by their time difference). The distance clock "
        "(fig3s, its rows): lags in frames, one frame = a mean fall of the window grains "
        "of the sampling resolution, so lag is proportional to distance fallen (the "
        "experiments' clock); during the accelerating start-up the two are not "
        "proportional, so the exponents differ. Two stretches: the default (lags 10 to "
        "a quarter of the median track, skipping the ballistic start; on the time clock "
        "the same frame lags times the median frame interval) and the late range of "
        f"{LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen. The theory rows use the time "
        "clock (the NLDE's), the late stretch where there is one."
    )


def write_markdown(path: Path, results, rows: list[Row], figures, title: str,
                   skipped=()) -> None:  # fmt: skip
    lines = [f"# {title or 'Silo discharge: the paper reproduced'}", ""]
    lines += [_outlet_line(r, w) for r, w in zip(results, wall_times(results), strict=True)]
    lines += [f"- not analysed: {name}" for name in skipped]
    lines.append(_versions_line(results))
    lines += ["", "## Readings", "",
              f"Primary reading: **({PRIMARY_READING})**. {READING_TEXT}", "",
              *(f"- ({key}) {name.split(': ', 1)[1]}" for key, (name, _) in READINGS.items()),
              "", "Verdicts: *agrees* = our whole 95 % interval lies within 10 % of the "
              "paper's value; *inconclusive* = it holds the paper's value but reaches beyond "
              "10 % of it; *differs* = it excludes it, with our signed relative difference. "
              "Rows without an interval compare orders and give no verdict; rows whose "
              "interval's units are not independent give none either. Several rows judge one "
              "paper value (readings, clocks, lag ranges): read them together, not as "
              "independent tests. The relation rows test section 4's alpha = 2/(3-q) on our "
              "own data, the q from alpha less the q of the PDF, paired run by run: *agrees* "
              f"= the interval holds 0 and lies within +-{RELATION_BAND:.2f} (10 % of q = 3/2, "
              "the q rows' band); *differs* = it excludes 0.",
              ""]  # fmt: skip
    lines += ["| quantity | paper | ours | verdict |", "|---|---|---|---|"]
    lines += ["| " + " | ".join(row.cells) + " |" for row in rows]
    lines += ["", "## Figures", ""]
    lines += [f"![{name}]({name})" for name in figures]
    lines += ["", "## Superstatistics from the data (Beck's method)", ""]
    for r in results:
        if r.superstatistics is not None:
            lines.append(f"- {r.label}: {r.superstatistics.statement}")
    notes = [f"- {r.label}: {note}" for r in results for note in r.notes]
    lines += ["", "## Notes", "", *notes,
              f"- p-values: calibrated Eq. 3.1 test on seeded subsamples of at most {SUBSAMPLE} "
              "increments; increments are correlated, so read them as distances, not as "
              "verdicts (q's verdict does not use them: exact Eq. 3.1 increments of 1000 "
              "tracks, each at its own Gamma-distributed beta, gave p = 0.01). q: "
              "maximum likelihood on every increment, 95 % intervals by the delete-one-run "
              "jackknife (the profile-likelihood interval, which treats increments as "
              "independent, is many times narrower: it is given beside it, and used only "
              "with fewer than 3 runs).",
              _msd_note(results), ""]  # fmt: skip
    path.write_text("\n".join(lines))


def write_json(path: Path, results, rows: list[Row], figures, title: str, skipped=()) -> dict:
    """``report.json``: every row with its numbers beside its text (docs/data-format.md)."""
    summary = {
        "schema": "silo-superstat report",
        "schema_version": 1,
        "library_version": __version__,
        "title": title,
        "primary_reading": PRIMARY_READING,
        "outlets": [r.outlet for r in results],
        "scenes": [
            {"label": r.label, "scene": r.data.scene_name, "scene_key": r.data.scene_key,
             "paper_case": r.data.paper_case, "outlet_width": r.outlet, "runs": r.data.run_count,
             "statuses": None if r.runs is None else dict(Counter(s.status for s in r.runs)),
             "library_versions": _run_versions(r), "wall_time": wall, "notes": r.notes,
             "tracks": r.data.source}
            for r, wall in zip(results, wall_times(results), strict=True)
        ],
        "rows": [row.as_dict() for row in rows],
        "figures": list(figures),
        "skipped": list(skipped),
    }  # fmt: skip
    summary = json_ready(summary)
    path.write_text(json.dumps(summary, indent=1, allow_nan=False))
    return summary
