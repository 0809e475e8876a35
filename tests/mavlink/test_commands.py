"""COMMAND_LONG / COMMAND_INT -> one COMMAND_ACK, with the commander, the streams and requested
messages behind it: handlers on a HandlerContext of real pure cores and fakes, no processes."""
import math

import pytest

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.types import Observation
from autopilot.mavlink import router
from px4.modes import FlightMode
from px4.wire import FORCE_ARM_MAGIC, Severity
from tests.mavlink.fakes import HOME, Env, acks, command_long, wire

READY = Observation(plant_alive=True, estimator_valid=True, gains_verified=True, controller_ready=True)
NAN7 = [math.nan] * 7


def ack_result(env, cmd, *params, link=0):
    router.route(env.ctx, env.links[link], command_long(cmd, *params))
    ack = acks(env.links[link])[-1]
    assert ack.command == cmd and (ack.target_system, ack.target_component) == (255, 190)
    return ack.result


def test_arming_follows_the_prearm_checks_and_is_idempotent():
    env = Env()
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    assert ack_result(env, arm, 1) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED and not env.commander.armed
    env.commander.observe(READY)
    assert ack_result(env, arm, 1) == mavlink.MAV_RESULT_ACCEPTED and env.commander.armed
    assert ack_result(env, arm, 1) == mavlink.MAV_RESULT_ACCEPTED  # a client's retry
    assert ack_result(env, arm, 0) == mavlink.MAV_RESULT_ACCEPTED and not env.commander.armed
    assert ack_result(env, arm, 0.5) == mavlink.MAV_RESULT_DENIED  # neither 0 nor 1
    assert env.gcs.statustexts[-1] == (Severity.ERROR, "ARM_DISARM param1 0.5 is not 0 or 1")


def test_force_arming_skips_the_estimator_check_but_not_a_missing_controller():
    env = Env()
    env.commander.observe(Observation(plant_alive=True, estimator_valid=False, gains_verified=True,
                                      controller_ready=True))
    assert ack_result(env, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_ARM_MAGIC) == mavlink.MAV_RESULT_ACCEPTED
    env2 = Env()
    env2.commander.observe(Observation(plant_alive=True, estimator_valid=True, gains_verified=True,
                                       controller_ready=False))
    assert ack_result(env2, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_ARM_MAGIC) == mavlink.MAV_RESULT_DENIED


def test_do_set_mode_and_nav_commands_reach_the_commander():
    env = Env()
    env.commander.observe(READY)
    custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_MODE, custom, 4, 3) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.mode is FlightMode.AUTO_LOITER
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_MODE, 0, 4, 3) == mavlink.MAV_RESULT_DENIED  # no custom flag
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_MODE, custom, 1, 0) == mavlink.MAV_RESULT_DENIED  # MANUAL: no sticks
    assert ack_result(env, mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7[:6], HOME.alt_amsl_m + 4.0) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.mode is FlightMode.AUTO_TAKEOFF and env.commander.guidance().kind.name == "IDLE"
    assert ack_result(env, mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7[:6], HOME.alt_amsl_m - 1.0) == mavlink.MAV_RESULT_DENIED
    assert ack_result(env, mavlink.MAV_CMD_NAV_LAND, *NAN7) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.mode is FlightMode.AUTO_LAND
    assert ack_result(env, 31337) == mavlink.MAV_RESULT_UNSUPPORTED


def test_takeoff_altitude_is_read_relative_to_home():
    env = Env()
    env.commander.observe(READY)
    env.commander.arm()
    ack_result(env, mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7[:6], HOME.alt_amsl_m + 7.5)
    g = env.commander.guidance()
    env.clock.t_us += 100_000_000
    assert env.commander.guidance().altitude_m == 7.5 and g.kind.name == "TAKEOFF"


