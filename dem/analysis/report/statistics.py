"""Every statistic of one outlet's runs: arrays in (tracks, stages, observables, run
summaries), one :class:`OutletResult` out. Nothing here opens a file.

Sample sizes: the parameter-free test against Eq. 3.1 uses a seeded random subsample of at
most ``SUBSAMPLE`` increments per component; the maximum-likelihood q is fitted on every
increment. Increments of one grain and of neighbouring grains are correlated: q's interval
is therefore the delete-one-run jackknife (runs are independent; with fewer than
``JACKKNIFE_RUNS`` runs the profile-likelihood interval, which treats increments as
independent, and says so), and the p-values treat correlated increments as independent:
read them as distances, not as exact probabilities.
"""

import math
import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import numpy as np

from superstat import InputError, superstatistics_from_series
from superstat.fit import compare_to_equation_3_1, compare_with_gaussian, fit_qgaussian

from ...checks import integer
from .. import (
    Tracks,
    default_fit_range,
    displacement_pdf,
    fit_msd_exponent,
    frame_drift,
    frame_standardised,
    global_drift,
    increments,
    local_drift,
    mean_squared_displacement,
    stage_average_velocity,
)
from ..intervals import MeanOverRuns, jackknife_half_width, mean_over_runs

SUBSAMPLE = 20_000  # increments per component for the Eq. 3.1 test
LOCAL_DRIFT_WIDTH = 1.0  # d: kernel of reading (d), the other grains' mean in the same frame
MIN_DENSITY = 0.2  # mass per d^2 below which a coarse-grained cell counts as empty
EARLY = 0.25  # "early in the discharge": the first quarter of each run's duration
# The MSD's local exponent falls with the lag, from near 2 (ballistic, lags of ~0.1 d of fall)
# to the paper's range; lags of 1-2 d of mean fall are the late range (Choi et al.: the
# superdiffusive regime holds until a grain has fallen about one diameter and beyond).
LATE_FALL = (1.0, 2.0)
LATE_TRACKS = 20  # tracks that must span a lag for the late fit to use it
JACKKNIFE_RUNS = 3  # runs needed for the q interval over runs (else the profile interval)

#: the drift readings: (a) is the paper's words read literally, (b) the primary reading
READINGS = {
    "a": ("a: one drift, one std", global_drift),
    "b": ("b: drift per frame, one std", frame_drift),
    "c": ("c: each frame standardised", frame_standardised),
    "d": ("d: local drift (other grains, 1 d kernel)", None),
}
PRIMARY_READING = "b"


@dataclass(frozen=True)
class OutletData:
    """The inputs of one outlet (one scene, or one set of tracks): its runs' arrays, read by
    the caller.

    ``summaries``: one per silo run, with ``status``, ``clogged``, ``exits``, ``flow_rate``,
    ``wall_time``, ``packing`` (dict: packing_fraction, fill_height, ...); None for tracks
    that come without a silo run (a table of tracks: then no row that needs the silo is
    made). ``observables``: one dict of arrays per run (``time``, ``neighbours_window``,
    ``contacts_window``). ``stages``: the velocity-field stages stacked over the runs that
    reached every stage (None if none did, or there is no silo). ``paper_case``: the
    paper's outlet this scene reproduces ("3.8 d", "11 d") or None. ``resolution``: d of
    mean fall between frames (our frames: a distance clock); None for frames taken at a
    fixed rate (a camera's), whose frame lag is a time. ``time_unit``: the unit of
    ``tracks.time``; None where the tracks have no clock but the frame (no time-clock MSD).
    ``source``: for tracks from a table, where they came from and how they were converted
    (JSON-ready; report.json's ``tracks``). ``exit_times``: each run's exit times;
    ``settled``: the settled packing of the first run with snapshots (arrays ``position``,
    ``diameter``, ``fixed``) or None.
    """

    label: str  # e.g. "D = 3.8 d"
    outlet_width: float | None  # d, the scene's (None: not a silo run)
    scene_name: str | None
    scene_key: str | None
    paper_case: str | None
    summaries: Sequence | None
    tracks: Tracks
    resolution: float | None  # d of mean fall between frames
    observables: Sequence[dict] = ()
    stages: object = None
    window: tuple | None = None  # the tracking window (x0, x1, z0, z1), d
    time_unit: str | None = "tau"
    source: dict | None = None
    exit_times: Sequence[np.ndarray] = ()  # per run, tau (the simulation's clock)
    settled: dict | None = None  # a run's first snapshot: position, diameter, fixed
    silo_width: float = math.nan  # d

    @property
    def run_count(self) -> int:
        """The independent runs (silo runs, or the tracks' runs: files of a table)."""
        if self.summaries is not None:
            return len(self.summaries)
        return int(np.unique(self.tracks.run).size)


