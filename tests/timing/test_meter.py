"""LoopMeter.record against the plain reference it replaced (max/abs, the window's general record)."""
import numpy as np

from autopilot.timing.meter import STATS_WINDOW_US, LoopMeter
from autopilot.timing.stats import TimingWindow


class ReferenceMeter(LoopMeter):
    def record(self, t_us, compute_us):
        if self.last_step_us is not None:
            self.jitter_max_us = max(self.jitter_max_us, abs((t_us - self.last_step_us) - self.period_us))
        else:
            self.window_start_us = t_us
        self.last_step_us = t_us
        self.steps += 1
        self.window_steps += 1
        if t_us - self.window_start_us >= STATS_WINDOW_US:
            self.rate_hz = (self.window_steps - 1) * 1e6 / (t_us - self.window_start_us) if self.window_steps > 1 else 0.0
            self.window_start_us, self.window_steps = t_us, 1
        self.compute_sum_us += compute_us
        self.compute_n += 1
        self.compute_max_us = max(self.compute_max_us, compute_us)
        if self.window is not None:
            t_ns = t_us * 1000
            self.window.record(t_ns, t_ns, t_ns + int(compute_us * 1000), False)


def _meter_state(m):
    return (m.steps, m.last_step_us, m.window_start_us, m.window_steps, m.rate_hz, m.jitter_max_us,
            m.compute_sum_us, m.compute_max_us, m.compute_n, m.stats())


def test_record_equals_the_reference_on_random_steps():
    rng = np.random.default_rng(3)
    for with_window in (False, True):
        fast = LoopMeter(4000.0, TimingWindow(4_000_000, 32) if with_window else None)
        ref = ReferenceMeter(4000.0, TimingWindow(4_000_000, 32) if with_window else None)
        t = int(rng.integers(0, 10**6))
        for k in range(3000):
            t += int(rng.choice([4000, 4000, 4000, 3990, 12_000, 1_500_000, 0]))
            compute = float(rng.choice([0.0, 35.123, 36.479, 999.9995, 8135.795])) * float(rng.random() * 2)
            fast.record(t, compute)
            ref.record(t, compute)
            if k == 1500:
                fast.set_period_us(2000.0)
                ref.set_period_us(2000.0)
            assert _meter_state(fast) == _meter_state(ref)
        if with_window:
            assert fast.window.summary() == ref.window.summary()
            assert list(fast.window._hist_compute) == list(ref.window._hist_compute)
