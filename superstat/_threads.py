"""How many threads a repeated computation runs on, chosen from its own measured times.

Where the result does not depend on the thread count (the DEM's chunked steps, the
q-Gaussian's density blocks), the count may change between two calls at no cost to the
result. What is fastest depends on what else the machine runs: on idle cores two threads
beat one; beside a busy core they can run at a tenth of its speed (a thread that waits, or
spins, for a partner whose core is taken: docs/performance.md). The load average answers
too late (a minute) and counts this process too. So a :class:`ThreadChoice` alternates a
*probe*, which times each candidate count in turn on the computation's own calls, with a
*hold* of the faster count. The hold lasts :data:`HOLD` times as long as the probe took, so
probing a count however slow costs at most about 1/(HOLD + 1) of the wall time, and a load
that comes or goes is followed one hold later. Each probe that confirms the count held before
doubles the next hold, up to :data:`HOLD_GROWTH` times: under a steady load the probes then
cost at most about 1/(HOLD x HOLD_GROWTH + 1) of the wall time, and a change of load is
still followed within the longest hold (8 s for probes of 0.1 s). One thread is probed
first: a computation called only a few times never runs slower than on one thread.
"""

import math
import threading

#: Wall-clock seconds each candidate runs per probe (and at least one unit of work): a
#: few scheduler slices, so one stalled slice does not decide.
PROBE_SECONDS = 0.05
#: The hold after a probe, in units of the probe's own duration.
HOLD = 20
#: The most a hold grows (doubling with each probe that confirms the count held before).
HOLD_GROWTH = 4


class ThreadChoice:
    """The thread count (and a budget of work units) for each call of a computation.

    ``most``: the largest count worth trying; the candidates are 1 and ``most``. Usage:
    ``threads, units = choice.next()``, run (at most ``units`` units of work, where the
    caller can cut its work) on ``threads`` threads, then ``choice.record(done, seconds)``.
    Safe to share between Python threads (a lock; a race would cost speed, never results).
    """

    def __init__(self, most: int):
        self.most = most
        self.candidates = (1, most) if most > 1 else (1,)
        self.per_unit = dict.fromkeys(self.candidates, math.nan)  # seconds, last probe
        self._held, self._growth = None, 1  # the count the last hold ran, its hold's growth
        self._lock = threading.Lock()
        self._start_probe()

    def next(self) -> tuple[int, int]:
        """(threads, at most this many units) for the next call."""
        with self._lock:
            per_unit = self.per_unit[self.threads]
            if self._probe is not None:
                left = PROBE_SECONDS - self._spent
                if self._units > 0:  # this probe's own rate so far
                    per_unit = self._spent / self._units
            else:
                left = self._hold_left
            if not per_unit > 0:  # never measured: a short first call
                return self.threads, 2
            return self.threads, max(1, math.ceil(left / per_unit))

    def record(self, units: int, seconds: float) -> None:
        """The last call did ``units`` units of work in ``seconds`` of wall clock."""
        with self._lock:
            if self._probe is None:
                self._hold_left -= seconds
                if self._hold_left <= 0:
                    self._start_probe()
                return
            self._spent += seconds
            self._units += units
            self._probe_seconds += seconds
            if self._spent < PROBE_SECONDS or self._units == 0:
                return
            self.per_unit[self.threads] = self._spent / self._units
            if self._probe + 1 < len(self.candidates):
                self._probe += 1
                self.threads = self.candidates[self._probe]
                self._spent = self._units = 0.0
                return
            threads = min(self.candidates, key=lambda count: self.per_unit[count])
            self._growth = min(2 * self._growth, HOLD_GROWTH) if threads == self._held else 1
            self.threads = self._held = threads
            self._probe = None
            self._hold_left = HOLD * self._growth * self._probe_seconds

    def _start_probe(self):
        self._probe = 0  # index of the candidate being probed; None while holding
        self.threads = self.candidates[0]
        self._spent = self._units = self._probe_seconds = 0.0