@dataclass
class ReadingResult:
    """One drift reading of one outlet: x and z statistics."""

    name: str
    increments: int
    std: list  # (x, z) in d, before rescaling: the reading's own spread, where it has one
    pvalue: list  # calibrated Eq. 3.1 p-values (subsample)
    pvalue_error: list  # their Monte Carlo standard errors
    pvalue_floor: list  # the smallest p-value the null's draws can give, 1/(draws + 1)
    statistic: list  # KS distances to Eq. 3.1
    sample_size: list  # increments in the Eq. 3.1 test
    q: list
    q_interval: list  # 95 %: jackknife over runs (>= 3 runs), else the profile interval
    q_interval_method: str  # "jackknife over N runs" or "profile likelihood"
    q_profile_interval: list  # the profile-likelihood interval (increments independent)
    delta_aic: list  # Gaussian AIC - q-Gaussian AIC (> 0 favours the q-Gaussian)
    pdf: list = field(repr=False)  # DisplacementPDF of x, z
    q_note: list = field(default_factory=lambda: ["", ""])  # why no q was fitted ("" if one was)
    # the jackknife's q refitted without each run, (runs, 2), and the runs' labels: for paired
    # comparisons (empty without the jackknife; NaN for a component it could not make)
    q_replicates: np.ndarray = field(repr=False, default_factory=lambda: np.empty((0, 2)))
    q_runs: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0, int))


@dataclass
class OutletResult:
    data: OutletData = field(repr=False)
    readings: dict
    msd: object = field(repr=False)
    msd_fit: object = None
    superstatistics: object = None
    msd_fit_local: object = None  # the exponents with the local drift removed (reading d)
    msd_fit_late: object = None  # reading b over lags of 1-2 d of mean fall
    msd_time: object = field(default=None, repr=False)  # the MSD against time (the paper's)
    msd_fit_time: object = None  # ... fitted over the default lags' stretch, in time
    msd_fit_time_late: object = None  # ... and over the late range's
    frame_interval: float = math.nan  # tau: the median time between consecutive frames
    neighbours_early: MeanOverRuns | None = None
    contacts_early: MeanOverRuns | None = None
    packing_fraction: float = math.nan
    number_density: float = math.nan  # grains per d^2 of the settled packing (Beverloo's rho)
    packing_fraction_start: float = math.nan
    packing_fraction_end: float = math.nan
    packing_height: float = math.nan
    velocity: object = field(default=None, repr=False)
    notes: list = field(default_factory=list)  # fits that could not be made, and why

    @property
    def label(self) -> str:
        return self.data.label

    @property
    def outlet(self) -> float:
        return self.data.outlet_width

    @property
    def runs(self):
        """The silo runs' summaries (None for tracks without a silo)."""
        return self.data.summaries

    @property
    def stages(self):
        return self.data.stages


def _subsample(values: np.ndarray, rng: np.random.Generator, size: int) -> np.ndarray:
    if values.size <= size:
        return values
    return values[rng.choice(values.size, size, replace=False)]


def reading_std(reading, component: int) -> float:
    """The std of a reading's increments about its drift, d: the reading's own spread, which
    counts the degrees of freedom its drift took (one a frame in reading b); for a reading
    with a spread per frame (c), the residuals' std (ddof 1)."""
    spread = reading.spread[:, component]
    if spread.size and np.all(spread == spread[0]):
        return float(spread[0])
    return float(np.std(reading.displacement[:, component], ddof=1))


