"""The truth source (HIL_STATE_QUATERNION) and the complementary filter, through the Estimator seam."""
import math

import numpy as np
import pytest

from autopilot.estimation.complementary import ComplementaryEstimator
from autopilot.estimation.samples import ImuSample, SampleRejection, TruthSample
from autopilot.estimation.truth import TruthEstimator
from quadrotor.frames import dcm_frd_to_ned, euler_zyx_from_quat, quat_from_euler_zyx


def truth(t, q, alt=488.0, lat=47.0, lon=8.0):
    return TruthSample(t, tuple(q), (0.0, 0.0, 0.0), lat, lon, alt, (0.0, 0.0, -0.5))


def test_truth_positions_are_relative_to_the_first_sample_and_bad_samples_rejected():
    est = TruthEstimator()
    assert est.state is None and not est.health().converged
    assert est.on_truth(truth(0, [1, 0, 0, 0])) is None
    assert est.on_truth(truth(4000, [1, 0, 0, 0], alt=490.5, lat=47.0 + 1e-5)) is None
    assert est.state.pos_ned_m[2] == pytest.approx(-2.5)
    assert est.state.pos_ned_m[0] == pytest.approx(1.112, abs=1e-3)  # 1e-5 deg of latitude
    assert est.origin.alt_amsl_m == 488.0
    assert est.on_truth(truth(8000, [math.nan, 0, 0, 0])) is SampleRejection.NON_FINITE
    assert est.on_truth(truth(8000, [0.1, 0, 0, 0])) is SampleRejection.BAD_QUATERNION
    assert est.state.time_us == 4000  # the last good sample stays
    assert est.health().last_update_us == 4000 and est.health().rejected_samples == 2
    assert est.on_truth(truth(12000, [1.2, 0, 0, 0])) is None
    assert np.linalg.norm(est.state.q_ned_frd) == pytest.approx(1.0)


def test_complementary_filter_converges_to_a_tilted_attitude_and_altitude():
    truth_q = quat_from_euler_zyx(0.2, -0.1, 0.0)
    R = dcm_frd_to_ned(truth_q)
    f_body = R.T @ np.array([0.0, 0.0, -9.81])  # specific force at rest
    mag_ned = np.array([0.2, 0.0, 0.4])
    est = ComplementaryEstimator(tau_s=0.3)
    est.on_imu(ImuSample(0, (0.0, 0.0, -9.81), (0.0, 0.0, 0.0), tuple(mag_ned), 100.0))  # starts level
    for k in range(1, 1500):
        est.on_imu(ImuSample(k * 4000, tuple(f_body), (0.0, 0.0, 0.0), tuple(R.T @ mag_ned), 101.0))
    phi, theta, _ = euler_zyx_from_quat(est.state.q_ned_frd)
    assert (phi, theta) == pytest.approx((0.2, -0.1), abs=0.01)
    assert -est.state.pos_ned_m[2] == pytest.approx(1.0, abs=0.05)
    assert est.health().converged
    assert est.on_imu(ImuSample(1500 * 4000, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))) is SampleRejection.NON_FINITE
