"""Offboard setpoints: SET_ATTITUDE_TARGET and SET_POSITION_TARGET_LOCAL_NED into one typed
`OffboardSetpoint` (docs/mavlink.md). Pure: message fields in, setpoint or rejection out.

SET_ATTITUDE_TARGET type_mask bits (ATTITUDE_TARGET_TYPEMASK): 1/2/4 ignore body roll/pitch/yaw
rate, 64 ignore thrust, 128 ignore attitude. The LPV loop controls altitude, so `thrust` is read
as a climb command: 0.5 holds, 1.0 climbs at MPC_Z_VEL_MAX_UP, 0.0 descends at MPC_Z_VEL_MAX_DN.
SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED) with type_mask 507 or 1531 gives an altitude
(z only; 507 also gives yaw), 1499 (or 475 with yaw) an altitude with vz as its feed-forward rate;
a z-ignored / vz-used mask gives a climb rate.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from autopilot.navigation.types import HorizontalTarget
from quadrotor.frames import euler_zyx_from_quat


class Rejection(enum.Enum):
    """Why an offboard message was not used (the value is the operator's text)."""

    NON_FINITE = "non-finite value in setpoint"
    BAD_QUATERNION = "quaternion far from unit norm"
    UNSUPPORTED_MASK = "unsupported type_mask"
    UNSUPPORTED_FRAME = "unsupported coordinate frame"
    NO_ESTIMATE = "position target needs the position estimate"


class Sanitised(enum.Enum):
    QUATERNION_NORMALISED = "non-unit quaternion normalised"
    THRUST_CLIPPED = "thrust outside [0, 1] clipped"
    TILT_CLIPPED = "tilt above LPV_TILT_MAX clipped"
    RATE_CLIPPED = "body rate above limit clipped"
    ALTITUDE_CLIPPED = "altitude outside [0, LPV_ALT_MAX] clipped"


@dataclass(frozen=True)
class OffboardLimits:
    tilt_max_rad: float
    rate_max_rad_s: tuple[float, float, float]  # body roll, pitch, yaw rate
    climb_max_m_s: float
    descent_max_m_s: float
    altitude_max_m: float


@dataclass(frozen=True)
class OffboardSetpoint:
    """The offboard client's current wish. Angles rad, altitude above home (up) m, rates rad/s."""

    phi_rad: float = 0.0
    theta_rad: float = 0.0
    psi_rad: float | None = None  # None: hold the current heading
    climb_rate_m_s: float = 0.0
    altitude_m: float | None = None
    altitude_time_us: int | None = None  # when the altitude arrived (it overrides thrust while fresh)
    altitude_rate_ff_m_s: float = 0.0  # vz given with the altitude (type_mask 1499): its rate, up
    body_rate_ff_rad_s: tuple[float, float, float] | None = None
    thrust: float = 0.5  # the raw (clipped) thrust field, echoed in ATTITUDE_TARGET
    q_ned_frd: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    # a position target with horizontal content (autopilot.mavlink.position_targets); while fresh
    # it overrides phi/theta through the horizontal position loop
    horizontal: HorizontalTarget | None = None
    position_time_us: int | None = None  # when that target arrived
    yaw_rate_rad_s: float | None = None  # yaw-rate control: heading psi_rad + rate (t - position_time)
    climb_accel_m_s2: float | None = None  # vertical acceleration control: climb_rate_m_s + this (t - t0)


@dataclass(frozen=True)
class ParseResult:
    setpoint: OffboardSetpoint | None
    rejection: Rejection | None = None
    sanitised: tuple[Sanitised, ...] = ()


MASK_ROLL_RATE, MASK_PITCH_RATE, MASK_YAW_RATE = 1, 2, 4
MASK_THRUST, MASK_ATTITUDE = 64, 128

POS_IGNORE_X, POS_IGNORE_Y, POS_IGNORE_Z = 1, 2, 4
POS_IGNORE_VX, POS_IGNORE_VY, POS_IGNORE_VZ = 8, 16, 32
POS_IGNORE_ACC = 64 | 128 | 256
POS_IGNORE_YAW, POS_IGNORE_YAW_RATE = 1024, 2048
MAV_FRAME_LOCAL_NED = 1


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def parse_attitude_target(prev: OffboardSetpoint, q: tuple[float, ...], body_rates: tuple[float, float, float],
                          thrust: float, type_mask: int, limits: OffboardLimits) -> ParseResult:
    """Apply a SET_ATTITUDE_TARGET to the previous setpoint."""
    fixes: list[Sanitised] = []
    sp = prev
    if not type_mask & MASK_ATTITUDE:
        qa = np.asarray(q, dtype=float)
        if qa.shape != (4,) or not np.all(np.isfinite(qa)):
            return ParseResult(None, Rejection.NON_FINITE)
        norm = float(np.linalg.norm(qa))
        if not 0.5 <= norm <= 1.5:
            return ParseResult(None, Rejection.BAD_QUATERNION)
        if abs(norm - 1.0) > 1e-3:
            fixes.append(Sanitised.QUATERNION_NORMALISED)
        qa = qa / norm
        phi, theta, psi = euler_zyx_from_quat(qa)
        phi_c = float(np.clip(phi, -limits.tilt_max_rad, limits.tilt_max_rad))
        theta_c = float(np.clip(theta, -limits.tilt_max_rad, limits.tilt_max_rad))
        if (phi_c, theta_c) != (phi, theta):
            fixes.append(Sanitised.TILT_CLIPPED)
        sp = replace(sp, phi_rad=phi_c, theta_rad=theta_c, psi_rad=psi, q_ned_frd=tuple(float(v) for v in qa),
                     horizontal=None, yaw_rate_rad_s=None)
    rate_bits = (MASK_ROLL_RATE, MASK_PITCH_RATE, MASK_YAW_RATE)
    if all(type_mask & b for b in rate_bits):
        sp = replace(sp, body_rate_ff_rad_s=None)
    else:
        rates = []
        for value, bit, rate_max in zip(body_rates, rate_bits, limits.rate_max_rad_s):
            if type_mask & bit:
                rates.append(0.0)
                continue
            if not math.isfinite(value):
                return ParseResult(None, Rejection.NON_FINITE)
            clipped = float(np.clip(value, -rate_max, rate_max))
            if clipped != value:
                fixes.append(Sanitised.RATE_CLIPPED)
            rates.append(clipped)
        sp = replace(sp, body_rate_ff_rad_s=(rates[0], rates[1], rates[2]))
    if not type_mask & MASK_THRUST:
        if not math.isfinite(thrust):
            return ParseResult(None, Rejection.NON_FINITE)
        t = float(np.clip(thrust, 0.0, 1.0))
        if t != thrust:
            fixes.append(Sanitised.THRUST_CLIPPED)
        sp = replace(sp, thrust=t, climb_rate_m_s=climb_rate_from_thrust(t, limits))
    return ParseResult(sp, None, tuple(fixes))


def climb_rate_from_thrust(thrust: float, limits: OffboardLimits) -> float:
    """0.5 -> 0 (hold), 1 -> +MPC_Z_VEL_MAX_UP, 0 -> -MPC_Z_VEL_MAX_DN, linear in between."""
    if thrust >= 0.5:
        return (thrust - 0.5) * 2.0 * limits.climb_max_m_s
    return (thrust - 0.5) * 2.0 * limits.descent_max_m_s


def parse_position_target(prev: OffboardSetpoint, now_us: int, frame: int, type_mask: int, z_ned_m: float,
                          vz_ned_m_s: float, yaw_rad: float, limits: OffboardLimits) -> ParseResult:
    """Apply a SET_POSITION_TARGET_LOCAL_NED (altitude, optionally yaw, or climb rate only)."""
    if frame != MAV_FRAME_LOCAL_NED:
        return ParseResult(None, Rejection.UNSUPPORTED_FRAME)
    horizontal = POS_IGNORE_X | POS_IGNORE_Y | POS_IGNORE_VX | POS_IGNORE_VY | POS_IGNORE_ACC
    if type_mask & horizontal != horizontal:
        return ParseResult(None, Rejection.UNSUPPORTED_MASK)
    fixes: list[Sanitised] = []
    sp = replace(prev, horizontal=None, yaw_rate_rad_s=None, climb_accel_m_s2=None)
    if not type_mask & POS_IGNORE_Z:
        if not math.isfinite(z_ned_m):
            return ParseResult(None, Rejection.NON_FINITE)
        alt = -z_ned_m
        alt_c = float(np.clip(alt, 0.0, limits.altitude_max_m))
        if alt_c != alt:
            fixes.append(Sanitised.ALTITUDE_CLIPPED)
        rate_ff = 0.0
        if not type_mask & POS_IGNORE_VZ:  # z with vz: vz is the altitude's feed-forward rate
            if not math.isfinite(vz_ned_m_s):
                return ParseResult(None, Rejection.NON_FINITE)
            rate_ff = float(np.clip(-vz_ned_m_s, -limits.descent_max_m_s, limits.climb_max_m_s))
        sp = replace(sp, altitude_m=alt_c, altitude_time_us=now_us, climb_rate_m_s=0.0,
                     altitude_rate_ff_m_s=rate_ff)
    elif not type_mask & POS_IGNORE_VZ:
        if not math.isfinite(vz_ned_m_s):
            return ParseResult(None, Rejection.NON_FINITE)
        climb = float(np.clip(-vz_ned_m_s, -limits.descent_max_m_s, limits.climb_max_m_s))
        sp = replace(sp, altitude_m=None, altitude_time_us=None, climb_rate_m_s=climb, altitude_rate_ff_m_s=0.0)
    else:
        return ParseResult(None, Rejection.UNSUPPORTED_MASK)
    if not type_mask & POS_IGNORE_YAW:
        if not math.isfinite(yaw_rad):
            return ParseResult(None, Rejection.NON_FINITE)
        sp = replace(sp, psi_rad=float(yaw_rad))
    return ParseResult(sp, None, tuple(fixes))