def _reading(name: str, reading, rng: np.random.Generator) -> ReadingResult:
    """The x and z statistics of one drift reading (a ``DriftReading``)."""
    keys = ("pvalue", "pvalue_error", "pvalue_floor", "statistic", "sample_size", "q",
            "q_interval", "q_profile_interval", "delta_aic", "q_note")  # fmt: skip
    values_of = {key: [] for key in keys}
    pdfs, stds = [], []
    run = reading.tracks.run[increments(reading.tracks).track[reading.keep]]
    runs = np.unique(run)
    method = (f"jackknife over {runs.size} runs" if runs.size >= JACKKNIFE_RUNS
              else "profile likelihood")  # fmt: skip
    replicates = np.full((runs.size if runs.size >= JACKKNIFE_RUNS else 0, 2), math.nan)
    for component in range(2):
        values = reading.standardised[:, component]
        stds.append(reading_std(reading, component))
        pdfs.append(displacement_pdf(values))
        sample = _subsample(values, rng, SUBSAMPLE)
        test = compare_to_equation_3_1(sample, seed=0)  # the shared, calibrated null
        note = ""
        try:
            comparison = compare_with_gaussian(values, loc=0.0)  # every increment
            fit = comparison.qgaussian_fit
            q, profile, delta_aic = fit.q, list(fit.q_interval), comparison.delta_aic
        except InputError as error:  # no q-Gaussian fits (an estimate on the search's bound)
            q, profile, delta_aic, note = math.nan, [math.nan, math.nan], math.nan, str(error)
        q_interval = profile
        if runs.size >= JACKKNIFE_RUNS and math.isfinite(q):
            q_interval, replicates[:, component] = _jackknife_q(values, run, runs, q)
        values_of["q_profile_interval"].append(profile)
        values_of["pvalue"].append(test.pvalue)
        values_of["pvalue_error"].append(test.pvalue_error)
        values_of["pvalue_floor"].append(test.pvalue_floor)
        values_of["statistic"].append(test.statistic)
        values_of["sample_size"].append(int(sample.size))
        values_of["q"].append(q)
        values_of["q_interval"].append(q_interval)
        values_of["delta_aic"].append(delta_aic)
        values_of["q_note"].append(note)
    return ReadingResult(name, int(reading.displacement.shape[0]), stds, pdf=pdfs,
                         q_interval_method=method, q_replicates=replicates,
                         q_runs=runs if replicates.size else runs[:0], **values_of)  # fmt: skip


def _jackknife_q(
    values: np.ndarray, run: np.ndarray, runs: np.ndarray, q: float
) -> tuple[list, np.ndarray]:
    """The delete-one-run jackknife interval of the pooled q: q +- t_{R-1} times the
    jackknife standard error, and the q refitted without each run. The runs are the
    independent units; the profile interval treats every increment as one and is many
    times too narrow (docs/fidelity.md: fresh seeds move q by 0.1-0.2 where the profile
    interval is +-0.006 wide)."""
    left_out = np.full(runs.size, math.nan)
    for k, label in enumerate(runs):
        try:
            left_out[k] = fit_qgaussian(values[run != label], loc=0.0, intervals=False).q
        except InputError:  # the other runs' increments fit no q-Gaussian
            return [math.nan, math.nan], np.full(runs.size, math.nan)
    half = float(jackknife_half_width(left_out))
    return [q - half, q + half], left_out


def _early_mean(observables: dict, name: str) -> float:
    time, values = observables.get("time"), observables.get(name)
    if time is None or values is None or time.size == 0:
        return math.nan
    early = time <= EARLY * time[-1]
    return float(np.nanmean(values[early])) if np.any(early) else math.nan


def _mean_observable(observables: Sequence[dict], name: str) -> MeanOverRuns | None:
    """The early mean of an observable over runs, None where the runs record none."""
    if not observables:
        return None
    return mean_over_runs([_early_mean(o, name) for o in observables])


def _fit(tracks, notes: list, label: str, **options):
    """An MSD exponent fit, or None with the reason in ``notes`` (tracks too short...); a
    fit's own note (a component with no exponent or no interval) goes there too."""
    try:
        fit = fit_msd_exponent(tracks, **options)
    except InputError as error:
        notes.append(f"MSD fit ({label}) not made: {error}")
        return None
    if fit.note:  # an exponent or an interval it could not give, and why
        notes.append(f"MSD fit ({label}): {fit.note}")
    return fit


