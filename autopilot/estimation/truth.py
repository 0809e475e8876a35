"""The thesis' full-state measurement: the state is the plant's HIL_STATE_QUATERNION
(`LPV_EST = 0`). A reference for the estimators and the source of the thesis study; PX4 never
flies on it. Positions are NED metres from the first sample, which is home."""
from __future__ import annotations

import math

import numpy as np

from autopilot.estimation.interface import EstimatorHealth
from autopilot.estimation.samples import GpsSample, ImuSample, SampleRejection, TruthSample, normalised_quaternion
from quadrotor.frames import GeodeticOrigin
from quadrotor.state import VehicleState


class TruthEstimator:
    """Implements `autopilot.estimation.interface.Estimator`; only `on_truth` moves the estimate."""

    def __init__(self) -> None:
        self._origin: GeodeticOrigin | None = None
        self._state: VehicleState | None = None
        self._rejected = 0

    @property
    def state(self) -> VehicleState | None:
        return self._state

    @property
    def origin(self) -> GeodeticOrigin | None:
        return self._origin

    def on_truth(self, s: TruthSample) -> SampleRejection | None:
        values = [*s.omega_frd_rad_s, *s.vel_ned_m_s, s.lat_deg, s.lon_deg, s.alt_amsl_m]
        if not math.isfinite(sum(float(v) for v in values)):
            self._rejected += 1
            return SampleRejection.NON_FINITE
        q, why, _ = normalised_quaternion(s.q_ned_frd)
        if q is None:
            self._rejected += 1
            return why
        if self._origin is None:
            self._origin = GeodeticOrigin(s.lat_deg, s.lon_deg, s.alt_amsl_m)
        pos = self._origin.to_ned(s.lat_deg, s.lon_deg, s.alt_amsl_m)
        self._state = VehicleState(s.time_us, q, np.array(s.omega_frd_rad_s, dtype=float), pos,
                                   np.array(s.vel_ned_m_s, dtype=float))
        return None

    def on_imu(self, sample: ImuSample) -> SampleRejection | None:  # noqa: ARG002 - truth needs no sensors
        return None

    def on_gps(self, sample: GpsSample) -> SampleRejection | None:  # noqa: ARG002
        return None

    def health(self) -> EstimatorHealth:
        ok = self._state is not None
        t = self._state.time_us if ok else None
        return EstimatorHealth(last_update_us=t, attitude_ok=ok, velocity_horiz_ok=ok, velocity_vert_ok=ok,
                               position_horiz_ok=ok, position_vert_ok=ok, global_position_ok=ok, converged=ok,
                               pos_horiz_accuracy_m=0.0 if ok else math.inf, pos_vert_accuracy_m=0.0 if ok else math.inf,
                               rejected_samples=self._rejected)
