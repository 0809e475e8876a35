"""The EKF against known truth: rest, rotation, the banked turn, biases, delayed GPS, SPD covariance."""
import dataclasses
import math

import numpy as np

from autopilot.estimation.ekf import Ekf
from autopilot.estimation.ekf_config import EkfConfig
from autopilot.estimation.ekf_models import tilt_from_accel
from autopilot.estimation.interface import StatusFlag
from tests.estimation import synth

FAST_START = EkfConfig(req_gps_healthy_s=2.0)  # GPS checks shortened so that tests run in seconds


def _errors(flight, after_s: float, fn):
    return np.array([fn(e.q_ned_frd, t.q_ned_frd) for tt, e, t in zip(flight.time_s, flight.estimate, flight.truth)
                     if tt >= after_s and e is not None])


def test_static_at_rest_converges_and_does_not_drift():
    q0 = synth.quat_from_euler_zyx(0.1, -0.05, 0.5)
    ekf = Ekf(FAST_START)
    f = synth.fly(ekf, synth.rest(q=q0), 40.0, noise=synth.QUIET)
    h = ekf.health()
    assert h.converged and h.attitude_ok and h.position_horiz_ok and h.global_position_ok
    assert h.flags & StatusFlag.ATTITUDE and h.flags & StatusFlag.POS_HORIZ_ABS
    est = f.estimate[-1]
    # at rest the accelerometer bias and the tilt cannot be told apart: the tilt is as good as the
    # alignment; the velocity is zero and the position does not wander off
    assert math.degrees(synth.tilt_error_rad(est.q_ned_frd, q0)) < 0.5
    assert math.degrees(synth.attitude_error_rad(est.q_ned_frd, q0)) < 1.0
    assert np.linalg.norm(est.vel_ned_m_s) < 0.05
    truth_local = -synth.origin_offset_ned(ekf)  # the truth (at home) in the EKF's local frame
    assert np.linalg.norm(est.pos_ned_m[:2] - truth_local[:2]) < 0.5
    assert abs(est.pos_ned_m[2]) < 0.1  # baro-relative height: zero where it aligned
    drift = [e.pos_ned_m for tt, e in zip(f.time_s, f.estimate) if tt > 20.0]
    assert np.ptp(np.array(drift)[:, 2]) < 0.2
    assert h.rejected_samples == 0


def test_nothing_before_alignment_then_a_state():
    ekf = Ekf(FAST_START)
    assert ekf.state is None and not ekf.health().attitude_ok
    synth.fly(ekf, synth.rest(), 1.5)
    assert ekf.state is not None and ekf.health().attitude_ok
    assert ekf.origin is None and not ekf.health().global_position_ok  # GPS checks still running


def test_constant_rate_rotation_is_tracked():
    ekf = Ekf(FAST_START)
    f = synth.fly(ekf, synth.constant_rate((0.6, -0.4, 1.2), after_s=5.0), 20.0)
    assert math.degrees(_errors(f, 5.0, synth.attitude_error_rad).max()) < 2.0  # the start of the spin
    assert math.degrees(_errors(f, 9.0, synth.attitude_error_rad).max()) < 0.3
    assert ekf.health().rejected_samples == 0 and ekf.health().converged


def test_banked_turn_attitude_held_by_gps_velocity():
    """45° of bank in a level turn: the accelerometer reads straight down the body z axis, so a
    filter that levels the attitude on the accelerometer would be 45° off; the EKF is not."""
    motion = synth.coordinated_turn(math.radians(45.0), 12.0, after_s=5.0)
    ekf = Ekf(FAST_START)
    f = synth.fly(ekf, motion, 40.0)
    tilt = _errors(f, 12.0, synth.tilt_error_rad)
    assert math.degrees(np.sqrt(np.mean(tilt ** 2))) < 0.3
    assert math.degrees(_errors(f, 12.0, synth.attitude_error_rad).max()) < 1.0
    t = motion(30.0)
    f_body = synth.dcm_frd_to_ned(t.q_ned_frd).T @ (t.accel_ned_m_s2 - np.array([0, 0, synth.G]))
    phi_acc, theta_acc = tilt_from_accel(*f_body)
    assert abs(phi_acc) < 1e-6 and abs(theta_acc) < 1e-6  # accel-only tilt: level, i.e. 45° wrong


def test_gyro_and_accel_biases_converge_when_rotating():
    """At rest the accelerometer bias and the tilt are one unknown; rotating separates them."""
    gyro_bias, accel_bias = (0.02, -0.015, 0.01), (0.15, -0.1, 0.08)
    noise = dataclasses.replace(synth.QUIET, gyro_bias=gyro_bias, accel_bias=accel_bias)
    ekf = Ekf(FAST_START)
    f = synth.fly(ekf, synth.constant_rate((0.6, -0.4, 1.2), after_s=5.0), 40.0, noise=noise)
    bg, ba = ekf.biases
    assert np.allclose(bg, gyro_bias, atol=2e-3)
    assert np.allclose(ba, accel_bias, atol=0.02)
    assert math.degrees(_errors(f, 30.0, synth.attitude_error_rad).max()) < 0.3


def test_latency_aware_fusion_beats_ignoring_the_delay():
    """GPS delivered 200 ms late in a turn: fusing it at its time (EKF2_GPS_DELAY = 200 ms) keeps
    the velocity and tilt right; fusing it as if it were current does not."""
    motion = synth.coordinated_turn(math.radians(35.0), 15.0, after_s=5.0)
    result = {}
    for delay_s in (0.2, 0.0):
        ekf = Ekf(EkfConfig(req_gps_healthy_s=2.0, gps_delay_s=delay_s))
        f = synth.fly(ekf, motion, 30.0, gps_latency_s=0.2)
        vel = np.array([np.linalg.norm(e.vel_ned_m_s - t.vel_ned_m_s) for tt, e, t in zip(f.time_s, f.estimate, f.truth)
                        if tt > 12.0])
        result[delay_s] = (np.sqrt(np.mean(vel ** 2)), np.sqrt(np.mean(_errors(f, 12.0, synth.tilt_error_rad) ** 2)))
    aware, naive = result[0.2], result[0.0]
    assert aware[0] < 0.05 and math.degrees(aware[1]) < 0.3
    assert naive[0] > 3 * aware[0] and naive[1] > 3 * aware[1]


def test_covariance_stays_symmetric_positive_definite():
    ekf = Ekf(FAST_START)
    worst = []

    def check(k, t, imu, gps):
        if k % 50 == 0 and ekf.state is not None:
            p = ekf.covariance
            assert np.array_equal(p, p.T)
            worst.append(np.linalg.eigvalsh(p).min())
        return imu, gps

    synth.fly(ekf, synth.coordinated_turn(math.radians(45.0), 12.0, after_s=3.0), 25.0, hook=check,
              gps_outage=(12.0, 15.0))
    assert len(worst) > 100 and min(worst) > 0.0
