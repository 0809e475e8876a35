"""What the OS may grant a real-time loop: CPU affinity, SCHED_FIFO priority, locked memory, and
the garbage collector kept off the hot path. Every request falls back silently (the grant says
what was obtained); nothing here is needed for correctness.
"""
from __future__ import annotations

import ctypes
import gc
import os
from dataclasses import dataclass, field

MCL_CURRENT, MCL_FUTURE = 1, 2


@dataclass(frozen=True)
class RealtimeGrant:
    cpus: tuple[int, ...] | None = None  # affinity obtained (None: not requested / refused)
    policy: str = "SCHED_OTHER"
    priority: int = 0
    memory_locked: bool = False
    refused: tuple[str, ...] = field(default_factory=tuple)

    def as_dict(self) -> dict:
        return {"cpus": list(self.cpus) if self.cpus else None, "policy": self.policy, "priority": self.priority,
                "memory_locked": self.memory_locked, "refused": list(self.refused)}


def request_realtime(cpu: int | None = None, priority: int = 0, lock_memory: bool = False) -> RealtimeGrant:
    """Pin to `cpu` (None: leave), switch to SCHED_FIFO at `priority` (0: leave), mlockall."""
    refused: list[str] = []
    cpus = None
    if cpu is not None and cpu >= 0:
        try:
            os.sched_setaffinity(0, {cpu})
            cpus = tuple(sorted(os.sched_getaffinity(0)))
        except (OSError, AttributeError, ValueError) as exc:
            refused.append(f"affinity: {exc}")
    policy, prio = "SCHED_OTHER", 0
    if priority > 0:
        try:
            p = min(priority, os.sched_get_priority_max(os.SCHED_FIFO))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(p))
            policy, prio = "SCHED_FIFO", p
        except (OSError, AttributeError) as exc:
            refused.append(f"SCHED_FIFO: {exc}")
    locked = False
    if lock_memory:
        try:
            locked = ctypes.CDLL(None, use_errno=True).mlockall(MCL_CURRENT | MCL_FUTURE) == 0
            if not locked:
                refused.append(f"mlockall: errno {ctypes.get_errno()}")
        except (OSError, AttributeError) as exc:
            refused.append(f"mlockall: {exc}")
    return RealtimeGrant(cpus, policy, prio, locked, tuple(refused))


class GcOffHotPath:
    """Context manager: collect, freeze the survivors (start-up objects leave the GC's view),
    disable automatic collection; `collect_if_due()` collects the young generation in slack
    time (the shell calls it only when the remaining slack allows). Restores GC on exit."""

    def __init__(self, young_threshold: int = 700, full_every: int = 1000) -> None:
        self.young_threshold = young_threshold
        self.full_every = full_every  # every N young collections, one of generation 1
        self.collections = 0
        self._was_enabled = True

    def __enter__(self) -> "GcOffHotPath":
        self._was_enabled = gc.isenabled()
        gc.collect()
        if hasattr(gc, "freeze"):
            gc.freeze()
        gc.disable()
        return self

    def collect_if_due(self) -> bool:
        if gc.get_count()[0] < self.young_threshold:
            return False
        self.collections += 1
        gc.collect(1 if self.collections % self.full_every == 0 else 0)
        return True

    def __exit__(self, *exc) -> None:
        if hasattr(gc, "unfreeze"):
            gc.unfreeze()
        if self._was_enabled:
            gc.enable()
