"""The rules every incoming message shares (echoes, addressing, unknown and unhandled types,
handler errors) and the handlers that only route fields: no processes, no sockets."""
import math

import pytest

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink import router
from autopilot.mavlink.faults import InputFault
from px4.modes import FlightMode
from tests.mavlink.fakes import Env, command_long, wire


def test_own_echo_is_dropped_and_foreign_targets_are_counted_not_handled():
    env = Env()
    link = env.links[0]
    router.route(env.ctx, link, command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, src_system=1, src_component=1))
    assert link.sent == [] and env.faults.total == 0
    router.route(env.ctx, link, command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=(2, 1)))
    assert link.sent == [] and env.faults.counts[InputFault.FOREIGN_TARGET] == 1
    router.route(env.ctx, link, command_long(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, target=(0, 0)))
    assert [m.get_type() for m in link.sent] == ["COMMAND_ACK"]  # broadcast target is ours


def test_unhandled_types_are_counted_quietly_and_a_raising_handler_is_contained():
    env = Env()
    link = env.links[0]
    router.route(env.ctx, link, wire(mavlink.MAVLink_rc_channels_override_message(1, 1, *([1500] * 8))))
    assert env.faults.counts[InputFault.UNHANDLED_MESSAGE] == 1 and env.faults.drain_reports() == []

    def boom(ctx, lnk, msg):
        raise ValueError("bad value")

    router.route(env.ctx, link, wire(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), {"HEARTBEAT": boom})
    assert env.faults.counts[InputFault.BAD_COMMAND] == 1
    assert env.faults.drain_reports() == ["Input: HEARTBEAT: ValueError"]


def test_set_mode_needs_the_custom_flag_and_goes_to_the_commander():
    env = Env()
    link = env.links[0]
    router.route(env.ctx, link, wire(mavlink.MAVLink_set_mode_message(1, 0, FlightMode.AUTO_LOITER.custom_mode)))
    assert env.commander.mode is FlightMode.ALTCTL and env.faults.counts[InputFault.BAD_COMMAND] == 1
    router.route(env.ctx, link, wire(mavlink.MAVLink_set_mode_message(
        1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, FlightMode.AUTO_LOITER.custom_mode)))
    assert env.commander.mode is FlightMode.AUTO_LOITER
    router.route(env.ctx, link, wire(mavlink.MAVLink_set_mode_message(
        1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, FlightMode.MANUAL.custom_mode)))
    assert env.commander.mode is FlightMode.AUTO_LOITER
    assert any("MANUAL" in n.text for n in env.commander.drain_notices())


def test_setpoint_messages_reach_the_offboard_input_as_typed_fields():
    env = Env()
    link = env.links[1]
    q = [math.cos(0.1), math.sin(0.1), 0.0, 0.0]
    router.route(env.ctx, link, wire(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, q, 0.1, 0.2, 0.3, 0.6)))
    router.route(env.ctx, link, wire(mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, 1499, 0, 0, -3.0, 0, 0, -0.5, 0, 0, 0, 0.7, 0)))
    (kind, q_got, rates, thrust, mask, _), pos = env.offboard.calls
    assert kind == "attitude" and mask == 7 and abs(thrust - 0.6) < 1e-6 and rates == pytest.approx((0.1, 0.2, 0.3))
    assert q_got == tuple(float(v) for v in wire(mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, 7, q, 0, 0, 0, 0)).q)
    assert pos[:3] == ("position", 1, 1499) and abs(pos[3] + 3.0) < 1e-6 and abs(pos[4] + 0.5) < 1e-6


def test_timesync_request_is_answered_with_vehicle_time_and_ftp_gets_a_nak():
    env = Env()
    env.clock.t_us = 1_234_000
    link = env.links[0]
    router.route(env.ctx, link, wire(mavlink.MAVLink_timesync_message(0, 42)))
    (ts,) = link.sent
    assert (ts.tc1, ts.ts1) == (1_234_000_000, 42)
    router.route(env.ctx, link, wire(mavlink.MAVLink_timesync_message(5, 42)))  # an answer: ignored
    assert len(link.sent) == 1
    router.route(env.ctx, link, wire(mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, [0] * 251)))
    assert link.sent[-1].get_type() == "FILE_TRANSFER_PROTOCOL" and link.sent[-1].payload[3] == 129  # NAK
