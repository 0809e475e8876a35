"""Real-time deadline loop and the serial link (pty pair), as real processes."""
import os
import select
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.telemetry import LPV_DEBUG_LAYOUT
from tests.autopilot.conftest import Autopilot, Gcs

pytestmark = pytest.mark.process

STEPS = LPV_DEBUG_LAYOUT.index("control steps")
MISSED = LPV_DEBUG_LAYOUT.index("deadline slots skipped by overruns (real time)")


def test_realtime_loop_keeps_absolute_deadlines(tmp_path, gcs_port):
    ap = Autopilot(tmp_path, gcs_port, extra=["--realtime"])
    gcs = Gcs(gcs_port)
    try:
        assert gcs.heartbeat() is not None
        gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, 100000)
        gcs.drain()
        msgs = gcs.collect(2.5, "DEBUG_FLOAT_ARRAY")
        assert len(msgs) >= 10
        a, b = msgs[0], msgs[-1]
        slots = (b.data[STEPS] - a.data[STEPS]) + (b.data[MISSED] - a.data[MISSED])
        expected = (b.time_usec - a.time_usec) * 250e-6
        # every slot either served or skipped by an overrun (one overrun may skip many slots on a
        # loaded machine; the skipped ones are counted); the figures are published once per slack,
        # so the two ends may be a slot or two apart
        assert abs(slots - expected) <= 3, (slots, expected)
    finally:
        gcs.close()
        ap.stop()


def test_serial_link_over_a_pty_pair(tmp_path, gcs_port):
    master, slave = os.openpty()
    ap = Autopilot(tmp_path, gcs_port, extra=["--serial", f"serial:{os.ttyname(slave)}:57600"])
    parser = mavlink.MAVLink(None, 0, 0)
    parser.robust_parsing = True
    enc = mavlink.MAVLink(None, 255, 190)

    def read_until(pred, timeout_s=5.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            r, _, _ = select.select([master], [], [], 0.1)
            if not r:
                continue
            for m in parser.parse_buffer(os.read(master, 4096)) or []:
                if m.get_type() != "BAD_DATA" and pred(m):
                    return m
        return None

    try:
        hb = read_until(lambda m: m.get_type() == "HEARTBEAT")
        assert hb is not None and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
        os.write(master, mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                                              1, 4, 3, 0, 0, 0, 0).pack(enc))
        ack = read_until(lambda m: m.get_type() == "COMMAND_ACK")
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert read_until(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == (4 << 16 | 3 << 24))
    finally:
        ap.stop()
        os.close(master)
        os.close(slave)
