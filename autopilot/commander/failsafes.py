"""The safety failsafes: data link loss, battery, geofence, a failed motor, a failed IMU
(docs/safety.md). What triggers each, after how long, and which action it asks for; the commander
carries the action out (mode change, motors off) and reports it.

| failsafe | trigger (armed, in the air) | action |
| --- | --- | --- |
| data link | no ground-station HEARTBEAT for COM_DL_LOSS_T (after one was seen) | NAV_DLL_ACT |
| battery low | the battery monitor's level LOW | warning |
| battery critical | level CRITICAL for COM_BAT_ACT_T | COM_LOW_BAT_ACT: warning / land / return |
| battery emergency | level EMERGENCY for COM_BAT_ACT_T | COM_LOW_BAT_ACT: warning / land / land |
| geofence | beyond GF_MAX_HOR_DIST from home or GF_MAX_VER_DIST above it (0: off) | GF_ACTION |
| motor | the rotor monitor finds a failed motor | COM_ACT_FAIL_ACT |
| IMU | the IMU monitor finds the gyro or accelerometer off, stuck or garbage | terminate |

Each fires once when its condition starts (a new trigger needs the condition to clear first);
the battery levels fire once per level. The operator's texts fit one STATUSTEXT (50 characters).
Pure: values in, `Trigger`s out.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Mapping, NamedTuple

from autopilot.battery import ChargeState
from autopilot.commander.monitors import Persistence
from autopilot.params.derived import DerivedParams
from px4.wire import Severity


class FailsafeAction(enum.IntEnum):
    """What a failsafe asks for, in increasing severity (the commander never steps down to a
    milder one while a more severe one is in force)."""

    NONE = 0
    WARN = 1
    HOLD = 2
    RETURN = 3
    LAND = 4
    DISARM = 5
    TERMINATE = 6


class SafetyFailsafe(enum.Enum):
    DATA_LINK = "data link lost"
    BATTERY_LOW = "low battery"
    BATTERY_CRITICAL = "critical battery"
    BATTERY_EMERGENCY = "emergency battery"
    GEOFENCE = "geofence breached"
    MOTOR = "motor failure"
    IMU = "IMU failure"


# parameter value -> action (PX4's numbering of each parameter)
NAV_DLL_ACT = {0: FailsafeAction.NONE, 1: FailsafeAction.HOLD, 2: FailsafeAction.RETURN, 3: FailsafeAction.LAND,
               5: FailsafeAction.TERMINATE, 6: FailsafeAction.DISARM}
GF_ACTION = {0: FailsafeAction.NONE, 1: FailsafeAction.WARN, 2: FailsafeAction.HOLD, 3: FailsafeAction.RETURN,
             4: FailsafeAction.TERMINATE, 5: FailsafeAction.LAND}
COM_ACT_FAIL_ACT = {0: FailsafeAction.NONE, 1: FailsafeAction.HOLD, 2: FailsafeAction.LAND, 3: FailsafeAction.RETURN,
                    4: FailsafeAction.TERMINATE}
COM_LOW_BAT_ACT = {  # (critical, emergency)
    0: (FailsafeAction.WARN, FailsafeAction.WARN),
    2: (FailsafeAction.LAND, FailsafeAction.LAND),
    3: (FailsafeAction.RETURN, FailsafeAction.LAND),
}
ACTION_WORDS = {FailsafeAction.WARN: "", FailsafeAction.HOLD: "holding", FailsafeAction.RETURN: "returning",
                FailsafeAction.LAND: "landing", FailsafeAction.DISARM: "disarming",
                FailsafeAction.TERMINATE: "motors off"}


@dataclass(frozen=True)
class Trigger:
    failsafe: SafetyFailsafe
    action: FailsafeAction
    text: str  # the operator's STATUSTEXT

    @property
    def severity(self) -> Severity:
        if self.action is FailsafeAction.NONE:  # a condition cleared
            return Severity.INFO
        if self.action >= FailsafeAction.TERMINATE:
            return Severity.EMERGENCY
        return Severity.CRITICAL if self.action > FailsafeAction.WARN else Severity.WARNING


@dataclass(frozen=True)
class SafetyInputs:
    """What the failsafes watch, once per observation."""

    now_us: int
    flying: bool  # armed and in the air
    gcs_heartbeat_us: int | None = None  # vehicle time of the last ground-station HEARTBEAT
    battery: ChargeState = ChargeState.UNDEFINED
    distance_from_home_m: float | None = None  # horizontal; None without a position estimate
    height_above_home_m: float = 0.0
    failed_motor: int | None = None  # 1..4
    motor_loss: float = 0.0  # the failed motor's thrust-loss estimate
    imu_fault: str | None = None  # e.g. "gyro stuck"


def _action(table: Mapping[int, FailsafeAction], value: float) -> FailsafeAction:
    return table.get(int(value), FailsafeAction.NONE)


STATUSTEXT_CHARS = 50


def _text(what: str, action: FailsafeAction, short: str) -> str:
    """The operator's text; with `short` (the failsafe's name) instead of `what` when too long."""
    words = ACTION_WORDS.get(action, "")
    for w in (what, short):
        text = f"Failsafe: {w}, {words}" if words else f"Warning: {w}"
        if len(text) <= STATUSTEXT_CHARS:
            return text
    return text[:STATUSTEXT_CHARS]


class _Settings(NamedTuple):
    """The parameters as the failsafes use them (derived once per parameter change)."""

    data_link_loss_us: int  # COM_DL_LOSS_T
    data_link_action: FailsafeAction  # NAV_DLL_ACT
    battery_actions: tuple[FailsafeAction, FailsafeAction]  # COM_LOW_BAT_ACT: (critical, emergency)
    battery_hold_us: int  # COM_BAT_ACT_T
    geofence_hor_m: float  # GF_MAX_HOR_DIST
    geofence_ver_m: float  # GF_MAX_VER_DIST
    geofence_action: FailsafeAction  # GF_ACTION
    motor_action: FailsafeAction  # COM_ACT_FAIL_ACT


def _settings(p: Mapping[str, float]) -> _Settings:
    return _Settings(int(float(p["COM_DL_LOSS_T"]) * 1e6), _action(NAV_DLL_ACT, p["NAV_DLL_ACT"]),
                     COM_LOW_BAT_ACT.get(int(p["COM_LOW_BAT_ACT"]), COM_LOW_BAT_ACT[0]),
                     int(float(p["COM_BAT_ACT_T"]) * 1e6), float(p["GF_MAX_HOR_DIST"]), float(p["GF_MAX_VER_DIST"]),
                     _action(GF_ACTION, p["GF_ACTION"]), _action(COM_ACT_FAIL_ACT, p["COM_ACT_FAIL_ACT"]))


_CLEARED_ON_GROUND = frozenset({SafetyFailsafe.DATA_LINK, SafetyFailsafe.GEOFENCE})
# the members `check` tests against, bound once (an enum member's lookup on its class costs about as
# much as the test itself, and hashing one for a set lookup twice that: `check` looks into the set
# of active failsafes only when there is one)
_LOW, _CRITICAL, _EMERGENCY = ChargeState.LOW, ChargeState.CRITICAL, ChargeState.EMERGENCY
_DATA_LINK, _BATTERY_LOW, _GEOFENCE = SafetyFailsafe.DATA_LINK, SafetyFailsafe.BATTERY_LOW, SafetyFailsafe.GEOFENCE
_MOTOR, _IMU = SafetyFailsafe.MOTOR, SafetyFailsafe.IMU


class SafetyMonitor:
    """Parameters read: COM_DL_LOSS_T, NAV_DLL_ACT, COM_LOW_BAT_ACT, COM_BAT_ACT_T, GF_ACTION,
    GF_MAX_HOR_DIST, GF_MAX_VER_DIST, COM_ACT_FAIL_ACT (derived once per change, `autopilot.params.derived`).

    Per observation only the conditions are evaluated; a failsafe's action and text are made when
    its condition starts or ends (the edge), not while it holds or stays clear."""

    def __init__(self, params: Mapping[str, float]) -> None:
        self._p = params
        self._settings = DerivedParams(params, _settings)
        self._active: set[SafetyFailsafe] = set()
        self._announced: set[SafetyFailsafe] = set()  # active with a trigger sent (their end is announced)
        self._critical_wait, self._emergency_wait = Persistence(), Persistence()
        self._battery_wait = {ChargeState.CRITICAL: self._critical_wait, ChargeState.EMERGENCY: self._emergency_wait}

    @property
    def active(self) -> frozenset[SafetyFailsafe]:
        return frozenset(self._active)

    def reset(self) -> None:
        """A new flight (arming): every failsafe may fire again."""
        self._active.clear()
        self._announced.clear()
        for p in self._battery_wait.values():
            p.reset()

    def update(self, s: SafetyInputs) -> list[Trigger]:
        return self.check(s.now_us, s.flying, s.gcs_heartbeat_us, s.battery, s.distance_from_home_m,
                          s.height_above_home_m, s.failed_motor, s.motor_loss, s.imu_fault)

    def check(self, now_us: int, flying: bool, gcs_heartbeat_us: int | None = None,
              battery: ChargeState = ChargeState.UNDEFINED, distance_from_home_m: float | None = None,
              height_above_home_m: float = 0.0, failed_motor: int | None = None, motor_loss: float = 0.0,
              imu_fault: str | None = None) -> list[Trigger]:
        """`update` on the `SafetyInputs` fields themselves (the commander's call: nothing built)."""
        active = self._active
        if not flying:
            self._critical_wait.reset()
            self._emergency_wait.reset()
            if active:
                active -= _CLEARED_ON_GROUND
                self._announced -= _CLEARED_ON_GROUND
            return []
        out: list[Trigger] = []
        k = self._settings()
        # data link: silence from every ground station (only once one has been heard)
        lost = gcs_heartbeat_us is not None and now_us - gcs_heartbeat_us > k.data_link_loss_us
        if lost != (bool(active) and _DATA_LINK in active):
            self._edge(out, _DATA_LINK, lost, k.data_link_action, "data link lost", regained="Data link regained")
        # battery: one trigger per level, the actions after COM_BAT_ACT_T
        if battery >= _LOW:
            if not active or _BATTERY_LOW not in active:
                self._edge(out, _BATTERY_LOW, True, FailsafeAction.WARN, "low battery level")
        if battery >= _CRITICAL:
            critical, emergency = k.battery_actions
            if self._critical_wait.update(True, now_us, k.battery_hold_us):
                self._edge(out, SafetyFailsafe.BATTERY_CRITICAL, True, critical, "critical battery level")
            if self._emergency_wait.update(battery >= _EMERGENCY, now_us, k.battery_hold_us):
                self._edge(out, SafetyFailsafe.BATTERY_EMERGENCY, True, emergency, "emergency battery level")
        else:
            self._critical_wait.reset()
            self._emergency_wait.reset()
        # geofence (against home; PX4 also predicts the breach, this checks where the vehicle is)
        hor, ver = k.geofence_hor_m, k.geofence_ver_m
        outside_h = hor > 0 and distance_from_home_m is not None and distance_from_home_m > hor
        outside = outside_h or (ver > 0 and height_above_home_m > ver)
        if outside != (bool(active) and _GEOFENCE in active):
            what = f"geofence ({distance_from_home_m:.0f} m from home)" if outside_h else f"geofence (height {ver:g} m)"
            self._edge(out, _GEOFENCE, outside, k.geofence_action, what, regained="Geofence: back inside")
        # a failed motor, a failed IMU (no end: they stay for the flight)
        if failed_motor is not None and _MOTOR not in active:
            self._edge(out, _MOTOR, True, k.motor_action, f"motor {failed_motor} lost {motor_loss:.0%} thrust")
        if imu_fault is not None and _IMU not in active:
            self._edge(out, _IMU, True, FailsafeAction.TERMINATE, f"IMU failure ({imu_fault})")
        return out

    def _edge(self, out: list[Trigger], fs: SafetyFailsafe, condition: bool, action: FailsafeAction, what: str,
              regained: str | None = None) -> None:
        if condition and fs not in self._active:
            self._active.add(fs)
            if action is not FailsafeAction.NONE:
                self._announced.add(fs)
                out.append(Trigger(fs, action, _text(what, action, fs.value)))
        elif not condition and fs in self._active and regained is not None:
            self._active.discard(fs)
            if fs in self._announced:
                self._announced.discard(fs)
                out.append(Trigger(fs, FailsafeAction.NONE, regained))
