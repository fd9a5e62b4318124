"""The Eq. 3.1 test with its shared, cached null: calibration, Monte Carlo error, the cache."""

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from superstat import _cache, qgaussian
from superstat.fit import (
    EQUATION_3_1_DRAWS,
    _null_statistics,
    _rescaled_ks_statistics,
    compare_to_equation_3_1,
)

REPOSITORY = Path(__file__).resolve().parents[1]


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    """An empty cache folder of this test's own, and no null left in memory."""
    monkeypatch.setenv(_cache.ENVIRONMENT_VARIABLE, str(tmp_path))
    _null_statistics.cache_clear()
    yield tmp_path
    _null_statistics.cache_clear()


@pytest.mark.parametrize("n", [50, 200, 2000])
def test_shared_null_rejects_exact_samples_at_the_nominal_rate(n, cache_dir):
    # 2000 exact Eq. 3.1 samples against the one default null of their size. A binomial(2000,
    # 0.05) count has sd 0.49 %; the null's own draw shifts the rate by ~0.49 % more, so 5 +- 2 %
    # is ~2.9 combined sd. The old 200-draw null of seed 0 rejected 0.5-1.5 % at n = 2000.
    rng = np.random.default_rng(4000 + n)
    samples = qgaussian.rvs(1.5, scale=0.5, size=(2000, n), random_state=rng) * 2.0 + 7.0
    pvalues = np.array([compare_to_equation_3_1(sample).pvalue for sample in samples])
    assert 0.03 <= np.mean(pvalues <= 0.05) <= 0.07
    assert stats.kstest(pvalues, "uniform").pvalue > 1e-3


def test_t3_null_has_the_law_of_rescaled_equation_3_1_samples(cache_dir):
    # The null is drawn as standard t3 (the statistic is affine invariant); the reference is
    # the statistic of samples drawn as the q-Gaussian of Eq. 3.1 itself.
    null = _null_statistics(100, EQUATION_3_1_DRAWS, 0)
    rng = np.random.default_rng(41)
    reference = _rescaled_ks_statistics(
        qgaussian.rvs(1.5, scale=0.5, size=(2000, 100), random_state=rng)
    )
    assert stats.ks_2samp(null, reference).pvalue > 1e-3


def test_pvalue_carries_its_monte_carlo_error_and_floor(cache_dir):
    rng = np.random.default_rng(8)
    uniform = compare_to_equation_3_1(rng.uniform(-1.0, 1.0, size=5000))
    assert uniform.draws == EQUATION_3_1_DRAWS >= 1900  # error <= 0.005 at p = 0.05
    assert uniform.pvalue_floor == pytest.approx(1 / (EQUATION_3_1_DRAWS + 1))
    # far from Eq. 3.1, yet not beyond every null distance: an exact sample with one huge
    # value has a large std, and its rescaled bulk is squeezed towards 0
    assert uniform.pvalue_floor <= uniform.pvalue < 0.01
    exact = compare_to_equation_3_1(qgaussian.rvs(1.5, scale=0.5, size=5000, random_state=rng))
    null = _null_statistics(5000, EQUATION_3_1_DRAWS, 0)
    count = int(np.sum(null >= exact.statistic))  # independent count of the exceedances
    assert exact.pvalue == pytest.approx((1 + count) / (EQUATION_3_1_DRAWS + 1), rel=1e-12)
    p = exact.pvalue
    assert exact.pvalue_error == pytest.approx(math.sqrt(p * (1 - p) / EQUATION_3_1_DRAWS))
    assert math.sqrt(0.05 * 0.95 / EQUATION_3_1_DRAWS) <= 0.005
    # the old interface: explicit draws and seed still select their own null
    small = compare_to_equation_3_1(rng.normal(size=300), draws=99, seed=3)
    assert (small.draws, small.seed, small.pvalue_floor) == (99, 3, 0.01)


