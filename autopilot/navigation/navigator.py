"""The navigator: what each flight mode asks of the loops (PX4's `navigator` and flight tasks). The
commander decides the mode; the navigator turns the mode into a plan of legs (hold, goto, takeoff,
land; `autopilot.navigation.legs`), flies the current leg with the moving setpoint of
`autopilot.navigation.approach`, and answers `guidance()` (docs/mavlink.md, "Modes").

| mode | plan |
| --- | --- |
| ALTCTL, POSCTL, AUTO LOITER | HOLD at the point where the vehicle stops (braking at MPC_ACC_HOR / 2), at the altitude and heading of entry |
| AUTO TAKEOFF | TAKEOFF to MIS_TAKEOFF_ALT (or the command's altitude) at MPC_TKO_SPEED, then AUTO LOITER |
| AUTO LAND | LAND where the vehicle stops |
| AUTO LOITER after DO_REPOSITION | GOTO the point, then HOLD there |
| AUTO RTL | GOTO up to RTL_RETURN_ALT above home (if lower), GOTO above home, LAND |
| AUTO MISSION | the mission's items (`autopilot.navigation.mission_runner`), after a TAKEOFF to MIS_TAKEOFF_ALT when started on the ground |

Horizontal control needs the estimate's horizontal position (`Observation.horizontal_ok`) and the
vehicle in the air; otherwise the guidance has no horizontal target and the vehicle flies level
(the fallback the commander announces). Pure: vehicle time from the injected clock, parameters by
PX4 name from a read-only mapping; events go back to the commander.
"""
from __future__ import annotations

import enum
import math
from typing import Callable, Mapping

from autopilot.commander.types import Guidance, GuidanceKind, Observation
from autopilot.navigation.approach import Approach, ApproachLimits, stopping_point
from autopilot.navigation.legs import Leg, LegKind, Ned, horizontal_distance_m
from autopilot.navigation.mission import MissionStore, MissionType
from autopilot.navigation.mission_runner import RETURN_TO_LAUNCH, MissionFrame, MissionRunner
from autopilot.navigation.types import HorizontalTarget
from px4.modes import FlightMode
from quadrotor.frames import wrap_pi

HOLD_MODES = frozenset({FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.AUTO_LOITER})
PLAN_MODES = frozenset({FlightMode.AUTO_RTL, FlightMode.AUTO_MISSION})  # need a position to go on


class NavEvent(enum.Enum):
    TAKEOFF_DONE = "takeoff done"
    POSITION_LOST = "horizontal position lost"
    POSITION_REGAINED = "horizontal position regained"
    MISSION_RTL = "mission: return to launch"
    MISSION_DONE = "mission finished"


