"""Fixed-rate loop timing: absolute deadlines, hybrid sleep + spin, overrun handling, timing stats.

Pure cores (`deadline`, `stats`, `meter`) with an injected clock; the shells (`rate_loop`,
`realtime`, `runner`) own the OS: sleeping, spinning, GC, CPU affinity and real-time priority.
See docs/timing.md.
"""
from autopilot.timing.deadline import DeadlinePlan
from autopilot.timing.monotonic import Clock, SystemClock
from autopilot.timing.rate_loop import RateLoop
from autopilot.timing.stats import TimingSummary, TimingWindow

__all__ = ["Clock", "DeadlinePlan", "RateLoop", "SystemClock", "TimingSummary", "TimingWindow"]
