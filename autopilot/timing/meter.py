"""The vehicle's loop meter: what the control step measures of itself, plus what the scheduler
around it knows (overruns and window percentiles of the real-time rate loop).

One `LoopMeter` is made by the process (`autopilot.main`) for the scheduling mode it runs in and
passed to the vehicle; the vehicle records every control step into it, the scheduler publishes its
own figures into it (`publish`), and the telemetry reads `stats()`. In lockstep the meter also
feeds a `TimingWindow` (period in vehicle time, exact by construction; compute = the control
step's own wall time), printed as the `TIMING` line on exit. See docs/timing.md.
"""
from __future__ import annotations

from dataclasses import dataclass

from autopilot.timing.stats import TimingSummary, TimingWindow

STATS_WINDOW_US = 1_000_000  # the rate is measured over windows of this much vehicle time


@dataclass(frozen=True)
class LoopStats:
    """Loop figures for telemetry (DEBUG_FLOAT_ARRAY, NAMED_VALUE_FLOAT, SYS_STATUS load)."""

    steps: int = 0
    rate_hz: float = 0.0  # measured over the last window, vehicle time
    period_jitter_max_us: float = 0.0
    overruns: int = 0  # deadline overrun events (real time; one per overrun however long)
    compute_mean_us: float = 0.0
    compute_max_us: float = 0.0
    load_permille: int = 0
    # window percentiles from the real-time rate loop (0 in lockstep), docs/timing.md
    period_p50_us: float = 0.0
    jitter_p99_us: float = 0.0
    compute_p99_us: float = 0.0
    missed_slots: int = 0  # slots skipped by overruns (real time): steps + missed_slots = slots elapsed


class LoopMeter:
    """Loop timing in vehicle time (rate, jitter) and compute time (wall).

    Parameters
    ----------
    period_us : the nominal control period [µs]
    window : a `TimingWindow` fed with every step (lockstep), or None
    """

    def __init__(self, period_us: float, window: TimingWindow | None = None) -> None:
        self.period_us = float(period_us)
        self.window = window
        self.steps = 0
        self.last_step_us: int | None = None
        self.window_start_us = 0
        self.window_steps = 0
        self.rate_hz = 0.0
        self.jitter_max_us = 0.0
        self.compute_sum_us = 0.0
        self.compute_max_us = 0.0
        self.compute_n = 0
        self._overruns = 0
        self._missed_slots = 0
        self._published: TimingSummary | None = None

    def set_period_us(self, period_us: float) -> None:
        self.period_us = float(period_us)

    def record(self, t_us: int, compute_us: float) -> None:
        """One control step at vehicle time `t_us` that took `compute_us` of wall time (once per
        step: plain comparisons instead of `max`, and the lockstep window's own short path)."""
        last = self.last_step_us
        if last is not None:
            j = (t_us - last) - self.period_us
            if j < 0:
                j = -j
            if j > self.jitter_max_us:
                self.jitter_max_us = j
        else:
            self.window_start_us = t_us
        self.last_step_us = t_us
        self.steps += 1
        n = self.window_steps + 1
        if t_us - self.window_start_us >= STATS_WINDOW_US:
            self.rate_hz = (n - 1) * 1e6 / (t_us - self.window_start_us) if n > 1 else 0.0
            self.window_start_us, n = t_us, 1
        self.window_steps = n
        self.compute_sum_us += compute_us
        self.compute_n += 1
        if compute_us > self.compute_max_us:
            self.compute_max_us = compute_us
        if self.window is not None:
            self.window.record_served(t_us * 1000, int(compute_us * 1000))

    def publish(self, overruns: int, missed_slots: int, summary: TimingSummary | None = None) -> None:
        """The scheduler's figures: deadline overruns and skipped slots so far, and (when refreshed)
        its window summary."""
        self._overruns = int(overruns)
        self._missed_slots = int(missed_slots)
        if summary is not None:
            self._published = summary

    @property
    def stats_overruns(self) -> int:
        """Deadline overruns the scheduler has published so far (0 in lockstep)."""
        return self._overruns

    def stats(self) -> LoopStats:
        mean = self.compute_sum_us / self.compute_n if self.compute_n else 0.0
        load = int(1000 * mean / self.period_us) if self.period_us > 0 else 0
        s = LoopStats(self.steps, self.rate_hz, self.jitter_max_us, self._overruns, mean, self.compute_max_us, load,
                      missed_slots=self._missed_slots)
        t = self._published
        if t is None:
            return s
        return LoopStats(s.steps, s.rate_hz, t.jitter_max_us, s.overruns, s.compute_mean_us, s.compute_max_us,
                         s.load_permille, t.period_p50_us, t.jitter_p99_us, t.compute_p99_us, s.missed_slots)
