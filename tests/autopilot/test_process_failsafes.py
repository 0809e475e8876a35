"""The safety failsafes in lockstep flights of the real plant and autopilot processes, on the
estimator (docs/safety.md, "Failsafes"): each trigger fires in flight, the vehicle does what the
parameter asks, and the plant's own summary (the truth) shows where the flight ended.

- data link loss (a ground station's HEARTBEATs stop): hold, and "Data link regained" when they
  come back;
- battery (a small, part-charged pack in the plant): low warning, critical -> return, the flight
  ends on the ground;
- geofence (a takeoff above GF_MAX_VER_DIST): land before the takeoff altitude;
- a motor off or degraded (failure injection): the rotor monitor names the motor; a degraded one
  is made up for and the vehicle lands, one that is off brings it down (the failure detector stops
  the motors); either way it ends disarmed on the ground near where it failed, never higher;
- the gyro stuck or the accelerometer off: motors off at once, the vehicle falls (one IMU:
  nothing left to fly on).
"""
import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from px4.failure import FailureType, FailureUnit
from tests.autopilot.lockstep_flight import CUSTOM, LAND, LOITER, RTL, Flight, disarmed, in_mode

pytestmark = pytest.mark.process

TAKEOFF_ALT_M = 2.5  # MIS_TAKEOFF_ALT's default


def texts_with(f: Flight, words: str) -> list[str]:
    return [t for t in f.statustexts if words in t]


def assert_ended_on_the_ground(f: Flight) -> dict:
    s = f.plant_summary()
    assert s["final_ned_m"][2] == pytest.approx(0.0, abs=0.01), s  # at rest on the ground (d = 0)
    return s


def test_data_link_loss_holds_and_the_link_comes_back(tmp_path):
    f = Flight(tmp_path, params={"NAV_DLL_ACT": 1, "COM_DL_LOSS_T": 5})
    try:
        f.arm_and_take_off()
        f.fly(2.0, f.with_heartbeat())  # a ground station is heard ...
        assert not texts_with(f, "data link")
        assert f.command(mavlink.MAV_CMD_DO_SET_MODE, CUSTOM, 2, 0, send=f.with_heartbeat()) == \
            mavlink.MAV_RESULT_ACCEPTED  # ALTCTL
        # ... then falls silent: after COM_DL_LOSS_T the failsafe switches to hold (AUTO LOITER)
        hold = f.wait(in_mode(LOITER), 8.0)
        assert hold is not None, f"no hold after the data link loss: {f.statustexts[-4:]}"
        assert texts_with(f, "Failsafe: data link lost, holding")
        assert f.vt.last["HEARTBEAT"].system_status == mavlink.MAV_STATE_CRITICAL
        f.fly(2.0)
        assert -f.vt.last["LOCAL_POSITION_NED"].z > 0.5  # held in the air, not landed
        f.fly(1.0, f.with_heartbeat())
        assert texts_with(f, "Data link regained")
        assert f.vt.last["HEARTBEAT"].custom_mode == LOITER  # the operator decides what comes next
        assert f.command(mavlink.MAV_CMD_NAV_LAND, *([math.nan] * 7), send=f.with_heartbeat()) == \
            mavlink.MAV_RESULT_ACCEPTED
        assert f.wait(disarmed, 20.0, f.with_heartbeat()) is not None, "no landing after the link came back"
    finally:
        f.close()
    assert_ended_on_the_ground(f)


def test_critical_battery_returns_and_the_flight_ends_on_the_ground(tmp_path):
    # a 400 mAh pack at 14 %: low (15 %) at once, critical (7 %) within ~10 s of hover
    f = Flight(tmp_path, params={"COM_LOW_BAT_ACT": 3, "COM_BAT_ACT_T": 1.0, "RTL_RETURN_ALT": 3.0},
               sitl_extra=["--battery-capacity-mah", "400", "--battery-soc", "0.14"])
    try:
        f.arm_and_take_off()
        rtl = f.wait(in_mode(RTL), 40.0)
        assert rtl is not None, f"no return on the critical battery level: {f.statustexts[-5:]}"
        assert texts_with(f, "Warning: low battery level")
        assert texts_with(f, "Failsafe: critical battery level, returning")
        assert f.wait(disarmed, 40.0) is not None, f"the return did not end disarmed: {f.statustexts[-5:]}"
        status = f.wait(lambda m: m.get_type() == "BATTERY_STATUS", 3.0)
    finally:
        f.close()
    assert status is not None and status.charge_state >= mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL
    assert_ended_on_the_ground(f)


