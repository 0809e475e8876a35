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
import struct
from dataclasses import dataclass

import numpy as np

from autopilot.control import fast_position as fp
from autopilot.frozen_init import fast_slots_init
from autopilot.navigation.types import HorizontalTarget, PositionGains, PositionLimits, Vec2

_NAN2 = (math.nan, math.nan)
_NAN = math.nan
# the compiled step's input and output in one C call each (native float64, as the buffer)
_PACK_INPUT = struct.Struct(f"{fp.N_INPUT}d")
_UNPACK_OUTPUT = struct.Struct(f"{fp.B_LEN - fp.O_OK}d")
_OUTPUT_OFFSET = fp.O_OK * 8


def _flag_and_pair(pair) -> tuple[float, float, float]:
    """A target's optional (north, east) pair as the kernel's inputs: (1, n, e), or (0, nan, nan)
    when absent; TypeError for anything but a 2-tuple (the caller then takes the readable way)."""
    if pair is None:
        return 0.0, _NAN, _NAN
    if type(pair) is not tuple or len(pair) != 2:
        raise TypeError
    return 1.0, pair[0], pair[1]


class _ListSlot:
    """A 2-list attribute stored at `_B[index:index + 2]`."""

    def __init__(self, index: int) -> None:
        self.index = index

    def __get__(self, obj, cls=None):
        return self if obj is None else obj._B[self.index:self.index + 2].tolist()

    def __set__(self, obj, value) -> None:
        obj._B[self.index:self.index + 2] = value


@fast_slots_init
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

    integral_ne_m_s2 = _ListSlot(fp.S_I0)
    _dv_f = _ListSlot(fp.S_DV0)

    def __init__(self, gravity_m_s2: float = 9.81) -> None:
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 > 0):
            raise ValueError(f"gravity_m_s2 must be positive, got {gravity_m_s2!r}")
        self._B = np.zeros(fp.B_LEN)  # the compiled step's buffer: input, gains, state, output
        self._out = self._B[fp.O_OK:fp.B_LEN]
        self._gains: PositionGains | None = None
        self._limits: PositionLimits | None = None
        self.gravity_m_s2 = float(gravity_m_s2)
        self.reset()

    @property
    def gravity_m_s2(self) -> float:
        return float(self._B[fp.G_GRAVITY])

    @gravity_m_s2.setter
    def gravity_m_s2(self, value: float) -> None:
        self._B[fp.G_GRAVITY] = value

    @property
    def _vel_prev(self) -> tuple[float, float] | None:
        B = self._B
        return (float(B[fp.S_PREV0]), float(B[fp.S_PREV1])) if B[fp.S_HAS_PREV] else None

    @_vel_prev.setter
    def _vel_prev(self, value: tuple[float, float] | None) -> None:
        B = self._B
        if value is None:
            B[fp.S_HAS_PREV] = 0.0
        else:
            B[fp.S_HAS_PREV], B[fp.S_PREV0], B[fp.S_PREV1] = 1.0, value[0], value[1]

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

        Compiled (`autopilot.control.fast_position.horizontal_step`, the arithmetic of
        `update_readable`); input it does not take (vectors not of two numbers) goes the readable way.
        """
        try:
            pn, pe = pos_ne_m
            vn, ve = vel_ne_m_s
        except (TypeError, ValueError):  # e.g. None, 3-vectors: the readable way (and its errors)
            return self.update_readable(pos_ne_m, vel_ne_m_s, psi_rad, target, gains, limits, dt_s, acc_up_m_s2)
        return self.update_values(pn, pe, vn, ve, psi_rad, target, gains, limits, dt_s, acc_up_m_s2)

    def update_values(self, pn: float, pe: float, vn: float, ve: float, psi_rad: float, target: HorizontalTarget,
                      gains: PositionGains, limits: PositionLimits, dt_s: float,
                      acc_up_m_s2: float = 0.0) -> HorizontalCommand | None:
        """`update` with the estimate as four values (north, east position; north, east velocity)."""
        B = self._B
        p, v, a = target.pos_ne_m, target.vel_ne_m_s, target.acc_ne_m_s2
        try:
            hp, p0, p1 = _flag_and_pair(p)
            hv, v0, v1 = _flag_and_pair(v)
            ha, a0, a1 = _flag_and_pair(a)
            try:  # numbers: one C call
                _PACK_INPUT.pack_into(B, 0, pn, pe, vn, ve, psi_rad, dt_s, acc_up_m_s2, hp, p0, p1, hv, v0, v1,
                                      ha, a0, a1)
            except struct.error:  # anything else numpy converts as before (or refuses)
                B[:fp.N_INPUT] = (pn, pe, vn, ve, psi_rad, dt_s, acc_up_m_s2, hp, p0, p1, hv, v0, v1, ha, a0, a1)
        except (TypeError, ValueError):  # e.g. lists: the readable way (and its errors)
            return self.update_readable((pn, pe), (vn, ve), psi_rad, target, gains, limits, dt_s, acc_up_m_s2)
        if gains is not self._gains or limits is not self._limits:
            B[fp.G_XY_P:fp.G_GRAVITY] = (gains.xy_p_1_s, gains.vel_p_1_s, gains.vel_i_1_s2, gains.vel_d_s,
                                         gains.veld_lp_hz, limits.tilt_max_rad, limits.vel_max_m_s)
            self._gains, self._limits = gains, limits
        fp.horizontal_step(B)
        ok, phi, theta, ax, ay, has_vsp, vsx, vsy, sat = _UNPACK_OUTPUT.unpack_from(B, _OUTPUT_OFFSET)
        if not ok:
            return None
        return HorizontalCommand(phi, theta, (ax, ay), (vsx, vsy) if has_vsp else None, bool(sat))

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
        dv_f, vel_prev = self._dv_f, self._vel_prev  # copies of the stored state: written back below
        for i, v in enumerate((vn, ve)):
            dv_f[i] += alpha * ((v - vel_prev[i]) / dt_s - dv_f[i])
        self._dv_f, self._vel_prev = dv_f, (vn, ve)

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
            ux = a_ff[0] + gains.vel_p_1_s * ex + I[0] - gains.vel_d_s * dv_f[0]  # (H3)
            uy = a_ff[1] + gains.vel_p_1_s * ey + I[1] - gains.vel_d_s * dv_f[1]
            ax, ay, sat = _clip_norm(ux, uy, a_max)  # (H4)
            if not (sat and ex * ux + ey * uy > 0.0):  # (H5)
                I[0] += gains.vel_i_1_s2 * ex * dt_s
                I[1] += gains.vel_i_1_s2 * ey * dt_s
                I[0], I[1], _ = _clip_norm(I[0], I[1], a_max)
                self.integral_ne_m_s2 = I
        phi, theta = tilt_from_acceleration(ax, ay, psi_rad, g_eff)  # (H6)-(H7)
        return HorizontalCommand(phi, theta, (ax, ay), vel_sp, sat)