def beck_series(tracks, reading, shortest: int = 8) -> tuple[list[np.ndarray], np.ndarray]:
    """The vertical increments of ``reading`` as Beck's series, and the run of each: one
    series per stretch of consecutive frames of a track, of at least ``shortest``
    increments. A grain that leaves the window and comes back, or an increment the reading
    drops, starts a new series: windows and lag-1 correlations must not join increments
    hundreds of frames apart."""
    steps = increments(tracks)
    track, frame = steps.track[reading.keep], steps.frame[reading.keep]
    order = np.lexsort((frame, track))
    values, track, frame = reading.displacement[order, 1], track[order], frame[order]
    cuts = np.flatnonzero((np.diff(track) != 0) | (np.diff(frame) != 1)) + 1
    pieces, first = np.split(values, cuts), np.concatenate([[0], cuts]).astype(np.int64)
    long = [k for k, piece in enumerate(pieces) if piece.size >= shortest]
    runs = tracks.run[track[first[long]]] if values.size else np.empty(0, np.int64)
    return [pieces[k] for k in long], runs


#: a share of one-frame increments exactly 0 beyond which positions are on a lattice
LATTICE_SHARE = 0.05
#: fewer increments a frame than this, and removing each frame's mean lowers q visibly
FEW_PER_FRAME = 30


def _sampling_notes(reading) -> list[str]:
    """What the primary reading's increments say about the data's sampling: positions on a
    lattice (pixels: ties at 0 that no continuous law gives; Eq. 3.1 tracks rounded to whole
    pixels, 70 % of the increments 0, fitted q = 2.44 for 1.5 in a read-only probe), and
    frames so sparse that removing their mean biases q (docs/analysis.md)."""
    notes, kept = [], increments(reading.tracks)
    steps = kept.displacement[reading.keep]
    for component, axis in enumerate("xz"):
        share = float(np.mean(steps[:, component] == 0.0)) if steps.size else 0.0
        if share > LATTICE_SHARE:
            notes.append(
                f"{axis}: {100 * share:.0f} % of the one-frame increments are exactly 0: "
                "positions on a lattice (whole pixels?), so q and the tails describe the "
                "rounding as much as the motion; sub-pixel positions are needed"
            )
    per_frame = np.unique(kept.frame[reading.keep], return_counts=True)[1]
    median = float(np.median(per_frame)) if per_frame.size else math.nan
    if median < FEW_PER_FRAME:
        notes.append(
            f"reading ({PRIMARY_READING}) removes each frame's mean from a median of "
            f"{median:g} increments a frame, which thins the tails: on exact Eq. 3.1 "
            "increments it lowers q by about 0.05 at 10 a frame and 0.02 at 30 "
            "(docs/analysis.md)"
        )
    return notes


