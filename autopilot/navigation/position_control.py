"""The horizontal position loop: position and velocity (NED, from the estimate) to an acceleration
demand, and that demand to the roll and pitch the LPV attitude/altitude loop is given
(docs/control_schemes.md, "Horizontal position loop"). PX4's multicopter position controller sits
outside its attitude controller in the same way.

Pure: values in, values out; the only state is the velocity integrator and the derivative filter.
Every control period, per horizontal axis pair (north, east):

    (H1) v_sp = v_ff + K_p (p_sp - p),        |v_sp| <= MPC_XY_VEL_MAX (norm, direction kept)
    (H2) e_v  = v_sp - v
    (H3) a    = a_ff + K_v e_v + I - K_d dv_f,  dv_f = the velocity estimate's derivative through a
              first-order low-pass at MPC_VELD_LP
    (H4) |a| <= G tan(tilt_max),  G = g + a_up  (the tilt bound, exact: see H7)
    (H5) I   += K_i e_v dt, except while (H4) clips and e_v points along a (conditional integration);
              |I| <= G tan(tilt_max)
    (H6) heading frame: a_f = cos(psi) a_n + sin(psi) a_e,  a_r = -sin(psi) a_n + cos(psi) a_e
    (H7) theta = atan2(-a_f, G),  phi = atan2(a_r cos(theta), G)

(H7) is the exact inverse for ZYX Euler angles: the LPV loop holds the vertical thrust component at
m G (its feed-forward T = m (z'' + g) / (cos(phi) cos(theta))), and the thrust direction -R e3 then
gives a_f = -G tan(theta), a_r = G tan(phi) / cos(theta); the total tilt obeys tan(tilt) = |a| / G,
so (H4) bounds it exactly. Without a position only (H2)-(H7) run (velocity control); with an
acceleration only, a = a_ff (open loop, integrator held).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.navigation.types import HorizontalTarget, PositionGains, PositionLimits, Vec2


@dataclass(frozen=True, slots=True)
class HorizontalCommand:
    """One step's result: the attitude for the LPV loop and what the loop demanded.

    phi_rad, theta_rad : ZYX roll and pitch setpoints;  acc_ne_m_s2 : acceleration demand after
    (H4);  vel_sp_ne_m_s : velocity demand (None without position or velocity control);
    saturated : (H4) clipped this step
    """

    phi_rad: float
    theta_rad: float
    acc_ne_m_s2: Vec2
    vel_sp_ne_m_s: Vec2 | None
    saturated: bool


def _clip_norm(x: float, y: float, limit: float) -> tuple[float, float, bool]:
    n = math.hypot(x, y)
    if n <= limit:
        return x, y, False
    s = limit / n
    return x * s, y * s, True


def tilt_from_acceleration(acc_n_m_s2: float, acc_e_m_s2: float, psi_rad: float,
                           vertical_m_s2: float) -> tuple[float, float]:
    """(H6)-(H7): the ZYX roll and pitch [rad] that give the horizontal acceleration (north, east)
    at heading `psi_rad` when the vertical thrust component is m `vertical_m_s2` (g + a_up)."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    a_f = c * acc_n_m_s2 + s * acc_e_m_s2
    a_r = -s * acc_n_m_s2 + c * acc_e_m_s2
    theta = math.atan2(-a_f, vertical_m_s2)
    phi = math.atan2(a_r * math.cos(theta), vertical_m_s2)
    return phi, theta


def acceleration_from_tilt(phi_rad: float, theta_rad: float, psi_rad: float,
                           vertical_m_s2: float) -> tuple[float, float]:
    """The inverse of `tilt_from_acceleration`: the horizontal acceleration (north, east) [m/s²]
    that roll, pitch and heading give with vertical thrust component m `vertical_m_s2`."""
    a_f = -vertical_m_s2 * math.tan(theta_rad)
    a_r = vertical_m_s2 * math.tan(phi_rad) / math.cos(theta_rad)
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    return c * a_f - s * a_r, s * a_f + c * a_r


