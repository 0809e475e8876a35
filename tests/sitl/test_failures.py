"""The plant's failure model on its own (values in, values out) and MAV_CMD_INJECT_FAILURE's decoding."""
import math

import pytest

from px4.failure import FailureRequest, FailureType, FailureUnit, InvalidFailure, decode_failure
from sitl.failures import (
    ACCEL_WRONG_BIAS_M_S2,
    BARO_WRONG_OFFSET_M,
    GPS_WRONG_OFFSET_M,
    GYRO_WRONG_BIAS_RAD_S,
    FailureInjector,
)
from sitl.sensors import BaroSample, GpsSample, ImuSample, MagSample, baro_m_per_hpa

GYRO_RANGE, ACCEL_RANGE = math.radians(2000.0), 24 * 9.80665


def imu(t, k=0.0):
    return ImuSample(t, (0.1 + k, -0.2, -9.8), (0.01 + k, 0.02, -0.03))


def injector(*requests):
    f = FailureInjector(GYRO_RANGE, ACCEL_RANGE, seed=3)
    for r in requests:
        f.apply(r)
    return f


def test_no_failure_passes_every_sample_through_unchanged():
    f = injector()
    s = imu(0)
    assert f.imu(s) == (s, True, True)
    mag, baro = MagSample(0, (0.2, 0.0, 0.4)), BaroSample(0, 955.0, 488.0, 11.8)
    gps = GpsSample(0, 47.0, 8.0, 500.0, (1.0, 0.0, 0.0), 0.5, 0.8)
    assert (f.mag(mag), f.baro(baro), f.gps(gps)) == (mag, baro, gps)
    assert f.rotor_command((300.0, 310.0, 320.0, 330.0)) == (300.0, 310.0, 320.0, 330.0)
    assert not f.any_active


def test_gyro_off_stuck_garbage_wrong_and_repair():
    f = injector()
    f.imu(imu(0, 0.5))  # the last good reading
    f.apply(FailureRequest(FailureUnit.SENSOR_GYRO, FailureType.OFF))
    out, accel_ok, gyro_ok = f.imu(imu(1))
    assert (accel_ok, gyro_ok) == (True, False) and out.gyro_frd_rad_s == (0.0, 0.0, 0.0)
    assert out.accel_frd_m_s2 == imu(1).accel_frd_m_s2  # the accelerometer is not affected
    f.apply(FailureRequest(FailureUnit.SENSOR_GYRO, FailureType.STUCK))
    assert [f.imu(imu(t, 0.1 * t))[0].gyro_frd_rad_s for t in (2, 3)] == [imu(0, 0.5).gyro_frd_rad_s] * 2
    f.apply(FailureRequest(FailureUnit.SENSOR_GYRO, FailureType.GARBAGE))
    garbage = [f.imu(imu(t))[0].gyro_frd_rad_s for t in range(4, 200)]
    flat = [abs(v) for g in garbage for v in g]
    assert max(flat) <= GYRO_RANGE and max(flat) > 0.8 * GYRO_RANGE and len(set(garbage)) == len(garbage)
    f.apply(FailureRequest(FailureUnit.SENSOR_GYRO, FailureType.WRONG))
    out = f.imu(imu(300))[0]
    assert out.gyro_frd_rad_s == pytest.approx([a + b for a, b in zip(imu(300).gyro_frd_rad_s, GYRO_WRONG_BIAS_RAD_S)])
    f.apply(FailureRequest(FailureUnit.SENSOR_GYRO, FailureType.OK))
    assert f.imu(imu(301)) == (imu(301), True, True) and not f.any_active


def test_accel_failures_leave_the_gyro_alone():
    f = injector(FailureRequest(FailureUnit.SENSOR_ACCEL, FailureType.WRONG))
    out, accel_ok, gyro_ok = f.imu(imu(0))
    assert accel_ok and gyro_ok and out.gyro_frd_rad_s == imu(0).gyro_frd_rad_s
    assert out.accel_frd_m_s2 == pytest.approx([a + b for a, b in zip(imu(0).accel_frd_m_s2, ACCEL_WRONG_BIAS_M_S2)])
    f.apply(FailureRequest(FailureUnit.SENSOR_ACCEL, FailureType.OFF))
    assert f.imu(imu(1))[1:] == (False, True)


