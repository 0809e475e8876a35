"""The fixed-rate loop on an injected clock: absolute deadlines, overruns, no catch-up burst."""
import random

import pytest

from autopilot.timing.deadline import DeadlinePlan
from autopilot.timing.rate_loop import RateLoop
from tests.timing.fake_clock import FakeClock

PERIOD = 4_000_000  # 250 Hz


def test_deadlines_do_not_drift_under_compute_and_wake_up_noise():
    rng = random.Random(1)
    clock = FakeClock(wake_late_ns=lambda k: rng.randrange(0, 150_000))  # woken up to 150 µs late
    loop = RateLoop(PERIOD, clock, spin_ns=200_000)
    t0 = clock.now_ns() + PERIOD
    starts = []

    def step():
        starts.append(clock.now_ns())
        clock.advance(rng.randrange(50_000, 3_000_000))  # compute 50 µs .. 3 ms

    loop.run(step, max_steps=10_000)
    # every release exactly on the grid t0 + k * period: no accumulated error after 10,000 steps
    assert starts == [t0 + k * PERIOD for k in range(10_000)]
    assert loop.plan.overruns == 0


def test_relative_sleep_would_drift_but_the_loop_does_not():
    # the same noise with `sleep(period)` after each step drifts by the compute time every step
    clock = FakeClock()
    loop = RateLoop(PERIOD, clock, spin_ns=0)
    starts = []
    loop.run(lambda: (starts.append(clock.now_ns()), clock.advance(1_000_000)), max_steps=1000)
    assert starts[-1] - starts[0] == 999 * PERIOD  # sleep(dt) would give 999 * (PERIOD + 1 ms)


def test_an_overrun_is_counted_once_and_the_next_deadline_is_the_next_slot():
    clock = FakeClock()
    loop = RateLoop(PERIOD, clock, spin_ns=100_000)
    t0 = clock.now_ns() + PERIOD
    starts = []

    def step():
        k = len(starts)
        starts.append(clock.now_ns())
        clock.advance(int(2.5 * PERIOD) if k == 3 else 500_000)  # step 3 takes 2.5 periods

    loop.run(step, max_steps=8)
    assert loop.plan.overruns == 1  # one event, though it covered three slot boundaries
    assert loop.plan.missed_slots == 2  # slots 4 and 5 skipped
    assert loop.stats.overruns == 1
    # step 3 started at slot 3 and ended at 5.5 periods: the next release is slot 6, then 7, ...
    assert starts == [t0 + k * PERIOD for k in (0, 1, 2, 3, 6, 7, 8, 9)]
    gaps = [b - a for a, b in zip(starts, starts[1:])]
    assert min(gaps) == PERIOD  # no burst: never two steps closer than one period


def test_a_step_ending_exactly_on_the_next_deadline_is_an_overrun_of_one_slot():
    plan = DeadlinePlan(1000, 1000)
    assert plan.complete(1000, 1000, 1999) is False and plan.next_deadline_ns == 2000
    assert plan.complete(2000, 2000, 3000) is True  # finished on the next release: that slot is lost
    assert (plan.overruns, plan.missed_slots, plan.next_deadline_ns) == (1, 1, 4000)


def test_a_late_release_that_finishes_in_its_slot_is_jitter_not_an_overrun():
    clock = FakeClock(wake_late_ns=lambda k: 1_000_000 if k == 5 else 0)  # one wake 1 ms late, no spin
    loop = RateLoop(PERIOD, clock, spin_ns=0)
    loop.run(lambda: clock.advance(100_000), max_steps=20)
    s = loop.summary()
    assert s.overruns == 0 and s.jitter_max_us == pytest.approx(1000.0) and s.lateness_max_us == pytest.approx(1000.0)


def test_rate_change_restarts_the_grid_one_new_period_later():
    clock = FakeClock()
    loop = RateLoop(PERIOD, clock, spin_ns=0)
    starts = []

    def step():
        starts.append(clock.now_ns())
        if len(starts) == 3:
            loop.set_period(1_000_000)
        clock.advance(10_000)

    loop.run(step, max_steps=6)
    assert [b - a for a, b in zip(starts, starts[1:])] == [PERIOD, PERIOD, 1_000_000, 1_000_000, 1_000_000]


def test_slack_work_is_offered_the_guard_and_the_loop_stops_on_request():
    clock = FakeClock()
    loop = RateLoop(PERIOD, clock, spin_ns=300_000)
    guards = []
    steps = []
    loop.run(lambda: steps.append(clock.now_ns()), slack=guards.append, should_stop=lambda: len(steps) >= 4)
    assert len(steps) == 4
    assert set(guards) == {s - 300_000 for s in steps}  # each slot's guard = deadline - spin


def test_end_time_bounds_the_run():
    clock = FakeClock()
    loop = RateLoop(PERIOD, clock)
    end = clock.now_ns() + 10 * PERIOD
    s = loop.run(lambda: None, end_ns=end)
    assert s.steps == 10


def test_bad_periods_are_refused():
    with pytest.raises(ValueError):
        DeadlinePlan(0, 0)
    with pytest.raises(ValueError):
        RateLoop(PERIOD, FakeClock(), spin_ns=-1)
