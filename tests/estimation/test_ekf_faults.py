"""Faults the EKF survives: GPS loss, wild GPS and baro samples, NaN, stuck and out-of-order samples."""
import dataclasses
import math

import numpy as np

from autopilot.estimation.ekf import Ekf
from autopilot.estimation.ekf_config import EkfConfig
from autopilot.estimation.samples import GpsSample, ImuSample, SampleRejection
from tests.estimation import synth

FAST_START = EkfConfig(req_gps_healthy_s=2.0)


def test_gps_loss_keeps_attitude_and_height_and_drops_the_horizontal_flags():
    motion = synth.coordinated_turn(math.radians(30.0), 10.0, after_s=3.0)
    ekf = Ekf(FAST_START)
    seen = {}

    def watch(k, t, imu, gps):
        if ekf.state is not None:
            seen[round(t, 3)] = ekf.health()
        return imu, gps

    f = synth.fly(ekf, motion, 40.0, gps_outage=(15.0, 25.0), hook=watch)
    before, during, after = seen[14.0], seen[20.0], seen[39.0]
    assert before.position_horiz_ok and before.velocity_horiz_ok and before.global_position_ok
    assert not during.position_horiz_ok and not during.velocity_horiz_ok and not during.global_position_ok
    assert during.attitude_ok and during.position_vert_ok and during.velocity_vert_ok
    assert after.position_horiz_ok and after.global_position_ok
    for tt, e, t in zip(f.time_s, f.estimate, f.truth):
        if 15.0 <= tt < 25.0:  # attitude, vertical velocity and height go on from IMU + baro
            assert math.degrees(synth.tilt_error_rad(e.q_ned_frd, t.q_ned_frd)) < 0.5
            assert abs(e.vel_ned_m_s[2] - t.vel_ned_m_s[2]) < 0.1
            assert abs(e.pos_ned_m[2] - t.pos_ned_m[2]) < 0.2
    e, t = f.estimate[-1], f.truth[-1]
    assert np.linalg.norm(e.vel_ned_m_s - t.vel_ned_m_s) < 0.1  # GPS back: horizontal velocity recovered


def test_gps_without_fix_is_not_used():
    ekf = Ekf(FAST_START)

    def no_fix(k, t, imu, gps):
        return imu, None if gps is None else dataclasses.replace(gps, fix_type=2)

    f = synth.fly(ekf, synth.rest(), 8.0, hook=no_fix)
    assert SampleRejection.NO_FIX in {r for rej in f.rejections for r in rej}
    assert ekf.origin is None and not ekf.health().position_horiz_ok and ekf.health().const_pos_mode
    assert ekf.health().rejected_samples == 0  # a missing fix is not a bad sample


def _wild_at(step: int, **changes):
    def hook(k, t, imu, gps):
        if k == step:
            if "baro" in changes and imu is not None:
                imu = dataclasses.replace(imu, baro_alt_amsl_m=changes["baro"])
            if "gps_north_m" in changes:
                lat, lon, alt = synth.geodetic_from_ned(changes["gps_north_m"], 0.0, 0.0, *synth.HOME)
                gps = GpsSample(imu.time_us, 3, lat, lon, alt, (0.0, 0.0, 0.0), 0.3, 0.5, 12)
        return imu, gps
    return hook


def test_a_wild_gps_sample_is_gated_counted_and_harmless():
    ekf = Ekf(FAST_START)
    base = synth.fly(Ekf(FAST_START), synth.rest(), 12.0)
    f = synth.fly(ekf, synth.rest(), 12.0, hook=_wild_at(2000, gps_north_m=80.0))  # t = 8 s
    h = ekf.health()
    assert h.rejected_samples == 1
    assert h.pos_horiz_ratio <= 1.0  # later samples pass again
    jump = max(np.linalg.norm(e.pos_ned_m - b.pos_ned_m) for e, b in zip(f.estimate[1990:], base.estimate[1990:]))
    assert jump < 0.05


def test_a_wild_baro_sample_is_gated_counted_and_harmless():
    ekf = Ekf(FAST_START)
    f = synth.fly(ekf, synth.rest(), 6.0, hook=_wild_at(1000, baro=synth.HOME[2] + 40.0))  # baro due at k % 5 == 0
    assert ekf.health().rejected_samples == 1
    assert max(abs(e.pos_ned_m[2]) for e in f.estimate[1000:]) < 0.1