def outlet_statistics(data: OutletData, *, rng: np.random.Generator) -> OutletResult:
    """Every statistic of one outlet's runs (the figures and the table are drawn from it)."""
    tracks, notes = data.tracks, []
    drifts, readings = {}, {}
    for key, (name, function) in READINGS.items():
        # a secondary reading may have too little data (sparse tracers: no other grain within
        # the local kernel); the report goes on without it, saying why
        try:
            drift = (local_drift(tracks, width=LOCAL_DRIFT_WIDTH) if function is None
                     else function(tracks))  # fmt: skip
            readings[key] = _reading(name, drift, rng)
        except InputError as error:
            if key == PRIMARY_READING:
                raise
            notes.append(f"reading ({key}) not made: {error}")
            continue
        drifts[key] = drift
    notes += _sampling_notes(drifts[PRIMARY_READING])
    corrected = drifts[PRIMARY_READING].corrected_tracks()
    msd = mean_squared_displacement(corrected)
    msd_fit = _fit(corrected, notes, "reading b, default lags")
    msd_fit_local = None
    if "d" in drifts:
        msd_fit_local = _fit(drifts["d"].corrected_tracks(), notes, "reading d, default lags")
    # the longest lag that LATE_TRACKS tracks span: beyond it the MSD rests on a few grains
    lengths = np.sort(corrected.spans)[::-1]
    spanned = int(lengths[min(LATE_TRACKS, lengths.size) - 1]) - 1
    if data.resolution is None:
        late, msd_fit_late = None, None
        notes.append(
            f"MSD fit over {LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen not made: the frames "
            "come at a fixed rate, not at a fixed fall (no distance clock)"
        )
    else:
        late = (round(LATE_FALL[0] / data.resolution), round(LATE_FALL[1] / data.resolution))
        late = (late[0], min(late[1], spanned))
        if late[1] > late[0] + 10:
            msd_fit_late = _fit(corrected, notes, "late range", lag_range=late)
        else:
            msd_fit_late = None
            notes.append(
                f"MSD fit over {LATE_FALL[0]:g}-{LATE_FALL[1]:g} d fallen not made: only "
                f"{spanned} frames of {data.resolution:g} d are spanned by {LATE_TRACKS} "
                "tracks"
            )
    # The paper's clock: the MSD against time, fitted over the same stretches of lag as the
    # frame clock (frame lags times the median frame interval)
    interval = _frame_interval(corrected)
    fits_time, msd_time = {"time": None, "time_late": None}, None
    if data.time_unit is None:
        notes.append("MSD against time not computed: the tracks' only clock is the frame")
    else:
        # our runs' frames are a fixed fall, not a fixed rate: a camera's only
        departure = _rate_departure(corrected) if data.resolution is None else 0.0
        if departure > 0.5:
            spread = _one_frame_intervals(corrected)
            notes.append(
                f"the frames do not come at a fixed rate: the tracks' times put "
                f"{spread.min():.3g} to {spread.max():.3g} {data.time_unit} between consecutive "
                f"frames, and depart by up to {departure:.3g} frame intervals from a fixed "
                "rate, so the frame clock's lag is no time lag: read the time-clock rows"
            )
        edges = np.geomspace(0.5 * interval, float(np.max(msd.lags)) * interval * 1.01, 60)
        msd_time = mean_squared_displacement(corrected, lag_edges=edges)
        stretches = {"time": default_fit_range(corrected)}
        if msd_fit_late is not None:
            stretches["time_late"] = late
        for key, (low, high) in stretches.items():
            fits_time[key] = _fit(corrected, notes, f"time clock, {key}",
                                  time_range=(low * interval, high * interval))  # fmt: skip
    # Beck's method on each track's vertical one-frame displacements (the primary reading);
    # a run's tracks share its flow: the intervals are jackknifed over runs where there are 3
    try:
        series, runs = beck_series(tracks, drifts[PRIMARY_READING])
        superstatistics = superstatistics_from_series(series, groups=runs)
    except InputError as error:
        superstatistics = None
        notes.append(f"Beck's method not applied: {error}")
    stages = data.stages
    velocity = (
        None
        if stages is None
        else stage_average_velocity(stages.density, stages.momentum, min_density=MIN_DENSITY)
    )
    result = OutletResult(
        data, readings, msd, msd_fit, superstatistics, msd_fit_local=msd_fit_local,
        msd_fit_late=msd_fit_late,
        neighbours_early=_mean_observable(data.observables, "neighbours_window"),
        contacts_early=_mean_observable(data.observables, "contacts_window"),
        velocity=velocity, notes=notes, msd_time=msd_time, msd_fit_time=fits_time["time"],
        msd_fit_time_late=fits_time["time_late"], frame_interval=interval,
    )  # fmt: skip
    if data.summaries is None:  # tracks without a silo: no packing to describe
        return result
    # a measure the run could not make (None: an empty bulk) is NaN in the mean
    packings = [{k: math.nan if v is None else v for k, v in s.packing.items()}
                for s in data.summaries]  # fmt: skip
    result.packing_fraction = float(
        np.mean([p.get("packing_fraction", math.nan) for p in packings])
    )
    result.packing_height = float(np.mean([p.get("fill_height", math.nan) for p in packings]))
    # grains, not mass, per area: the flow rate counts grains (their areas differ with p > 0)
    result.number_density = result.packing_fraction / data.summaries[0].scene.mean_grain_area
    if stages is not None:
        result.packing_fraction_start = _bulk_fraction(stages, result.packing_height, 0)
        result.packing_fraction_end = _bulk_fraction(stages, result.packing_height, -1)
    return result


