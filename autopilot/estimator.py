"""State estimation for the LPV loop: the full-state measurement from HIL_STATE_QUATERNION (as
the thesis assumes) or a complementary filter on HIL_SENSOR (attitude and altitude).

Pure: samples in (typed, SI, NED/FRD), `VehicleState` out; no sockets, no clock. Positions are
NED metres relative to the local origin, the first position sample (flat-earth conversion).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from quadrotor.state import VehicleState
from quadrotor.frames import dcm_frd_to_ned, euler_zyx_from_quat, quat_multiply

EARTH_RADIUS_M = 6_371_000.0
GRAVITY_M_S2 = 9.81


class EstimatorKind(enum.IntEnum):
    """LPV_EST values."""

    FULL_STATE = 0
    COMPLEMENTARY = 1


class SampleRejection(enum.Enum):
    NON_FINITE = "non-finite value in plant data"
    BAD_QUATERNION = "plant quaternion far from unit norm"


@dataclass(frozen=True)
class GeodeticOrigin:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))
        return np.array([north, east, -(alt_amsl_m - self.alt_amsl_m)])

    def to_geodetic(self, pos_ned_m: np.ndarray) -> tuple[float, float, float]:
        lat = self.lat_deg + math.degrees(pos_ned_m[0] / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(pos_ned_m[1] / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return lat, lon, self.alt_amsl_m - float(pos_ned_m[2])


@dataclass(frozen=True)
class StateSample:
    """HIL_STATE_QUATERNION in SI units."""

    time_us: int
    q_ned_frd: np.ndarray
    omega_frd_rad_s: np.ndarray
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    vel_ned_m_s: np.ndarray


@dataclass(frozen=True)
class SensorSample:
    """HIL_SENSOR in SI units (specific force FRD m/s², gyro rad/s, mag gauss, baro altitude m)."""

    time_us: int
    accel_frd_m_s2: np.ndarray
    gyro_frd_rad_s: np.ndarray
    mag_frd_gauss: np.ndarray
    pressure_alt_m: float


def check_quaternion(q: np.ndarray) -> tuple[np.ndarray | None, SampleRejection | None, bool]:
    """(normalised q, rejection, was_normalised)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:  # the usual (4,): plain floats, no numpy reductions
        vals = q.tolist()
        if not all(map(math.isfinite, vals)):
            return None, SampleRejection.NON_FINITE, False
        n = math.sqrt(sum([v * v for v in vals]))
    else:
        if not np.all(np.isfinite(q)):
            return None, SampleRejection.NON_FINITE, False
        n = float(np.linalg.norm(q))
    if not 0.5 <= n <= 1.5:
        return None, SampleRejection.BAD_QUATERNION, False
    return q / n, None, abs(n - 1.0) > 1e-3


class FullStateEstimator:
    """The state is the plant's HIL_STATE_QUATERNION (thesis: full-state measurement)."""

    def __init__(self) -> None:
        self.origin: GeodeticOrigin | None = None
        self.state: VehicleState | None = None

    def on_state(self, s: StateSample) -> SampleRejection | None:
        omega, vel = np.asarray(s.omega_frd_rad_s, float), np.asarray(s.vel_ned_m_s, float)
        values = omega.ravel().tolist() + vel.ravel().tolist() + [float(s.lat_deg), float(s.lon_deg), float(s.alt_amsl_m)]
        if not all(map(math.isfinite, values)):
            return SampleRejection.NON_FINITE
        q, why, _ = check_quaternion(s.q_ned_frd)
        if q is None:
            return why
        if self.origin is None:
            self.origin = GeodeticOrigin(s.lat_deg, s.lon_deg, s.alt_amsl_m)
        pos = self.origin.to_ned(s.lat_deg, s.lon_deg, s.alt_amsl_m)
        self.state = VehicleState(s.time_us, q, omega, pos, vel)
        return None

    def on_sensor(self, s: SensorSample) -> SampleRejection | None:  # noqa: ARG002 - unused by design
        return None


