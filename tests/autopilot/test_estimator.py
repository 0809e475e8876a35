"""The state sources: full state from HIL_STATE_QUATERNION and the complementary filter."""
import math

import numpy as np
import pytest

from autopilot.estimator import (ComplementaryEstimator, FullStateEstimator, SampleRejection, SensorSample,
                                 StateSample)
from quadrotor.frames import dcm_frd_to_ned, euler_zyx_from_quat, quat_from_euler_zyx


def state_sample(t, q, alt=488.0):
    return StateSample(t, np.asarray(q, float), np.zeros(3), 47.0, 8.0, alt, np.array([0.0, 0.0, -0.5]))


def test_full_state_positions_are_relative_to_the_first_sample_and_bad_samples_rejected():
    est = FullStateEstimator()
    assert est.on_state(state_sample(0, [1, 0, 0, 0])) is None
    assert est.on_state(state_sample(4000, [1, 0, 0, 0], alt=490.5)) is None
    assert est.state.pos_ned_m[2] == pytest.approx(-2.5)
    assert est.on_state(state_sample(8000, [math.nan, 0, 0, 0])) is SampleRejection.NON_FINITE
    assert est.on_state(state_sample(8000, [0.1, 0, 0, 0])) is SampleRejection.BAD_QUATERNION
    assert est.state.time_us == 4000  # the last good sample stays
    assert est.on_state(state_sample(12000, [1.2, 0, 0, 0])) is None
    assert np.linalg.norm(est.state.q_ned_frd) == pytest.approx(1.0)


def test_complementary_filter_converges_to_a_tilted_attitude_and_altitude():
    truth_q = quat_from_euler_zyx(0.2, -0.1, 0.0)
    R = dcm_frd_to_ned(truth_q)
    f_body = R.T @ np.array([0.0, 0.0, -9.81])  # specific force at rest
    mag_ned = np.array([0.2, 0.0, 0.4])
    est = ComplementaryEstimator(tau_s=0.3)
    est.on_sensor(SensorSample(0, np.array([0.0, 0.0, -9.81]), np.zeros(3), mag_ned, 100.0))  # starts level
    for k in range(1, 1500):
        est.on_sensor(SensorSample(k * 4000, f_body, np.zeros(3), R.T @ mag_ned, 101.0))
    phi, theta, _ = euler_zyx_from_quat(est.state.q_ned_frd)
    assert (phi, theta) == pytest.approx((0.2, -0.1), abs=0.01)
    assert -est.state.pos_ned_m[2] == pytest.approx(1.0, abs=0.05)
    assert est.converged
