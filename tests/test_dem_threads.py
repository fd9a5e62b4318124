"""The thread count a chunked simulation (or the q-Gaussian density) picks while it runs."""

import copy

import numpy as np
import pytest

from dem.scenes.silo import open_outlet, settled_silo
from superstat._threads import HOLD, HOLD_GROWTH, PROBE_SECONDS, ThreadChoice


def _drive(choice, per_step, start, end, stop_every=37):
    """Run ``choice`` against a fake clock from ``start`` to ``end`` seconds: a call of s
    steps on t threads takes s * per_step(t, now) seconds, and (like a neighbour-list
    rebuild) no call runs more than ``stop_every`` steps. Returns the time spent on each
    count, the steps done and the clock."""
    now, spent, steps = start, {}, 0
    while now < end:
        threads, budget = choice.next()
        assert budget >= 1 and threads in choice.candidates
        done = min(budget, stop_every)
        seconds = done * per_step(threads, now)
        choice.record(done, seconds)
        now += seconds
        steps += done
        spent[threads] = spent.get(threads, 0.0) + seconds
    return spent, steps, now


@pytest.mark.parametrize("costs", [{2: 1e-4, 1: 1.8e-4}, {2: 5e-3, 1: 2e-4}])
def test_the_faster_count_is_held_and_probing_costs_at_most_a_hold_fraction(costs):
    # idle cores (2 threads faster) and a busy core (2 threads 25x slower, OpenMP spinning)
    choice = ThreadChoice(2)
    wall = 30.0
    spent, steps, _ = _drive(choice, lambda threads, now: costs[threads], 0.0, wall)
    best = min(costs, key=costs.get)
    assert choice.threads == best
    oracle_steps = sum(spent.values()) / costs[best]  # always on the faster count
    # a probe runs each count for PROBE_SECONDS (plus at most one call), then holds HOLD x,
    # and up to HOLD_GROWTH x that once the probes keep confirming the count
    assert steps >= oracle_steps * (1 - 1.0 / (HOLD + 1)) * 0.97
    assert spent[best] / sum(spent.values()) >= HOLD / (HOLD + 1) * 0.97
    holds = _holds(ThreadChoice(2), lambda threads, now: costs[threads], 0.0, 60.0)
    assert holds[:3] == [HOLD, 2 * HOLD, 4 * HOLD] and HOLD_GROWTH == 4  # doubling
    assert set(holds[3:]) == {HOLD * HOLD_GROWTH}  # then the longest hold, steadily


def _holds(choice, per_step, start, end):
    """The length of each hold from ``start`` to ``end``, in units of its probe's time."""
    now, holds = start, []
    while now < end:
        threads, budget = choice.next()
        done = min(budget, 37)
        seconds = done * per_step(threads, now)
        was_probing = choice._probe is not None
        choice.record(done, seconds)
        if was_probing and choice._probe is None:  # a probe ended: its hold begins
            holds.append(round(choice._hold_left / choice._probe_seconds))
        now += seconds
    return holds


def test_a_load_that_comes_and_goes_is_followed():
    # two threads are 2x faster, then 20x slower between t = 10 s and 20 s, then faster again
    def per_step(threads, now):
        loaded = 10.0 <= now < 20.0
        return {2: 4e-3 if loaded else 1e-4, 1: 2e-4}[threads]

    choice = ThreadChoice(2)
    now, seen = 0.0, []
    for end in (10.0, 20.0, 30.0):
        _, _, now = _drive(choice, per_step, now, end)
        seen.append(choice.threads)
    # each phase lasts 10 s, longer than a probe and its longest hold (HOLD x HOLD_GROWTH x
    # 0.1 s = 8 s)
    assert seen == [2, 1, 2]


def test_calls_that_stop_before_a_step_and_the_first_call_are_short():
    choice = ThreadChoice(3)
    assert choice.candidates == (1, 3)  # one thread first: never slower on a few calls
    assert choice.next() == (1, 2)  # never measured: two steps
    choice.record(0, 1e-3)  # a call that only found the list needs a rebuild
    choice.record(2, 2e-3)
    # 3 ms for 2 steps so far: the probe's remaining 47 ms at 1.5 ms a step
    threads, budget = choice.next()
    assert threads == 1 and budget == int(np.ceil((PROBE_SECONDS - 3e-3) / 1.5e-3))


def _discharge(settled, **settings):
    simulation = open_outlet(copy.deepcopy(settled), 30.0, 8.0, chunks=2)
    for name, value in settings.items():
        setattr(simulation, name, value)
    return simulation


def test_the_trajectory_does_not_depend_on_how_the_run_is_cut_into_kernel_calls():
    # what lets the thread count change between calls: reference, one uninterrupted run
    settled = settled_silo(600, 30.0, settle_time=0.3)
    whole = _discharge(settled, adaptive_threads=False)
    whole.run(4000)
    cut = _discharge(settled, adaptive_threads=False)
    for length in (1, 2, 5, 13, 29, 50, 100, 200, 500, 3100):
        cut.run(length)
    assert cut.steps == 4000 and whole.rebuilds > 2
    for name in ("positions", "velocities", "spins", "forces", "torques"):
        np.testing.assert_array_equal(getattr(cut.state, name), getattr(whole.state, name))


def test_adaptive_threads_give_the_same_trajectory_and_restore_numbas_count(
    numba_threads, monkeypatch
):
    import numba

    import superstat._threads

    # probes and holds short enough that this short run changes its count many times
    monkeypatch.setattr(superstat._threads, "PROBE_SECONDS", 1e-4)
    monkeypatch.setattr(superstat._threads, "HOLD", 2)
    numba_threads(2)
    settled = settled_silo(600, 30.0, settle_time=0.3)
    fixed = _discharge(settled, adaptive_threads=False)
    fixed.run(4000)
    adaptive = _discharge(settled)
    adaptive._threads = choice = ThreadChoice(2)
    counts = []
    record = choice.record
    choice.record = lambda steps, seconds: (counts.append(choice.threads),
                                            record(steps, seconds))  # fmt: skip
    adaptive.run(4000)
    assert adaptive._threads is choice and {1, 2} <= set(counts)
    assert numba.get_num_threads() == 2
    for name in ("positions", "velocities", "spins", "forces", "torques"):
        np.testing.assert_array_equal(getattr(adaptive.state, name), getattr(fixed.state, name))
