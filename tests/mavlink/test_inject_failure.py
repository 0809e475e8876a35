"""MAV_CMD_INJECT_FAILURE on the vehicle's side: SYS_FAILURE_EN, the check against what the plant
simulates, the relay to the plant and the plant's answer reported to the operator (handlers on a
HandlerContext of real pure cores; the plant is the list the relay sends to)."""
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.failure_injection import PLANT_ACK_TIMEOUT_US
from autopilot.mavlink import router
from px4.failure import FailureType, FailureUnit
from px4.wire import Severity
from tests.mavlink.fakes import Env, acks, command_long

INJECT = mavlink.MAV_CMD_INJECT_FAILURE


def inject(env, unit, kind, instance=0, param4=0.0):
    router.route(env.ctx, env.links[0], command_long(INJECT, unit, kind, instance, param4, 0, 0, 0))
    return acks(env.links[0])[-1].result


def plant_ack(env, result=mavlink.MAV_RESULT_ACCEPTED):
    return env.failures.on_plant_ack(mavlink.MAVLink_command_ack_message(INJECT, result, 0, 0, 1, 1))


def test_refused_unless_sys_failure_en():
    env = Env()
    assert inject(env, FailureUnit.SENSOR_GPS, FailureType.OFF) == mavlink.MAV_RESULT_DENIED
    assert env.plant_sent == []
    assert env.gcs.statustexts[-1] == (Severity.WARNING, "Failure injection disabled (SYS_FAILURE_EN = 0)")


def test_relayed_to_the_plant_and_reported_when_it_is_carried_out():
    env = Env()
    env.params.set("SYS_FAILURE_EN", 1)
    assert inject(env, FailureUnit.SENSOR_GPS, FailureType.OFF) == mavlink.MAV_RESULT_ACCEPTED
    (sent,) = env.plant_sent
    assert (sent.command, sent.param1, sent.param2, sent.param3) == (INJECT, 4.0, 1.0, 0.0)
    assert plant_ack(env)
    assert env.gcs.statustexts[-1] == (Severity.WARNING, "Failure injected: gps off")
    assert inject(env, FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, 2, 0.3) == mavlink.MAV_RESULT_ACCEPTED
    assert env.plant_sent[-1].param4 == pytest.approx(0.3)
    assert plant_ack(env)
    assert env.gcs.statustexts[-1] == (Severity.WARNING, "Failure injected: motor 2 degraded to 30% thrust")
    assert set(env.failures.active) == {"SENSOR_GPS/0", "SYSTEM_MOTOR/2"}
    assert inject(env, FailureUnit.SENSOR_GPS, FailureType.OK) == mavlink.MAV_RESULT_ACCEPTED
    assert plant_ack(env) and set(env.failures.active) == {"SYSTEM_MOTOR/2"}
    assert env.gcs.statustexts[-1] == (Severity.INFO, "Failure cleared: gps")


def test_what_the_plant_does_not_simulate_is_unsupported_and_not_sent():
    env = Env()
    env.params.set("SYS_FAILURE_EN", 1)
    for unit, kind, instance in ((FailureUnit.SENSOR_AIRSPEED, FailureType.OFF, 0),
                                 (FailureUnit.SENSOR_GYRO, FailureType.SLOW, 0),
                                 (FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 7),
                                 (FailureUnit.SYSTEM_MAVLINK_SIGNAL, FailureType.OFF, 0)):
        assert inject(env, unit, kind, instance) == mavlink.MAV_RESULT_UNSUPPORTED
    assert env.plant_sent == []
    assert env.gcs.statustexts[-1][1].startswith("Failure injection: ")


def test_a_refusal_or_silence_of_the_plant_is_reported():
    env = Env()
    env.params.set("SYS_FAILURE_EN", 1)
    inject(env, FailureUnit.SENSOR_BARO, FailureType.STUCK)
    assert plant_ack(env, mavlink.MAV_RESULT_UNSUPPORTED)
    assert env.gcs.statustexts[-1] == (Severity.ERROR, "Failure injection refused by the plant: baro stuck")
    assert env.failures.active == {}
    inject(env, FailureUnit.SENSOR_MAG, FailureType.GARBAGE)
    env.failures.service(env.clock() + PLANT_ACK_TIMEOUT_US + 1)
    assert env.gcs.statustexts[-1] == (Severity.ERROR, "Failure injection: no answer from the plant for mag garbage")
    assert not plant_ack(env)  # nothing pending any more: a late answer is not mistaken for another
