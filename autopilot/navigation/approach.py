"""The setpoint of the automatic modes (hold, goto, return, mission legs): a point that moves from
where the vehicle is to a target along the straight line, with speed and acceleration limits, and
stops there (docs/control_schemes.md, "Setpoints of the automatic modes").

Pure: the state is the setpoint's position p and velocity v (NED); `step(target, limits, dt)`
advances them and returns (p, v, a) for the position loop (a as its feed-forward):

    (A1) d = target - p,  u = d / |d|
    (A2) s_max = the largest speed along u with |v_xy| <= V_xy and v_z within [-V_up, V_down];
         a_max likewise from A_xy, A_up, A_down
    (A3) s_d = min(s_max, sqrt(2 (a_max / 2) |d|), k |d|),  k = TAIL_GAIN_1_S
    (A4) v+ = v + clip(s_d u - v),  the change limited to A_xy dt (horizontal) and A_z dt (vertical)
    (A5) p+ = p + (v + v+) dt / 2,  a = (v+ - v) / dt

(A3) decelerates at half the acceleration limit, so the velocity demand it gives can always be
followed within the limit (A4) and the point never overshoots the target; the linear tail
(k |d|, from |d| = a_max / k² on, where it needs exactly a_max to follow) ends the approach
exponentially (time constant 1/k) instead of chattering around the target. Within `ARRIVED_M` of the target and slower than `ARRIVED_M_S` the point snaps onto it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

isfinite, sqrt, hypot = math.isfinite, math.sqrt, math.hypot
_ZERO = 0.0  # the one zero `advance` stores at rest (its identity tells a snapped point)

ARRIVED_M = 1e-3
ARRIVED_M_S = 1e-3
TAIL_GAIN_1_S = 1.5  # k of (A3): the last part of an approach converges with time constant 1/k


@dataclass(frozen=True, slots=True)
class ApproachLimits:
    """speed_xy_m_s : horizontal speed (MPC_XY_CRUISE, or a commanded speed);  speed_up_m_s,
    speed_down_m_s : vertical speeds (MPC_Z_VEL_MAX_UP/DN);  acc_xy_m_s2 : MPC_ACC_HOR;
    acc_up_m_s2, acc_down_m_s2 : MPC_ACC_UP_MAX, MPC_ACC_DOWN_MAX"""

    speed_xy_m_s: float = 5.0
    speed_up_m_s: float = 3.0
    speed_down_m_s: float = 1.5
    acc_xy_m_s2: float = 3.0
    acc_up_m_s2: float = 4.0
    acc_down_m_s2: float = 3.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ApproachLimits.{f.name} must be a positive finite number, got {v!r}")


@dataclass(frozen=True, slots=True)
class ApproachSample:
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    acc_ned_m_s2: tuple[float, float, float]


def _along(u_xy: float, u_z: float, lim_xy: float, lim_up: float, lim_down: float) -> float:
    """The largest magnitude along the unit direction (u_xy horizontal, u_z down) within the
    per-axis limits."""
    out = math.inf
    if u_xy > 1e-12:
        out = lim_xy / u_xy
    if u_z < -1e-12:
        out = min(out, lim_up / -u_z)
    elif u_z > 1e-12:
        out = min(out, lim_down / u_z)
    return out


class Approach:
    """The moving setpoint of the module docstring, started at `pos_ned_m` with `vel_ned_m_s`."""

    def __init__(self, pos_ned_m, vel_ned_m_s=(0.0, 0.0, 0.0)) -> None:
        p = np.asarray(pos_ned_m, dtype=float).reshape(-1)
        v = np.asarray(vel_ned_m_s, dtype=float).reshape(-1)
        if p.shape != (3,) or v.shape != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise ValueError("Approach needs finite 3-vectors for position and velocity")
        self.p = [float(x) for x in p]
        self.v = [float(x) for x in v]
        self.a = [0.0, 0.0, 0.0]

    def sample(self) -> ApproachSample:
        return ApproachSample((self.p[0], self.p[1], self.p[2]), (self.v[0], self.v[1], self.v[2]),
                              (self.a[0], self.a[1], self.a[2]))

    def distance_m(self, target) -> float:
        return math.dist(self.p, target)

    def arrived(self, target) -> bool:
        """The point sits on `target` at rest."""
        return self.distance_m(target) <= ARRIVED_M and math.hypot(*self.v) <= ARRIVED_M_S

    def step(self, target, limits: ApproachLimits, dt_s: float) -> ApproachSample:
        """Advance by `dt_s` toward `target` (NED, 3); a non-finite target or dt holds the point."""
        self.advance(target, limits, dt_s)
        return self.sample()

    def advance(self, target, limits: ApproachLimits, dt_s: float) -> None:
        """`step` without building the sample (the leg flight reads `p`, `v`, `a`): the arithmetic
        of `step_readable` in plain scalars, in the same order (min / max of two written as the
        comparisons the builtins make, so NaN and signed zeros come out the same). A point it
        snapped onto the target (the target's own floats, the stored zeros) is left as it is:
        every branch would store those very values again."""
        tx, ty, tz = target
        p, v, a = self.p, self.v, self.a
        p0, p1, p2 = p
        v0, v1, v2 = v
        if (p0 is tx and p1 is ty and p2 is tz and v0 is _ZERO and v1 is _ZERO and v2 is _ZERO and a[0] is _ZERO
                and a[1] is _ZERO and a[2] is _ZERO):
            return  # at rest on the target (snapped there): every branch below leaves these very values
        tx, ty, tz = float(tx), float(ty), float(tz)
        if not (isfinite(tx) and isfinite(ty) and isfinite(tz) and isfinite(dt_s) and dt_s > 0.0):
            self.a = [_ZERO, _ZERO, _ZERO]
            return
        d0, d1, d2 = tx - p0, ty - p1, tz - p2
        dist = sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dist <= ARRIVED_M and hypot(v0, v1, v2) <= ARRIVED_M_S:
            self.p, self.v, self.a = [tx, ty, tz], [_ZERO, _ZERO, _ZERO], [_ZERO, _ZERO, _ZERO]
            return
        if dist > 1e-12:  # (A1)-(A3)
            u0, u1, u2 = d0 / dist, d1 / dist, d2 / dist
            u_xy = hypot(u0, u1)
            s_max = _along(u_xy, u2, limits.speed_xy_m_s, limits.speed_up_m_s, limits.speed_down_m_s)
            a_max = _along(u_xy, u2, limits.acc_xy_m_s2, limits.acc_up_m_s2, limits.acc_down_m_s2)
            a_dec = 0.5 * a_max
            s_d = s_max  # min(s_max, sqrt(2 a_dec dist), k dist)
            x = sqrt(2.0 * a_dec * dist)
            if x < s_d:
                s_d = x
            x = TAIL_GAIN_1_S * dist
            if x < s_d:
                s_d = x
            vd0, vd1, vd2 = s_d * u0, s_d * u1, s_d * u2
        else:
            vd0 = vd1 = vd2 = 0.0
        # (A4): the change of velocity within the acceleration limits
        dvx, dvy = vd0 - v0, vd1 - v1
        lim_xy = limits.acc_xy_m_s2 * dt_s
        n = hypot(dvx, dvy)
        if n > lim_xy:
            dvx, dvy = dvx * lim_xy / n, dvy * lim_xy / n
        dvz = vd2 - v2
        hi = limits.acc_down_m_s2 * dt_s  # max(-A_up dt, min(A_down dt, dvz))
        dvz = dvz if dvz < hi else hi
        lo = -limits.acc_up_m_s2 * dt_s
        dvz = dvz if dvz > lo else lo
        n0, n1, n2 = v0 + dvx, v1 + dvy, v2 + dvz
        self.p = [p0 + 0.5 * (v0 + n0) * dt_s, p1 + 0.5 * (v1 + n1) * dt_s, p2 + 0.5 * (v2 + n2) * dt_s]  # (A5)
        self.a = [dvx / dt_s, dvy / dt_s, dvz / dt_s]
        self.v = [n0, n1, n2]

    def step_readable(self, target, limits: ApproachLimits, dt_s: float) -> ApproachSample:
        """`step` written the way (A1)-(A5) read: the reference `advance` is tested against."""
        tx, ty, tz = (float(x) for x in target)
        if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz) and math.isfinite(dt_s)
                and dt_s > 0.0):
            self.a = [0.0, 0.0, 0.0]
            return self.sample()
        p, v = self.p, self.v
        d = [tx - p[0], ty - p[1], tz - p[2]]
        dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if dist <= ARRIVED_M and math.hypot(*v) <= ARRIVED_M_S:
            self.p, self.v, self.a = [tx, ty, tz], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
            return self.sample()
        if dist > 1e-12:  # (A1)-(A3)
            u = [x / dist for x in d]
            u_xy = math.hypot(u[0], u[1])
            s_max = _along(u_xy, u[2], limits.speed_xy_m_s, limits.speed_up_m_s, limits.speed_down_m_s)
            a_max = _along(u_xy, u[2], limits.acc_xy_m_s2, limits.acc_up_m_s2, limits.acc_down_m_s2)
            a_dec = 0.5 * a_max
            s_d = min(s_max, math.sqrt(2.0 * a_dec * dist), TAIL_GAIN_1_S * dist)
            v_d = [s_d * x for x in u]
        else:
            v_d = [0.0, 0.0, 0.0]
        # (A4): the change of velocity within the acceleration limits
        dvx, dvy = v_d[0] - v[0], v_d[1] - v[1]
        lim_xy = limits.acc_xy_m_s2 * dt_s
        n = math.hypot(dvx, dvy)
        if n > lim_xy:
            dvx, dvy = dvx * lim_xy / n, dvy * lim_xy / n
        dvz = v_d[2] - v[2]
        dvz = max(-limits.acc_up_m_s2 * dt_s, min(limits.acc_down_m_s2 * dt_s, dvz))
        v_new = [v[0] + dvx, v[1] + dvy, v[2] + dvz]
        self.p = [p[i] + 0.5 * (v[i] + v_new[i]) * dt_s for i in range(3)]  # (A5)
        self.a = [dvx / dt_s, dvy / dt_s, dvz / dt_s]
        self.v = v_new
        return self.sample()


def stopping_point(pos_ned_m, vel_ned_m_s, limits: ApproachLimits) -> tuple[float, float, float]:
    """Where a point at `pos_ned_m` moving at `vel_ned_m_s` comes to rest braking at half the
    acceleration limits (the deceleration of (A3)): p + v |v| / (2 a), per horizontal pair and
    vertical axis. The hold of a mode entered in motion is placed there (PX4 brakes, then holds)."""
    p = [float(x) for x in pos_ned_m]
    v = [float(x) for x in vel_ned_m_s]
    sp = math.hypot(v[0], v[1])
    out = list(p)
    if sp > 0.0:
        k = sp / (2.0 * 0.5 * limits.acc_xy_m_s2)
        out[0] += v[0] * k
        out[1] += v[1] * k
    a_z = limits.acc_up_m_s2 if v[2] > 0 else limits.acc_down_m_s2  # braking a descent pushes up
    out[2] += v[2] * abs(v[2]) / (2.0 * 0.5 * a_z)
    return out[0], out[1], out[2]
