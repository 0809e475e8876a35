"""The lockstep loop's wait for the plant's answer: poll while answers come within the budget
(autopilot/timing/answer_wait.py)."""
import subprocess
import sys

import pytest

from autopilot.timing.answer_wait import AnswerWait


def test_polls_while_answers_come_within_the_budget_and_stops_when_they_do_not():
    w = AnswerWait(500_000)
    assert w.poll_ns() == 500_000
    for _ in range(100):
        w.record(150_000)
    assert w.poll_ns() == 500_000
    misses = 0
    while w.poll_ns():  # the plant stopped answering in time: polling stops within a few waits
        w.record(2_000_000)
        misses += 1
    assert misses == 11  # 0.5 > (15/16)^11
    hits = 0
    while not w.poll_ns():  # answers in time again: polling comes back, at a higher hit rate
        w.record(100_000)
        hits += 1
    assert hits == 11  # 1 - (1 - 0.49) (15/16)^11 >= 0.75
    w.record(2_000_000)  # one miss now does not stop it again
    assert w.poll_ns() == 500_000


def test_a_wait_at_the_budget_is_a_hit_and_one_past_it_a_miss():
    w = AnswerWait(1000)
    for _ in range(64):
        w.record(1000)
    assert w.hit_rate == pytest.approx(1.0)
    for _ in range(64):
        w.record(1001)
    assert w.hit_rate < 0.02 and w.poll_ns() == 0


def test_a_zero_budget_never_polls_and_a_negative_one_is_refused():
    w = AnswerWait(0)
    w.record(0)
    assert w.poll_ns() == 0
    with pytest.raises(ValueError, match="poll budget"):
        AnswerWait(-1)


def test_the_autopilot_refuses_a_negative_poll_budget():
    r = subprocess.run([sys.executable, "-m", "autopilot.main", "--answer-poll-us", "-5"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "--answer-poll-us must be >= 0" in r.stderr
