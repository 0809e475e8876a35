"""The clock a rate loop runs on: monotonic nanoseconds, a blocking wait and a spin.

`SystemClock` is the real one (`time.monotonic_ns`, `select`/`sleep`, busy-wait). Tests inject a
fake with the same three methods, so the schedule is deterministic.
"""
from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now_ns(self) -> int:
        """Monotonic time [ns]."""

    def wait_ns(self, timeout_ns: int) -> None:
        """Block for at most `timeout_ns` (may return early, e.g. when input is readable)."""

    def spin_until(self, deadline_ns: int) -> int:
        """Busy-wait until `deadline_ns`; return the time at which it returned [ns]."""


class SystemClock:
    """`time.monotonic_ns` with `time.sleep` as the blocking wait (a shell may pass its own `wait`)."""

    def __init__(self, wait=None) -> None:
        self._wait = wait

    now_ns = staticmethod(time.monotonic_ns)

    def wait_ns(self, timeout_ns: int) -> None:
        if self._wait is not None:
            self._wait(timeout_ns)
        elif timeout_ns > 0:
            time.sleep(timeout_ns * 1e-9)

    @staticmethod
    def spin_until(deadline_ns: int, _now=time.monotonic_ns) -> int:
        t = _now()
        while t < deadline_ns:  # bounded by the deadline (the clock is monotonic)
            t = _now()
        return t
