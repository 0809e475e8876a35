"""Timing statistics on known sequences."""
import numpy as np
import pytest

from autopilot.timing.stats import HIST_MAX_US, TimingWindow

US = 1000


def feed(w, starts_us, compute_us, deadlines_us=None):
    deadlines_us = deadlines_us or starts_us
    for d, s, c in zip(deadlines_us, starts_us, compute_us):
        w.record(d * US, s * US, (s + c) * US, False)


def test_period_jitter_compute_on_a_known_sequence():
    w = TimingWindow(1000 * US, window=64)
    starts = [0, 1000, 2010, 2990, 4000, 5300]  # periods 1000, 1010, 980, 1010, 1300
    deadlines = [0, 1000, 2000, 3000, 4000, 5000]
    feed(w, starts, [100, 200, 300, 400, 500, 600], deadlines)
    s = w.summary()
    assert s.steps == 6 and s.window_steps == 5
    assert s.period_p50_us == pytest.approx(1010.0)
    assert s.jitter_max_us == pytest.approx(300.0)
    assert s.jitter_p50_us == pytest.approx(10.0)  # |jitter| = 0, 10, 20, 10, 300
    assert s.jitter_p99_us == pytest.approx(np.percentile([0, 10, 20, 10, 300], 99))
    assert s.lateness_max_us == pytest.approx(300.0)  # the last release was 300 µs late
    assert s.compute_max_us == pytest.approx(600.0)  # window holds steps 1..5 (the first has no period)
    assert s.compute_p50_us == pytest.approx(400.0)
    assert s.run_compute_max_us == pytest.approx(600.0) and s.run_jitter_max_us == pytest.approx(300.0)
    assert s.period_mean_us == pytest.approx(1060.0) and s.rate_hz == pytest.approx(1e6 / 1060.0)


def test_the_window_keeps_the_last_n_and_the_run_histogram_keeps_everything():
    w = TimingWindow(1000 * US, window=4)
    starts = [0]
    for p in [1500] + [1000] * 200:  # one 500 µs jitter early, then perfect periods
        starts.append(starts[-1] + p)
    feed(w, starts, [50] * len(starts))
    s = w.summary()
    assert s.window_steps == 4 and s.jitter_max_us == 0.0  # the spike has left the window
    assert s.run_jitter_max_us == pytest.approx(500.0)  # ... but not the whole-run figures
    assert s.run_jitter_p99_us == 0.0  # 1 of 201 periods: above the 99th percentile only
    assert s.steps == 202


def test_overruns_and_huge_values_are_counted_not_lost():
    w = TimingWindow(1000 * US, window=8)
    w.record(0, 0, 10 * US, False)
    w.record(1000 * US, 1000 * US, (1000 + 5 * HIST_MAX_US) * US, True, 99)
    s = w.summary()
    assert s.overruns == 1 and s.missed_slots == 99
    assert s.run_compute_max_us == pytest.approx(5.0 * HIST_MAX_US)
    assert s.run_compute_p99_us == HIST_MAX_US  # histogram's last bin collects the overflow


def test_empty_stats_are_zero():
    s = TimingWindow(1000 * US).summary()
    assert s.steps == 0 and s.jitter_p99_us == 0.0 and s.rate_hz == 0.0


def _state(w):
    return (w.steps, w.overruns, w.missed_slots, w._i, w._n_period, w._last_start, w._max_jitter_ns,
            w._max_compute_ns, w._period_sum_ns, list(w._period), list(w._lateness), list(w._compute),
            list(w._hist_jitter), list(w._hist_compute))


def test_record_served_equals_record_at_the_deadline_on_random_steps():
    rng = np.random.default_rng(7)
    a, b = TimingWindow(4000 * US, window=16), TimingWindow(4000 * US, window=16)
    t = 0
    for k in range(500):
        t += int(rng.choice([4000 * US, 4000 * US, 3999 * US, 8000 * US, 40_000_000 * US]))
        compute = int(rng.choice([0, 999, 1000, 37_123, 25_000_000 * US]))
        a.record(t, t, t + compute, False)
        b.record_served(t, compute)
        if k == 250:
            a.set_nominal(2000 * US)
            b.set_nominal(2000 * US)
        assert _state(a) == _state(b)
    assert a.summary() == b.summary()