class ComplementaryEstimator:
    """Attitude (Mahony-type) and altitude (second-order) complementary filter on HIL_SENSOR.

    Attitude: q' = 1/2 q ⊗ (gyro + k e), e = f_meas × f_pred (tilt from the specific force) plus a
    heading error from the magnetometer's horizontal direction; k = 1/tau. Altitude: the baro
    altitude corrects the integrated vertical acceleration with gains 2/tau (position) and
    1/tau² (velocity). Horizontal position/velocity come from HIL_STATE_QUATERNION when present
    (there is no horizontal control), else zero.
    """

    def __init__(self, tau_s: float = 0.5) -> None:
        self.tau_s = float(tau_s)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.h_m = 0.0
        self.v_up_m_s = 0.0
        self.baro0_m: float | None = None
        self.mag_ref_ned: np.ndarray | None = None
        self.last_time_us: int | None = None
        self.samples = 0
        self.horizontal = FullStateEstimator()
        self.state: VehicleState | None = None

    def on_state(self, s: StateSample) -> SampleRejection | None:
        return self.horizontal.on_state(s)

    def on_sensor(self, s: SensorSample) -> SampleRejection | None:
        values = np.concatenate([s.accel_frd_m_s2, s.gyro_frd_rad_s, s.mag_frd_gauss, [s.pressure_alt_m]])
        if not np.all(np.isfinite(values)):
            return SampleRejection.NON_FINITE
        f = np.asarray(s.accel_frd_m_s2, float)
        gyro = np.asarray(s.gyro_frd_rad_s, float)
        if self.last_time_us is None:
            self._initialise(s)
            self.last_time_us = s.time_us
            return None
        dt = (s.time_us - self.last_time_us) * 1e-6
        self.last_time_us = s.time_us
        if not 0.0 < dt < 0.1:
            return None
        k = 1.0 / self.tau_s
        R = dcm_frd_to_ned(self.q)
        correction = np.zeros(3)
        fn = float(np.linalg.norm(f))
        if 0.5 * GRAVITY_M_S2 < fn < 1.5 * GRAVITY_M_S2:
            f_pred = R.T @ np.array([0.0, 0.0, -1.0])
            correction += np.cross(f / fn, f_pred)
        mag = np.asarray(s.mag_frd_gauss, float)
        if self.mag_ref_ned is not None and np.linalg.norm(mag) > 1e-6:
            m_ned = R @ mag
            m_h = np.array([m_ned[0], m_ned[1], 0.0])
            r_h = np.array([self.mag_ref_ned[0], self.mag_ref_ned[1], 0.0])
            if np.linalg.norm(m_h) > 1e-6 and np.linalg.norm(r_h) > 1e-6:
                yaw_err = np.cross(m_h / np.linalg.norm(m_h), r_h / np.linalg.norm(r_h))[2]
                correction += R.T @ np.array([0.0, 0.0, yaw_err])
        w = gyro + k * correction
        dq = np.concatenate([[0.0], w])
        self.q = self.q + 0.5 * dt * quat_multiply(self.q, dq)
        self.q = self.q / np.linalg.norm(self.q)
        # altitude
        a_ned = dcm_frd_to_ned(self.q) @ f + np.array([0.0, 0.0, GRAVITY_M_S2])
        a_up = -a_ned[2]
        h_baro = s.pressure_alt_m - (self.baro0_m or 0.0)
        err = h_baro - self.h_m
        self.v_up_m_s += (a_up + err / self.tau_s**2) * dt
        self.h_m += (self.v_up_m_s + 2.0 * err / self.tau_s) * dt
        self.samples += 1
        base = self.horizontal.state
        pos = np.array([0.0, 0.0, 0.0]) if base is None else np.array(base.pos_ned_m, float)
        vel = np.array([0.0, 0.0, 0.0]) if base is None else np.array(base.vel_ned_m_s, float)
        pos[2], vel[2] = -self.h_m, -self.v_up_m_s
        self.state = VehicleState(s.time_us, self.q.copy(), gyro.copy(), pos, vel)
        return None

    @property
    def converged(self) -> bool:
        return self.samples >= int(3.0 * self.tau_s * 250)

    def _initialise(self, s: SensorSample) -> None:
        f = np.asarray(s.accel_frd_m_s2, float)
        phi = math.atan2(-f[1], -f[2])
        theta = math.atan2(f[0], math.hypot(f[1], f[2]))
        half = 0.5
        qx = np.array([math.cos(half * phi), math.sin(half * phi), 0.0, 0.0])
        qy = np.array([math.cos(half * theta), 0.0, math.sin(half * theta), 0.0])
        self.q = quat_multiply(qy, qx)
        self.baro0_m = float(s.pressure_alt_m)
        mag = np.asarray(s.mag_frd_gauss, float)
        if np.linalg.norm(mag) > 1e-6:
            # Reference: the field as seen at start, in NED with the initial heading taken as the truth
            # heading (0 unless the plant says otherwise through HIL_STATE_QUATERNION).
            psi0 = 0.0
            if self.horizontal.state is not None:
                psi0 = euler_zyx_from_quat(self.horizontal.state.q_ned_frd)[2]
            qz = np.array([math.cos(half * psi0), 0.0, 0.0, math.sin(half * psi0)])
            self.q = quat_multiply(qz, self.q)
            self.mag_ref_ned = dcm_frd_to_ned(self.q) @ mag
