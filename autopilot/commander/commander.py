"""The commander: arming, flight modes, land detection and failsafes (PX4 `commander`, docs/mavlink.md).

A pure state machine: no sockets, no wall clock. Time comes from the injected `clock` (vehicle
time in µs: sensor time in lockstep), parameters from a read-only mapping, the vehicle's condition
from `observe()`. Requests return a `Decision`; messages meant for the operator are queued as
`Notice`s and drained by the shell (which sends them as STATUSTEXT). What each mode asks of the
loops is the navigator's (`autopilot.navigation.navigator`), the land detector its own module.
(About 370 lines: one state machine; its conditions are in `monitors`, `failsafes` and
`land_detector`, what the modes fly in `autopilot.navigation`.)
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

from autopilot.commander.failsafes import FailsafeAction, SafetyFailsafe, SafetyMonitor, Trigger
from autopilot.commander.land_detector import LandDetector
from autopilot.commander.modes import SUPPORTED_MODES
from autopilot.commander.monitors import FailureMonitors, OffboardLink, prearm_failures
from autopilot.commander.types import (ACCEPTED, Decision, Failsafe, Guidance, LandedState, Notice, Observation,
                                       OffboardLossAction, PrearmFailure, SystemStatus, Verdict)
from autopilot.navigation.legs import Ned
from autopilot.navigation.mission import MissionStore
from autopilot.navigation.navigator import PLAN_MODES, NavEvent, Navigator
from px4.modes import FlightMode
from px4.wire import Severity

_SAFETY_FAILSAFES = {SafetyFailsafe.DATA_LINK: Failsafe.DATA_LINK, SafetyFailsafe.BATTERY_LOW: Failsafe.BATTERY,
                     SafetyFailsafe.BATTERY_CRITICAL: Failsafe.BATTERY, SafetyFailsafe.BATTERY_EMERGENCY: Failsafe.BATTERY,
                     SafetyFailsafe.GEOFENCE: Failsafe.GEOFENCE, SafetyFailsafe.MOTOR: Failsafe.MOTOR,
                     SafetyFailsafe.IMU: Failsafe.IMU}

# the members the per-observation code tests against, bound once (an enum member's lookup on its
# class costs about as much as the test itself)
_OFFBOARD, _AUTO_LAND, _AUTO_TAKEOFF = FlightMode.OFFBOARD, FlightMode.AUTO_LAND, FlightMode.AUTO_TAKEOFF
_PLANT_LOSS, _ESTIMATOR, _ATTITUDE = Failsafe.PLANT_LOSS, Failsafe.ESTIMATOR, Failsafe.ATTITUDE

# PX4's commander makes a pass, then sleeps COMMANDER_MONITORING_INTERVAL (Commander.cpp): the
# vehicle runs `observe` on that schedule (`autopilot.timing.passes`, docs/architecture.md "Rates")
COMMANDER_INTERVAL_US = 10_000

ARMABLE_MODES = frozenset({FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.AUTO_LOITER, FlightMode.AUTO_TAKEOFF,
                           FlightMode.AUTO_MISSION, FlightMode.OFFBOARD})


class Commander:
    """Arming, modes, land detector and failsafes.

    Parameters read (from `params`, by PX4 name): COM_OF_LOSS_T, COM_OBL_ACT, COM_DISARM_LAND,
    COM_DISARM_PRFLT, COM_EKF_FAIL_T, FD_FAIL_R, FD_FAIL_P, FD_FAIL_R_TTRI, FD_FAIL_P_TTRI,
    MIS_TAKEOFF_ALT, LNDMC_TRIG_TIME, LNDMC_ALT_MAX, LNDMC_Z_VEL_MAX (and the navigator's and the
    safety failsafes', `autopilot.commander.failsafes`).

    Safety failsafes (data link, battery, geofence, motor, IMU) are carried out here: hold ->
    AUTO LOITER, return -> AUTO RTL (AUTO LAND when a return is impossible), land -> AUTO LAND,
    disarm and terminate -> motors off. The strongest action taken stays in force: a milder one
    that fires later is only announced, until the operator chooses a mode or the vehicle is re-armed.
    """

    def __init__(self, clock: Callable[[], int], params: Mapping[str, float],
                 initial_mode: FlightMode = FlightMode.ALTCTL, missions: MissionStore | None = None) -> None:
        self._clock = clock
        self._p = params
        self._mode = initial_mode
        self._armed = False
        self._obs = Observation()
        self._notices: list[Notice] = []
        self._failsafes: set[Failsafe] = set()
        self._offboard = OffboardLink(clock, params)
        self.navigator = Navigator(clock, params, missions if missions is not None else MissionStore())
        self._land = LandDetector(params)
        self._took_off_since_arm = False
        self._arm_time_us = 0
        self._landed_since_us: int | None = None
        self._monitors = FailureMonitors(params)
        self._safety = SafetyMonitor(params)
        self._safety_action = FailsafeAction.NONE  # the strongest safety action in force
        self._gcs_heartbeat_us: int | None = None

    # ---- state -----------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> FlightMode:
        return self._mode

    @property
    def in_air(self) -> bool:
        return self._land.in_air

    @property
    def observation(self) -> Observation:
        return self._obs

    @property
    def failsafes(self) -> frozenset[Failsafe]:
        return frozenset(self._failsafes)

    @property
    def system_status(self) -> SystemStatus:
        return SystemStatus.CRITICAL if self._failsafes else SystemStatus.ACTIVE if self._armed else SystemStatus.STANDBY

    @property
    def landed_state(self) -> LandedState:
        if not self.in_air:
            return LandedState.ON_GROUND
        if self._mode is FlightMode.AUTO_TAKEOFF or self.navigator.taking_off:
            return LandedState.TAKEOFF
        if self._mode is FlightMode.AUTO_LAND or self.navigator.landing:
            return LandedState.LANDING
        return LandedState.IN_AIR

    def offboard_fresh(self) -> bool:
        return self._offboard.fresh()

    def has_notices(self) -> bool:
        """A notice is waiting for `drain_notices` (the service tick's cheap check)."""
        return bool(self._notices)

    def drain_notices(self) -> list[Notice]:
        out, self._notices = self._notices, []
        return out

    def guidance(self) -> Guidance:
        return self.navigator.guidance(self._mode, self._armed, self._obs)

    # ---- inputs ------------------------------------------------------------------------------
    def observe(self, obs: Observation) -> None:
        """Take the latest vehicle condition and run the time-driven transitions (the clock read
        once: every monitor judges the observation at the same vehicle time)."""
        self._obs = obs
        now = self._clock()
        # each monitor below is called only when it has something to do: the skipped calls would
        # return at their first test (plant data alive and no failsafe to clear; not in OFFBOARD;
        # not armed on the ground); the failure monitors and the land detector are called here,
        # their (rare) findings handled by `_on_failure_monitors` and `_on_land_change`
        if not obs.plant_alive or self._failsafes:
            self._update_plant_failsafe()
        land = self._land
        axis, estimator_failed = self._monitors.update(obs.roll_rad, obs.pitch_rad, obs.estimator_failing,
                                                       self._armed and land.in_air, now)
        if axis is not None or estimator_failed:
            self._on_failure_monitors(axis, estimator_failed)
        change = land.update(self._armed, obs.altitude_m, obs.climb_rate_m_s, now, obs.thrust_of_hover)
        if change is not None:
            self._on_land_change(change, now)
        self._update_safety_failsafes(now)
        for event in self.navigator.update(self._mode, obs, self._armed, land.in_air):
            self._on_navigation(event)
        if self._mode is _OFFBOARD:
            self._update_offboard_loss()
        if self._armed and not land.in_air:
            self._update_auto_disarm()

    def gcs_heartbeat(self) -> None:
        """A ground station's HEARTBEAT arrived (the data link failsafe's input)."""
        self._gcs_heartbeat_us = self._clock()

    def offboard_setpoint_received(self, needs_position: bool = False) -> None:
        """An offboard setpoint arrived (`needs_position`: position or velocity control)."""
        self._offboard.received(needs_position)

    def prearm_failures(self) -> list[PrearmFailure]:
        return prearm_failures(self._obs)

    def arm(self, force: bool = False) -> Decision:
        if self._armed:
            return ACCEPTED
        failures = self.prearm_failures()
        if not force and failures:
            return self._refuse(Verdict.TEMPORARILY_REJECTED, f"Arming denied: {failures[0].value}")
        if force and (PrearmFailure.CONTROLLER in failures or PrearmFailure.PLANT_LINK in failures):
            # Forcing skips the checks, not the impossible: without a controller or plant data
            # there is nothing to fly with.
            bad = PrearmFailure.CONTROLLER if PrearmFailure.CONTROLLER in failures else PrearmFailure.PLANT_LINK
            return self._refuse(Verdict.DENIED, f"Arming denied: {bad.value}")
        if self._mode not in ARMABLE_MODES:
            return self._refuse(Verdict.DENIED, f"Arming denied: not armable in {self._mode.name}")
        if self._mode is FlightMode.OFFBOARD and not self.offboard_fresh():
            return self._refuse(Verdict.TEMPORARILY_REJECTED, "Arming denied: no offboard setpoint")
        reason = self.navigator.refusal(self._mode, self._obs, True, False)
        if reason is not None:
            return self._refuse(Verdict.DENIED, reason)
        self._armed = True
        self._arm_time_us = self._clock()
        self._failsafes -= {Failsafe.ESTIMATOR, Failsafe.ATTITUDE, Failsafe.POSITION_LOSS, *_SAFETY_FAILSAFES.values()}
        self._safety.reset()  # a new flight
        self._safety_action = FailsafeAction.NONE
        self._took_off_since_arm = False
        self._landed_since_us = None
        self.navigator.enter(self._mode, self._obs, self.in_air)
        self._notify(Severity.INFO, "Armed by external command" + (" (forced)" if force else ""))
        return ACCEPTED

    def disarm(self, force: bool = False) -> Decision:
        if not self._armed:
            return ACCEPTED
        if self.in_air and not force:
            return self._refuse(Verdict.DENIED, "Disarming denied: not landed")
        self._do_disarm("Disarmed by external command")
        return ACCEPTED

    def set_mode(self, mode: FlightMode | None, requested: str = "") -> Decision:
        if mode is None or mode not in SUPPORTED_MODES:
            what = requested or (mode.name if mode is not None else "requested")
            return self._refuse(Verdict.DENIED, f"Mode {what} not supported")
        if mode is self._mode:
            return ACCEPTED
        if mode is FlightMode.OFFBOARD and not self.offboard_fresh():
            return self._refuse(Verdict.TEMPORARILY_REJECTED, "Offboard denied: no setpoint within COM_OF_LOSS_T")
        if mode is FlightMode.OFFBOARD and self._offboard.needs_position and not self._obs.horizontal_ok:
            return self._refuse(Verdict.TEMPORARILY_REJECTED, "Offboard denied: no position estimate")
        reason = self.navigator.refusal(mode, self._obs, self._armed, self.in_air)
        if reason is not None:
            return self._refuse(Verdict.DENIED, reason)
        if mode is FlightMode.AUTO_TAKEOFF:
            self.navigator.set_takeoff_altitude(float(self._p["MIS_TAKEOFF_ALT"]))
        self._enter(mode)
        self._safety_action = FailsafeAction.NONE  # the operator has taken over
        return ACCEPTED

    def takeoff(self, altitude_m: float | None = None) -> Decision:
        """NAV_TAKEOFF: climb to `altitude_m` above home (MIS_TAKEOFF_ALT when None/NaN)."""
        if altitude_m is None or not math.isfinite(altitude_m):
            altitude_m = float(self._p["MIS_TAKEOFF_ALT"])
        if altitude_m <= 0.0:
            return self._refuse(Verdict.DENIED, f"Takeoff denied: altitude {altitude_m:.1f} m below home")
        self.navigator.set_takeoff_altitude(altitude_m)
        if self._mode is not FlightMode.AUTO_TAKEOFF:
            self._enter(FlightMode.AUTO_TAKEOFF)
        return ACCEPTED

    def land(self) -> Decision:
        if self._mode is not FlightMode.AUTO_LAND:
            self._enter(FlightMode.AUTO_LAND)
        return ACCEPTED

    def reposition(self, target_ned_m: Ned, speed_xy_m_s: float | None = None, psi_rad: float | None = None) -> Decision:
        """DO_REPOSITION: AUTO LOITER at `target_ned_m` (flown to at `speed_xy_m_s`, heading `psi_rad`)."""
        if not (self._armed and self.in_air):
            return self._refuse(Verdict.DENIED, "Reposition denied: not flying")
        if not self._obs.horizontal_ok:
            return self._refuse(Verdict.DENIED, "Reposition denied: no position estimate")
        if self._mode is not FlightMode.AUTO_LOITER:
            self._enter(FlightMode.AUTO_LOITER)
        self.navigator.reposition(target_ned_m, speed_xy_m_s, psi_rad, self._obs)
        return ACCEPTED

    def start_mission(self, first_seq: int | None = None) -> Decision:
        """MISSION_START: AUTO MISSION from item `first_seq` (None: the current item)."""
        if first_seq is not None and not self.navigator.set_mission_current(first_seq):
            return self._refuse(Verdict.DENIED, f"Mission denied: no item {first_seq}")
        return self.set_mode(FlightMode.AUTO_MISSION)

    # ---- internals ---------------------------------------------------------------------------
    def _timeout_us(self, name: str) -> int:
        return int(float(self._p[name]) * 1e6)

    def _notify(self, severity: Severity, text: str) -> None:
        self._notices.append(Notice(severity, text))

    def _refuse(self, verdict: Verdict, reason: str) -> Decision:
        self._notify(Severity.CRITICAL, reason)
        return Decision(verdict, reason)

    def _enter(self, mode: FlightMode) -> None:
        self._mode = mode
        self._failsafes -= {Failsafe.OFFBOARD_LOSS, Failsafe.POSITION_LOSS}  # the operator (or the failsafe) chose
        self.navigator.enter(mode, self._obs, self.in_air)

    def _do_disarm(self, why: str, severity: Severity = Severity.INFO) -> None:
        self._armed = False
        self._notify(severity, why)

    def _on_navigation(self, event: NavEvent) -> None:
        if event is NavEvent.TAKEOFF_DONE and self._mode is FlightMode.AUTO_TAKEOFF:
            self._enter(FlightMode.AUTO_LOITER)
            self._notify(Severity.INFO, "Takeoff complete, holding")
        elif event is NavEvent.POSITION_LOST:
            if self._mode is FlightMode.AUTO_LAND or self.navigator.landing:
                self._notify(Severity.WARNING, "Position lost: landing level")
            elif self._mode in PLAN_MODES:
                self._enter(FlightMode.AUTO_LAND)
                self._failsafes.add(Failsafe.POSITION_LOSS)
                self._notify(Severity.CRITICAL, "Failsafe: position lost, landing")
            else:
                self._notify(Severity.WARNING, "Position lost: holding altitude, level")
        elif event is NavEvent.POSITION_REGAINED:
            self._notify(Severity.INFO, "Position regained")
        elif event is NavEvent.MISSION_RTL:
            self._enter(FlightMode.AUTO_RTL)
            self._notify(Severity.INFO, "Mission: returning to launch")
        elif event is NavEvent.MISSION_DONE:
            self._notify(Severity.INFO, "Mission finished")

    def _update_plant_failsafe(self) -> None:
        lost = not self._obs.plant_alive
        if lost and self._armed and _PLANT_LOSS not in self._failsafes:
            self._failsafes.add(_PLANT_LOSS)
            self._notify(Severity.CRITICAL, "Failsafe: plant data lost")
        elif not lost and self._failsafes and _PLANT_LOSS in self._failsafes:
            self._failsafes.discard(_PLANT_LOSS)
            self._notify(Severity.INFO, "Plant data regained")

    def _on_failure_monitors(self, axis: str | None, estimator_failed: bool) -> None:
        """What the failure monitors found (`observe` calls them: the failed axis or None, whether
        the estimator failsafe's condition has held).

        Failure detector: motors off when it trips (the vehicle is lost; stopping is the safe end).
        Estimator failsafe: land when the attitude or height estimate has been unusable for
        COM_EKF_FAIL_T in the air (not judged in the air after the failure detector tripped)."""
        if axis is not None:
            self._failsafes.add(_ATTITUDE)
            self._land.reset_on_ground()
            limit = "FD_FAIL_R" if axis == "roll" else "FD_FAIL_P"
            self._do_disarm(f"Failure detector: {axis} beyond {limit}, motors off", Severity.EMERGENCY)
        if estimator_failed and _ESTIMATOR not in self._failsafes:
            self._failsafes.add(_ESTIMATOR)
            self._enter(_AUTO_LAND)
            self._notify(Severity.CRITICAL, "Failsafe: estimator failed, landing")

    def _on_land_change(self, change: str, now: int) -> None:
        """The land detector's change ("liftoff" or "landed") at `now`."""
        if change == "liftoff":
            self._took_off_since_arm = True
        elif change == "landed":
            self._landed_since_us = now
            self._notify(Severity.INFO, "Landing detected")

    def _update_offboard_loss(self) -> None:
        if self._mode is not _OFFBOARD or self.offboard_fresh():
            return
        if not self._armed:
            self._enter(FlightMode.AUTO_LOITER)
            self._notify(Severity.WARNING, "Offboard setpoints lost, leaving offboard")
            return
        action = OffboardLossAction(int(self._p["COM_OBL_ACT"]))
        target = FlightMode.AUTO_LAND if action is OffboardLossAction.LAND else FlightMode.AUTO_LOITER
        self._enter(target)
        self._failsafes.add(Failsafe.OFFBOARD_LOSS)
        self._notify(Severity.CRITICAL, f"Failsafe: offboard lost, {'landing' if target is FlightMode.AUTO_LAND else 'holding'}")

    def _update_safety_failsafes(self, now: int) -> None:
        obs = self._obs
        if not (self._armed and self._land.in_air):  # on the ground: the monitor only forgets (no inputs needed)
            self._safety.check(now, False)
            return
        home_n, home_e, home_d = self.navigator.home_ned_m
        distance = (math.hypot(obs.pos_ne_m[0] - home_n, obs.pos_ne_m[1] - home_e) if obs.horizontal_ok else None)
        for trigger in self._safety.check(now, True, self._gcs_heartbeat_us, obs.battery, distance,
                                          obs.altitude_m + home_d, obs.failed_motor, obs.motor_loss, obs.imu_fault):
            self._carry_out(trigger)

    def _carry_out(self, t: Trigger) -> None:
        failsafe = _SAFETY_FAILSAFES[t.failsafe]
        if t.action is FailsafeAction.NONE:  # the condition has cleared
            self._failsafes.discard(failsafe)
            self._notify(t.severity, t.text)
            return
        if t.action is FailsafeAction.WARN or t.action <= self._safety_action or not self._armed:
            self._notify(t.severity, t.text)
            return
        self._failsafes.add(failsafe)
        self._safety_action = t.action
        if t.action >= FailsafeAction.DISARM:
            self._land.reset_on_ground()
            self._do_disarm(t.text, t.severity)
            return
        self._notify(t.severity, t.text)
        if t.action is FailsafeAction.HOLD:
            self._enter(FlightMode.AUTO_LOITER)
        elif t.action is FailsafeAction.RETURN:
            reason = self.navigator.refusal(FlightMode.AUTO_RTL, self._obs, self._armed, self.in_air)
            if reason is None:
                self._enter(FlightMode.AUTO_RTL)
            else:
                self._enter(FlightMode.AUTO_LAND)
                self._notify(Severity.CRITICAL, "Cannot return: no position, landing")
        else:
            self._enter(FlightMode.AUTO_LAND)

    def _update_auto_disarm(self) -> None:
        if not self._armed or self.in_air:
            return
        now = self._clock()
        if self._took_off_since_arm and self._landed_since_us is not None:
            if now - self._landed_since_us >= self._timeout_us("COM_DISARM_LAND"):
                self._do_disarm("Disarmed after landing")
            return
        prflt = float(self._p["COM_DISARM_PRFLT"])
        climbing = self._mode is _AUTO_TAKEOFF or self.navigator.taking_off
        if prflt > 0 and not climbing and now - self._arm_time_us >= int(prflt * 1e6):
            self._do_disarm("Disarmed: no takeoff within COM_DISARM_PRFLT")