def statistics_of(outlets: Sequence[OutletData], *, seed: int = 0, workers: int | None = None,
                  progress: bool = False,
                  desc: str = "statistics (fits, bootstrap)") -> list[OutletResult]:  # fmt: skip
    """:func:`outlet_statistics` of each outlet, in the order given, on ``workers`` processes
    (default: the cores, at most one per outlet; 1 computes here). Outlet i draws from its
    own generator, the i-th stream spawned from ``seed`` (``numpy.random.SeedSequence``), so
    its numbers depend neither on the other outlets' draws nor on the order in which the
    outlets finish nor on ``workers``. ``progress``: a bar on stderr."""
    from tqdm.auto import tqdm

    cores = os.cpu_count() or 1
    workers = cores if workers is None else integer("statistics", "workers", workers, 1)
    workers = min(workers, len(outlets))
    streams = np.random.SeedSequence(seed).spawn(len(outlets))
    results: list = [None] * len(outlets)
    bar = tqdm(total=len(outlets), desc=desc, unit="outlet", disable=not progress)
    if workers <= 1:
        try:  # closed before a Ctrl-C's message, not redrawn after it at exit
            for k, (data, stream) in enumerate(zip(outlets, streams, strict=True)):
                bar.set_postfix_str(f"{data.label}, {data.run_count} runs")
                results[k] = outlet_statistics(data, rng=np.random.default_rng(stream))
                bar.update(1)
        finally:
            bar.close()
        return results
    # the most increments first: the last outlet to start should be a short one
    order = sorted(range(len(outlets)), key=lambda k: -outlets[k].tracks.time.size)
    # spawn, not fork: numba's threading layer and matplotlib do not survive a fork
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_threads,
                             initargs=(max(1, cores // workers),)) as pool:  # fmt: skip
        futures = {pool.submit(_statistics_task, outlets[k], streams[k]): k for k in order}
        try:
            for future in as_completed(futures):
                k = futures[future]
                result = future.result()
                result.data = outlets[k]
                results[k] = result
                bar.set_postfix_str(f"{outlets[k].label}, {outlets[k].run_count} runs")
                bar.update(1)
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise
        finally:
            bar.close()
    return results


def _threads(count: int) -> None:
    """A pool process's numba threads: its share of the cores (the fits are the same bit
    for bit on any count)."""
    import numba

    numba.set_num_threads(min(count, numba.config.NUMBA_NUM_THREADS))


def _statistics_task(data: OutletData, stream: np.random.SeedSequence) -> OutletResult:
    result = outlet_statistics(data, rng=np.random.default_rng(stream))
    result.data = None  # the caller holds it: not sent back
    return result


def _one_frame_intervals(tracks: Tracks) -> np.ndarray:
    """The times between consecutive samples of a track one frame apart."""
    steps = np.diff(tracks.time)
    within = np.ones(steps.size, dtype=bool)
    within[tracks.offsets[1:-1] - 1] = False  # a step from one track into the next
    frames = np.diff(tracks.frame)[within]
    return steps[within][frames == 1]


def _rate_departure(tracks: Tracks) -> float:
    """How far the samples' times depart from one fixed frame rate, in frame intervals: the
    largest |t - t0 - (frame - frame0) / rate| over the tracks (t0, frame0: each track's
    first sample; 1/rate: the time per frame of the track spanning most frames, where the
    rounding of its two ends weighs least). Times rounded when written (30 fps in whole ms:
    33 and 34 ms) stay within a few roundings; a rate that changes drifts by many frames."""
    first = tracks.offsets[:-1]
    last = tracks.offsets[1:] - 1
    longest = int(np.argmax(tracks.frame[last] - tracks.frame[first]))
    period = float((tracks.time[last[longest]] - tracks.time[first[longest]])
                   / (tracks.frame[last[longest]] - tracks.frame[first[longest]]))  # fmt: skip
    track = np.repeat(np.arange(first.size), np.diff(tracks.offsets))
    expected = tracks.time[first][track] + (tracks.frame - tracks.frame[first][track]) * period
    return float(np.max(np.abs(tracks.time - expected)) / period)


def _frame_interval(tracks: Tracks) -> float:
    """The median time between consecutive samples of a track (one frame), tau."""
    return float(np.median(_one_frame_intervals(tracks)))


def _bulk_fraction(stages, height: float, stage: int) -> float:
    """Packing fraction of the bulk at one stage, from the coarse-grained density (area
    fraction = mass density x pi/4, since a disk of diameter a has mass a^2), runs averaged."""
    width = float(stages.x[-1] + stages.x[0])
    x, z = np.meshgrid(stages.x, stages.z)
    bulk = (x > 3) & (x < width - 3) & (z > 3) & (z < height - 6)
    return float(np.mean(stages.density[:, stage][:, bulk]) * math.pi / 4)
