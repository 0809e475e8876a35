"""The fixed-rate loop: wait for the absolute deadline (blocking wait, then a short spin), run
the step, account for it. The clock is injected (`monotonic.Clock`), so tests drive it
deterministically.

Per slot: `slack(guard_ns)` runs the shell's background work (input, telemetry, GC) and must
return by `guard_ns = deadline - spin_ns`; between slack calls the loop blocks in
`clock.wait_ns` (the shell's select on its sockets) until the guard; then it spins to the
deadline, calls `step()`, and records the timing. A step may return the time [ns] its work ended
(before a deliberate wait, e.g. to send at a fixed offset): compute time is measured to it, while
overruns are judged on when the step returned. Overruns: see `deadline.DeadlinePlan`.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Callable

from autopilot.timing.deadline import DeadlinePlan
from autopilot.timing.monotonic import Clock
from autopilot.timing.stats import TimingSummary, TimingWindow

MAX_WAITS_PER_SLOT = 10_000  # bound on slack/wait rounds inside one slot
DEFAULT_SPIN_NS = 200_000


def _never() -> bool:
    return False


def _no_slack(guard_ns: int) -> None:
    return None


class RateLoop:
    def __init__(self, period_ns: int, clock: Clock, spin_ns: int = DEFAULT_SPIN_NS, window: int = 8192) -> None:
        if spin_ns < 0:
            raise ValueError(f"spin_ns must be >= 0, got {spin_ns!r}")
        self.clock = clock
        self.spin_ns = int(spin_ns)
        self.plan = DeadlinePlan(period_ns, clock.now_ns() + period_ns)
        self.stats = TimingWindow(period_ns, window)

    @property
    def period_ns(self) -> int:
        return self.plan.period_ns

    def set_period(self, period_ns: int) -> None:
        if period_ns != self.plan.period_ns:
            self.plan.set_period(period_ns, self.clock.now_ns())
            self.stats.set_nominal(period_ns)

    def summary(self) -> TimingSummary:
        s = self.stats.summary()
        return replace(s, missed_slots=self.plan.missed_slots)

    def run(self, step: Callable[[], object], slack: Callable[[int], object] = _no_slack,
            should_stop: Callable[[], bool] = _never, max_steps: int = 2**62,
            end_ns: int | None = None) -> TimingSummary:
        """Serve slots until `should_stop()`, `max_steps` steps, or the next deadline is past `end_ns`."""
        clock, plan, stats = self.clock, self.plan, self.stats
        now, wait, spin_until = clock.now_ns, clock.wait_ns, clock.spin_until
        record, complete = stats.record, plan.complete
        end = end_ns if end_ns is not None else 2**62
        served = 0
        if plan.slots == 0:  # anchor the grid at the start of the run, not at construction
            plan.next_deadline_ns = now() + plan.period_ns
        while served < max_steps and not should_stop():
            deadline = plan.next_deadline_ns
            if deadline > end:
                break
            guard = deadline - self.spin_ns
            for _ in range(MAX_WAITS_PER_SLOT):
                slack(guard)
                t = now()
                if t >= guard:
                    break
                wait(guard - t)
                if now() >= guard:
                    break
            deadline = plan.next_deadline_ns  # slack may have changed the rate
            start = spin_until(deadline)
            work_end = step()
            finish = now()
            missed_before = plan.missed_slots
            overrun = complete(deadline, start, finish)
            record(deadline, start, work_end if isinstance(work_end, int) else finish, overrun,
                   plan.missed_slots - missed_before)
            served += 1
        return self.summary()
