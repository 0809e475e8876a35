"""Conditions that must persist before the commander acts on them (PX4's hysteresis): a failsafe
trigger is a condition that has held continuously for a parameter's time. Pure: the caller passes
the condition, vehicle time and the hold time."""
from __future__ import annotations

import math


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


class FailureMonitors:
    """PX4's attitude failure detector (roll beyond FD_FAIL_R or pitch beyond FD_FAIL_P for
    FD_FAIL_R_TTRI / FD_FAIL_P_TTRI) and the estimator failsafe's trigger (the attitude or height
    estimate unusable for COM_EKF_FAIL_T), both only in the air. Pure: the caller passes the
    condition, whether the vehicle is flying and vehicle time."""

    def __init__(self, params) -> None:
        self._p = params
        self._roll = Persistence()
        self._pitch = Persistence()
        self._estimator = Persistence()

    def _hold_us(self, name: str) -> int:
        return int(float(self._p[name]) * 1e6)

    def attitude_failure(self, roll_rad: float, pitch_rad: float, flying: bool, now_us: int) -> str | None:
        """"roll" or "pitch" when that axis has been beyond its limit for its trigger time."""
        if not flying:
            self._roll.reset()
            self._pitch.reset()
            return None
        roll = self._roll.update(abs(roll_rad) > math.radians(float(self._p["FD_FAIL_R"])), now_us,
                                 self._hold_us("FD_FAIL_R_TTRI"))
        pitch = self._pitch.update(abs(pitch_rad) > math.radians(float(self._p["FD_FAIL_P"])), now_us,
                                   self._hold_us("FD_FAIL_P_TTRI"))
        return "roll" if roll else "pitch" if pitch else None

    def estimator_failed(self, failing: bool, flying: bool, now_us: int) -> bool:
        if not flying:
            self._estimator.reset()
            return False
        return self._estimator.update(failing, now_us, self._hold_us("COM_EKF_FAIL_T"))
