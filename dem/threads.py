"""How many threads a chunked simulation runs on, chosen from its own measured step times.

A chunked trajectory depends on the chunk count only, never on the thread count, so the
count may change between two kernel calls at no cost to the result. What is fastest depends
on what else the machine runs: on idle cores two threads beat one, beside a busy core they
can run at a tenth of its speed (OpenMP's spinning wait) or two thirds (passive wait). So a
:class:`ThreadChoice` alternates a *probe*, which times each candidate count in turn on the
simulation's own steps, with a *hold* of the faster count. The hold lasts :data:`HOLD` times
as long as the probe took, so probing a count however slow costs at most 1/(HOLD + 1) of
the wall time; a load that comes or goes is followed one hold later.
"""

import math

#: Wall-clock seconds each candidate runs per probe (and at least one step): a few
#: scheduler slices, so one stalled slice does not decide.
PROBE_SECONDS = 0.05
#: The hold after a probe, in units of the probe's own duration.
HOLD = 20


class ThreadChoice:
    """The thread count and step budget of each kernel call of a chunked simulation.

    ``most``: the largest count worth trying (numba's count, at most one thread a chunk);
    the candidates are ``most`` and 1. Usage: ``threads, steps = choice.next()``, run at
    most ``steps`` steps on ``threads`` threads, then ``choice.record(steps_done, seconds)``.
    """

    def __init__(self, most: int):
        self.most = most
        self.candidates = (most, 1) if most > 1 else (1,)
        self.per_step = dict.fromkeys(self.candidates, math.nan)  # seconds, last probe
        self.threads = self.candidates[0]
        self._probe = 0  # index of the candidate being probed; None while holding
        self._spent = self._steps = 0.0  # of the candidate being probed
        self._probe_seconds = 0.0
        self._hold_left = 0.0

    def next(self) -> tuple[int, int]:
        """(threads, at most this many steps) for the next call."""
        per_step = self.per_step[self.threads]
        if self._probe is not None:
            left = PROBE_SECONDS - self._spent
            if self._steps > 0:  # this probe's own rate so far
                per_step = self._spent / self._steps
        else:
            left = self._hold_left
        if not per_step > 0:  # never measured: a short first call
            return self.threads, 2
        return self.threads, max(1, math.ceil(left / per_step))

    def record(self, steps: int, seconds: float) -> None:
        """The last call ran ``steps`` steps in ``seconds`` of wall clock."""
        if self._probe is None:
            self._hold_left -= seconds
            if self._hold_left <= 0:
                self._start_probe()
            return
        self._spent += seconds
        self._steps += steps
        self._probe_seconds += seconds
        if self._spent < PROBE_SECONDS or self._steps == 0:
            return
        self.per_step[self.threads] = self._spent / self._steps
        if self._probe + 1 < len(self.candidates):
            self._probe += 1
            self.threads = self.candidates[self._probe]
            self._spent = self._steps = 0.0
            return
        self.threads = min(self.candidates, key=lambda count: self.per_step[count])
        self._probe = None
        self._hold_left = HOLD * self._probe_seconds

    def _start_probe(self):
        self._probe = 0
        self.threads = self.candidates[0]
        self._spent = self._steps = self._probe_seconds = 0.0