class PositionController:
    """The cascade of the module docstring (PX4's `PositionControl`, horizontal part).

    Parameters
    ----------
    gravity_m_s2 : g of the vehicle model
    """

    def __init__(self, gravity_m_s2: float = 9.81) -> None:
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 > 0):
            raise ValueError(f"gravity_m_s2 must be positive, got {gravity_m_s2!r}")
        self.gravity_m_s2 = float(gravity_m_s2)
        self.reset()

    def reset(self) -> None:
        """Forget the integrator and the derivative filter (on arming, landing, loss of position)."""
        self.integral_ne_m_s2: list[float] = [0.0, 0.0]
        self._vel_prev: tuple[float, float] | None = None
        self._dv_f = [0.0, 0.0]

    def update(self, pos_ne_m: Vec2, vel_ne_m_s: Vec2, psi_rad: float, target: HorizontalTarget,
               gains: PositionGains, limits: PositionLimits, dt_s: float,
               acc_up_m_s2: float = 0.0) -> HorizontalCommand | None:
        """One control period. Returns None (and changes nothing) for non-finite input: the caller
        then flies level (the loop never raises on bad values).

        pos_ne_m, vel_ne_m_s : the estimate (north, east);  psi_rad : heading to fly at;
        target : what to follow;  dt_s : control period [s];  acc_up_m_s2 : the vertical
        acceleration the altitude channel is asked for (enters G)

        The control step's form of `update_readable` (same arithmetic in the same order; the input
        check is one sum, with the element-wise check when the sum is not finite, and the filter
        loop is unrolled); `tests/navigation/test_position_control.py` holds them equal.
        """
        if len(pos_ne_m) == 2 and len(vel_ne_m_s) == 2:
            pn, pe = pos_ne_m
            vn, ve = vel_ne_m_s
            total = pn + pe + vn + ve + psi_rad + dt_s + acc_up_m_s2
            finite = math.isfinite(total) or all(math.isfinite(v) for v in (pn, pe, vn, ve, psi_rad, dt_s,
                                                                             acc_up_m_s2))
        else:
            finite = all(math.isfinite(v) for v in (*pos_ne_m, *vel_ne_m_s, psi_rad, dt_s, acc_up_m_s2))
        if not (finite and dt_s > 0 and target.finite()):
            return None
        g = self.gravity_m_s2
        g_eff = max(g + acc_up_m_s2, 0.5 * g)
        a_max = g_eff * math.tan(limits.tilt_max_rad)
        vn, ve = float(vel_ne_m_s[0]), float(vel_ne_m_s[1])
        # velocity derivative through the first-order low-pass (H3)
        prev = self._vel_prev
        if prev is None:
            prev = (vn, ve)
        alpha = 1.0 - math.exp(-2.0 * math.pi * gains.veld_lp_hz * dt_s)
        dv = self._dv_f
        dv[0] += alpha * ((vn - prev[0]) / dt_s - dv[0])
        dv[1] += alpha * ((ve - prev[1]) / dt_s - dv[1])
        self._vel_prev = (vn, ve)

        a_ff = target.acc_ne_m_s2 or (0.0, 0.0)
        vel_sp: Vec2 | None = None
        pos_sp, vel_tgt = target.pos_ne_m, target.vel_ne_m_s
        if pos_sp is not None:  # (H1)
            v_ff = vel_tgt or (0.0, 0.0)
            kp = gains.xy_p_1_s
            vx = v_ff[0] + kp * (pos_sp[0] - float(pos_ne_m[0]))
            vy = v_ff[1] + kp * (pos_sp[1] - float(pos_ne_m[1]))
            vx, vy, _ = _clip_norm(vx, vy, limits.vel_max_m_s)
            vel_sp = (vx, vy)
        elif vel_tgt is not None:
            vx, vy, _ = _clip_norm(vel_tgt[0], vel_tgt[1], limits.vel_max_m_s)
            vel_sp = (vx, vy)

        if vel_sp is None:  # acceleration only: open loop
            ax, ay, sat = _clip_norm(a_ff[0], a_ff[1], a_max)
        else:
            ex, ey = vel_sp[0] - vn, vel_sp[1] - ve  # (H2)
            I = self.integral_ne_m_s2
            kv, kd = gains.vel_p_1_s, gains.vel_d_s
            ux = a_ff[0] + kv * ex + I[0] - kd * dv[0]  # (H3)
            uy = a_ff[1] + kv * ey + I[1] - kd * dv[1]
            ax, ay, sat = _clip_norm(ux, uy, a_max)  # (H4)
            if not (sat and ex * ux + ey * uy > 0.0):  # (H5)
                ki = gains.vel_i_1_s2
                I[0] += ki * ex * dt_s
                I[1] += ki * ey * dt_s
                I[0], I[1], _ = _clip_norm(I[0], I[1], a_max)
        phi, theta = tilt_from_acceleration(ax, ay, psi_rad, g_eff)  # (H6)-(H7)
        return HorizontalCommand(phi, theta, (ax, ay), vel_sp, sat)

    def update_readable(self, pos_ne_m: Vec2, vel_ne_m_s: Vec2, psi_rad: float, target: HorizontalTarget,
                        gains: PositionGains, limits: PositionLimits, dt_s: float,
                        acc_up_m_s2: float = 0.0) -> HorizontalCommand | None:
        """`update` written the way (H1)-(H7) read: the reference it is tested against."""
        values = (*pos_ne_m, *vel_ne_m_s, psi_rad, dt_s, acc_up_m_s2)
        if not (all(math.isfinite(v) for v in values) and dt_s > 0 and target.finite_readable()):
            return None
        g_eff = max(self.gravity_m_s2 + acc_up_m_s2, 0.5 * self.gravity_m_s2)
        a_max = g_eff * math.tan(limits.tilt_max_rad)
        vn, ve = float(vel_ne_m_s[0]), float(vel_ne_m_s[1])
        # velocity derivative through the first-order low-pass (H3)
        if self._vel_prev is None:
            self._vel_prev = (vn, ve)
        alpha = 1.0 - math.exp(-2.0 * math.pi * gains.veld_lp_hz * dt_s)
        for i, v in enumerate((vn, ve)):
            self._dv_f[i] += alpha * ((v - self._vel_prev[i]) / dt_s - self._dv_f[i])
        self._vel_prev = (vn, ve)

        a_ff = target.acc_ne_m_s2 or (0.0, 0.0)
        vel_sp: Vec2 | None = None
        if target.pos_ne_m is not None:  # (H1)
            v_ff = target.vel_ne_m_s or (0.0, 0.0)
            vx = v_ff[0] + gains.xy_p_1_s * (target.pos_ne_m[0] - float(pos_ne_m[0]))
            vy = v_ff[1] + gains.xy_p_1_s * (target.pos_ne_m[1] - float(pos_ne_m[1]))
            vx, vy, _ = _clip_norm(vx, vy, limits.vel_max_m_s)
            vel_sp = (vx, vy)
        elif target.vel_ne_m_s is not None:
            vx, vy, _ = _clip_norm(target.vel_ne_m_s[0], target.vel_ne_m_s[1], limits.vel_max_m_s)
            vel_sp = (vx, vy)

        if vel_sp is None:  # acceleration only: open loop
            ax, ay, sat = _clip_norm(a_ff[0], a_ff[1], a_max)
        else:
            ex, ey = vel_sp[0] - vn, vel_sp[1] - ve  # (H2)
            I = self.integral_ne_m_s2
            ux = a_ff[0] + gains.vel_p_1_s * ex + I[0] - gains.vel_d_s * self._dv_f[0]  # (H3)
            uy = a_ff[1] + gains.vel_p_1_s * ey + I[1] - gains.vel_d_s * self._dv_f[1]
            ax, ay, sat = _clip_norm(ux, uy, a_max)  # (H4)
            if not (sat and ex * ux + ey * uy > 0.0):  # (H5)
                I[0] += gains.vel_i_1_s2 * ex * dt_s
                I[1] += gains.vel_i_1_s2 * ey * dt_s
                I[0], I[1], _ = _clip_norm(I[0], I[1], a_max)
        phi, theta = tilt_from_acceleration(ax, ay, psi_rad, g_eff)  # (H6)-(H7)
        return HorizontalCommand(phi, theta, (ax, ay), vel_sp, sat)
