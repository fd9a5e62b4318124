"""OpenMP's wait policy, chosen on import from the machine's load (see :mod:`superstat`)."""

import os


def choose_wait_policy() -> None:
    """Passive (sleeping) threads when the 1-minute load average leaves less than one core
    idle, OpenMP's default (spinning) otherwise; nothing if the environment chose, or where
    the operating system gives no load average (Windows)."""
    load = getattr(os, "getloadavg", None)
    if "OMP_WAIT_POLICY" in os.environ or load is None:
        return
    if load()[0] > (os.cpu_count() or 1) - 1:
        os.environ["OMP_WAIT_POLICY"] = "passive"


choose_wait_policy()
