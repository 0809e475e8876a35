"""What the commander watches: conditions that must persist before it acts on them (PX4's
hysteresis: a failsafe trigger is a condition that has held continuously for a parameter's time),
the failure detector and estimator failsafe built on them, the offboard setpoint stream's
freshness, and the pre-arm checks. Pure: the caller passes conditions and vehicle time."""
from __future__ import annotations

import math

from autopilot.battery import ChargeState
from autopilot.params.derived import DerivedParams
from autopilot.commander.types import Observation, PrearmFailure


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
    condition, whether the vehicle is flying and vehicle time. The limits and times are derived from
    the parameters once per change (`autopilot.params.derived`)."""

    def __init__(self, params) -> None:
        self._p = params
        self._roll = Persistence()
        self._pitch = Persistence()
        self._estimator = Persistence()
        self._limits = DerivedParams(params, _failure_limits)

    def attitude_failure(self, roll_rad: float, pitch_rad: float, flying: bool, now_us: int) -> str | None:
        """"roll" or "pitch" when that axis has been beyond its limit for its trigger time."""
        if not flying:
            self._roll.reset()
            self._pitch.reset()
            return None
        roll_max_rad, roll_hold_us, pitch_max_rad, pitch_hold_us, _ = self._limits()
        roll = self._roll.update(abs(roll_rad) > roll_max_rad, now_us, roll_hold_us)
        pitch = self._pitch.update(abs(pitch_rad) > pitch_max_rad, now_us, pitch_hold_us)
        return "roll" if roll else "pitch" if pitch else None

    def update(self, roll_rad: float, pitch_rad: float, estimator_failing: bool, flying: bool,
               now_us: int) -> tuple[str | None, bool]:
        """`attitude_failure` and then `estimator_failed` in one call (the commander's, per
        observation): (the failed axis or None, whether the estimator failsafe's condition has
        held). A failed axis stops the motors, so the estimator's condition is then judged on
        the ground (not flying), as it would be after the commander's reaction."""
        if not flying:
            self._roll.reset()
            self._pitch.reset()
            self._estimator.reset()
            return None, False
        roll_max_rad, roll_hold_us, pitch_max_rad, pitch_hold_us, estimator_hold_us = self._limits()
        # Persistence.update inlined for a condition that does not hold (the usual case)
        if abs(roll_rad) > roll_max_rad:
            roll = self._roll.update(True, now_us, roll_hold_us)
        else:
            roll = self._roll._since_us = None
        if abs(pitch_rad) > pitch_max_rad:
            pitch = self._pitch.update(True, now_us, pitch_hold_us)
        else:
            pitch = self._pitch._since_us = None
        if roll or pitch:
            self._estimator.reset()
            return ("roll" if roll else "pitch"), False
        if estimator_failing:
            return None, self._estimator.update(True, now_us, estimator_hold_us)
        self._estimator._since_us = None
        return None, False

    def estimator_failed(self, failing: bool, flying: bool, now_us: int) -> bool:
        if not flying:
            self._estimator.reset()
            return False
        return self._estimator.update(failing, now_us, self._limits()[4])


def _failure_limits(p) -> tuple[float, int, float, int, int]:
    """FD_FAIL_R [rad], FD_FAIL_R_TTRI [µs], FD_FAIL_P [rad], FD_FAIL_P_TTRI [µs], COM_EKF_FAIL_T [µs]."""
    return (math.radians(float(p["FD_FAIL_R"])), int(float(p["FD_FAIL_R_TTRI"]) * 1e6),
            math.radians(float(p["FD_FAIL_P"])), int(float(p["FD_FAIL_P_TTRI"]) * 1e6),
            int(float(p["COM_EKF_FAIL_T"]) * 1e6))


class OffboardLink:
    """The offboard client's setpoint stream: fresh while a setpoint arrived within COM_OF_LOSS_T
    (vehicle time), and whether the latest asks for position or velocity control."""

    def __init__(self, clock, params) -> None:
        self._clock = clock
        self._p = params
        self._last_us: int | None = None
        self.needs_position = False

    def received(self, needs_position: bool = False) -> None:
        self._last_us = self._clock()
        self.needs_position = needs_position

    def fresh(self) -> bool:
        last = self._last_us
        return last is not None and self._clock() - last <= int(float(self._p["COM_OF_LOSS_T"]) * 1e6)


def prearm_failures(obs: Observation) -> list[PrearmFailure]:
    """The pre-arm checks that fail for `obs`, in the order they are evaluated."""
    checks = ((obs.imu_fault is None, PrearmFailure.IMU), (obs.plant_alive, PrearmFailure.PLANT_LINK),
              (obs.estimator_valid, PrearmFailure.ESTIMATOR), (obs.gains_verified, PrearmFailure.GAINS),
              (obs.controller_ready, PrearmFailure.CONTROLLER), (obs.plant_rate_ok, PrearmFailure.PLANT_RATE),
              (obs.battery < ChargeState.CRITICAL, PrearmFailure.BATTERY))
    return [failure for ok, failure in checks if not ok]
