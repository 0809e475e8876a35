"""SET_POSITION_TARGET_LOCAL_NED and SET_POSITION_TARGET_GLOBAL_INT with horizontal content, as
PX4 v1.14 takes them (`mavlink_receiver.cpp`), into the offboard setpoint (docs/mavlink.md,
"Offboard"). Pure: message fields and the estimate in, setpoint or rejection out.

- type_mask: bits 1/2/4 ignore x/y/z, 8/16/32 vx/vy/vz, 64/128/256 ax/ay/az, 512 force (refused:
  PX4 has no force setpoints), 1024 yaw, 2048 yaw rate. North and east always come in pairs (PX4's
  position controller needs both or neither); at least one of position, velocity, acceleration.
- frames: MAV_FRAME_LOCAL_NED as given; MAV_FRAME_BODY_NED velocity and acceleration rotated from
  the body (the estimate's attitude, as PX4 does) to NED, position ignored; LOCAL_OFFSET_NED and
  BODY_OFFSET_NED refused (PX4 refuses them too). GLOBAL_INT: latitude/longitude to the local
  frame with the estimator's origin, altitude AMSL (GLOBAL_INT) or above home
  (GLOBAL_RELATIVE_ALT_INT); the position only when x, y and z are all used (PX4).
- horizontal: a `HorizontalTarget` for the position loop (position with velocity and acceleration
  feed-forward, velocity with acceleration feed-forward, or acceleration alone);
- vertical: z -> altitude target (vz its feed-forward), vz alone -> climb rate, az alone -> climb
  rate integrated from the vertical speed at arrival, none -> hold the altitude;
- yaw: the yaw field, or the yaw rate (heading integrated from the heading at arrival), or keep.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from autopilot.mavlink.setpoints import (MAV_FRAME_LOCAL_NED, OffboardLimits, OffboardSetpoint, ParseResult, Rejection,
                                         Sanitised)
from autopilot.navigation.types import HorizontalTarget
from quadrotor.frames import GeodeticOrigin, dcm_frd_to_ned, euler_zyx_from_quat
from quadrotor.state import VehicleState

IGNORE_X, IGNORE_Y, IGNORE_Z, IGNORE_VX, IGNORE_VY, IGNORE_VZ = 1, 2, 4, 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ, FORCE, IGNORE_YAW, IGNORE_YAW_RATE = 64, 128, 256, 512, 1024, 2048
HORIZONTAL_BITS = IGNORE_X | IGNORE_Y | IGNORE_VX | IGNORE_VY | IGNORE_AX | IGNORE_AY
MAV_FRAME_BODY_NED = 8
MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 5, 6


@dataclass(frozen=True, slots=True)
class PositionTargetMessage:
    """The fields of either message, typed. For SET_POSITION_TARGET_GLOBAL_INT (`is_global`) x, y
    are latitude and longitude [deg] and z the altitude [m]; otherwise x, y, z are NED [m]."""

    frame: int
    type_mask: int
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    afx: float
    afy: float
    afz: float
    yaw: float
    yaw_rate: float
    time_boot_ms: int = 0
    is_global: bool = False

    @property
    def horizontal_ignored(self) -> bool:
        return self.type_mask & HORIZONTAL_BITS == HORIZONTAL_BITS


def _pair(mask: int, bit_a: int, bit_b: int) -> bool | None:
    """True both used, False both ignored, None a lone axis (refused)."""
    a, b = not mask & bit_a, not mask & bit_b
    return a if a == b else None


def parse_position_target_full(prev: OffboardSetpoint, now_us: int, m: PositionTargetMessage,
                               state: VehicleState | None, origin: GeodeticOrigin | None,
                               home_up_m: float, limits: OffboardLimits) -> ParseResult:
    """Apply a position target with horizontal content (module docstring) to `prev`."""
    mask = m.type_mask
    values = (m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz)
    if m.is_global:
        if m.frame not in (MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return ParseResult(None, Rejection.UNSUPPORTED_FRAME)
    elif m.frame not in (MAV_FRAME_LOCAL_NED, MAV_FRAME_BODY_NED):
        return ParseResult(None, Rejection.UNSUPPORTED_FRAME)
    pos_xy, vel_xy, acc_xy = (_pair(mask, IGNORE_X, IGNORE_Y), _pair(mask, IGNORE_VX, IGNORE_VY),
                              _pair(mask, IGNORE_AX, IGNORE_AY))
    if None in (pos_xy, vel_xy, acc_xy):
        return ParseResult(None, Rejection.UNSUPPORTED_MASK)
    use_z, use_vz, use_az = not mask & IGNORE_Z, not mask & IGNORE_VZ, not mask & IGNORE_AZ
    if (acc_xy or use_az) and mask & FORCE:
        return ParseResult(None, Rejection.UNSUPPORTED_MASK)
    body = not m.is_global and m.frame == MAV_FRAME_BODY_NED
    if body or (m.is_global and not (pos_xy and use_z)):
        pos_xy, use_z = False, False  # PX4: no position in the body frame; global needs x, y and z
    used = [v for v, u in zip(values, (pos_xy, pos_xy, use_z, vel_xy, vel_xy, use_vz, acc_xy, acc_xy, use_az)) if u]
    if not all(math.isfinite(v) for v in used):
        return ParseResult(None, Rejection.NON_FINITE)
    if not (pos_xy or vel_xy or acc_xy or use_z or use_vz or use_az):
        return ParseResult(None, Rejection.UNSUPPORTED_MASK)
    if (body or pos_xy and m.is_global) and state is None:
        return ParseResult(None, Rejection.NO_ESTIMATE)
    if m.is_global and pos_xy and origin is None:
        return ParseResult(None, Rejection.NO_ESTIMATE)

    vel = np.array([m.vx if vel_xy else 0.0, m.vy if vel_xy else 0.0, m.vz if use_vz else 0.0])
    acc = np.array([m.afx if acc_xy else 0.0, m.afy if acc_xy else 0.0, m.afz if use_az else 0.0])
    if body:  # rotated from the body to NED by the estimate's attitude (PX4)
        r = dcm_frd_to_ned(state.q_ned_frd)
        vel = r @ vel if (vel_xy or use_vz) else vel
        acc = r @ acc if (acc_xy or use_az) else acc
        vel_xy = use_vz = vel_xy or use_vz
        acc_xy = use_az = acc_xy or use_az
    z_ned = m.z
    pos = (m.x, m.y)
    if m.is_global and pos_xy:
        alt_amsl = m.z if m.frame == MAV_FRAME_GLOBAL_INT else origin.alt_amsl_m + home_up_m + m.z
        n, e, z_ned = (float(v) for v in origin.to_ned(m.x, m.y, alt_amsl))
        pos = (n, e)
    horizontal = None
    if pos_xy or vel_xy or acc_xy:
        horizontal = HorizontalTarget(pos if pos_xy else None, (float(vel[0]), float(vel[1])) if vel_xy else None,
                                      (float(acc[0]), float(acc[1])) if acc_xy else None)
    fixes: list[Sanitised] = []
    sp = replace(prev, horizontal=horizontal, position_time_us=now_us, yaw_rate_rad_s=None, climb_accel_m_s2=None,
                 phi_rad=0.0, theta_rad=0.0, body_rate_ff_rad_s=None)
    climb_now = -float(state.vel_ned_m_s[2]) if state is not None else 0.0
    if use_z:
        alt = -z_ned
        alt_c = float(np.clip(alt, 0.0, limits.altitude_max_m))
        if alt_c != alt:
            fixes.append(Sanitised.ALTITUDE_CLIPPED)
        rate = float(np.clip(-vel[2], -limits.descent_max_m_s, limits.climb_max_m_s)) if use_vz else 0.0
        sp = replace(sp, altitude_m=alt_c, altitude_time_us=now_us, climb_rate_m_s=0.0, altitude_rate_ff_m_s=rate)
    else:
        climb = -float(vel[2]) if use_vz else (climb_now if use_az else 0.0)
        sp = replace(sp, altitude_m=None, altitude_time_us=None, altitude_rate_ff_m_s=0.0,
                     climb_rate_m_s=float(np.clip(climb, -limits.descent_max_m_s, limits.climb_max_m_s)),
                     climb_accel_m_s2=-float(acc[2]) if use_az and not use_vz else None)
    if not mask & IGNORE_YAW:
        if not math.isfinite(m.yaw):
            return ParseResult(None, Rejection.NON_FINITE)
        sp = replace(sp, psi_rad=float(m.yaw))
    elif not mask & IGNORE_YAW_RATE:
        if not math.isfinite(m.yaw_rate):
            return ParseResult(None, Rejection.NON_FINITE)
        rate = float(np.clip(m.yaw_rate, -limits.rate_max_rad_s[2], limits.rate_max_rad_s[2]))
        if rate != m.yaw_rate:
            fixes.append(Sanitised.RATE_CLIPPED)
        base = euler_zyx_from_quat(state.q_ned_frd)[2] if state is not None else (prev.psi_rad or 0.0)
        sp = replace(sp, psi_rad=float(base), yaw_rate_rad_s=rate)
    return ParseResult(sp, None, tuple(fixes))
