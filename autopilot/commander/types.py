"""The commander's vocabulary: request outcomes, operator notices, vehicle states, pre-arm checks,
failsafes, what a flight mode asks of the loop (`Guidance`) and what the commander is told of the
vehicle (`Observation`). Values only; the state machine is `autopilot.commander.commander`."""
from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

from autopilot.battery import ChargeState
from autopilot.frozen_init import fast_frozen_init
from autopilot.navigation.types import HorizontalTarget, Vec2
from px4.wire import Severity
from quadrotor.frames import GeodeticOrigin


class Verdict(enum.Enum):
    """Outcome of a request (mapped to MAV_RESULT by the MAVLink layer)."""

    ACCEPTED = "accepted"
    TEMPORARILY_REJECTED = "temporarily rejected"
    DENIED = "denied"
    UNSUPPORTED = "unsupported"
    FAILED = "failed"


@dataclass(frozen=True)
class Decision:
    verdict: Verdict
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.verdict is Verdict.ACCEPTED


ACCEPTED = Decision(Verdict.ACCEPTED)


@dataclass(frozen=True)
class Notice:
    severity: Severity
    text: str


class SystemStatus(enum.IntEnum):
    """MAV_STATE values the vehicle reports."""

    UNINIT = 0
    BOOT = 1
    STANDBY = 3
    ACTIVE = 4
    CRITICAL = 5


class LandedState(enum.IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class PrearmFailure(enum.Enum):
    """Pre-arm checks, in the order they are evaluated; the value is the operator's text."""

    IMU = "IMU failure"  # first: a failed IMU is why the estimator (and the plant link's freshness) fail
    PLANT_LINK = "plant link not alive"
    ESTIMATOR = "estimator not valid"
    GAINS = "no verified gains for the active parameters"
    CONTROLLER = "controller not ready"
    PLANT_RATE = "plant step differs from LPV_RATE_HZ (lockstep)"
    BATTERY = "battery below the critical level"


class Failsafe(enum.Enum):
    OFFBOARD_LOSS = "offboard setpoints lost"
    PLANT_LOSS = "plant data lost"
    ESTIMATOR = "estimator failed"
    ATTITUDE = "attitude failure (failure detector)"
    POSITION_LOSS = "horizontal position lost in an automatic mode"
    # the safety failsafes of `autopilot.commander.failsafes` whose action changed the flight
    DATA_LINK = "data link lost"
    BATTERY = "battery level"
    GEOFENCE = "geofence breached"
    MOTOR = "motor failure"
    IMU = "IMU failure"


class OffboardLossAction(enum.IntEnum):
    """COM_OBL_ACT values (PX4's numbering)."""

    LAND = 0
    HOLD = 1


class GuidanceKind(enum.Enum):
    IDLE = "idle"  # disarmed: motors off
    HOLD = "hold"  # hold altitude, heading and (with a position estimate) position
    TAKEOFF = "takeoff"  # climb to the takeoff altitude
    LAND = "land"  # descend at MPC_LAND_SPEED until touchdown
    NAVIGATE = "navigate"  # fly to a point (goto, return, mission legs)
    OFFBOARD = "offboard"  # follow the offboard setpoint


@fast_frozen_init
@dataclass(frozen=True)
class Guidance:
    """What the flight mode asks of the loop; the shell turns it into a controller setpoint."""

    kind: GuidanceKind
    altitude_m: float | None = None  # target altitude above home (up)
    climb_rate_m_s: float = 0.0  # used when altitude_m is None
    psi_rad: float = 0.0  # heading to hold
    horizontal: HorizontalTarget | None = None  # None: level attitude (no horizontal control)
    altitude_rate_ff_m_s: float = 0.0  # the altitude target's rate (up), with altitude_m


@fast_frozen_init
@dataclass(frozen=True)
class Observation:
    """The vehicle's condition as the commander needs it."""

    altitude_m: float = 0.0  # above home, up
    climb_rate_m_s: float = 0.0  # up
    psi_rad: float = 0.0
    plant_alive: bool = False
    estimator_valid: bool = False
    gains_verified: bool = False
    controller_ready: bool = False
    plant_rate_ok: bool = True  # lockstep: the plant's sensor step equals the LPV period
    estimator_failing: bool = False  # attitude or height estimate unusable (the estimator failsafe's input)
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    pos_ne_m: Vec2 = (0.0, 0.0)  # north, east in the local frame
    vel_ne_m_s: Vec2 = (0.0, 0.0)
    horizontal_ok: bool = False  # the estimate's horizontal position and velocity may be flown on
    origin: GeodeticOrigin | None = None  # the local frame's geodetic origin (None before GPS)
    battery: ChargeState = ChargeState.UNDEFINED  # the battery monitor's level (UNDEFINED: no battery)
    failed_motor: int | None = None  # 1..4, from the rotor monitor (while armed)
    motor_loss: float = 0.0  # that motor's thrust-loss estimate, 0..1
    imu_fault: str | None = None  # the IMU monitor's finding, e.g. "gyro stuck" (None: healthy)
    thrust_of_hover: float = 1.0  # the collective thrust last commanded, as a fraction of hover thrust


_OBSERVATION_FIELDS = tuple(f.name for f in dataclasses.fields(Observation))
_new, _set = object.__new__, object.__setattr__


def observation_from_fields(values: dict) -> Observation:
    """`Observation(**values)` for a dict holding every field in field order (the vehicle's
    per-step observation), without calling `__init__`: the instance's `__dict__` is `values`,
    exactly what `fast_frozen_init`'s `__init__` would have stored (so equality, `repr` and
    `dataclasses.replace` are unchanged; tests/commander/test_types.py). The caller hands the dict
    over and keeps no reference to it (the instance stays frozen)."""
    obs = _new(Observation)
    _set(obs, "__dict__", values)
    return obs
