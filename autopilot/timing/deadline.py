"""Absolute-deadline arithmetic for a fixed-rate loop (pure: times are passed in).

Slot k is released at `t0 + k * period`; deadlines never accumulate the error of a relative
`sleep(dt)`. A step overruns when it finishes at or after the end of its slot (the next release),
or starts that late. An overrun is counted once, however many slots it covers, and the next
release is the first slot boundary after the step finished: the missed slots are skipped
(counted in `missed_slots`), never run as a catch-up burst.
"""
from __future__ import annotations


class DeadlinePlan:
    def __init__(self, period_ns: int, first_deadline_ns: int) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns!r}")
        self.period_ns = int(period_ns)
        self.next_deadline_ns = int(first_deadline_ns)
        self.slots = 0  # slots served
        self.overruns = 0  # overrun events (each counted once)
        self.missed_slots = 0  # slots skipped because of overruns

    def complete(self, deadline_ns: int, start_ns: int, end_ns: int) -> bool:
        """Record the step served for the slot released at `deadline_ns` (started `start_ns`,
        ended `end_ns`); advance to the next slot. Returns True when the step overran. If the
        period was changed during the step (`set_period`), the re-armed deadline stands."""
        period = self.period_ns
        if self.next_deadline_ns == deadline_ns:
            base, nxt = deadline_ns, deadline_ns + period
        else:  # re-armed during the step
            base, nxt = self.next_deadline_ns - period, self.next_deadline_ns
        self.slots += 1
        if end_ns < nxt:
            self.next_deadline_ns = nxt
            return False
        self.overruns += 1
        k = (end_ns - base) // period + 1  # first boundary strictly after end_ns
        self.missed_slots += k - 1
        self.next_deadline_ns = base + k * period
        return True

    def set_period(self, period_ns: int, now_ns: int) -> None:
        """Change the rate: the next release is one new period after `now_ns`."""
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns!r}")
        self.period_ns = int(period_ns)
        self.next_deadline_ns = int(now_ns) + self.period_ns
