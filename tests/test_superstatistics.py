"""Beck's superstatistics from series with a known precision process, and its two checks."""

import math

import numpy as np
import pytest
from scipy import special, stats
from scipy.signal import lfilter

from dem.analysis.synthetic import gamma_precision_series
from superstat import InputError, superstatistics_from_series
from superstat.superstatistics import (
    SEPARATION_RATIO,
    _bracket,
    _gamma_mle,
    _trigamma_inverse,
)


def _ar1(phi: float, length: int, rng: np.random.Generator) -> np.ndarray:
    """Gaussian AR(1), u_t = phi u_t-1 + e_t: constant precision, correlation time
    (1 + phi)/(1 - phi)."""
    return lfilter([1.0], [1.0, -phi], rng.standard_normal(length))


def test_gamma_blocks_with_the_window_given():
    rng = np.random.default_rng(30)
    u, _ = gamma_precision_series(100_000, 100, 1.5, 2.0, rng)
    result = superstatistics_from_series(u, window=100)
    assert result.window == 100 and result.beta.size == 1000
    assert result.c_interval[0] < 1.5 < result.c_interval[1]
    assert result.b_interval[0] < 2.0 < result.b_interval[1]
    assert result.q_interval[0] < 1.5 < result.q_interval[1]  # q = 1 + 1/(c + 1/2)
    assert result.q == pytest.approx(1 + 1 / (result.c + 0.5), rel=1e-14)
    assert result.preferred_class == "chi-squared"
    # u is white (tau_u = 1); ln beta's autocorrelation is the triangle 1 - k/100, whose
    # integrated time is the block: the ratio is 100
    assert result.increment_correlation_time == pytest.approx(1.0, abs=0.05)
    assert result.separation_interval[0] < 100 < result.separation_interval[1]
    assert result.separation_holds and "holds" in result.statement
    assert result.fluctuation_resolved
    assert result.fluctuation_pvalue == pytest.approx(1 / (result.surrogates + 1))
    assert result.superstatistical and result.caveat == ""


def test_gamma_blocks_with_the_window_from_the_kurtosis():
    rng = np.random.default_rng(31)
    u, _ = gamma_precision_series(100_000, 200, 1.5, 2.0, rng)
    result = superstatistics_from_series(u)
    assert result.window_from_kurtosis
    k = np.flatnonzero(result.mean_kurtosis >= 3.0)[0]  # first candidate at or above 3
    assert result.windows[k - 1] <= result.window <= result.windows[k]
    # Windows shorter than the blocks: bias of c measured in docs/analysis.md (< 5 % here).
    assert abs(result.c - 1.5) < 0.1
    assert abs(result.q - 1.5) < 0.03
    # the interval brackets the window noise: ML c below, noise-free c above
    assert result.c_interval[0] < result.c < result.c_noise_free < result.c_interval[1]
    # the noise a constant beta shows through windows of T white samples: ln of a
    # chi-squared(T - 1)/(T - 1) has variance psi'((T - 1)/2)
    noise = special.polygamma(1, (result.window - 1) / 2)
    assert result.null_log_beta_variance == pytest.approx(noise, rel=0.05)


def test_gaussian_series_shows_no_superstatistics():
    rng = np.random.default_rng(32)
    result = superstatistics_from_series(rng.standard_normal(50_000))
    assert result.q < 1.01
    assert not result.fluctuation_resolved and "NOT resolved" in result.statement
    assert not result.separation_holds and not result.superstatistical
    assert "sampling noise" in result.caveat and result.caveat in result.statement


def test_constant_variance_through_short_windows_is_not_a_fluctuation():
    # the reproducer: windows of 5 white samples give c = 1.34, q = 1.54
    u = np.random.default_rng(1).standard_normal(200_000)
    result = superstatistics_from_series(u, window=5)
    assert result.q > 1.5  # the window noise alone
    assert not result.fluctuation_resolved and result.fluctuation_pvalue > 0.05
    # what a constant beta gives at T = 5 (from the surrogates): the same c
    assert result.null_c == pytest.approx(result.c, rel=0.05)
    assert "do not measure superstatistics" in result.statement