def test_message_intervals_are_set_per_link_and_reported():
    env = Env()
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    assert ack_result(env, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, 20_000) == mavlink.MAV_RESULT_ACCEPTED
    assert env.gcs.streams_for(env.links[0]).interval_us(att) == 20_000
    assert env.gcs.streams_for(env.links[1]).interval_us(att) == 10_000  # the onboard link keeps its default
    assert ack_result(env, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att) == mavlink.MAV_RESULT_ACCEPTED
    interval = [m for m in env.links[0].sent if m.get_type() == "MESSAGE_INTERVAL"][-1]
    assert (interval.message_id, interval.interval_us) == (att, 20_000)
    assert ack_result(env, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att, -1) == mavlink.MAV_RESULT_ACCEPTED
    assert env.gcs.streams_for(env.links[0]).interval_us(att) == 0
    assert ack_result(env, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == mavlink.MAV_RESULT_DENIED
    assert ack_result(env, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, math.nan, 1000) == mavlink.MAV_RESULT_DENIED


def test_requested_messages_follow_the_ack_and_unavailable_ones_are_denied():
    home = mavlink.MAVLINK_MSG_ID_HOME_POSITION
    msg = mavlink.MAVLink_home_position_message(0, 0, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0)
    env = Env(available={home: [msg]})
    assert ack_result(env, mavlink.MAV_CMD_REQUEST_MESSAGE, home) == mavlink.MAV_RESULT_ACCEPTED
    assert env.links[0].types() == ["COMMAND_ACK", "HOME_POSITION"]
    assert ack_result(env, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_BATTERY_STATUS) == \
        mavlink.MAV_RESULT_DENIED
    assert env.links[0].types()[-1] == "COMMAND_ACK"


def test_command_int_carries_the_same_request():
    env = Env()
    env.commander.observe(READY)
    msg = wire(mavlink.MAVLink_command_int_message(1, 1, 6, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0,
                                                   1, 0, 0, 0, 0, 0, 0))
    router.route(env.ctx, env.links[0], msg)
    assert acks(env.links[0])[-1].result == mavlink.MAV_RESULT_ACCEPTED and env.commander.armed


FLYING = Observation(10.0, 0.0, 0.0, True, True, True, True, pos_ne_m=(1.0, 2.0), horizontal_ok=True, origin=HOME)


def in_the_air(env):
    env.commander.observe(FLYING)
    env.commander.arm()
    env.clock.t_us += 10_000
    env.commander.observe(FLYING)
    assert env.commander.in_air


def command_int(env, cmd, frame, p1=0.0, p2=0.0, p3=0.0, p4=math.nan, x=0, y=0, z=math.nan):
    router.route(env.ctx, env.links[0], wire(mavlink.MAVLink_command_int_message(1, 1, frame, cmd, 0, 0, p1, p2, p3, p4,
                                                                                 x, y, z)))
    return acks(env.links[0])[-1].result


def test_reposition_as_mavsdk_sends_it_goes_to_the_point_in_auto_loiter():
    env = Env()
    lat, lon, _ = HOME.to_geodetic((30.0, -10.0, 0.0))
    x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
    assert command_int(env, mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_GLOBAL_INT, -1, 1, 0, math.nan, x, y,
                       HOME.alt_amsl_m + 6.0) == mavlink.MAV_RESULT_DENIED  # not flying
    in_the_air(env)
    assert command_int(env, mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_GLOBAL_INT, -1, 1, 0, 0.5, x, y,
                       HOME.alt_amsl_m + 6.0) == mavlink.MAV_RESULT_ACCEPTED
    leg = env.commander.navigator.leg
    assert env.commander.mode is FlightMode.AUTO_LOITER and leg.kind.name == "GOTO" and leg.psi_rad == 0.5
    assert leg.target_ned_m[:2] == pytest.approx((30.0, -10.0), abs=0.01)  # 1e-7 deg is ~1 cm
    assert leg.target_ned_m[2] == pytest.approx(-6.0)
    # COMMAND_LONG, latitude/longitude NaN and a relative altitude frame unavailable: here, at the AMSL altitude
    assert ack_result(env, mavlink.MAV_CMD_DO_REPOSITION, 2.0, 1, 0, math.nan, math.nan, math.nan,
                      HOME.alt_amsl_m + 4.0) == mavlink.MAV_RESULT_ACCEPTED
    leg = env.commander.navigator.leg
    assert leg.target_ned_m == pytest.approx((1.0, 2.0, -4.0)) and leg.speed_xy_m_s == 2.0
    assert command_int(env, mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -1, 1, 0,
                       math.nan, x, y, 3.0) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.navigator.leg.target_ned_m[2] == pytest.approx(-3.0)


def test_return_home_and_mission_start_commands():
    env = Env()
    assert ack_result(env, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_DENIED  # on the ground
    assert ack_result(env, mavlink.MAV_CMD_MISSION_START, 0, 0) == mavlink.MAV_RESULT_DENIED  # no mission
    in_the_air(env)
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_HOME, 1) == mavlink.MAV_RESULT_ACCEPTED  # here
    assert env.commander.navigator.home_ned_m == (1.0, 2.0, -10.0)
    assert env.links[0].types()[-1] == "COMMAND_ACK"  # the fake GCS has no HOME_POSITION to send
    lat, lon, _ = HOME.to_geodetic((-5.0, 5.0, 0.0))
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, HOME.alt_amsl_m) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.navigator.home_ned_m == pytest.approx((-5.0, 5.0, 0.0), abs=0.1)  # COMMAND_LONG's float32
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, math.nan, lon, 1.0) == mavlink.MAV_RESULT_DENIED
    assert ack_result(env, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.mode is FlightMode.AUTO_RTL
    assert env.commander.navigator.leg.target_ned_m[:2] == pytest.approx((-5.0, 5.0), abs=0.1)
    from tests.mavlink.test_mission_protocol import item, upload
    upload(env, env.links[0], [item(0), item(1, 1e-4)])
    assert ack_result(env, mavlink.MAV_CMD_MISSION_START, 1, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.mode is FlightMode.AUTO_MISSION and env.commander.navigator.mission.current_seq == 1
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert env.commander.navigator.mission.current_seq == 0
    assert ack_result(env, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 9) == mavlink.MAV_RESULT_DENIED


def test_get_home_position_sends_it_after_the_ack():
    home = mavlink.MAVLINK_MSG_ID_HOME_POSITION
    env = Env(available={home: [mavlink.MAVLink_home_position_message(0, 0, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0)]})
    assert ack_result(env, mavlink.MAV_CMD_GET_HOME_POSITION) == mavlink.MAV_RESULT_ACCEPTED
    assert env.links[0].types()[-2:] == ["COMMAND_ACK", "HOME_POSITION"]
    assert ack_result(Env(), mavlink.MAV_CMD_GET_HOME_POSITION) == mavlink.MAV_RESULT_DENIED
