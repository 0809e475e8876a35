"""The navigator: what each flight mode asks of the loops (PX4's `navigator` and flight tasks). The
commander decides the mode; the navigator turns the mode into a plan of legs (hold, goto, takeoff,
land; `autopilot.navigation.legs`) that `autopilot.navigation.leg_flight` flies, sequences the
mission's items, and answers `guidance()` (docs/mavlink.md, "Modes").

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
from typing import Callable, Mapping

from autopilot.commander.types import Guidance, GuidanceKind, Observation
from autopilot.navigation.approach import ApproachLimits, stopping_point
from autopilot.navigation.leg_flight import LegFlight, LegProgress, here_ned
from autopilot.navigation.legs import Leg, LegKind, Ned, rtl_plan
from autopilot.params.derived import DerivedParams
from autopilot.navigation.mission import MissionStore, MissionType
from autopilot.navigation.mission_runner import RETURN_TO_LAUNCH, MissionFrame, MissionRunner
from px4.modes import FlightMode

HOLD_MODES = frozenset({FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.AUTO_LOITER})
PLAN_MODES = frozenset({FlightMode.AUTO_RTL, FlightMode.AUTO_MISSION})  # need a position to go on
_OFFBOARD = FlightMode.OFFBOARD  # read every period: a global is cheaper than the enum's attribute
_REACHED, _DONE = LegProgress.REACHED, LegProgress.DONE
_TAKEOFF, _LAND = LegKind.TAKEOFF, LegKind.LAND


class NavEvent(enum.Enum):
    TAKEOFF_DONE = "takeoff done"
    POSITION_LOST = "horizontal position lost"
    POSITION_REGAINED = "horizontal position regained"
    MISSION_RTL = "mission: return to launch"
    MISSION_DONE = "mission finished"


class Navigator:
    """Plans the legs of the current mode (module docstring).

    Parameters read: MIS_TAKEOFF_ALT, MPC_XY_CRUISE, MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP, MPC_Z_VEL_MAX_DN,
    MPC_ACC_HOR, MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX, RTL_RETURN_ALT, NAV_MC_ALT_RAD, LPV_ALT_MAX (and the
    leg flight's: MPC_TKO_SPEED, MIS_TKO_ACC_RAD, MPC_LAND_SPEED, NAV_ACC_RAD, MPC_YAWRAUTO_MAX).
    """

    def __init__(self, clock: Callable[[], int], params: Mapping[str, float], store: MissionStore) -> None:
        self._clock = clock
        self._p = params
        self.store = store
        self.mission = MissionRunner(store)
        self.flight = LegFlight(clock, params)
        self.home_ned_m: Ned = (0.0, 0.0, 0.0)
        self._from_mission = False
        self._takeoff_alt_m = float(params["MIS_TAKEOFF_ALT"])
        self._takeoff_done = False
        self._last_us: int | None = None
        self._had_position = False
        self._in_air = False
        self._obs: Observation | None = None
        store.on_change(self._on_store_change)  # after the runner's own listener
        self._limits_by_speed = DerivedParams(params, lambda _p: {})  # a new dict after every parameter change

    # ---- what the commander asks --------------------------------------------------------------
    @property
    def leg(self) -> Leg | None:
        return self.flight.leg

    @property
    def taking_off(self) -> bool:
        legs = self.flight.legs
        return bool(legs) and legs[0].kind is _TAKEOFF

    @property
    def landing(self) -> bool:
        legs = self.flight.legs
        return bool(legs) and legs[0].kind is _LAND and self.flight.descending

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
        f, here = self.flight, here_ned(obs)
        self._obs, self._in_air, self._from_mission = obs, in_air, False
        f.reset_phase()
        if mode is FlightMode.OFFBOARD:
            f.clear()
            return
        f.psi_rad = obs.psi_rad
        after_takeoff = self._takeoff_done and self.taking_off
        self._takeoff_done = False
        stop = stopping_point(here, (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0), self._limits(None))
        if mode in HOLD_MODES:
            if after_takeoff:  # hold where the takeoff went, at its altitude
                f.hold((self.leg.target_ned_m[0], self.leg.target_ned_m[1], -self._takeoff_alt_m), obs)
            else:
                f.hold((stop[0], stop[1], here[2]), obs)
        elif mode is FlightMode.AUTO_TAKEOFF:
            f.start_takeoff(Leg(LegKind.TAKEOFF, (here[0], here[1], -self._takeoff_alt_m)), obs)
        elif mode is FlightMode.AUTO_LAND:
            f.set_plan([Leg(LegKind.LAND, (stop[0], stop[1], here[2]))], obs, fresh=True)
            f.descending = True
        elif mode is FlightMode.AUTO_RTL:
            f.set_plan(rtl_plan(self.home_ned_m, here, float(self._p["RTL_RETURN_ALT"]), float(self._p["NAV_MC_ALT_RAD"])),
                       obs, fresh=True)
        elif mode is FlightMode.AUTO_MISSION:
            self._from_mission = True
            if self.mission.finished:  # flown to the end before: start again
                self.mission.restart(0)
            if in_air:
                self._next_mission_leg(obs, fresh=True)
            else:  # started on the ground: take off first
                f.start_takeoff(Leg(LegKind.TAKEOFF, (here[0], here[1], -float(self._p["MIS_TAKEOFF_ALT"]))), obs)

    def reposition(self, target_ned_m: Ned, speed_xy_m_s: float | None, psi_rad: float | None,
                   obs: Observation) -> None:
        """DO_REPOSITION (the commander is in AUTO LOITER): fly to the point, hold there."""
        self._from_mission = False
        self.flight.set_plan([Leg(LegKind.GOTO, target_ned_m, speed_xy_m_s=speed_xy_m_s, psi_rad=psi_rad),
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
            self._next_mission_leg(self._obs)

    # ---- every control period -------------------------------------------------------------------
    def update(self, mode: FlightMode, obs: Observation, armed: bool, in_air: bool) -> list[NavEvent]:
        now = self._clock()
        last = self._last_us
        if last is None:
            dt = 0.0
        else:  # max(0, min(0.1, elapsed)) as the builtins compare
            dt = (now - last) * 1e-6
            dt = dt if dt < 0.1 else 0.1
            dt = dt if dt > 0.0 else 0.0
        self._last_us, self._obs = now, obs
        events: list[NavEvent] = []
        offboard = mode is _OFFBOARD
        flight = self.flight
        if armed and in_air and not self._in_air and not offboard:
            flight.recapture(obs, self._limits(None))  # liftoff: hold where the vehicle left the ground
        horizontal_ok = obs.horizontal_ok
        if horizontal_ok != self._had_position:
            self._had_position = horizontal_ok
            if armed and in_air:
                events.append(NavEvent.POSITION_REGAINED if horizontal_ok else NavEvent.POSITION_LOST)
                if horizontal_ok and not offboard:
                    flight.recapture(obs, self._limits(None))
        self._in_air = in_air
        legs = flight.legs
        if not armed or not legs or offboard or dt <= 0.0:
            return events
        leg = legs[0]
        progress = flight.step(obs, in_air, dt, self._limits(leg.speed_xy_m_s))
        if progress is _REACHED and leg.mission_seq is not None:
            self.mission.item_reached()
        elif progress is _DONE:
            events += self._advance(leg, obs)
        return events

    def guidance(self, mode: FlightMode, armed: bool, obs: Observation) -> Guidance:
        if not armed:
            return Guidance(GuidanceKind.IDLE, altitude_m=obs.altitude_m, psi_rad=obs.psi_rad)
        if mode is _OFFBOARD:
            return Guidance(GuidanceKind.OFFBOARD, psi_rad=self.flight.psi_rad)
        return self.flight.guidance(obs, self._in_air)

    # ---- internals ---------------------------------------------------------------------------------
    def _limits(self, speed_xy_m_s: float | None) -> ApproachLimits:
        """The approach limits for a leg's speed (None: the mission's or MPC_XY_CRUISE), kept per
        speed until a parameter changes (`autopilot.params.derived`; a plain mapping: built on
        every call)."""
        p = self._p
        speed = speed_xy_m_s if speed_xy_m_s is not None else (self.mission.speed_xy_m_s if self._from_mission
                                                                and self.mission.speed_xy_m_s else p["MPC_XY_CRUISE"])
        cache = self._limits_by_speed()
        limits = cache.get(speed)
        if limits is None:
            limits = self._build_limits(speed)
            if len(cache) < 64:  # commanded speeds are few; bound the memory anyway
                cache[speed] = limits
        return limits

    def _build_limits(self, speed: float) -> ApproachLimits:
        p = self._p
        return ApproachLimits(min(float(speed), float(p["MPC_XY_VEL_MAX"])), float(p["MPC_Z_VEL_MAX_UP"]),
                              float(p["MPC_Z_VEL_MAX_DN"]), float(p["MPC_ACC_HOR"]), float(p["MPC_ACC_UP_MAX"]),
                              float(p["MPC_ACC_DOWN_MAX"]))

    def _advance(self, leg: Leg, obs: Observation) -> list[NavEvent]:
        if leg.kind is LegKind.LAND:  # touchdown: the land leg stays (the commander disarms)
            if self._from_mission and leg.mission_seq is not None:
                self.mission.item_done()
                return [NavEvent.MISSION_DONE] if self.mission.finished else []
            return []
        if leg.kind is LegKind.TAKEOFF:
            if not self._from_mission:
                self._takeoff_done = True
                return [NavEvent.TAKEOFF_DONE]
            self.flight.end_takeoff(leg)
        if self._from_mission:
            if leg.mission_seq is not None:
                self.mission.item_done()
            return self._next_mission_leg(obs, previous=leg)
        self.flight.pop()
        return []

    def _next_mission_leg(self, obs: Observation, fresh: bool = False, previous: Leg | None = None) -> list[NavEvent]:
        f = self.flight
        if obs.origin is None:
            f.hold(here_ned(obs), obs)
            return []
        a = f.approach
        here = (a.p[0], a.p[1], a.p[2]) if a is not None and not fresh else here_ned(obs)
        step = self.mission.step(MissionFrame(obs.origin, self.home_ned_m, here, float(self._p["LPV_ALT_MAX"])))
        if step is RETURN_TO_LAUNCH:
            return [NavEvent.MISSION_RTL]
        if step is None:  # finished: hold at the last point, in AUTO MISSION
            f.set_plan([Leg(LegKind.HOLD, previous.target_ned_m if previous is not None else here, hold_s=None)], obs,
                       fresh=a is None)
            return [NavEvent.MISSION_DONE]
        f.set_plan([step], obs, fresh=fresh or a is None)
        return []