@pytest.mark.parametrize("phi", [0.0, 0.9])
def test_fluctuation_test_keeps_its_level_for_constant_precision(phi):
    # 20 constant-precision series (white, AR(1)), 19 surrogates each: "resolved" has
    # probability 1/20 for an exact test. binomial(20, 0.05): P(>= 5) = 0.0026.
    resolved = []
    for i in range(20):
        u = _ar1(phi, 5000, np.random.default_rng([33, i]))
        result = superstatistics_from_series(u, surrogates=19, resamples=100, seed=i)
        resolved.append(result.fluctuation_resolved)
        assert not result.separation_holds
    assert sum(resolved) <= 4


def test_fluctuation_test_keeps_its_level_for_a_persistent_series():
    # AR(1) of phi = 0.99 in windows of 100: the autocovariance cut at 4 x its correlation
    # cut-off made the surrogates' circulant spectrum 2-3 % negative, set to 0; they came out
    # rougher than the data and constant precision read as resolved in most series (issue 16
    # review: 6 of 10). The support now grows until that part is below 1e-3. Binomial(20,
    # 0.05): P(>= 5) = 0.0026.
    resolved = [
        superstatistics_from_series(
            _ar1(0.99, 20_000, np.random.default_rng([34, i])), window=100, surrogates=19,
            resamples=40, seed=i,
        ).fluctuation_resolved
        for i in range(20)
    ]  # fmt: skip
    assert sum(resolved) <= 4


@pytest.mark.parametrize("block", [50, 200])
def test_gamma_blocks_resolve_the_fluctuation(block):
    rng = np.random.default_rng(34 + block)
    u, _ = gamma_precision_series(20_000, block, 1.5, 2.0, rng)
    result = superstatistics_from_series(u)
    assert result.window < block  # the kurtosis window (26-46 here) is shorter than a block
    assert result.fluctuation_resolved
    assert result.fluctuation_pvalue == pytest.approx(1 / (result.surrogates + 1))
    assert result.log_beta_variance > 5 * result.null_log_beta_variance


@pytest.mark.parametrize("block", [1, 2, 3, 150, 400])
def test_separation_needs_a_slowly_changing_precision(block):
    # tau_u = 1 (white) and tau_beta = block (the triangle 1 - k/block): the ratio is block.
    rng = np.random.default_rng(35 + block)
    u, _ = gamma_precision_series(100_000, block, 1.5, 2.0, rng)
    result = superstatistics_from_series(u, resamples=400)
    low, high = result.separation_interval
    assert low <= block <= high
    assert result.separation_holds == (block >= 150)
    if block < 10:
        assert "does NOT hold" in result.statement and not result.superstatistical
        assert "does not change slowly" in result.caveat


def test_correlated_increments_break_the_separation():
    phi = 0.98  # AR(1): integrated correlation time (1 + phi)/(1 - phi) = 99 samples
    u = _ar1(phi, 50_000, np.random.default_rng(36))
    result = superstatistics_from_series(u, window=200)
    assert result.increment_correlation_time == pytest.approx(99, rel=0.3)
    assert not result.separation_holds and result.separation_interval[0] < SEPARATION_RATIO
    assert "does NOT hold" in result.statement


def test_log_abs_covariance_of_correlated_gaussians():
    # The identity behind tau_beta: for standard normals of correlation r,
    # Cov(ln|X|, ln|Y|) = arcsin(r)^2 / 2 and Var ln|X| = pi^2/8 (Monte Carlo, 5 sigma).
    rng = np.random.default_rng(37)
    x, e = rng.standard_normal((2, 2_000_000))
    for r in (0.5, 0.9):
        a, b = np.log(np.abs(x)), np.log(np.abs(r * x + math.sqrt(1 - r * r) * e))
        products = (a - a.mean()) * (b - b.mean())
        assert abs(products.mean() - 0.5 * math.asin(r) ** 2) < 5 * products.std() / 1414
    assert np.var(np.log(np.abs(x))) == pytest.approx(math.pi**2 / 8, rel=0.01)


