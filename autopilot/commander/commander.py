"""The commander: arming, flight modes, land detection and failsafes (PX4 `commander`, docs/mavlink.md).

A pure state machine: no sockets, no wall clock. Time comes from the injected `clock` (vehicle
time in µs: sensor time in lockstep), parameters from a read-only mapping, the vehicle's condition
from `observe()`. Requests return a `Decision`; messages meant for the operator are queued as
`Notice`s and drained by the shell (which sends them as STATUSTEXT).
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

from autopilot.commander.modes import SUPPORTED_MODES
from autopilot.commander.types import (ACCEPTED, Decision, Failsafe, Guidance, GuidanceKind, LandedState, Notice,
                                       Observation, OffboardLossAction, PrearmFailure, SystemStatus, Verdict)
from px4.modes import FlightMode
from px4.wire import Severity


ARMABLE_MODES = frozenset({FlightMode.ALTCTL, FlightMode.AUTO_LOITER, FlightMode.AUTO_TAKEOFF, FlightMode.OFFBOARD})


class Commander:
    """Arming, modes, land detector and failsafes.

    Parameters read (from `params`, by PX4 name): COM_OF_LOSS_T, COM_OBL_ACT, COM_DISARM_LAND,
    COM_DISARM_PRFLT, MIS_TAKEOFF_ALT, MIS_TKO_ACC_RAD, MPC_TKO_SPEED, MPC_LAND_SPEED,
    LNDMC_TRIG_TIME, LNDMC_ALT_MAX, LNDMC_Z_VEL_MAX.
    """

    def __init__(self, clock: Callable[[], int], params: Mapping[str, float],
                 initial_mode: FlightMode = FlightMode.ALTCTL) -> None:
        self._clock = clock
        self._p = params
        self._mode = initial_mode
        self._armed = False
        self._obs = Observation()
        self._notices: list[Notice] = []
        self._failsafes: set[Failsafe] = set()
        self._last_offboard_us: int | None = None
        self._hold_alt_m = 0.0
        self._hold_psi_rad = 0.0
        self._takeoff_alt_m = float(params["MIS_TAKEOFF_ALT"])
        self._in_air = False
        self._took_off_since_arm = False
        self._arm_time_us = 0
        self._still_since_us: int | None = None
        self._landed_since_us: int | None = None
        self._takeoff_start_us = 0
        self._takeoff_start_alt_m = 0.0

    # ---- state -----------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> FlightMode:
        return self._mode

    @property
    def failsafes(self) -> frozenset[Failsafe]:
        return frozenset(self._failsafes)

    @property
    def system_status(self) -> SystemStatus:
        if self._failsafes:
            return SystemStatus.CRITICAL
        return SystemStatus.ACTIVE if self._armed else SystemStatus.STANDBY

    @property
    def landed_state(self) -> LandedState:
        if not self._in_air:
            return LandedState.ON_GROUND
        if self._mode is FlightMode.AUTO_TAKEOFF:
            return LandedState.TAKEOFF
        if self._mode is FlightMode.AUTO_LAND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    def offboard_fresh(self) -> bool:
        if self._last_offboard_us is None:
            return False
        return self._clock() - self._last_offboard_us <= self._timeout_us("COM_OF_LOSS_T")

    def drain_notices(self) -> list[Notice]:
        out, self._notices = self._notices, []
        return out

    def guidance(self) -> Guidance:
        if not self._armed:
            return Guidance(GuidanceKind.IDLE, altitude_m=self._obs.altitude_m, psi_rad=self._obs.psi_rad)
        if self._mode is FlightMode.OFFBOARD:
            return Guidance(GuidanceKind.OFFBOARD, psi_rad=self._hold_psi_rad)
        if self._mode is FlightMode.AUTO_TAKEOFF:
            # an altitude ramp at MPC_TKO_SPEED from where the climb started, up to the target
            speed = float(self._p["MPC_TKO_SPEED"])
            ramp = self._takeoff_start_alt_m + speed * (self._clock() - self._takeoff_start_us) * 1e-6
            return Guidance(GuidanceKind.TAKEOFF, altitude_m=min(self._takeoff_alt_m, ramp),
                            climb_rate_m_s=speed, psi_rad=self._hold_psi_rad)
        if self._mode is FlightMode.AUTO_LAND:
            return Guidance(GuidanceKind.LAND, altitude_m=None,
                            climb_rate_m_s=-float(self._p["MPC_LAND_SPEED"]), psi_rad=self._hold_psi_rad)
        return Guidance(GuidanceKind.HOLD, altitude_m=self._hold_alt_m, psi_rad=self._hold_psi_rad)

    # ---- inputs ------------------------------------------------------------------------------
    def observe(self, obs: Observation) -> None:
        """Take the latest vehicle condition and run the time-driven transitions."""
        self._obs = obs
        self._update_plant_failsafe()
        self._update_land_detector()
        self._update_takeoff()
        self._update_offboard_loss()
        self._update_auto_disarm()

    def offboard_setpoint_received(self) -> None:
        self._last_offboard_us = self._clock()

    def prearm_failures(self) -> list[PrearmFailure]:
        o = self._obs
        checks = (
            (o.plant_alive, PrearmFailure.PLANT_LINK),
            (o.estimator_valid, PrearmFailure.ESTIMATOR),
            (o.gains_verified, PrearmFailure.GAINS),
            (o.controller_ready, PrearmFailure.CONTROLLER),
            (o.plant_rate_ok, PrearmFailure.PLANT_RATE),
        )
        return [failure for ok, failure in checks if not ok]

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
        self._armed = True
        self._arm_time_us = self._clock()
        self._took_off_since_arm = False
        self._landed_since_us = None
        self._capture_hold()
        self._start_takeoff_ramp()
        self._notify(Severity.INFO, "Armed by external command" + (" (forced)" if force else ""))
        return ACCEPTED

    def disarm(self, force: bool = False) -> Decision:
        if not self._armed:
            return ACCEPTED
        if self._in_air and not force:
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
        if mode is FlightMode.AUTO_TAKEOFF:
            self._takeoff_alt_m = float(self._p["MIS_TAKEOFF_ALT"])
        self._enter(mode)
        return ACCEPTED

    def takeoff(self, altitude_m: float | None = None) -> Decision:
        """NAV_TAKEOFF: climb to `altitude_m` above home (MIS_TAKEOFF_ALT when None/NaN)."""
        if altitude_m is None or not math.isfinite(altitude_m):
            altitude_m = float(self._p["MIS_TAKEOFF_ALT"])
        if altitude_m <= 0.0:
            return self._refuse(Verdict.DENIED, f"Takeoff denied: altitude {altitude_m:.1f} m below home")
        self._takeoff_alt_m = float(altitude_m)
        if self._mode is not FlightMode.AUTO_TAKEOFF:
            self._enter(FlightMode.AUTO_TAKEOFF)
        return ACCEPTED

    def land(self) -> Decision:
        if self._mode is not FlightMode.AUTO_LAND:
            self._enter(FlightMode.AUTO_LAND)
        return ACCEPTED

    # ---- internals ---------------------------------------------------------------------------
    def _timeout_us(self, name: str) -> int:
        return int(float(self._p[name]) * 1e6)

    def _notify(self, severity: Severity, text: str) -> None:
        self._notices.append(Notice(severity, text))

    def _refuse(self, verdict: Verdict, reason: str) -> Decision:
        self._notify(Severity.CRITICAL, reason)
        return Decision(verdict, reason)

    def _capture_hold(self) -> None:
        self._hold_alt_m = self._obs.altitude_m
        self._hold_psi_rad = self._obs.psi_rad

    def _start_takeoff_ramp(self) -> None:
        self._takeoff_start_us = self._clock()
        self._takeoff_start_alt_m = self._obs.altitude_m

    def _enter(self, mode: FlightMode) -> None:
        self._mode = mode
        if mode is FlightMode.AUTO_TAKEOFF:
            self._start_takeoff_ramp()
        self._failsafes.discard(Failsafe.OFFBOARD_LOSS)  # the operator (or the failsafe) chose a mode
        if mode in (FlightMode.ALTCTL, FlightMode.AUTO_LOITER):
            self._hold_alt_m = self._obs.altitude_m
        if mode is not FlightMode.OFFBOARD:
            self._hold_psi_rad = self._obs.psi_rad

    def _do_disarm(self, why: str) -> None:
        self._armed = False
        self._notify(Severity.INFO, why)

    def _update_plant_failsafe(self) -> None:
        lost = not self._obs.plant_alive
        if lost and self._armed and Failsafe.PLANT_LOSS not in self._failsafes:
            self._failsafes.add(Failsafe.PLANT_LOSS)
            self._notify(Severity.CRITICAL, "Failsafe: plant data lost")
        elif not lost and Failsafe.PLANT_LOSS in self._failsafes:
            self._failsafes.discard(Failsafe.PLANT_LOSS)
            self._notify(Severity.INFO, "Plant data regained")

    def _update_land_detector(self) -> None:
        o, now = self._obs, self._clock()
        near_ground = o.altitude_m < float(self._p["LNDMC_ALT_MAX"])
        if not self._in_air:
            if self._armed and not near_ground:
                self._in_air = True
                self._took_off_since_arm = True
                self._still_since_us = None
            return
        still = near_ground and abs(o.climb_rate_m_s) < float(self._p["LNDMC_Z_VEL_MAX"])
        if not still:
            self._still_since_us = None
            return
        if self._still_since_us is None:
            self._still_since_us = now
        if now - self._still_since_us >= self._timeout_us("LNDMC_TRIG_TIME"):
            self._in_air = False
            self._still_since_us = None
            self._landed_since_us = now
            self._notify(Severity.INFO, "Landing detected")

    def _update_takeoff(self) -> None:
        if not (self._armed and self._mode is FlightMode.AUTO_TAKEOFF):
            return
        if self._obs.altitude_m >= self._takeoff_alt_m - float(self._p["MIS_TKO_ACC_RAD"]):
            self._enter(FlightMode.AUTO_LOITER)
            self._hold_alt_m = self._takeoff_alt_m
            self._notify(Severity.INFO, "Takeoff complete, holding")

    def _update_offboard_loss(self) -> None:
        if self._mode is not FlightMode.OFFBOARD or self.offboard_fresh():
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

    def _update_auto_disarm(self) -> None:
        if not self._armed or self._in_air:
            return
        now = self._clock()
        if self._took_off_since_arm and self._landed_since_us is not None:
            if now - self._landed_since_us >= self._timeout_us("COM_DISARM_LAND"):
                self._do_disarm("Disarmed after landing")
            return
        prflt = float(self._p["COM_DISARM_PRFLT"])
        if prflt > 0 and self._mode is not FlightMode.AUTO_TAKEOFF and now - self._arm_time_us >= int(prflt * 1e6):
            self._do_disarm("Disarmed: no takeoff within COM_DISARM_PRFLT")
