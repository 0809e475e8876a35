"""Conditions that must persist before the commander acts on them (PX4's hysteresis): a failsafe
trigger is a condition that has held continuously for a parameter's time. Pure: the caller passes
the condition, vehicle time and the hold time."""
from __future__ import annotations


class Persistence:
    """Whether `condition` has held continuously for at least `hold_us` (since it last became true)."""

    def __init__(self) -> None:
        self._since_us: int | None = None

    def update(self, condition: bool, now_us: int, hold_us: int) -> bool:
        if not condition:
            self._since_us = None
            return False
        if self._since_us is None:
            self._since_us = now_us
        return now_us - self._since_us >= hold_us

    def reset(self) -> None:
        self._since_us = None
