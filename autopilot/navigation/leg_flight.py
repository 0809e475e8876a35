"""Flying a plan of legs (PX4's flight tasks): the moving setpoint (`approach`), the holds' timers,
the takeoff ramp, the landing's two phases (over the point, then down), the heading ramp, and the
guidance of the leg being flown. The navigator decides the plan; this module flies it.

| leg | guidance |
| --- | --- |
| HOLD, GOTO | altitude and its rate from the setpoint's height; position, velocity, acceleration from the setpoint |
| TAKEOFF | altitude ramp at MPC_TKO_SPEED to the leg's altitude (from where the climb started); north/east held |
| LAND | over the point at the setpoint's altitude until within NAV_ACC_RAD, then down at MPC_LAND_SPEED |

Horizontal targets go out only with the estimate's horizontal position and in the air. Pure:
vehicle time from the injected clock, parameters by PX4 name.
"""
from __future__ import annotations

import enum
import math
from typing import Callable, Mapping

from autopilot.commander.types import Guidance, GuidanceKind, Observation
from autopilot.navigation.approach import Approach, ApproachLimits, stopping_point
from autopilot.navigation.legs import Leg, LegKind, Ned, horizontal_distance_m
from autopilot.navigation.types import HorizontalTarget


class LegProgress(enum.Enum):
    FLYING = "flying"
    REACHED = "reached"  # the point of a leg without end (hold for ever) is reached, once
    DONE = "done"  # the leg is over


# enum members as module constants: read every period, a global is cheaper than the class attribute
_HOLD, _GOTO, _TAKEOFF, _LAND = LegKind.HOLD, LegKind.GOTO, LegKind.TAKEOFF, LegKind.LAND
_FLYING, _REACHED, _DONE = LegProgress.FLYING, LegProgress.REACHED, LegProgress.DONE
_G_HOLD, _G_NAVIGATE = GuidanceKind.HOLD, GuidanceKind.NAVIGATE
_G_TAKEOFF, _G_LAND = GuidanceKind.TAKEOFF, GuidanceKind.LAND


_PI, _TAU = math.pi, 2.0 * math.pi  # wrap_pi's constants


def here_ned(obs: Observation) -> Ned:
    return float(obs.pos_ne_m[0]), float(obs.pos_ne_m[1]), -float(obs.altitude_m)


