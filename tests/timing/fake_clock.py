"""A deterministic clock for the rate loop: time moves only when the loop waits or spins, or when
a test's step says it computed for a while."""
from __future__ import annotations


class FakeClock:
    def __init__(self, t0_ns: int = 1_000_000_000, wake_late_ns=lambda k: 0) -> None:
        self.t = t0_ns
        self.waits = 0
        self._wake_late = wake_late_ns  # extra lateness of the k-th blocking wait (OS wake-up)

    def now_ns(self) -> int:
        return self.t

    def wait_ns(self, timeout_ns: int) -> None:
        self.t += max(0, timeout_ns) + self._wake_late(self.waits)
        self.waits += 1

    def spin_until(self, deadline_ns: int) -> int:
        self.t = max(self.t, deadline_ns)
        return self.t

    def advance(self, ns: int) -> None:
        self.t += ns
