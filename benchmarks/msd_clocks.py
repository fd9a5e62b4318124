"""Pairs kept by a gap-aware track, and the cost of the time clock against the frame clock.

1. Tracks of 50-600 frames with 0-3 missed frames each: pairs at a few frame lags when a gap
   stays inside the track (``Tracks.from_arrays(..., frames=...)``) and when the track is split
   at every gap (the former reading of a missed frame).
2. ``mean_squared_displacement`` on the same tracks (frames at irregular times): the frame
   clock (batched FFTs, every lag) against the time clock (numba pass, B log-spaced bins),
   interleaved, median of ``--rounds``.

    python benchmarks/msd_clocks.py --rounds 3
"""

import argparse
import time

import numpy as np

from dem.analysis import Tracks, mean_squared_displacement
from dem.analysis.synthetic import fractional_brownian_tracks


def gapped_sample(rng, count):
    positions, frames, pieces = [], [], []
    for span in rng.integers(50, 600, count):
        missed = rng.choice(np.arange(1, span - 1), int(rng.integers(0, 4)), replace=False)
        f = np.setdiff1d(np.arange(span), missed)
        p = rng.normal(size=(f.size, 2)).cumsum(0)
        positions.append(p)
        frames.append(f)
        cut = np.flatnonzero(np.diff(f) != 1) + 1
        pieces.extend(piece for piece in np.split(p, cut) if len(piece) >= 2)
    return positions, frames, pieces


def pairs_table(rng):
    positions, frames, pieces = gapped_sample(rng, 2000)
    lags = np.array([1, 10, 40, 100, 300])
    gapped = mean_squared_displacement(Tracks.from_arrays(positions, frames=frames))
    split = mean_squared_displacement(pieces)
    print("| frame lag | pairs, gaps kept | pairs, split at gaps | lost by splitting |")
    print("|---|---|---|---|")
    for lag in lags:
        kept, cut = gapped.pairs[lag - 1], split.pairs[lag - 1]
        print(f"| {lag} | {kept} | {cut} | {1 - cut / kept:.1%} |")


def cost_table(rng, rounds, tracks, samples):
    sample = fractional_brownian_tracks(np.full(tracks, samples), 1.5, rng)
    frame_times = np.cumsum(rng.uniform(0.5, 1.5, samples))
    data = Tracks.from_arrays(sample, frame_times=frame_times)
    duration = frame_times[-1] - frame_times[0]
    bins = (20, 50, 100)
    mean_squared_displacement(data.track(0)[None], lag_edges=[0.0, 1.0])  # compile once
    seconds = {"frames": [], **{b: [] for b in bins}}
    for _ in range(rounds):  # interleaved: the load of a shared machine hits both alike
        start = time.perf_counter()
        mean_squared_displacement(data)
        seconds["frames"].append(time.perf_counter() - start)
        for b in bins:
            edges = np.geomspace(1.0, duration, b + 1)
            start = time.perf_counter()
            mean_squared_displacement(data, lag_edges=edges)
            seconds[b].append(time.perf_counter() - start)
    frames = np.median(seconds["frames"])
    print(f"\n{tracks} tracks x {samples} samples, median of {rounds} interleaved rounds:\n")
    print("| clock | seconds | / frame clock |")
    print("|---|---|---|")
    print(f"| frames, all {samples - 1} lags (FFT) | {frames:.2f} | 1 |")
    for b in bins:
        t = np.median(seconds[b])
        print(f"| time, {b} log bins (numba) | {t:.2f} | {t / frames:.2f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--tracks", type=int, default=10_000)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    pairs_table(rng)
    cost_table(rng, args.rounds, args.tracks, args.samples)


if __name__ == "__main__":
    main()