def test_tracks_with_their_own_precision_resolve_a_fluctuation():
    rng = np.random.default_rng(38)
    lengths = rng.integers(200, 400, 150)
    betas = rng.gamma(1.5, 2.0 / 3.0, lengths.size)
    tracks = [rng.standard_normal(n) / math.sqrt(b) for n, b in zip(lengths, betas, strict=True)]
    result = superstatistics_from_series(tracks)
    assert result.fluctuation_resolved
    assert result.c_interval[0] < 1.5 < result.c_interval[1]
    same = superstatistics_from_series([rng.standard_normal(n) for n in lengths])
    assert not same.fluctuation_resolved


def test_windows_never_straddle_two_series():
    rng = np.random.default_rng(39)
    series = [rng.standard_normal(5000), 4.0 * rng.standard_normal(5000)]
    result = superstatistics_from_series(series, window=50)
    assert result.beta.size == 200
    # beta of one window is 49 / chi-squared(49) times the series' own beta (1 or 1/16).
    low, high = 49 / stats.chi2.ppf([1 - 1e-6, 1e-6], 49)
    near_one = (result.beta > low) & (result.beta < high)
    near_sixteenth = (result.beta > low / 16) & (result.beta < high / 16)
    assert np.all(near_one | near_sixteenth) and near_one.sum() == 100


def test_local_kurtosis_of_heavy_tails_is_each_window_s_own():
    # q = 2.43 (c = 0.2): precisions over 30 decades. Differences of running power sums gave
    # the short windows a mean kurtosis of -1e16 and chose the longest window (c = 0.12)
    rng = np.random.default_rng(0)
    beta = rng.gamma(0.2, 5.0, size=400)
    series = (rng.standard_normal((400, 100)) / np.sqrt(beta)[:, None]).ravel()
    result = superstatistics_from_series(series, surrogates=19, resamples=40)
    for window, kurtosis in zip(result.windows[:8], result.mean_kurtosis[:8], strict=True):
        frames = np.lib.stride_tricks.sliding_window_view(series, window)
        deviations = frames - frames.mean(axis=1, keepdims=True)
        m2 = np.mean(deviations**2, axis=1)
        direct = np.mean(np.mean(deviations**4, axis=1) / m2**2)
        assert kurtosis == pytest.approx(direct, rel=1e-10)
    assert result.window_from_kurtosis and result.window <= 50


def test_log_normal_precision_prefers_the_log_normal_class():
    rng = np.random.default_rng(35)
    beta = np.repeat(np.exp(rng.normal(0.0, 1.0, 1000)), 100)
    u = rng.standard_normal(beta.size) / np.sqrt(beta)
    assert superstatistics_from_series(u, window=100).preferred_class == "log-normal"


def test_the_seed_fixes_the_random_parts():
    u, _ = gamma_precision_series(10_000, 100, 1.5, 2.0, np.random.default_rng(40))
    first, again = (superstatistics_from_series(u, seed=3) for _ in range(2))
    other = superstatistics_from_series(u, seed=4)
    assert first.c_interval == again.c_interval and first.statement == again.statement
    assert first.c == other.c and first.c_interval != other.c_interval


def test_gamma_shape_and_trigamma_inverse():
    beta = np.random.default_rng(41).gamma(1.5, 2.0, 20_000)
    shape, _, scale = stats.gamma.fit(beta, floc=0)  # scipy's own maximum likelihood
    assert _gamma_mle(beta) == pytest.approx((shape, scale), rel=1e-6)
    values = np.logspace(-6, 6, 25)
    assert special.polygamma(1, _trigamma_inverse(values)) == pytest.approx(values, rel=1e-10)


