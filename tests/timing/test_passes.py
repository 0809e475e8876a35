"""A task in passes: a pass, then a sleep of its interval (autopilot/timing/passes.py), as the
commander runs (PX4's 10 ms)."""
import pytest

from autopilot.commander.commander import COMMANDER_INTERVAL_US
from autopilot.timing.passes import PassSchedule


def _passes(times_us, interval_us=COMMANDER_INTERVAL_US):
    s = PassSchedule(interval_us)
    return [t for t in times_us if s.due(t)]


def test_on_the_250_hz_lockstep_grid_a_pass_runs_every_third_step():
    assert COMMANDER_INTERVAL_US == 10_000
    steps = [4000 * k for k in range(30)]
    assert _passes(steps) == steps[::3]


def test_a_pass_is_due_at_least_one_interval_after_the_last_one_ran():
    # real time: step and service ticks at uneven times; the deadline counts from the pass that ran
    times = [0, 3_000, 9_999, 10_000, 10_500, 19_999, 20_001, 45_000, 54_999, 55_000]
    assert _passes(times) == [0, 10_000, 20_001, 45_000, 55_000]


def test_a_clock_that_went_back_makes_a_pass_at_once():
    s = PassSchedule(COMMANDER_INTERVAL_US)
    assert s.due(5_000_000)
    assert not s.due(5_004_000)
    assert s.due(1_000)  # a new plant session restarted vehicle time
    assert not s.due(5_000)
    assert s.due(11_000)


def test_a_pass_outside_the_schedule_moves_the_next_one():
    s = PassSchedule(10_000)
    assert s.due(0)
    s.ran(6_000)  # a request woke the task
    assert not s.due(12_000)
    assert s.due(16_000)


@pytest.mark.parametrize("bad", [0, -10_000])
def test_an_interval_that_is_not_positive_is_refused(bad):
    with pytest.raises(ValueError, match="pass interval"):
        PassSchedule(bad)