def test_nan_and_implausible_samples_are_refused_and_counted_never_raised():
    ekf = Ekf(FAST_START)
    synth.fly(ekf, synth.rest(), 4.0)
    t0 = ekf.state.time_us
    n0 = ekf.health().rejected_samples
    nan = math.nan
    assert ekf.on_imu(ImuSample(t0 + 4000, (nan, 0.0, -9.8), (0.0, 0.0, 0.0))) is SampleRejection.NON_FINITE
    assert ekf.on_imu(ImuSample(t0 + 4000, (0.0, 0.0, -9.8), (math.inf, 0.0, 0.0))) is SampleRejection.NON_FINITE
    assert ekf.on_imu(ImuSample(t0 + 4000, (0.0, 0.0, -9.8e3), (0.0, 0.0, 0.0))) is SampleRejection.IMPLAUSIBLE
    assert ekf.on_imu(ImuSample(t0, (0.0, 0.0, -9.8), (0.0, 0.0, 0.0))) is SampleRejection.OUT_OF_ORDER
    assert ekf.on_gps(GpsSample(t0, 3, nan, 8.5, 488.0, (0.0, 0.0, 0.0), 0.3, 0.5, 12)) is SampleRejection.NON_FINITE
    assert ekf.on_gps(GpsSample(t0, 3, 47.4, 8.5, 488.0, (nan, 0.0, 0.0), 0.3, 0.5, 12)) is SampleRejection.NON_FINITE
    assert ekf.on_gps(GpsSample(t0, 3, 147.4, 8.5, 488.0, (0.0, 0.0, 0.0), 0.3, 0.5, 12)) is SampleRejection.IMPLAUSIBLE
    # a bad magnetometer or baro reading inside a good IMU sample: the IMU part is used, the rest counted
    f = (0.0, 0.0, -synth.G)
    assert ekf.on_imu(ImuSample(t0 + 4000, f, (0.0, 0.0, 0.0), (nan, 0.1, 0.4), nan)) is None
    assert ekf.health().rejected_samples == n0 + 9
    s = ekf.state
    assert s.time_us == t0 + 4000 and np.all(np.isfinite(np.concatenate([s.q_ned_frd, s.pos_ned_m, s.vel_ned_m_s])))


def test_a_stuck_magnetometer_is_refused_while_rotating():
    ekf = Ekf(FAST_START)
    stuck = {}

    def freeze(k, t, imu, gps):
        if t >= 8.0 and imu.mag_frd_gauss is not None:
            stuck.setdefault("m", imu.mag_frd_gauss)
            imu = dataclasses.replace(imu, mag_frd_gauss=stuck["m"])
        return imu, gps

    f = synth.fly(ekf, synth.constant_rate((0.0, 0.0, 0.5), after_s=8.0), 14.0, hook=freeze)
    assert ekf.health().rejected_samples > 300  # 100 Hz for ~5 s after the first second stuck
    err = [synth.attitude_error_rad(e.q_ned_frd, t.q_ned_frd) for e, t in zip(f.estimate[-50:], f.truth[-50:])]
    assert math.degrees(max(err)) < 1.0  # the heading did not follow the frozen field


def test_an_imu_gap_and_a_repeated_gps_sample_do_not_break_the_filter():
    ekf = Ekf(FAST_START)

    def gap(k, t, imu, gps):
        if 8.0 <= t < 8.5:  # half a second without IMU samples (and so without anything fused)
            return None, None
        if gps is not None and 9.0 <= t < 9.5:
            assert ekf.on_gps(gps) is None
        return imu, gps  # the same GPS sample again: out of order

    f = synth.fly(ekf, synth.rest(), 12.0, hook=gap)
    assert SampleRejection.OUT_OF_ORDER in {r for rej in f.rejections for r in rej}
    e = f.estimate[-1]
    assert np.linalg.norm(e.vel_ned_m_s) < 0.1 and math.degrees(synth.attitude_error_rad(e.q_ned_frd, f.truth[-1].q_ned_frd)) < 1.0
    assert ekf.health().converged
