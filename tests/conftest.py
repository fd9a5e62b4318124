import sys
from pathlib import Path

import pytest

# tests/mpref.py (the mpmath references) is imported by name from the tests.
sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(autouse=True, scope="session")
def _private_superstat_cache(tmp_path_factory):
    """Keep every test (and the subprocesses it starts) out of the user's real cache folder."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SUPERSTAT_CACHE_DIR", str(tmp_path_factory.mktemp("superstat-cache")))
        yield


@pytest.fixture
def one_numba_thread():
    """numba's parallel kernels on one thread for the test (restored after): small problems
    only wait for a second core, which a loaded machine does not give."""
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(threads)


@pytest.fixture
def numba_threads():
    """numba's ``set_num_threads`` for a test comparing thread counts (the count is restored
    after); the test is skipped where numba was started with one thread."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba was started with one thread")
    threads = numba.get_num_threads()
    yield numba.set_num_threads
    numba.set_num_threads(threads)
