"""All frame and attitude conversions (docs/conventions.md §1: world NED, body FRD, ZYX Euler, w-x-y-z quaternions).

A quaternion `q_ned_frd` is the attitude of the FRD body relative to NED: its rotation matrix
`dcm_frd_to_ned(q)` maps body vectors to NED (v_ned = R v_frd), as in PX4 and MAVLink's
ATTITUDE_QUATERNION / SET_ATTITUDE_TARGET.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def quat_from_euler_zyx(phi_rad: float, theta_rad: float, psi_rad: float) -> np.ndarray:
    """q = q_z(psi) q_y(theta) q_x(phi), w first."""
    cr, sr = math.cos(0.5 * phi_rad), math.sin(0.5 * phi_rad)
    cp, sp = math.cos(0.5 * theta_rad), math.sin(0.5 * theta_rad)
    cy, sy = math.cos(0.5 * psi_rad), math.sin(0.5 * psi_rad)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_zyx_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """(phi, theta, psi) in rad from a unit quaternion (w, x, y, z); theta clamped at ±pi/2."""
    w, x, y, z = q.tolist() if isinstance(q, np.ndarray) and q.dtype == float else (float(v) for v in q)
    return euler_zyx_from_quat_wxyz(w, x, y, z)


def euler_zyx_from_quat_wxyz(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """`euler_zyx_from_quat` on the four float components (no array; for per-step code)."""
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    theta = math.asin(s)
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def dcm_frd_to_ned(q: np.ndarray) -> np.ndarray:
    """Rotation matrix R with v_ned = R @ v_frd for the attitude quaternion q (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def dcm_from_euler_zyx(phi_rad: float, theta_rad: float, psi_rad: float) -> np.ndarray:
    """Standard ZYX rotation R = Rz(psi) Ry(theta) Rx(phi), v_ned = R v_frd (replaces the thesis text's garbled 3.5)."""
    cf, sf = math.cos(phi_rad), math.sin(phi_rad)
    ct, st = math.cos(theta_rad), math.sin(theta_rad)
    cp, sp = math.cos(psi_rad), math.sin(psi_rad)
    return np.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_rates_from_body_rates(
    phi_rad: float, theta_rad: float, p_rad_s: float, q_rad_s: float, r_rad_s: float
) -> np.ndarray:
    """[phi', theta', psi'] = T(phi, theta) [p, q, r] (standard ZYX; replaces the thesis text's garbled 3.6)."""
    return np.array(euler_rates_from_body_rates_floats(phi_rad, theta_rad, p_rad_s, q_rad_s, r_rad_s))


def euler_rates_from_body_rates_floats(
    phi_rad: float, theta_rad: float, p_rad_s: float, q_rad_s: float, r_rad_s: float
) -> tuple[float, float, float]:
    """`euler_rates_from_body_rates` as a tuple of floats (no array; for per-step code)."""
    sf, cf = math.sin(phi_rad), math.cos(phi_rad)
    ct, tt = math.cos(theta_rad), math.tan(theta_rad)
    return (
        p_rad_s + sf * tt * q_rad_s + cf * tt * r_rad_s,
        cf * q_rad_s - sf * r_rad_s,
        (sf * q_rad_s + cf * r_rad_s) / ct,
    )


def body_rates_from_euler_rates(
    phi_rad: float, theta_rad: float, dphi_rad_s: float, dtheta_rad_s: float, dpsi_rad_s: float
) -> np.ndarray:
    """[p, q, r] from Euler angle rates (inverse of `euler_rates_from_body_rates`)."""
    sf, cf = math.sin(phi_rad), math.cos(phi_rad)
    st, ct = math.sin(theta_rad), math.cos(theta_rad)
    return np.array(
        [
            dphi_rad_s - st * dpsi_rad_s,
            cf * dtheta_rad_s + sf * ct * dpsi_rad_s,
            -sf * dtheta_rad_s + cf * ct * dpsi_rad_s,
        ]
    )


def quat_normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    n = float(np.sqrt(q @ q))
    if not math.isfinite(n) or n < 1e-9:
        raise ValueError(f"cannot normalise quaternion {q!r}")
    return q / n


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b (w first)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


# --- geodetic <-> local NED --------------------------------------------------------------------
EARTH_RADIUS_M = 6371000.0  # PX4 CONSTANTS_RADIUS_OF_EARTH


def geodetic_from_ned(
    n_m: float, e_m: float, d_m: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m) of a NED offset from a reference point.

    Azimuthal equidistant projection on a sphere, as PX4's `MapProjection::reproject`
    (lib/geo), so that an autopilot using PX4's projection recovers `n_m, e_m` exactly;
    altitude `alt = alt0 - d`.
    """
    lat0, lon0 = math.radians(lat0_deg), math.radians(lon0_deg)
    x_rad, y_rad = n_m / EARTH_RADIUS_M, e_m / EARTH_RADIUS_M
    c = math.sqrt(x_rad * x_rad + y_rad * y_rad)
    if c > 0.0:
        sin_c, cos_c = math.sin(c), math.cos(c)
        lat = math.asin(cos_c * math.sin(lat0) + x_rad * sin_c * math.cos(lat0) / c)
        lon = lon0 + math.atan2(y_rad * sin_c, c * math.cos(lat0) * cos_c - x_rad * math.sin(lat0) * sin_c)
    else:
        lat, lon = lat0, lon0
    return math.degrees(lat), math.degrees(lon), alt0_m - d_m


def ned_from_geodetic(
    lat_deg: float, lon_deg: float, alt_m: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """(n_m, e_m, d_m) of a geodetic point from a reference point (PX4 `MapProjection::project`)."""
    lat0, lon0 = math.radians(lat0_deg), math.radians(lon0_deg)
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    cos_d_lon = math.cos(lon - lon0)
    arg = max(-1.0, min(1.0, math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_d_lon))
    c = math.acos(arg)
    k = 1.0 if abs(c) < 1e-12 else c / math.sin(c)
    n = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_d_lon) * EARTH_RADIUS_M
    e = k * math.cos(lat) * math.sin(lon - lon0) * EARTH_RADIUS_M
    return n, e, alt0_m - alt_m


@dataclass(frozen=True)
class GeodeticOrigin:
    """The geodetic point at the origin of a local NED frame (home), with the conversions both
    ways in PX4's projection (`geodetic_from_ned`, `ned_from_geodetic`)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        return np.array(ned_from_geodetic(lat_deg, lon_deg, alt_amsl_m, self.lat_deg, self.lon_deg, self.alt_amsl_m))

    def to_geodetic(self, pos_ned_m) -> tuple[float, float, float]:
        n, e, d = (float(v) for v in pos_ned_m)
        return geodetic_from_ned(n, e, d, self.lat_deg, self.lon_deg, self.alt_amsl_m)
