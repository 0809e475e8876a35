"""Each sensor failure injected in a lockstep hover (real plant and autopilot processes, realistic
sensors), with the outcome docs/safety.md ("Sensor failures") documents:

- magnetometer off / stuck / garbage / wrong, GPS off / stuck / garbage / wrong, a biased gyro or
  accelerometer: the vehicle flies on (a failed GPS takes the horizontal position away: the hold
  flies level), lands on command and ends disarmed on the ground; failures of one unit follow each
  other in one flight, each repaired (FailureType.OK) before the next;
- barometer stuck: flies on (a reading that repeats while the vehicle climbs or descends is
  refused), lands;
- barometer off, garbage or wrong: the height estimate fails its checks, the estimator failsafe
  lands the vehicle, it disarms on the ground.
(The IMU's off / stuck / garbage: test_process_failsafes.py.)
"""
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from px4.failure import FailureType, FailureUnit
from tests.autopilot.lockstep_flight import Flight, disarmed

pytestmark = pytest.mark.process

ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
REALISTIC = ["--noise", "realistic", "--seed", "3"]
KINDS = (FailureType.OFF, FailureType.STUCK, FailureType.GARBAGE, FailureType.WRONG)


def hover(tmp_path) -> Flight:
    f = Flight(tmp_path, params={"SYS_FAILURE_EN": 1}, sitl_extra=REALISTIC)
    f.arm_and_take_off()
    f.fly(0.5)
    return f


def flying(f: Flight) -> bool:
    return bool(f.vt.last["HEARTBEAT"].base_mode & ARMED) and -f.vt.last["LOCAL_POSITION_NED"].z > 1.0


def land_and_end(f: Flight) -> dict:
    assert f.command(mavlink.MAV_CMD_NAV_LAND, *([math.nan] * 7)) == mavlink.MAV_RESULT_ACCEPTED
    assert f.wait(disarmed, 30.0) is not None, f"no landing: {f.statustexts[-5:]}"
    f.close()
    s = f.plant_summary()
    assert s["final_ned_m"][2] == pytest.approx(0.0, abs=0.01), s
    assert s["max_height_m"] < 3.5, s  # never climbing away
    return s


@pytest.mark.parametrize("unit, kinds", [(FailureUnit.SENSOR_MAG, KINDS), (FailureUnit.SENSOR_GPS, KINDS),
                                         (FailureUnit.SENSOR_GYRO, (FailureType.WRONG,)),
                                         (FailureUnit.SENSOR_ACCEL, (FailureType.WRONG,)),
                                         (FailureUnit.SENSOR_BARO, (FailureType.STUCK,))],
                         ids=["mag", "gps", "gyro-wrong", "accel-wrong", "baro-stuck"])
def test_the_vehicle_flies_on_and_lands(tmp_path, unit, kinds):
    f = hover(tmp_path)
    try:
        for kind in kinds:
            assert f.inject(unit, kind) == mavlink.MAV_RESULT_ACCEPTED
            f.fly(3.0)
            assert flying(f), f"{unit.name} {kind.name}: {f.statustexts[-4:]}"
            assert f.inject(unit, FailureType.OK) == mavlink.MAV_RESULT_ACCEPTED
            f.fly(1.0)
        land_and_end(f)
    finally:
        f.close()
    assert not [t for t in f.statustexts if t.startswith("Failsafe")], f.statustexts
    if unit is FailureUnit.SENSOR_GPS:
        assert [t for t in f.statustexts if t.startswith("Position lost")]


@pytest.mark.parametrize("kind", [FailureType.OFF, FailureType.GARBAGE, FailureType.WRONG],
                         ids=lambda k: f"baro-{k.name.lower()}")
def test_a_failed_barometer_lands_the_vehicle(tmp_path, kind):
    f = hover(tmp_path)
    try:
        assert f.inject(FailureUnit.SENSOR_BARO, kind) == mavlink.MAV_RESULT_ACCEPTED
        assert f.wait(disarmed, 40.0) is not None, f"still armed: {f.statustexts[-5:]}"
    finally:
        f.close()
    assert "Failsafe: estimator failed, landing" in f.statustexts
    assert "Disarmed after landing" in f.statustexts
    s = f.plant_summary()
    assert s["final_ned_m"][2] == pytest.approx(0.0, abs=0.01) and s["max_height_m"] < 3.5, s
