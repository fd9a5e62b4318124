"""OpenMP's wait policy, chosen on import from the machine's load (see :mod:`superstat`)."""

import os


def _running_now() -> int | None:
    """Tasks running or waiting for a core at this instant, this process included (the fourth
    field of Linux's /proc/loadavg); None where the system does not say."""
    try:
        with open("/proc/loadavg") as f:
            return int(f.read().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        return None


def choose_wait_policy() -> None:
    """Passive (sleeping) threads when the other processes leave less than one core idle,
    OpenMP's default (spinning) otherwise; nothing if the environment chose, or where the
    operating system gives no load average (Windows). The load is the 1-minute load average,
    capped by what runs now where the system says: the average still counts for a minute a
    load that has ended (a run just finished; each of a series of benchmarks would see the
    previous one and sleep), and a load that has just begun is not in it yet either way."""
    load = getattr(os, "getloadavg", None)
    if "OMP_WAIT_POLICY" in os.environ or load is None:
        return
    try:
        others = load()[0]
    except OSError:  # no load average to be had (no /proc in a sandbox): OpenMP's default
        return
    running = _running_now()
    if running is not None:
        others = min(others, running - 1)
    if others > (os.cpu_count() or 1) - 1:
        os.environ["OMP_WAIT_POLICY"] = "passive"


choose_wait_policy()
