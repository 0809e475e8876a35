"""MAV_CMD_INJECT_FAILURE's vocabulary (MAVLink FAILURE_UNIT / FAILURE_TYPE), shared by the autopilot,
which accepts the command from a ground station, and the plant, which carries the failure out.

    COMMAND_LONG(MAV_CMD_INJECT_FAILURE): param1 unit, param2 type, param3 instance (0 = all),
    param4 (lpv-quad's extension) the thrust fraction a degraded motor keeps (unit MOTOR, type WRONG).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

MOTOR_DEGRADED_DEFAULT_FRACTION = 0.5  # MOTOR/WRONG without a valid param4


class FailureUnit(enum.IntEnum):
    """MAVLink FAILURE_UNIT."""

    SENSOR_GYRO = 0
    SENSOR_ACCEL = 1
    SENSOR_MAG = 2
    SENSOR_BARO = 3
    SENSOR_GPS = 4
    SENSOR_OPTICAL_FLOW = 5
    SENSOR_VIO = 6
    SENSOR_DISTANCE_SENSOR = 7
    SENSOR_AIRSPEED = 8
    SYSTEM_BATTERY = 100
    SYSTEM_MOTOR = 101
    SYSTEM_SERVO = 102
    SYSTEM_AVOIDANCE = 103
    SYSTEM_RC_SIGNAL = 104
    SYSTEM_MAVLINK_SIGNAL = 105


class FailureType(enum.IntEnum):
    """MAVLink FAILURE_TYPE."""

    OK = 0
    OFF = 1
    STUCK = 2
    GARBAGE = 3
    WRONG = 4
    SLOW = 5
    DELAYED = 6
    INTERMITTENT = 7


SENSOR_FAILURES = frozenset({FailureType.OFF, FailureType.STUCK, FailureType.GARBAGE, FailureType.WRONG})
# what the plant can carry out (OK, the repair, is always accepted for these units)
PLANT_FAILURES: dict[FailureUnit, frozenset[FailureType]] = {
    FailureUnit.SENSOR_GYRO: SENSOR_FAILURES,
    FailureUnit.SENSOR_ACCEL: SENSOR_FAILURES,
    FailureUnit.SENSOR_MAG: SENSOR_FAILURES,
    FailureUnit.SENSOR_BARO: SENSOR_FAILURES,
    FailureUnit.SENSOR_GPS: SENSOR_FAILURES,
    FailureUnit.SYSTEM_MOTOR: frozenset({FailureType.OFF, FailureType.WRONG}),
    FailureUnit.SYSTEM_BATTERY: frozenset({FailureType.OFF}),
}
MOTOR_COUNT = 4


class InvalidFailure(ValueError):
    """A MAV_CMD_INJECT_FAILURE that names no failure the plant can carry out."""


@dataclass(frozen=True)
class FailureRequest:
    """One decoded MAV_CMD_INJECT_FAILURE. `instance` 0 is every instance (motors 1..4)."""

    unit: FailureUnit
    kind: FailureType
    instance: int = 0
    thrust_fraction: float = MOTOR_DEGRADED_DEFAULT_FRACTION  # MOTOR / WRONG only

    @property
    def label(self) -> str:
        what = self.unit.name.split("_", 1)[1].lower()
        if self.instance:
            what += f" {self.instance}"
        how = self.kind.name.lower()
        if self.unit is FailureUnit.SYSTEM_MOTOR and self.kind is FailureType.WRONG:
            how = f"degraded to {self.thrust_fraction:.0%} thrust"
        return f"{what} {how}"


def decode_failure(param1: float, param2: float, param3: float, param4: float = math.nan) -> FailureRequest:
    """The request carried by COMMAND_LONG params 1-4; raises `InvalidFailure` for a unit or type the
    plant does not simulate or an instance it does not have."""
    try:
        unit = FailureUnit(int(param1))
        kind = FailureType(int(param2))
        instance = int(param3)
    except (ValueError, OverflowError):
        raise InvalidFailure(f"unknown failure unit/type ({param1!r}, {param2!r})") from None
    supported = PLANT_FAILURES.get(unit)
    if supported is None:
        raise InvalidFailure(f"failure of {unit.name} not simulated")
    if kind is not FailureType.OK and kind not in supported:
        raise InvalidFailure(f"{unit.name} {kind.name} not simulated")
    top = MOTOR_COUNT if unit is FailureUnit.SYSTEM_MOTOR else 1
    if not 0 <= instance <= top:
        raise InvalidFailure(f"{unit.name} has no instance {instance}")
    fraction = float(param4) if math.isfinite(param4) and 0.0 < param4 < 1.0 else MOTOR_DEGRADED_DEFAULT_FRACTION
    return FailureRequest(unit, kind, instance, fraction)
