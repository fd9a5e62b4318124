"""Synthetic data with known answers, for the tests and the estimator benchmarks.

* fractional Brownian tracks (exact, by circulant embedding: Davies & Harte, Biometrika 74,
  95, 1987): <x^2> = <z^2> = scale^2 k^alpha at every lag k, alpha = 2 H;
* Brownian tracks with a drift;
* series whose precision beta is redrawn from a Gamma law every block of samples (Eq. 4.3):
  the marginal is the q-Gaussian of Eq. 4.4 with q = 1 + 1/(c + 1/2).
"""

from collections.abc import Sequence

import numpy as np
from scipy import fft

from dem.checks import InputError, InputTypeError

# Samples per batched FFT in the fBm generator (bounds memory).
_CHUNK_SAMPLES = 1 << 22


def _rng(rng, where: str) -> None:
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"{where}: rng must be a numpy.random.Generator")


def _lengths(lengths, where: str) -> np.ndarray:
    lengths = np.asarray(lengths)
    if lengths.ndim != 1 or lengths.size == 0 or not np.issubdtype(lengths.dtype, np.integer):
        raise InputError(f"{where}: lengths must be a non-empty 1-D array of integers")
    if lengths.min() < 2:
        raise InputError(f"{where}: every length must be >= 2, got min {lengths.min()}")
    return lengths.astype(np.int64)


def fractional_gaussian_noise_spectrum(steps: int, hurst: float) -> np.ndarray:
    """Eigenvalues of the circulant embedding (size 2 steps) of fGn's autocovariance.

    gamma(k) = (|k+1|^2H - 2|k|^2H + |k-1|^2H) / 2, the covariance of unit-variance fGn.
    """
    k = np.arange(steps + 1, dtype=np.float64)
    two_h = 2.0 * hurst
    gamma = 0.5 * (np.abs(k + 1) ** two_h - 2 * k**two_h + np.abs(k - 1) ** two_h)
    row = np.concatenate([gamma, gamma[-2:0:-1]])
    eigenvalues = fft.fft(row).real
    if eigenvalues.min() < -1e-10 * eigenvalues.max():
        raise ValueError(f"circulant embedding is not positive for H = {hurst}")
    return np.clip(eigenvalues, 0.0, None)


def fractional_brownian_tracks(
    lengths: Sequence[int], msd_exponent: float, rng: np.random.Generator, *, scale: float = 1.0
) -> list[np.ndarray]:
    """Exact fBm tracks (n_i, 2) starting at the origin, x and z independent.

    The MSD at lag k samples is ``scale**2 * k**msd_exponent`` in each component; the
    exponent lies in (0, 2). Each track is a prefix of a longer exact sample (a prefix of a
    stationary-increment process keeps its law); the real and imaginary parts of one
    circulant draw give x and z.
    """
    _rng(rng, "fractional_brownian_tracks")
    lengths = _lengths(lengths, "fractional_brownian_tracks")
    if not 0.0 < msd_exponent < 2.0:
        raise InputError(
            f"fractional_brownian_tracks: msd_exponent must lie in (0, 2), got {msd_exponent}"
        )
    steps = int(lengths.max()) - 1
    eigenvalues = fractional_gaussian_noise_spectrum(steps, 0.5 * msd_exponent)
    amplitude = np.sqrt(eigenvalues / eigenvalues.size)
    tracks: list[np.ndarray] = []
    rows = max(1, _CHUNK_SAMPLES // eigenvalues.size)
    for start in range(0, lengths.size, rows):  # chunks of tracks, bounded memory
        count = min(rows, lengths.size - start)
        draw = rng.standard_normal((count, eigenvalues.size)) + 1j * rng.standard_normal(
            (count, eigenvalues.size)
        )
        noise = fft.fft(amplitude * draw, axis=1)[:, :steps]
        paths = np.zeros((count, steps + 1, 2))
        paths[:, 1:, 0] = np.cumsum(noise.real, axis=1)
        paths[:, 1:, 1] = np.cumsum(noise.imag, axis=1)
        tracks.extend(scale * paths[i, : lengths[start + i]] for i in range(count))
    return tracks


def brownian_tracks_with_drift(
    lengths: Sequence[int], drift, sigma: float, rng: np.random.Generator
) -> list[np.ndarray]:
    """Tracks whose one-sample steps are N(drift, sigma^2) per component, from the origin.

    ``drift`` is (2,) (the same for all steps) or (L - 1, 2) with L the longest track: the
    step from sample t to t + 1 has mean drift[t] (a drift that changes from frame to frame
    for tracks that all start in frame 0).
    """
    _rng(rng, "brownian_tracks_with_drift")
    lengths = _lengths(lengths, "brownian_tracks_with_drift")
    drift = np.asarray(drift, dtype=np.float64)
    steps = int(lengths.max()) - 1
    if drift.shape == (2,):
        drift = np.broadcast_to(drift, (steps, 2))
    if drift.shape != (steps, 2):
        raise InputError(f"brownian_tracks_with_drift: drift must be (2,) or ({steps}, 2)")
    return [
        np.vstack(
            [
                np.zeros((1, 2)),
                np.cumsum(drift[: n - 1] + sigma * rng.standard_normal((n - 1, 2)), 0),
            ]
        )
        for n in lengths
    ]


def gamma_precision_series(
    length: int, block: int, c: float, b: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(u, beta): beta ~ Gamma(c, scale b) redrawn every ``block`` samples, u | beta Gaussian.

    Within a block u is iid N(0, 1/beta) (Eq. 4.1); the marginal of u is Eq. 4.4,
    ``qgaussian(1 + 1/(c + 1/2), scale=1/sqrt(b (c + 1/2)))``.
    """
    _rng(rng, "gamma_precision_series")
    if block < 1 or length < block:
        raise InputError(
            f"gamma_precision_series: need 1 <= block <= length, got {block}, {length}"
        )
    if not (c > 0 and b > 0):
        raise InputError(f"gamma_precision_series: c and b must be > 0, got c={c}, b={b}")
    blocks = -(-length // block)
    beta = np.repeat(rng.gamma(c, b, size=blocks), block)[:length]
    return rng.standard_normal(length) / np.sqrt(beta), beta