def test_mag_baro_gps_failures():
    mag = MagSample(10, (0.2, 0.05, 0.4))
    baro = BaroSample(10, 955.0, 488.0, 11.8)
    gps = GpsSample(10, 47.0, 8.0, 500.0, (1.0, 0.0, 0.0), 0.5, 0.8)
    f = injector(FailureRequest(FailureUnit.SENSOR_MAG, FailureType.OFF),
                 FailureRequest(FailureUnit.SENSOR_BARO, FailureType.OFF),
                 FailureRequest(FailureUnit.SENSOR_GPS, FailureType.OFF))
    assert (f.mag(mag), f.baro(baro), f.gps(gps)) == (None, None, None)
    f = injector()
    f.mag(mag), f.baro(baro), f.gps(gps)
    for unit in (FailureUnit.SENSOR_MAG, FailureUnit.SENSOR_BARO, FailureUnit.SENSOR_GPS):
        f.apply(FailureRequest(unit, FailureType.STUCK))
    later_mag, later_baro = MagSample(20, (0.3, 0.1, 0.3)), BaroSample(20, 954.0, 496.0, 11.7)
    later_gps = GpsSample(20, 47.001, 8.0, 510.0, (2.0, 0.0, 0.0), 0.5, 0.8)
    assert f.mag(later_mag) == MagSample(20, mag.field_frd_gauss)  # restamped, same value
    assert f.baro(later_baro) == BaroSample(20, 955.0, 488.0, 11.8)
    assert f.gps(later_gps) == GpsSample(20, 47.0, 8.0, 500.0, (1.0, 0.0, 0.0), 0.5, 0.8)
    for unit in (FailureUnit.SENSOR_MAG, FailureUnit.SENSOR_BARO, FailureUnit.SENSOR_GPS):
        f.apply(FailureRequest(unit, FailureType.WRONG))
    m = f.mag(later_mag).field_frd_gauss
    assert math.hypot(*m) == pytest.approx(math.hypot(*later_mag.field_frd_gauss))
    assert m[0] * later_mag.field_frd_gauss[0] + m[1] * later_mag.field_frd_gauss[1] == pytest.approx(0.0)  # 90 deg
    b = f.baro(later_baro)
    assert b.pressure_alt_m - later_baro.pressure_alt_m == pytest.approx(BARO_WRONG_OFFSET_M)
    # the pressure moves with the height (lower pressure: higher)
    assert later_baro.abs_pressure_hpa - b.abs_pressure_hpa == pytest.approx(BARO_WRONG_OFFSET_M / baro_m_per_hpa(496.0))
    g = f.gps(later_gps)
    assert math.radians(g.lat_deg - later_gps.lat_deg) * 6_371_000.0 == pytest.approx(GPS_WRONG_OFFSET_M)
    for unit in (FailureUnit.SENSOR_MAG, FailureUnit.SENSOR_BARO, FailureUnit.SENSOR_GPS):
        f.apply(FailureRequest(unit, FailureType.GARBAGE))
    mags = [f.mag(MagSample(t, (0.2, 0.0, 0.4))).field_frd_gauss for t in range(50)]
    assert all(math.hypot(*v) <= 1.0 + 1e-9 for v in mags) and len(set(mags)) == 50
    heights = [f.baro(BaroSample(t, 955.0, 488.0, 11.8)).pressure_alt_m for t in range(50)]
    assert max(heights) - min(heights) > 100.0


def test_motor_off_and_degraded_scale_the_speed_by_the_root_of_the_thrust_kept():
    f = injector(FailureRequest(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 2))
    assert f.rotor_command((400.0,) * 4) == (400.0, 0.0, 400.0, 400.0)
    f.apply(FailureRequest(FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, 4, 0.36))
    assert f.rotor_command((400.0,) * 4) == pytest.approx((400.0, 0.0, 400.0, 240.0))
    f.apply(FailureRequest(FailureUnit.SYSTEM_MOTOR, FailureType.OK, 0))
    assert f.rotor_command((400.0,) * 4) == (400.0,) * 4 and not f.any_active


def test_decode_failure_accepts_what_the_plant_simulates_and_names_what_it_does_not():
    assert decode_failure(4, 1, 0) == FailureRequest(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    assert decode_failure(101, 4, 3, 0.25).thrust_fraction == 0.25
    assert decode_failure(101, 4, 3, math.nan).thrust_fraction == 0.5  # MAVSDK sends no param4
    assert decode_failure(101, 4, 3, 0.0).label == "motor 3 degraded to 50% thrust"
    assert decode_failure(0, 0, 0).kind is FailureType.OK
    for params, why in (((5, 1, 0), "OPTICAL_FLOW"), ((0, 5, 0), "SLOW"), ((101, 2, 0), "STUCK"),
                        ((101, 1, 5), "instance 5"), ((0, 1, 2), "instance 2"), ((77, 1, 0), "unknown"),
                        ((0, 99, 0), "unknown"), ((math.nan, 1, 0), "unknown")):
        with pytest.raises(InvalidFailure, match=why):
            decode_failure(*params)
