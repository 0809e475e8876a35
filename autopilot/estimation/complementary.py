"""A complementary filter on HIL_SENSOR (attitude and altitude), LPV_EST = 1 until the EKF
replaces it; horizontal position and velocity from HIL_STATE_QUATERNION."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.estimation.interface import EstimatorHealth
from autopilot.estimation.samples import GpsSample, ImuSample, SampleRejection, TruthSample
from autopilot.estimation.truth import TruthEstimator
from quadrotor.frames import GeodeticOrigin, dcm_frd_to_ned, euler_zyx_from_quat, quat_multiply
from quadrotor.state import VehicleState

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class _Reading:
    time_us: int
    accel_frd_m_s2: np.ndarray
    gyro_frd_rad_s: np.ndarray
    mag_frd_gauss: np.ndarray
    pressure_alt_m: float


class ComplementaryEstimator:
    """Attitude (Mahony-type) and altitude (second-order) complementary filter on HIL_SENSOR.

    Attitude: q' = 1/2 q ⊗ (gyro + k e), e = f_meas × f_pred (tilt from the specific force) plus a
    heading error from the magnetometer's horizontal direction; k = 1/tau. Altitude: the baro
    altitude corrects the integrated vertical acceleration with gains 2/tau (position) and
    1/tau² (velocity). Horizontal position/velocity come from HIL_STATE_QUATERNION when present
    (there is no horizontal control), else zero.
    """

    def __init__(self, tau_s: float = 0.5) -> None:
        self._mag = (0.0, 0.0, 0.0)
        self._baro_m = 0.0
        self._rejected = 0
        self.tau_s = float(tau_s)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.h_m = 0.0
        self.v_up_m_s = 0.0
        self.baro0_m: float | None = None
        self.mag_ref_ned: np.ndarray | None = None
        self.last_time_us: int | None = None
        self.samples = 0
        self.horizontal = TruthEstimator()
        self.state: VehicleState | None = None

    @property
    def origin(self) -> GeodeticOrigin | None:
        return self.horizontal.origin

    def on_truth(self, s: TruthSample) -> SampleRejection | None:
        return self.horizontal.on_truth(s)

    def on_gps(self, s: GpsSample) -> SampleRejection | None:  # noqa: ARG002 - horizontal from truth
        return None

    def health(self) -> EstimatorHealth:
        ok = self.state is not None
        conv = ok and self.converged
        h = self.horizontal.health()
        return EstimatorHealth(last_update_us=self.state.time_us if ok else None, attitude_ok=conv,
                               velocity_horiz_ok=h.velocity_horiz_ok, velocity_vert_ok=conv,
                               position_horiz_ok=h.position_horiz_ok, position_vert_ok=conv,
                               global_position_ok=h.global_position_ok, converged=conv, rejected_samples=self._rejected)

    def on_imu(self, s: ImuSample) -> SampleRejection | None:
        if not s.finite():
            self._rejected += 1
            return SampleRejection.NON_FINITE
        if s.mag_frd_gauss is not None:
            self._mag = s.mag_frd_gauss
        if s.baro_alt_amsl_m is not None:
            self._baro_m = s.baro_alt_amsl_m
        s = _Reading(s.time_us, np.array(s.accel_frd_m_s2), np.array(s.gyro_frd_rad_s), np.array(self._mag), self._baro_m)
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

    def _initialise(self, s: _Reading) -> None:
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
