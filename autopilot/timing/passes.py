"""A task that runs in passes: one pass, then a sleep of `interval_us`, as PX4's commander does
(one pass, then COMMANDER_MONITORING_INTERVAL, 10 ms). The next pass runs at the first moment at
least one interval after the previous pass: on the 4 ms grid of a 250 Hz lockstep, every third
control step (12 ms); in real time, the first step or service tick past the interval
(docs/architecture.md, "Rates").

A task may also be woken for a pass between its scheduled ones (`ran`): PX4's commander handles
a command in a pass that has just refreshed its view, so the vehicle runs one when a command
arrives.

Pure: the caller gives the vehicle time [µs]. A clock that went back (a new plant session) makes
the next call a pass at once, so a task never waits out a stale deadline.
"""
from __future__ import annotations


class PassSchedule:
    """`due(now_us)`: True when a pass is due now (and counts it as run).

    Parameters
    ----------
    interval_us : the sleep after each pass [µs] (> 0)
    """

    __slots__ = ("interval_us", "_last_us")

    def __init__(self, interval_us: int) -> None:
        if not interval_us > 0:
            raise ValueError(f"pass interval must be > 0 µs, got {interval_us!r}")
        self.interval_us = int(interval_us)
        self._last_us: int | None = None  # when the last pass ran

    def due(self, now_us: int) -> bool:
        last = self._last_us
        if last is not None and 0 <= now_us - last < self.interval_us:
            return False
        self._last_us = now_us
        return True

    def ran(self, now_us: int) -> None:
        """A pass ran at `now_us` outside the schedule (a request woke the task): the next is due
        one interval later."""
        self._last_us = now_us
