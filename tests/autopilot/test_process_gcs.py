"""The autopilot process toward a pymavlink ground station over loopback UDP (no plant needed)."""
import math
import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.params.table import BY_NAME, PARAMS
from tests.autopilot.conftest import Autopilot, Gcs

pytestmark = pytest.mark.process

MODE_ALTCTL = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2, 0)
MODE_LOITER = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3)
MODE_OFFBOARD = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)


def param_value(gcs: Gcs, name: str, timeout_s=3.0):
    return gcs.recv("PARAM_VALUE", timeout_s, lambda m: m.param_id == name)


def decoded(msg) -> float:
    if msg.param_type == mavlink.MAV_PARAM_TYPE_INT32:
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
    return msg.param_value


def set_param(gcs: Gcs, name: str, value: float):
    spec = BY_NAME.get(name)
    if spec is not None and spec.type.name == "INT32":
        wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        gcs.mav.param_set_send(1, 1, name.encode(), wire, mavlink.MAV_PARAM_TYPE_INT32)
    else:
        gcs.mav.param_set_send(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)


def test_heartbeat_is_px4_quadrotor_in_standby(gcs):
    hb = gcs.heartbeat()
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == 2 << 16 and hb.system_status == mavlink.MAV_STATE_STANDBY


def test_arming_refused_without_plant_with_reason(gcs):
    gcs.drain()
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert ack.target_system == 255 and ack.target_component == 190
    text = gcs.recv("STATUSTEXT", 2.0, lambda m: "Arming denied" in m.text)
    assert text is not None and "plant" in text.text
    # forcing does not help without plant data: there is nothing to fly with
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert not gcs.heartbeat().base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_mode_switches_show_in_heartbeat_and_unsupported_are_denied(gcs):
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_LOITER)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == (4 << 16 | 3 << 24)) is not None
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_ALTCTL)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == 2 << 16) is not None
    ack = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == (4 << 16 | 2 << 24)) is not None
    ack = gcs.command(mavlink.MAV_CMD_NAV_LAND, *([math.nan] * 7))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == (4 << 16 | 6 << 24)) is not None
    gcs.drain()
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 1, 0)  # MANUAL
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert gcs.recv("STATUSTEXT", 2, lambda m: "not supported" in m.text) is not None
    # pymavlink's own PX4 mode helper (SET_MODE message / DO_SET_MODE) understands our modes
    gcs.conn.set_mode_px4("LOITER", None, None)
    assert gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == (4 << 16 | 3 << 24)) is not None


def test_offboard_entry_needs_setpoint_and_loss_leaves_offboard(gcs):
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_OFFBOARD)
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert gcs.recv("STATUSTEXT", 2, lambda m: "Offboard denied" in m.text) is not None
    for _ in range(3):
        gcs.mav.set_attitude_target_send(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5)
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_OFFBOARD)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == 6 << 16) is not None
    # no more setpoints: after COM_OF_LOSS_T the vehicle leaves offboard (disarmed: to hold)
    assert gcs.recv("STATUSTEXT", 5, lambda m: "Offboard setpoints lost" in m.text) is not None
    assert gcs.recv("HEARTBEAT", 3, lambda m: m.custom_mode == (4 << 16 | 3 << 24)) is not None


def test_commands_duplicates_nan_params_and_wrong_target(gcs):
    first = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_LOITER, *([math.nan] * 4))
    again = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_LOITER, *([math.nan] * 4), confirmation=1)
    assert first.result == again.result == mavlink.MAV_RESULT_ACCEPTED
    # disarm while disarmed is accepted (idempotent), NaN in unused params
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, *([math.nan] * 6))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    # NaN where a value is needed: denied, loop keeps going
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, math.nan, math.nan)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert gcs.command(31999).result == mavlink.MAV_RESULT_UNSUPPORTED
    # addressed to another system or component: ignored, no ack
    gcs.drain()
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_ALTCTL, target=(7, 1), timeout_s=1.0) is None
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_ALTCTL, target=(1, 99), timeout_s=1.0) is None
    assert gcs.heartbeat().custom_mode == (4 << 16 | 3 << 24)
    # broadcast target 0 is for us
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, *MODE_ALTCTL, target=(0, 0)).result == mavlink.MAV_RESULT_ACCEPTED
    # COMMAND_INT works too
    gcs.mav.command_int_send(1, 1, 0, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, *MODE_LOITER, 0, 0, 0, 0)
    ack = gcs.recv("COMMAND_ACK", 3, lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED


def test_request_message_autopilot_version_and_home(gcs):
    ack = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ver = gcs.recv("AUTOPILOT_VERSION", 3)
    for cap in (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
                mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT, mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET):
        assert ver.capabilities & cap
    assert not ver.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_FTP
    # no plant data yet: no home position
    ack = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    ack = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED and gcs.recv("EXTENDED_SYS_STATE", 2) is not None


def test_message_interval_changes_stream_rate(gcs):
    def rate(name, seconds=2.0):
        msgs = gcs.collect(seconds, name)
        if len(msgs) < 2:
            return 0.0
        return (len(msgs) - 1) / ((msgs[-1].time_boot_ms - msgs[0].time_boot_ms) * 1e-3)

    base = rate("ATTITUDE_TARGET", 3.0)
    assert 1.5 <= base <= 2.5  # PX4 normal-mode default: 2 Hz
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, 20000)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    gcs.drain()
    fast = rate("ATTITUDE_TARGET", 2.0)
    assert 40.0 <= fast <= 55.0
    gcs.mav.command_long_send(1, 1, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                              mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, 0, 0, 0, 0, 0, 0)
    mi = gcs.recv("MESSAGE_INTERVAL", 2)
    assert mi.interval_us == 20000
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, -1).result == 0
    gcs.drain()
    assert gcs.collect(1.5, "ATTITUDE_TARGET") == []
    # A message the vehicle has no stream for (it measures no vibration) is refused.
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VIBRATION, 100000)
    assert ack.result == mavlink.MAV_RESULT_DENIED


