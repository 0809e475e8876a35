"""The IMU monitor on in-process flights with the plant's sensor and failure models: each failure
of the gyro or accelerometer found quickly, none found in realistic or noiseless flights, at rest
or through a touchdown shock."""
import math

import pytest

from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.estimation.imu_health import RECOVER_SAMPLES, ImuFault, ImuHealth, ImuMonitor
from px4.failure import FailureRequest, FailureType, FailureUnit
from tests.estimation.failure_flight import fly

pytestmark = pytest.mark.solver  # the packaged design (cached; synthesised if missing)

UNITS = {"gyro": FailureUnit.SENSOR_GYRO, "accel": FailureUnit.SENSOR_ACCEL}
FAULTS = {FailureType.OFF: ImuFault.OFF, FailureType.STUCK: ImuFault.STUCK, FailureType.GARBAGE: ImuFault.GARBAGE}


def monitor_flight(**kw):
    m = ImuMonitor()
    for step in fly(**kw):
        h = m.update(step.accel_ok, step.imu.accel_frd_m_s2, step.gyro_ok, step.imu.gyro_frd_rad_s)
        yield step, h


@pytest.mark.parametrize("sensor", ["gyro", "accel"])
@pytest.mark.parametrize("kind", [FailureType.OFF, FailureType.STUCK, FailureType.GARBAGE], ids=lambda k: k.name)
def test_each_imu_failure_is_found_within_a_fifth_of_a_second(sensor, kind):
    found = None
    for step, h in monitor_flight(duration_s=3.6, failure=FailureRequest(UNITS[sensor], kind), t_fail_s=3.0):
        if not h.ok:
            found = (step.t_s, h)
            break
    assert found is not None, f"{sensor} {kind.name} not found"
    t, h = found
    assert getattr(h, sensor) is FAULTS[kind] and t - 3.0 < 0.2
    assert getattr(h, "accel" if sensor == "gyro" else "gyro") is None


def test_a_biased_imu_is_left_to_the_estimator():
    for sensor in UNITS.values():
        assert all(h.ok for _, h in monitor_flight(duration_s=4.0, failure=FailureRequest(sensor, FailureType.WRONG)))


@pytest.mark.parametrize("noise", ["realistic", "none"])
def test_no_alarm_in_flight(noise):
    hover = AttitudeAltitudeSetpoint(altitude_m=5.0)
    if noise == "none":  # a noiseless, windless hover converges until the readings repeat
        flights = monitor_flight(duration_s=20.0, noise="none", wind=False, setpoint=lambda t: hover)
    else:
        flights = monitor_flight(duration_s=15.0)
    assert all(h.ok for _, h in flights)


def test_rest_and_a_touchdown_shock_are_not_failures():
    m = ImuMonitor()
    for _ in range(1000):  # a noiseless sensor at rest repeats itself exactly
        assert m.update(True, (0.0, 0.0, -9.80665), True, (0.0, 0.0, 0.0)).ok
    assert m.update(True, (3.0, -1.0, -160.0), True, (0.5, 0.2, 0.0)).ok  # one 16 g impact
    assert m.update(True, (0.0, 0.0, -9.80665), True, (0.0, 0.0, 0.0)).ok


def test_a_sensor_recovers_after_a_run_of_good_samples():
    m = ImuMonitor()
    for _ in range(10):
        h = m.update(True, (0.0, 0.0, -9.8), False, (0.0, 0.0, 0.0))
    assert h == ImuHealth(gyro=ImuFault.OFF) and h.describe() == "gyro off"
    for k in range(RECOVER_SAMPLES):
        h = m.update(True, (0.0, 0.0, -9.8 + 0.01 * k), True, (0.001 * k, 0.0, 0.0))
    assert h.ok and h.describe() == "ok"
    for k in range(30):  # the gyro turning while the accelerometer repeats itself: stuck
        h = m.update(True, (0.0, 0.0, -9.8), True, (0.001 * k, 0.0, 0.0))
    assert h == ImuHealth(accel=ImuFault.STUCK)
    h = m.update(math.nan, (math.nan,) * 3, True, (0.0, 0.0, 0.0))  # NaN: a jump, not a crash
    assert h.gyro is None


def test_a_noiseless_gyro_at_zero_through_a_vertical_liftoff_is_not_stuck():
    """Noiseless sensors, a straight climb: the accelerometer changes with the thrust while the
    gyro reads exactly zero (no rotation); the same gyro holding a non-zero reading is stuck."""
    m = ImuMonitor()
    for k in range(100):
        assert m.update(True, (0.0, 0.0, -9.80665 - 0.02 * k), True, (0.0, 0.0, 0.0)).ok
    for k in range(30):
        h = m.update(True, (0.0, 0.0, -9.80665 - 0.02 * k), True, (0.0, 0.003, 0.0))
    assert h == ImuHealth(gyro=ImuFault.STUCK)


def test_a_touchdown_shock_with_a_still_noiseless_gyro_is_not_stuck():
    """Noiseless sensors at touchdown: the gyro repeats a small non-zero rate while the
    accelerometer's spread is the impact's step: no stuck gyro."""
    m = ImuMonitor()
    for k in range(40):
        shock = -180.0 if k == 20 else 0.0
        assert m.update(True, (0.0, 0.0, -9.80665 + shock), True, (0.0, 1e-4, 0.0)).ok