def test_bad_series_are_rejected():
    with pytest.raises(ValueError, match="series 0"):
        superstatistics_from_series(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        superstatistics_from_series(np.full(100, np.nan))
    with pytest.raises(ValueError, match="window must be"):
        superstatistics_from_series(np.ones(100) + np.arange(100), window=1)
    with pytest.raises(ValueError, match="1-D array or a sequence"):
        superstatistics_from_series(np.zeros((10, 10)))
    u = np.random.default_rng(0).standard_normal(1000)
    with pytest.raises(ValueError, match="surrogates must be >= 19"):
        superstatistics_from_series(u, surrogates=10)
    with pytest.raises(ValueError, match="resamples must be >= 38"):
        superstatistics_from_series(u, resamples=20)
    with pytest.raises(TypeError, match="seed"):
        superstatistics_from_series(u, seed=1.5)
    with pytest.raises(ValueError, match="confidence must lie"):
        superstatistics_from_series(u, confidence=1.0)


# Issue 18, held-out campaign item 15: the reproducers give a clear error or the right answer.
def _gamma_blocks(length=4000, block=100, seed=1):
    rng = np.random.default_rng(seed)
    precision = np.repeat(rng.gamma(3.0, size=length // block), block)
    return rng.standard_normal(length) / np.sqrt(precision)


@pytest.mark.parametrize(
    ("series", "dtype"),
    [
        (np.random.default_rng(0).random(2000) > 0.5, "bool"),
        (_gamma_blocks() * (1 + 1j), "complex128"),
        (np.array(["1.0"] * 100), "<U3"),
    ],
)
def test_series_that_are_not_real_numbers_are_refused(series, dtype):
    with pytest.raises(TypeError, match=f"series 0 must hold real numbers, got dtype {dtype}"):
        superstatistics_from_series(series)


@pytest.mark.parametrize("factor", [2.0**-480, 1e-150, 3.0, 1e150, 2.0**480])
def test_the_method_is_scale_free(factor):
    # c, q, the window and both tests do not depend on the series' units; beta and b scale
    # as 1/factor^2, the log-likelihoods shift by N ln(factor^2)
    u = _gamma_blocks()
    settings = {"surrogates": 39, "resamples": 80}
    reference = superstatistics_from_series(u, **settings)
    scaled = superstatistics_from_series(u * factor, **settings)
    assert scaled.window == reference.window
    for name in ("c", "q", "c_noise_free", "fluctuation_pvalue", "separation_ratio"):
        assert getattr(scaled, name) == pytest.approx(getattr(reference, name), rel=1e-12)
    np.testing.assert_allclose(scaled.c_interval, reference.c_interval, rtol=1e-12)
    np.testing.assert_allclose(scaled.beta * factor**2, reference.beta, rtol=1e-12)
    np.testing.assert_allclose(np.array(scaled.b_interval) * factor**2, reference.b_interval)
    assert scaled.b * factor**2 == pytest.approx(reference.b, rel=1e-12)
    shift = reference.beta.size * math.log(factor**2)
    for name, fitted in scaled.classes.items():
        expected = reference.classes[name].log_likelihood + shift
        assert fitted.log_likelihood == pytest.approx(expected, rel=1e-12, abs=1e-6)


@pytest.mark.parametrize("factor", [1e200, 1e-200])
def test_a_beta_outside_float64_is_refused_not_miscomputed(factor):
    # beta = 1/variance ~ 1e-400 or 1e400: the estimate could not hold it (issue 18:
    # ZeroDivisionError at 1e200, "the series is constant" at 1e-200)
    with pytest.raises(ValueError, match="puts beta = 1/variance outside float64"):
        superstatistics_from_series(_gamma_blocks() * factor, surrogates=39, resamples=80)


def test_constant_windows_of_a_discrete_series():
    rng = np.random.default_rng(0)
    coin = (rng.random(2000) > 0.5).astype(np.int64)
    # a window of 4 coin flips is constant 1/8 of the time: beta would be infinite
    with pytest.raises(ValueError, match=r"of the 500 windows of 4 samples are constant"):
        superstatistics_from_series(coin, window=4, surrogates=39, resamples=80)
    result = superstatistics_from_series(coin, surrogates=39, resamples=80)
    # the kurtosis criterion skips constant windows: against a direct two-pass computation
    standard = (coin - coin.mean()) / coin.std()
    for window, kurtosis in zip(result.windows, result.mean_kurtosis, strict=True):
        views = np.lib.stride_tricks.sliding_window_view(standard, window)
        views = views[np.ptp(views, axis=1) > 0]
        centred = views - views.mean(axis=1, keepdims=True)
        m2, m4 = np.mean(centred**2, axis=1), np.mean(centred**4, axis=1)
        assert kurtosis == pytest.approx(np.mean(m4 / m2**2), rel=1e-9)
    assert not result.superstatistical


@pytest.mark.slow
@pytest.mark.parametrize("phi", [0.0, 0.9])
def test_fluctuation_test_level_with_more_repeats(phi):
    # 200 series of 2e4 samples, default 199 surrogates (benchmarks/superstatistics_checks.py
    # tabulates the same): binomial(200, 0.05) lies in [2, 19] with probability > 0.998.
    resolved = sum(
        superstatistics_from_series(
            _ar1(phi, 20_000, np.random.default_rng([42, i])), seed=i
        ).fluctuation_resolved
        for i in range(200)
    )
    assert 2 <= resolved <= 19


@pytest.mark.slow
def test_c_interval_covers_the_true_c():
    # 40 series, Gamma blocks of 100 (benchmarks/superstatistics_checks.py coverage: 93 % of
    # 100 at this size, the old Wald interval 63 %). binomial(40, 0.93): P(< 32) = 0.03.
    covered = 0
    for i in range(40):
        u, _ = gamma_precision_series(20_000, 100, 1.5, 2.0, np.random.default_rng([43, i]))
        result = superstatistics_from_series(u, seed=i)
        covered += result.c_interval[0] < 1.5 < result.c_interval[1]
    assert covered >= 32


def test_a_list_of_numbers_is_one_series():
    # not a sequence of one-sample series ("series 0 must be 1-D ..., got shape ()")
    u, _ = gamma_precision_series(4000, 100, 1.5, 2.0, np.random.default_rng(31))
    kwargs = dict(window=100, surrogates=19, resamples=100)
    ours = superstatistics_from_series(list(u), **kwargs)
    reference = superstatistics_from_series(np.asarray(u), **kwargs)
    assert ours.c == reference.c and ours.c_interval == reference.c_interval


def test_grouped_intervals_are_the_jackknife_of_the_fits_without_each_group():
    # the reference replicates: the whole method run on the series without each group
    rng = np.random.default_rng(41)
    groups = np.repeat(np.arange(5), 12)
    tracks = [rng.standard_normal(300) / math.sqrt(rng.gamma(1.5, 2 / 3)) for _ in groups]
    options = {"window": 30, "surrogates": 19, "resamples": 100}
    whole = superstatistics_from_series(tracks, groups=groups, **options)
    assert whole.interval_method == "jackknife over 5 groups"
    left = [superstatistics_from_series([t for t, g in zip(tracks, groups, strict=True)
                                         if g != k], **options) for k in range(5)]  # fmt: skip
    t = stats.t.ppf(0.975, 4)

    def half(values):  # of the logarithms: c and b are positive
        logs = np.log(values)
        return t * math.sqrt(4 / 5 * np.sum((logs - logs.mean()) ** 2))

    assert whole.c_interval[0] == pytest.approx(whole.c * math.exp(-half([r.c for r in left])))
    spread = math.exp(half([r.b for r in left]))
    assert whole.b_interval == pytest.approx((whole.b / spread, whole.b * spread))
    assert whole.c_interval[1] > whole.c_noise_free > whole.c_interval[0]
    # fewer than 3 groups: the bootstrap's intervals, as without groups
    two = superstatistics_from_series(tracks, groups=groups % 2, **options)
    alone = superstatistics_from_series(tracks, **options)
    assert two.interval_method == "block bootstrap" and two.c_interval == alone.c_interval
    with pytest.raises(InputError, match="groups must be one integer or string label per series"):
        superstatistics_from_series(tracks, groups=groups[:-1], **options)
    # a group whose series are all shorter than T holds no window: it is not a group here
    short = superstatistics_from_series([*tracks[:24], rng.standard_normal(20)],
                                        groups=[*groups[:24], 9], **options)  # fmt: skip
    assert short.interval_method == "block bootstrap"  # 2 groups with windows, not 3


def test_a_noise_free_c_below_the_ml_c_turns_the_bracket_round():
    # 5 % of the series at 6 times the spread: ln beta spreads more than a Gamma law of the
    # ML shape allows, so the noise-free c is the smaller; the interval ran from the ML c's
    # lower end down to the noise-free c's upper one, (2.71, 2.16), and the report's verdict
    # on it raised (no report was written)
    from dem.analysis.report.table import beck_row

    rng = np.random.default_rng(1)
    series = [(6.0 if k % 20 == 0 else 1.0) * rng.standard_normal(399) for k in range(300)]
    for groups in (None, np.arange(300) // 60):
        s = superstatistics_from_series(series, groups=groups, surrogates=99, resamples=200)
        assert s.c_noise_free < s.c
        low, high = s.c_interval
        assert low < s.c_noise_free < s.c < high
        assert s.q_interval[0] < s.q < s.q_interval[1]
        assert f"The noise-free c {s.c_noise_free:.3g} lies below the ML c" in s.statement
    assert s.interval_method == "jackknife over 5 groups"
    assert beck_row("11 d", s).cells[-1].split()[0] in ("agrees", "inconclusive", "differs")
    # a replicate's infinite noise-free c leaves that estimate no spread: an open end
    assert _bracket(2.0, (1.5, 2.5), 1.8, (math.nan, math.nan)) == (0.0, 2.5)
    assert _bracket(2.0, (1.5, 2.5), 2.8, (2.1, math.nan)) == (1.5, math.inf)


def test_tracks_that_share_their_runs_flow_need_the_jackknife_over_runs():
    # each run's tracks share its precision level (its flow): the bootstrap over blocks of
    # windows takes them as independent, and its c interval is too narrow for the spread of
    # c from one set of runs to the next; the jackknife over runs is not
    rng = np.random.default_rng(42)
    estimates, bootstrap, jackknife = [], [], []
    groups = np.repeat(np.arange(6), 20)
    for _ in range(12):
        levels = np.exp(rng.normal(0.0, 0.6, 6))
        tracks = [rng.standard_normal(200) / math.sqrt(levels[g] * rng.gamma(1.5, 2 / 3))
                  for g in groups]  # fmt: skip
        options = {"window": 25, "surrogates": 19, "resamples": 200}
        free = superstatistics_from_series(tracks, **options)
        runs = superstatistics_from_series(tracks, groups=groups, **options)
        assert runs.c == free.c
        estimates.append(free.c)
        bootstrap.append(free.c - free.c_interval[0])
        jackknife.append(runs.c - runs.c_interval[0])
    spread = np.std(estimates, ddof=1)  # a 95 % lower end lies about 2 spreads below
    assert np.mean(bootstrap) < 1.4 * spread < 1.7 * spread < np.mean(jackknife)


def test_grouped_separation_interval_is_the_jackknife_of_the_ratio_without_each_group():
    # the reference replicates: the whole method run on the series without each group
    # (each group offset by its own mean: the method centres u on the pooled mean before
    # ln|u|, so a replicate that kept the whole's centre would not be these; a review's
    # offsets of 0.1 per group gave [137, 256] for the refits' [78, 451])
    rng = np.random.default_rng(43)
    groups = np.repeat(np.arange(4), 10)
    tracks = [0.1 * g + rng.standard_normal(300) / math.sqrt(rng.gamma(1.5, 2 / 3))
              for g in groups]  # fmt: skip
    options = {"window": 30, "surrogates": 19, "resamples": 100}
    whole = superstatistics_from_series(tracks, groups=groups, **options)
    assert whole.separation_method == "jackknife over 4 groups"
    assert "jackknife over 4 groups): the time-scale separation" in whole.statement
    left = [superstatistics_from_series([t for t, g in zip(tracks, groups, strict=True)
                                         if g != k], **options) for k in range(4)]  # fmt: skip
    logs = np.log([r.separation_ratio for r in left])
    half = stats.t.ppf(0.975, 3) * math.sqrt(3 / 4 * np.sum((logs - logs.mean()) ** 2))
    ratio = superstatistics_from_series(tracks, **options).separation_ratio
    assert whole.separation_ratio == ratio
    assert whole.separation_interval == pytest.approx(
        (ratio * math.exp(-half), ratio * math.exp(half)), rel=1e-12
    )
    assert whole.separation_holds == (whole.separation_interval[0] >= SEPARATION_RATIO)
    two = superstatistics_from_series(tracks, groups=groups % 2, **options)
    assert two.separation_method == "block bootstrap"


def test_a_correlation_time_at_its_floor_is_named_as_such():
    # |u| = 1 up to 1 %: ln|u| varies far less than a Gaussian's, no beta to time; signs that
    # flip 4 times in 5: u anti-correlated at lag 1. Both times are their floor of 1 sample
    # in every replicate, so the ratio's interval has no width: a floor, not a precise ratio
    rng = np.random.default_rng(1)
    tracks = [np.cumprod(np.where(rng.random(2000) < 0.8, -1.0, 1.0))
              * np.exp(0.01 * rng.standard_normal(2000)) for _ in range(12)]  # fmt: skip
    result = superstatistics_from_series(
        tracks, groups=np.repeat(np.arange(4), 3), surrogates=19, resamples=100
    )
    assert result.separation_interval == (1.0, 1.0)
    unvarying = "(its floor: ln|u| varies no more than a Gaussian's, no beta to time)"
    floor = "(its floor: no positive correlation at lag 1)"
    assert f"ln beta decorrelates in 1 samples {unvarying}, u in 1 {floor}" in result.statement
    assert not result.separation_holds
    # a measured time carries no such note
    persistent = [lfilter([1.0], [1.0, -0.5], rng.standard_normal(2000)) for _ in range(12)]
    measured = superstatistics_from_series(persistent, surrogates=19, resamples=100)
    assert measured.increment_correlation_time > 2.0
    assert f"u in {measured.increment_correlation_time:.3g} (ratio" in measured.statement


def test_tracks_that_share_their_runs_beta_need_the_jackknife_for_the_separation():
    # each run's tracks share one slowly varying precision (an AR(1) ln beta, correlation
    # time 19 samples): the segment bootstrap takes the 120 tracks as independent and its
    # lower end of tau_beta/tau_u lies too close for the spread of the ratio from one set of
    # runs to the next (a 95 % lower end lies about 2 spreads below); the jackknife over
    # the 6 runs does not
    rng = np.random.default_rng(44)
    groups = np.repeat(np.arange(6), 20)
    estimates, bootstrap, jackknife = [], [], []
    for _ in range(12):
        log_beta = 0.8 * lfilter([math.sqrt(1 - 0.9**2)], [1.0, -0.9],
                                 rng.standard_normal((6, 200)), axis=1)  # fmt: skip
        tracks = [rng.standard_normal(200) * np.exp(-log_beta[g] / 2) for g in groups]
        options = {"window": 10, "surrogates": 19, "resamples": 200}
        free = superstatistics_from_series(tracks, **options)
        runs = superstatistics_from_series(tracks, groups=groups, **options)
        assert runs.separation_ratio == free.separation_ratio
        estimates.append(math.log(free.separation_ratio))
        bootstrap.append(math.log(free.separation_ratio / free.separation_interval[0]))
        jackknife.append(math.log(runs.separation_ratio / runs.separation_interval[0]))
    spread = np.std(estimates, ddof=1)
    assert np.mean(bootstrap) < 1.5 * spread < 1.7 * spread < np.mean(jackknife)