def test_geofence_height_breach_lands_below_the_takeoff_altitude(tmp_path):
    f = Flight(tmp_path, params={"MIS_TAKEOFF_ALT": 6.0, "GF_MAX_VER_DIST": 3.0, "GF_ACTION": 5})
    try:
        f.arm()
        assert f.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7)) == mavlink.MAV_RESULT_ACCEPTED
        assert f.wait(in_mode(LAND), 15.0) is not None, f"no landing on the breach: {f.statustexts[-4:]}"
        assert texts_with(f, "Failsafe: geofence (height 3 m), landing")
        assert f.wait(disarmed, 30.0) is not None
    finally:
        f.close()
    s = assert_ended_on_the_ground(f)
    assert 3.0 < s["max_height_m"] < 4.5  # stopped just past the fence, far below the 6 m asked for


@pytest.mark.parametrize("kind", [FailureType.WRONG, FailureType.OFF], ids=["degraded", "off"])
def test_a_failed_motor_is_named_and_the_vehicle_ends_disarmed_on_the_ground(tmp_path, kind):
    f = Flight(tmp_path, params={"SYS_FAILURE_EN": 1, "COM_ACT_FAIL_ACT": 2})
    try:
        f.arm_and_take_off()
        f.fly(1.0)
        assert f.inject(FailureUnit.SYSTEM_MOTOR, kind, 2, 0.4) == mavlink.MAV_RESULT_ACCEPTED
        assert f.wait(disarmed, 30.0) is not None, f"still armed: {f.statustexts[-5:]}"
    finally:
        f.close()
    named = texts_with(f, "Failsafe: motor 2 lost")
    assert named and named[0].endswith("thrust, landing"), f.statustexts[-6:]
    assert not [t for t in f.statustexts if "motor 1" in t or "motor 3" in t or "motor 4" in t]
    if kind is FailureType.WRONG:  # 40 % of its thrust left, made up for: the vehicle lands under control
        assert texts_with(f, "Landing detected") and texts_with(f, "Disarmed after landing")
    else:  # three rotors cannot hold the attitude: the failure detector stops the motors
        assert texts_with(f, "Failure detector")
    s = assert_ended_on_the_ground(f)
    assert s["max_height_m"] < TAKEOFF_ALT_M + 0.3  # never climbing ...
    assert math.hypot(*s["final_ned_m"][:2]) < 10.0  # ... nor drifting away


@pytest.mark.parametrize("unit, kind, finding", [(FailureUnit.SENSOR_GYRO, FailureType.STUCK, "gyro stuck"),
                                                 (FailureUnit.SENSOR_ACCEL, FailureType.OFF, "accel off")],
                         ids=["gyro-stuck", "accel-off"])
def test_a_failed_imu_stops_the_motors(tmp_path, unit, kind, finding):
    # realistic sensors: a noiseless simulated gyro stuck in a still hover reads what a still
    # vehicle's does, and cannot be told from it until the vehicle moves (docs/safety.md)
    f = Flight(tmp_path, params={"SYS_FAILURE_EN": 1}, sitl_extra=["--noise", "realistic", "--seed", "3"])
    try:
        f.arm_and_take_off()
        f.fly(0.5)
        assert f.inject(unit, kind) == mavlink.MAV_RESULT_ACCEPTED
        assert f.wait(disarmed, 2.0) is not None, f"still armed: {f.statustexts[-4:]}"
        assert texts_with(f, f"Failsafe: IMU failure ({finding}), motors off")
        # the vehicle falls; without a working IMU the estimate (and the telemetry paced on it)
        # stops, so this waits on the wall clock: the lockstep plant runs on regardless
        time.sleep(2.0)
        f.off.drain()  # what queued meanwhile (a full socket buffer would drop the answer)
        ack = f.off.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=5.0)  # pre-arm: the IMU is still bad
        refusal = f.off.recv("STATUSTEXT", 3.0, lambda m: m.text.startswith("Arming denied"))
    finally:
        f.close()
    assert ack is not None and ack.result != mavlink.MAV_RESULT_ACCEPTED
    assert refusal is not None and refusal.text == "Arming denied: IMU failure"
    s = assert_ended_on_the_ground(f)
    assert s["max_height_m"] > TAKEOFF_ALT_M - 0.3