def test_null_is_cached_on_disk_without_pickle_and_reused(cache_dir):
    first = _null_statistics(300, 500, 7).copy()
    files = list(cache_dir.iterdir())
    assert [f.suffix for f in files] == [".npy"]  # no temporary file left behind
    stored = np.load(files[0], allow_pickle=False)
    np.testing.assert_array_equal(stored, first)
    # a new process (memory cache cleared) reads the file instead of drawing: plant a
    # different valid null and see it come back
    planted = np.sort(np.random.default_rng(1).uniform(0.01, 0.2, 500))
    np.save(files[0], planted, allow_pickle=False)
    _null_statistics.cache_clear()
    np.testing.assert_array_equal(_null_statistics(300, 500, 7), planted)


@pytest.mark.parametrize(
    "content",
    [
        np.array([{"a": 1}] * 500, dtype=object),  # needs pickle: must be refused
        np.linspace(0.1, 0.0, 500),  # not sorted
        np.linspace(0.0, 0.1, 499),  # wrong size
        b"not an npy file",
    ],
    ids=["pickled-objects", "unsorted", "short", "garbage"],
)
def test_bad_cache_files_are_recomputed(cache_dir, content):
    reference = _null_statistics(200, 500, 2).copy()
    _null_statistics.cache_clear()
    (path,) = cache_dir.iterdir()
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        with open(path, "wb") as file:
            np.save(file, content, allow_pickle=True)
    np.testing.assert_array_equal(_null_statistics(200, 500, 2), reference)
    np.testing.assert_array_equal(np.load(path, allow_pickle=False), reference)


def test_concurrent_processes_share_one_valid_file(cache_dir):
    script = (
        "from superstat.fit import _null_statistics\n"
        "print(repr(float(_null_statistics(4000, 2000, 5).sum())))\n"
    )
    environment = {
        **os.environ,
        "PYTHONPATH": str(REPOSITORY),
        "SUPERSTAT_CACHE_DIR": str(cache_dir),
    }
    processes = [
        subprocess.Popen(
            [sys.executable, "-c", script], env=environment, stdout=subprocess.PIPE, text=True
        )
        for _ in range(3)
    ]
    outputs = {process.communicate(timeout=120)[0].strip() for process in processes}
    assert all(process.returncode == 0 for process in processes)
    assert len(outputs) == 1  # the same null in every process
    (path,) = cache_dir.iterdir()
    stored = np.load(path, allow_pickle=False)
    assert repr(float(stored.sum())) == outputs.pop()


def test_unwritable_cache_only_warns(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv(_cache.ENVIRONMENT_VARIABLE, str(blocker / "cache"))
    _null_statistics.cache_clear()
    with pytest.warns(RuntimeWarning, match="SUPERSTAT_CACHE_DIR"):
        result = compare_to_equation_3_1(np.random.default_rng(2).normal(size=50), draws=99)
    assert 0 < result.pvalue <= 1
    _null_statistics.cache_clear()


def test_default_cache_folder_follows_the_platform(monkeypatch, tmp_path):
    monkeypatch.delenv(_cache.ENVIRONMENT_VARIABLE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    if sys.platform not in ("win32", "darwin"):
        assert _cache.cache_directory() == tmp_path / "superstat"
    monkeypatch.setenv(_cache.ENVIRONMENT_VARIABLE, str(tmp_path / "x"))
    assert _cache.cache_directory() == tmp_path / "x"


@pytest.mark.parametrize("factor", [1e300, 1e-300, 3.0e-310])
def test_the_test_is_scale_free_to_the_float_range(factor):
    """compare_to_equation_3_1 rescales by the sample's own mean and std: a sample times any
    factor gives the same statistic and p-value, its mean and std times the factor."""
    sample = qgaussian.rvs(1.5, scale=0.5, size=400, random_state=np.random.default_rng(4))
    plain = compare_to_equation_3_1(sample, draws=200)
    scaled = compare_to_equation_3_1(sample * factor, draws=200)
    assert scaled.statistic == pytest.approx(plain.statistic, rel=1e-9)
    assert scaled.pvalue == plain.pvalue
    assert scaled.std == pytest.approx(plain.std * factor, rel=1e-9)
    tolerance = 1e-9 * plain.std * factor
    assert scaled.mean == pytest.approx(plain.mean * factor, rel=1e-9, abs=tolerance)
