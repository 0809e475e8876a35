"""How the lockstep loop waits for the plant's next sample after a control step: a short poll
without sleeping (select with a zero timeout) while the sample usually comes within the budget,
then the blocking wait.

Why: on this machine (a 2-vCPU microVM) a process that sleeps in `select` and is woken by the
plant's datagram pays the sleep and the wake-up in CPU time and in cold caches (measured:
docs/timing.md, "Lockstep speed"); the plant needs about 100 µs per step, so a poll of up to
`budget_ns` mostly finds the sample without sleeping. When the samples stop coming within the
budget (a loaded machine, a plant that paused or stopped), polling would only burn CPU that the
plant may need: the policy then waits blocking until answers come in time again.

Pure: the caller measures how long each wait took (`record`) and asks whether to poll (`poll_ns`).
"""
from __future__ import annotations

DEFAULT_BUDGET_NS = 500_000  # longer than the plant's step and the two datagrams on this machine
HIT_WEIGHT = 1.0 / 16.0  # the share of the newest wait in the hit rate (about the last 16 waits)
STOP_HIT_RATE = 0.5  # polling stops when fewer than half the recent samples came within the budget
RESUME_HIT_RATE = 0.75  # ... and resumes when three quarters do again (no flapping in between)


class AnswerWait:
    """Parameters
    ----------
    budget_ns : the longest poll before the blocking wait [ns] (0: never poll)
    """

    __slots__ = ("budget_ns", "hit_rate", "polling")

    def __init__(self, budget_ns: int = DEFAULT_BUDGET_NS) -> None:
        if budget_ns < 0:
            raise ValueError(f"poll budget must be >= 0 ns, got {budget_ns!r}")
        self.budget_ns = int(budget_ns)
        self.hit_rate = 1.0  # the recent share of waits that ended within the budget
        self.polling = True  # (a zero budget polls for 0 ns: `poll_ns` is 0 either way)

    def poll_ns(self) -> int:
        """How long to poll before the blocking wait [ns] (0: wait blocking at once)."""
        return self.budget_ns if self.polling else 0

    def record(self, waited_ns: int) -> None:
        """A wait for the plant's sample took `waited_ns` (polled or blocking, until readable or
        the wait's timeout)."""
        hit = 1.0 if waited_ns <= self.budget_ns else 0.0
        rate = self.hit_rate = self.hit_rate + (hit - self.hit_rate) * HIT_WEIGHT
        self.polling = rate >= (STOP_HIT_RATE if self.polling else RESUME_HIT_RATE)