class LegFlight:
    """The current plan and its moving setpoint (module docstring)."""

    def __init__(self, clock: Callable[[], int], params: Mapping[str, float]) -> None:
        self._clock = clock
        self._p = params
        self.legs: list[Leg] = []
        self.approach: Approach | None = None
        self.psi_rad = 0.0  # the heading flown (ramps toward a leg's heading)
        self._ramp_start_us = 0
        self._ramp_start_alt_m = 0.0
        self._reached_us: int | None = None
        self.descending = False
        self._touched_down = False
        self._hold_guidance: tuple | None = None  # (the objects it was built from..., the Guidance)

    @property
    def leg(self) -> Leg | None:
        return self.legs[0] if self.legs else None

    # ---- plans --------------------------------------------------------------------------------
    def clear(self) -> None:
        self.legs, self.approach = [], None

    def reset_phase(self) -> None:
        self._reached_us, self.descending, self._touched_down = None, False, False

    def hold(self, point: Ned, obs: Observation) -> None:
        """HOLD at `point` for ever, the setpoint starting where the vehicle is (its height fixed)."""
        self.legs = [Leg(LegKind.HOLD, point, hold_s=None)]
        self.approach = Approach((obs.pos_ne_m[0], obs.pos_ne_m[1], point[2]), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0))

    def start_takeoff(self, leg: Leg, obs: Observation) -> None:
        self.legs = [leg]
        self._ramp_start_us, self._ramp_start_alt_m = self._clock(), obs.altitude_m
        self.approach = Approach(here_ned(obs), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0))

    def set_plan(self, legs: list[Leg], obs: Observation, fresh: bool = False) -> None:
        """Fly `legs`; the setpoint restarts from the estimate when `fresh` (else it goes on)."""
        self.legs, self._reached_us = legs, None
        if fresh or self.approach is None:
            self.approach = Approach(here_ned(obs), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], -obs.climb_rate_m_s))
        if self.leg is not None and self.leg.kind is LegKind.TAKEOFF:
            self.start_takeoff(self.leg, obs)

    def recapture(self, obs: Observation, limits: ApproachLimits) -> None:
        """Liftoff, or the position estimate back: the setpoint restarts from the estimate; a hold
        or takeoff outside a mission holds where the vehicle comes to rest."""
        leg = self.leg
        if leg is None or self.approach is None:
            return
        z = self.approach.p[2]
        if leg.kind in (LegKind.HOLD, LegKind.TAKEOFF) and leg.mission_seq is None:
            stop = stopping_point((obs.pos_ne_m[0], obs.pos_ne_m[1], z), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0),
                                  limits)
            self.legs[0] = Leg(leg.kind, (stop[0], stop[1], leg.target_ned_m[2]), leg.hold_s, psi_rad=leg.psi_rad)
        self.approach = Approach((obs.pos_ne_m[0], obs.pos_ne_m[1], z), (obs.vel_ne_m_s[0], obs.vel_ne_m_s[1], 0.0))

    def end_takeoff(self, leg: Leg) -> None:
        """A takeoff leg is over: the setpoint goes on from its altitude, at rest vertically."""
        if self.approach is not None:
            a = self.approach
            a.p[2], a.v[2], a.a[2] = leg.target_ned_m[2], 0.0, 0.0

    def pop(self) -> Leg:
        """The current leg is over: on to the next; a plan ends holding where it went."""
        leg = self.legs.pop(0)
        self._reached_us = None
        if not self.legs:
            self.legs = [Leg(LegKind.HOLD, leg.target_ned_m, hold_s=None, psi_rad=leg.psi_rad)]
        return leg

    # ---- every control period -------------------------------------------------------------------
    def step(self, obs: Observation, in_air: bool, dt_s: float, limits: ApproachLimits) -> LegProgress:
        legs = self.legs
        if not legs:
            return _FLYING
        leg = legs[0]
        a = self.approach
        if a is not None:
            t, kind = leg.target_ned_m, leg.kind
            if kind is _TAKEOFF or kind is _LAND:  # their altitude is the ramp's / descent's
                a.advance((t[0], t[1], a.p[2]), limits, dt_s)
            else:
                a.advance(t, limits, dt_s)
        if leg.psi_rad is not None:  # wrap_pi(psi + max(-turn, min(turn, wrap_pi(leg.psi - psi)))), inlined
            turn = math.radians(float(self._p["MPC_YAWRAUTO_MAX"])) * dt_s
            psi = self.psi_rad
            e = (leg.psi_rad - psi + _PI) % _TAU - _PI
            e = e if e < turn else turn
            lo = -turn
            e = e if e > lo else lo
            self.psi_rad = (psi + e + _PI) % _TAU - _PI
        return self._progress(leg, obs, in_air, self._clock())

    def _progress(self, leg: Leg, obs: Observation, in_air: bool, now: int) -> LegProgress:
        p, kind = self._p, leg.kind
        if kind is _TAKEOFF:
            done = obs.altitude_m >= -leg.target_ned_m[2] - float(p["MIS_TKO_ACC_RAD"])
            return _DONE if done else _FLYING
        if kind is _LAND:
            if not self.descending:
                self.descending = (not obs.horizontal_ok or self.approach is None
                                   or horizontal_distance_m(here_ned(obs), leg.target_ned_m) <= float(p["NAV_ACC_RAD"]))
                return _FLYING
            if in_air or self._touched_down:
                return _FLYING
            self._touched_down = True
            return _DONE
        if self._reached_us is None:
            if kind is _HOLD or self._within_acceptance(leg, obs, float(p["NAV_ACC_RAD"]), float(p["NAV_MC_ALT_RAD"])):
                self._reached_us = now
                if leg.hold_s is None and kind is _GOTO:
                    return _REACHED
        if self._reached_us is None or leg.hold_s is None:
            return _FLYING
        return _DONE if now - self._reached_us >= int(leg.hold_s * 1e6) else _FLYING

    @staticmethod
    def _within_acceptance(leg: Leg, obs: Observation, accept_xy_m: float, accept_z_m: float) -> bool:
        """`within_acceptance(leg, here_ned(obs), accept_xy_m, accept_z_m)` without the tuple."""
        pos, t = obs.pos_ne_m, leg.target_ned_m
        xy = leg.accept_xy_m if leg.accept_xy_m is not None else accept_xy_m
        z = leg.accept_z_m if leg.accept_z_m is not None else accept_z_m
        return (math.hypot(float(pos[0]) - t[0], float(pos[1]) - t[1]) <= xy
                and abs(-float(obs.altitude_m) - t[2]) <= z)

    def guidance(self, obs: Observation, in_air: bool) -> Guidance:
        legs, a = self.legs, self.approach
        if not legs or a is None:
            return Guidance(_G_HOLD, altitude_m=obs.altitude_m, psi_rad=self.psi_rad)
        leg = legs[0]
        kind = leg.kind
        if kind is _TAKEOFF or (kind is _LAND and self.descending):
            return self._vertical_guidance(leg, kind, a, obs, in_air)
        # HOLD, GOTO, LAND before its descent: the last guidance again when it was built from the
        # same objects (`is`: the same values to the bit; a hold at rest on its point builds none)
        p, v, acc, psi = a.p, a.v, a.a, self.psi_rad
        p0, p1, p2, v0, v1, v2, c0, c1 = p[0], p[1], p[2], v[0], v[1], v[2], acc[0], acc[1]
        horizontal_on = obs.horizontal_ok and in_air
        k = self._hold_guidance
        if (k is not None and k[0] is leg and k[1] is p0 and k[2] is p1 and k[3] is p2 and k[4] is v0
                and k[5] is v1 and k[6] is v2 and k[7] is c0 and k[8] is c1 and k[9] is psi and k[10] is horizontal_on):
            return k[11]
        horizontal = HorizontalTarget((p0, p1), (v0, v1), (c0, c1)) if horizontal_on else None
        # Guidance(kind, altitude_m, climb_rate_m_s, psi_rad, horizontal, altitude_rate_ff_m_s)
        g = Guidance(_G_NAVIGATE if kind is _GOTO else _G_HOLD, -p2, 0.0, psi, horizontal, -v2)
        self._hold_guidance = (leg, p0, p1, p2, v0, v1, v2, c0, c1, psi, horizontal_on, g)
        return g

    def _vertical_guidance(self, leg: Leg, kind: LegKind, a: Approach, obs: Observation, in_air: bool) -> Guidance:
        """TAKEOFF (the altitude ramp) and the descent of a LAND."""
        horizontal = None
        if obs.horizontal_ok and in_air:
            p, v, acc = a.p, a.v, a.a
            horizontal = HorizontalTarget((p[0], p[1]), (v[0], v[1]), (acc[0], acc[1]))
        if kind is _TAKEOFF:
            speed = float(self._p["MPC_TKO_SPEED"])
            ramp = self._ramp_start_alt_m + speed * (self._clock() - self._ramp_start_us) * 1e-6
            return Guidance(_G_TAKEOFF, altitude_m=min(-leg.target_ned_m[2], ramp), climb_rate_m_s=speed,
                            psi_rad=self.psi_rad, horizontal=horizontal)
        return Guidance(_G_LAND, climb_rate_m_s=-float(self._p["MPC_LAND_SPEED"]), psi_rad=self.psi_rad,
                        horizontal=horizontal)