def test_parameter_list_read_set_and_refusals(gcs):
    gcs.mav.param_request_list_send(1, 1)
    values = {}
    for msg in gcs.collect(3.0, "PARAM_VALUE"):
        values[msg.param_id] = msg
        if len(values) == len(PARAMS):
            break
    assert set(values) == {p.name for p in PARAMS}
    rate = values["LPV_RATE_HZ"]
    assert rate.param_type == mavlink.MAV_PARAM_TYPE_INT32 and decoded(rate) == 250 and rate.param_count == len(PARAMS)
    gcs.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
    assert param_value(gcs, "MIS_TAKEOFF_ALT").param_value == pytest.approx(2.5)
    gcs.mav.param_request_read_send(1, 1, b"", values["COM_OBL_ACT"].param_index)
    assert decoded(param_value(gcs, "COM_OBL_ACT")) == 0
    set_param(gcs, "MIS_TAKEOFF_ALT", 4.5)
    assert param_value(gcs, "MIS_TAKEOFF_ALT").param_value == pytest.approx(4.5)
    set_param(gcs, "COM_OBL_ACT", 1)
    assert decoded(param_value(gcs, "COM_OBL_ACT")) == 1
    gcs.drain()
    set_param(gcs, "MIS_TAKEOFF_ALT", 1000.0)  # out of range: the old value comes back
    assert param_value(gcs, "MIS_TAKEOFF_ALT").param_value == pytest.approx(4.5)
    assert gcs.recv("STATUSTEXT", 2, lambda m: "MIS_TAKEOFF_ALT refused" in m.text) is not None
    set_param(gcs, "NO_SUCH_PARAM", 1.0)
    assert gcs.recv("STATUSTEXT", 2, lambda m: "unknown NO_SUCH_PARAM" in m.text) is not None
    set_param(gcs, "MIS_TAKEOFF_ALT", math.nan)
    assert param_value(gcs, "MIS_TAKEOFF_ALT").param_value == pytest.approx(4.5)


def test_parameters_persist_across_restart(tmp_path, gcs_port):
    params_file = tmp_path / "persist.json"
    ap = Autopilot(tmp_path, gcs_port, params_file=params_file)
    g = Gcs(gcs_port)
    try:
        assert g.heartbeat() is not None
        set_param(g, "COM_OF_LOSS_T", 2.5)
        assert param_value(g, "COM_OF_LOSS_T").param_value == pytest.approx(2.5)
        set_param(g, "LPV_SCHEME", 2)
        assert decoded(param_value(g, "LPV_SCHEME")) == 2
    finally:
        ap.stop()
        g.close()
    ap = Autopilot(tmp_path, gcs_port, params_file=params_file)
    g = Gcs(gcs_port)
    try:
        assert g.heartbeat() is not None
        g.mav.param_request_read_send(1, 1, b"COM_OF_LOSS_T", -1)
        assert param_value(g, "COM_OF_LOSS_T").param_value == pytest.approx(2.5)
        g.mav.param_request_read_send(1, 1, b"LPV_SCHEME", -1)
        assert decoded(param_value(g, "LPV_SCHEME")) == 2
    finally:
        ap.stop()
        g.close()


def test_ftp_is_nakked_and_timesync_answered(gcs):
    payload = struct.pack("<HBBBBBBI", 7, 0, 4, 0, 0, 0, 0, 0) + b"@PARAM/param.pck\0"
    gcs.mav.file_transfer_protocol_send(0, 1, 1, list(payload.ljust(251, b"\0")))
    reply = gcs.recv("FILE_TRANSFER_PROTOCOL", 2)
    seq, _, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(reply.payload))
    assert opcode == 129 and req_opcode == 4 and seq == 8
    gcs.mav.timesync_send(0, 123456789)
    ts = gcs.recv("TIMESYNC", 2, lambda m: m.ts1 == 123456789)
    assert ts is not None and ts.tc1 > 0