class Navigator:
    """Plans and flies the legs of the current mode (module docstring).

    Parameters read: MIS_TAKEOFF_ALT, MPC_TKO_SPEED, MIS_TKO_ACC_RAD, MPC_LAND_SPEED, MPC_XY_CRUISE,
    MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP, MPC_Z_VEL_MAX_DN, MPC_ACC_HOR, MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX,
    NAV_ACC_RAD, NAV_MC_ALT_RAD, RTL_RETURN_ALT, MPC_YAWRAUTO_MAX, LPV_ALT_MAX.
    """

    def __init__(self, clock: Callable[[], int], params: Mapping[str, float], store: MissionStore) -> None:
        self._clock = clock
        self._p = params
        self.store = store
        self.mission = MissionRunner(store)
        self.home_ned_m: Ned = (0.0, 0.0, 0.0)
        self._legs: list[Leg] = []
        self._from_mission = False
        self._approach: Approach | None = None
        self._psi_rad = 0.0  # the heading flown (ramps toward a leg's heading)
        self._takeoff_alt_m = float(params["MIS_TAKEOFF_ALT"])
        self._ramp_start_us = 0
        self._ramp_start_alt_m = 0.0
        self._reached_us: int | None = None
        self._descending = False
        self._touched_down = False
        self._takeoff_done = False
        self._last_us: int | None = None
        self._had_position = False
        self._in_air = False
        self._obs: Observation | None = None
        store.on_change(self._on_store_change)  # after the runner's own listener

    # ---- what the commander asks --------------------------------------------------------------
    @property
    def leg(self) -> Leg | None:
        return self._legs[0] if self._legs else None

    @property
    def taking_off(self) -> bool:
        return self.leg is not None and self.leg.kind is LegKind.TAKEOFF

    @property
    def landing(self) -> bool:
        return self.leg is not None and self.leg.kind is LegKind.LAND and self._descending

    def set_takeoff_altitude(self, altitude_m: float) -> None:
        self._takeoff_alt_m = float(altitude_m)

    def set_home(self, home_ned_m: Ned) -> None:
        self.home_ned_m = tuple(float(v) for v in home_ned_m)  # type: ignore[assignment]

    def refusal(self, mode: FlightMode, obs: Observation, armed: bool, in_air: bool) -> str | None:
        """Why `mode` cannot be entered now (None: it can)."""
        if mode is FlightMode.AUTO_MISSION:
            if self.mission.count == 0:
                return "Mission denied: no mission uploaded"
            if obs.origin is None or not obs.horizontal_ok:
                return "Mission denied: no global position"
        if mode is FlightMode.AUTO_RTL:
            if not (armed and in_air):
                return "Return denied: not flying"
            if not obs.horizontal_ok:
                return "Return denied: no position estimate"
        return None

    def enter(self, mode: FlightMode, obs: Observation, in_air: bool) -> None:
        """Plan `mode` from the vehicle's state (on mode entry and on arming)."""
        here = self._here(obs)
        self._obs = obs
        self._in_air, self._from_mission, self._reached_us = in_air, False, None
        self._descending = self._touched_down = False
        if mode is FlightMode.OFFBOARD:
            self._legs, self._approach = [], None
            return
        self._psi_rad = obs.psi_rad
        after_takeoff = self._takeoff_done and self.taking_off
        self._takeoff_done = False
        if mode in HOLD_MODES:
            if after_takeoff:  # hold where the takeoff went, at its altitude
                self._hold((self.leg.target_ned_m[0], self.leg.target_ned_m[1], -self._takeoff_alt_m), obs)
            else:
                stop = stopping_point(here, (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0), self._limits(None))
                self._hold((stop[0], stop[1], here[2]), obs)
        elif mode is FlightMode.AUTO_TAKEOFF:
            self._start_takeoff(Leg(LegKind.TAKEOFF, (here[0], here[1], -self._takeoff_alt_m)), obs)
        elif mode is FlightMode.AUTO_LAND:
            stop = stopping_point(here, (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0), self._limits(None))
            self._set_plan([Leg(LegKind.LAND, (stop[0], stop[1], here[2]))], obs, fresh=True)
            self._descending = True
        elif mode is FlightMode.AUTO_RTL:
            self._set_plan(self._rtl_plan(obs), obs, fresh=True)
        elif mode is FlightMode.AUTO_MISSION:
            self._from_mission = True
            if self.mission.finished:  # flown to the end before: start again
                self.mission.restart(0)
            if in_air:
                self._legs = []
                self._next_mission_leg(obs, fresh=True)
            else:  # started on the ground: take off first
                self._start_takeoff(Leg(LegKind.TAKEOFF, (here[0], here[1], -float(self._p["MIS_TAKEOFF_ALT"]))), obs)

    def reposition(self, target_ned_m: Ned, speed_xy_m_s: float | None, psi_rad: float | None,
                   obs: Observation) -> None:
        """DO_REPOSITION (the commander is in AUTO LOITER): fly to the point, hold there."""
        self._from_mission = False
        self._set_plan([Leg(LegKind.GOTO, target_ned_m, speed_xy_m_s=speed_xy_m_s, psi_rad=psi_rad),
                        Leg(LegKind.HOLD, target_ned_m, hold_s=None, psi_rad=psi_rad)], obs, fresh=True)

    def set_mission_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT / MISSION_START: item `seq` is next (flown
        at once when the mission is being flown). False: no such item."""
        if not self.mission.set_current(seq):
            return False
        self._replan_mission()
        return True

    def _on_store_change(self, mission_type: MissionType) -> None:
        if mission_type is MissionType.MISSION:  # replaced while flown: fly the new one from its start
            self._replan_mission()

    def _replan_mission(self) -> None:
        if self._from_mission and self._in_air and self._obs is not None:
            self._legs = []
            self._next_mission_leg(self._obs)

    # ---- every control period -------------------------------------------------------------------
    def update(self, mode: FlightMode, obs: Observation, armed: bool, in_air: bool) -> list[NavEvent]:
        now = self._clock()
        dt = 0.0 if self._last_us is None else max(0.0, min(0.1, (now - self._last_us) * 1e-6))
        self._last_us, self._obs = now, obs
        events: list[NavEvent] = []
        if armed and in_air and not self._in_air and mode is not FlightMode.OFFBOARD:
            self._recapture(obs)  # liftoff: hold the point where the vehicle left the ground
        if obs.horizontal_ok != self._had_position:
            self._had_position = obs.horizontal_ok
            if armed and in_air:
                events.append(NavEvent.POSITION_REGAINED if obs.horizontal_ok else NavEvent.POSITION_LOST)
                if obs.horizontal_ok and mode is not FlightMode.OFFBOARD:
                    self._recapture(obs)
        self._in_air = in_air
        leg = self.leg
        if not armed or leg is None or mode is FlightMode.OFFBOARD or dt <= 0.0:
            return events
        limits = self._limits(leg.speed_xy_m_s)
        if self._approach is not None:
            target = self._approach_target(leg)
            self._approach.step(target, limits, dt)
        if leg.psi_rad is not None:
            step = math.radians(float(self._p["MPC_YAWRAUTO_MAX"])) * dt
            self._psi_rad = wrap_pi(self._psi_rad + max(-step, min(step, wrap_pi(leg.psi_rad - self._psi_rad))))
        if self._leg_done(leg, obs, in_air, now):
            events += self._advance(mode, obs)
        return events

    def guidance(self, mode: FlightMode, armed: bool, obs: Observation) -> Guidance:
        if not armed:
            return Guidance(GuidanceKind.IDLE, altitude_m=obs.altitude_m, psi_rad=obs.psi_rad)
        if mode is FlightMode.OFFBOARD:
            return Guidance(GuidanceKind.OFFBOARD, psi_rad=self._psi_rad)
        leg, a = self.leg, self._approach
        horizontal = None
        if a is not None and obs.horizontal_ok and self._in_air:
            horizontal = HorizontalTarget((a.p[0], a.p[1]), (a.v[0], a.v[1]), (a.a[0], a.a[1]))
        if leg is None or a is None:
            return Guidance(GuidanceKind.HOLD, altitude_m=obs.altitude_m, psi_rad=self._psi_rad)
        if leg.kind is LegKind.TAKEOFF:
            speed = float(self._p["MPC_TKO_SPEED"])
            ramp = self._ramp_start_alt_m + speed * (self._clock() - self._ramp_start_us) * 1e-6
            return Guidance(GuidanceKind.TAKEOFF, altitude_m=min(-leg.target_ned_m[2], ramp), climb_rate_m_s=speed,
                            psi_rad=self._psi_rad, horizontal=horizontal)
        if leg.kind is LegKind.LAND and self._descending:
            return Guidance(GuidanceKind.LAND, climb_rate_m_s=-float(self._p["MPC_LAND_SPEED"]), psi_rad=self._psi_rad,
                            horizontal=horizontal)
        kind = GuidanceKind.NAVIGATE if leg.kind is LegKind.GOTO else GuidanceKind.HOLD
        return Guidance(kind, altitude_m=-a.p[2], psi_rad=self._psi_rad, horizontal=horizontal,
                        altitude_rate_ff_m_s=-a.v[2])

    # ---- internals ---------------------------------------------------------------------------------
    def _here(self, obs: Observation) -> Ned:
        return float(obs.pos_ne_m[0]), float(obs.pos_ne_m[1]), -float(obs.altitude_m)

    def _limits(self, speed_xy_m_s: float | None) -> ApproachLimits:
        p = self._p
        speed = speed_xy_m_s if speed_xy_m_s is not None else (self.mission.speed_xy_m_s if self._from_mission
                                                                and self.mission.speed_xy_m_s else p["MPC_XY_CRUISE"])
        return ApproachLimits(min(float(speed), float(p["MPC_XY_VEL_MAX"])), float(p["MPC_Z_VEL_MAX_UP"]),
                              float(p["MPC_Z_VEL_MAX_DN"]), float(p["MPC_ACC_HOR"]), float(p["MPC_ACC_UP_MAX"]),
                              float(p["MPC_ACC_DOWN_MAX"]))

    def _approach_target(self, leg: Leg) -> Ned:
        a = self._approach
        t = leg.target_ned_m
        if leg.kind in (LegKind.TAKEOFF, LegKind.LAND):  # horizontal only: the altitude is the ramp's / descent's
            return t[0], t[1], a.p[2]
        return t

    def _hold(self, point: Ned, obs: Observation) -> None:
        self._legs = [Leg(LegKind.HOLD, point, hold_s=None)]
        self._approach = Approach((obs.pos_ne_m[0], obs.pos_ne_m[1], point[2]),
                                  (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0))

    def _start_takeoff(self, leg: Leg, obs: Observation) -> None:
        self._legs = [leg]
        self._ramp_start_us, self._ramp_start_alt_m = self._clock(), obs.altitude_m
        self._approach = Approach(self._here(obs), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0))

    def _set_plan(self, legs: list[Leg], obs: Observation, fresh: bool = False) -> None:
        self._legs, self._reached_us = legs, None
        if fresh or self._approach is None:
            self._approach = Approach(self._here(obs), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], -obs.climb_rate_m_s))
        if self.leg is not None and self.leg.kind is LegKind.TAKEOFF:
            self._start_takeoff(self.leg, obs)

    def _recapture(self, obs: Observation) -> None:
        """Liftoff, or the position estimate back: restart the setpoint from the estimate; a hold
        or takeoff holds where the vehicle is now."""
        leg = self.leg
        if leg is None or self._approach is None:
            return
        z = self._approach.p[2]
        if leg.kind in (LegKind.HOLD, LegKind.TAKEOFF) and leg.mission_seq is None:
            stop = stopping_point((obs.pos_ne_m[0], obs.pos_ne_m[1], z), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0),
                                  self._limits(None))
            self._legs[0] = Leg(leg.kind, (stop[0], stop[1], leg.target_ned_m[2]), leg.hold_s, psi_rad=leg.psi_rad)
        self._approach = Approach((obs.pos_ne_m[0], obs.pos_ne_m[1], z), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0))

    def _rtl_plan(self, obs: Observation) -> list[Leg]:
        home, here = self.home_ned_m, self._here(obs)
        ret_up = max(obs.altitude_m, -home[2] + float(self._p["RTL_RETURN_ALT"]))
        legs = []
        if obs.altitude_m < ret_up - float(self._p["NAV_MC_ALT_RAD"]):
            legs.append(Leg(LegKind.GOTO, (here[0], here[1], -ret_up)))
        legs += [Leg(LegKind.GOTO, (home[0], home[1], -ret_up)), Leg(LegKind.LAND, (home[0], home[1], -ret_up))]
        return legs

    def _leg_done(self, leg: Leg, obs: Observation, in_air: bool, now: int) -> bool:
        p = self._p
        if leg.kind is LegKind.TAKEOFF:
            return obs.altitude_m >= -leg.target_ned_m[2] - float(p["MIS_TKO_ACC_RAD"])
        if leg.kind is LegKind.LAND:
            if not self._descending:
                near = (not obs.horizontal_ok or self._approach is None
                        or horizontal_distance_m(self._here(obs), leg.target_ned_m) <= float(p["NAV_ACC_RAD"]))
                self._descending = near
                return False
            if in_air or self._touched_down:
                return False
            self._touched_down = True
            return True
        if self._reached_us is None:
            if leg.kind is LegKind.HOLD:
                self._reached_us = now
            else:
                accept_xy = leg.accept_xy_m if leg.accept_xy_m is not None else float(p["NAV_ACC_RAD"])
                accept_z = leg.accept_z_m if leg.accept_z_m is not None else float(p["NAV_MC_ALT_RAD"])
                here = self._here(obs)
                if (horizontal_distance_m(here, leg.target_ned_m) <= accept_xy
                        and abs(here[2] - leg.target_ned_m[2]) <= accept_z):
                    self._reached_us = now
                    if leg.hold_s is None and leg.mission_seq is not None:
                        self.mission.item_reached()
        if self._reached_us is None or leg.hold_s is None:
            return False
        return now - self._reached_us >= int(leg.hold_s * 1e6)

    def _advance(self, mode: FlightMode, obs: Observation) -> list[NavEvent]:
        leg = self._legs[0]
        if leg.kind is LegKind.LAND:  # touchdown: the land leg stays (the commander disarms)
            if self._from_mission and leg.mission_seq is not None:
                self.mission.item_done()
                return [NavEvent.MISSION_DONE] if self.mission.finished else []
            return []
        if leg.kind is LegKind.TAKEOFF:
            if not self._from_mission:
                self._takeoff_done = True
                return [NavEvent.TAKEOFF_DONE]
            if self._approach is not None:  # go on from the takeoff altitude
                a = self._approach
                a.p[2], a.v[2], a.a[2] = leg.target_ned_m[2], 0.0, 0.0
        if self._from_mission:
            if leg.mission_seq is not None:
                self.mission.item_done()
            self._legs = []
            return self._next_mission_leg(obs, previous=leg)
        self._legs.pop(0)
        self._reached_us = None
        if not self._legs:  # a plan ends holding where it went
            self._legs = [Leg(LegKind.HOLD, leg.target_ned_m, hold_s=None, psi_rad=leg.psi_rad)]
        return []

    def _next_mission_leg(self, obs: Observation, fresh: bool = False, previous: Leg | None = None) -> list[NavEvent]:
        if obs.origin is None:
            self._hold(self._here(obs), obs)
            return []
        a = self._approach
        here = (a.p[0], a.p[1], a.p[2]) if a is not None and not fresh else self._here(obs)
        frame = MissionFrame(obs.origin, self.home_ned_m, here, float(self._p["LPV_ALT_MAX"]))
        step = self.mission.step(frame)
        if step is RETURN_TO_LAUNCH:
            return [NavEvent.MISSION_RTL]
        if step is None:  # finished: hold at the last point, in AUTO MISSION
            last = previous.target_ned_m if previous is not None else here
            self._from_mission = False
            self._set_plan([Leg(LegKind.HOLD, last, hold_s=None)], obs, fresh=a is None)
            self._from_mission = True
            return [NavEvent.MISSION_DONE]
        self._set_plan([step], obs, fresh=fresh or a is None)
        return []
