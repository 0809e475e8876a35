"""Bad input never stops the loop: fuzzed and malformed MAVLink at the GCS and plant ports, with the
real plant in lockstep. The loop rate is measured in vehicle time from the autopilot's own
DEBUG_FLOAT_ARRAY (control steps / time_usec): in lockstep every HIL_SENSOR gets one step."""
import math
import random
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.telemetry import LPV_DEBUG_LAYOUT
from tests.autopilot.conftest import Autopilot, Gcs, Sitl

pytestmark = pytest.mark.process

STEPS = LPV_DEBUG_LAYOUT.index("control steps")
BAD_FRAMES = LPV_DEBUG_LAYOUT.index("bad frames received")


def loop_rate(msgs) -> float:
    first, last = msgs[0], msgs[-1]
    return (last.data[STEPS] - first.data[STEPS]) / ((last.time_usec - first.time_usec) * 1e-6)


def fuzz_datagrams(rng: random.Random, n: int) -> list[bytes]:
    enc = mavlink.MAVLink(None, 255, 190)
    good = [
        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3, 0, 0, 0, 0).pack(enc),
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(enc),
        mavlink.MAVLink_param_request_read_message(1, 1, b"LPV_ALPHA", -1).pack(enc),
    ]
    hostile = [
        mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, [math.nan, 0, 0, 0], 0, 0, 0, 0.5).pack(enc),
        mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 7, [3.0, 0.2, 0, 0], 0, 0, 0, 7.0).pack(enc),
        mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, [1, 0, 0, 0], math.inf, 0, 0, -3).pack(enc),
        mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0, 0, 0, math.nan, 0, 0, 0, 0, 0, 0, 0, 0).pack(enc),
        mavlink.MAVLink_command_long_message(9, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(enc),
        mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, math.inf, math.nan, 0, 0, 0, 0, 0).pack(enc),
        mavlink.MAVLink_param_set_message(1, 1, b"LPV_ALPHA", math.nan, 9).pack(enc),
        mavlink.MAVLink_hil_sensor_message(1, *([math.nan] * 13), 0, 0).pack(enc),
    ]
    out = []
    for i in range(n):
        kind = i % 6
        if kind == 0:
            out.append(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300))))
        elif kind == 1:
            frame = rng.choice(good + hostile)
            out.append(frame[: rng.randint(1, len(frame) - 1)])  # truncated
        elif kind == 2:
            frame = bytearray(rng.choice(good + hostile))
            frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)  # one bit flipped
            out.append(bytes(frame))
        elif kind == 3:
            frame = bytearray(rng.choice(good))
            frame[7:10] = bytes([0xEE, 0xEE, 0x0E])  # unknown message id (CRC cannot match)
            out.append(bytes(frame))
        elif kind == 4:
            out.append(rng.choice(hostile))
        else:
            out.append(b"".join(rng.choice(good + hostile) for _ in range(rng.randint(2, 5))))
    return out


def test_fuzz_and_floods_do_not_stop_the_loop_or_change_its_rate(tmp_path, gcs_port):
    sitl = Sitl()
    ap = Autopilot(tmp_path, gcs_port, plant_port=sitl.port)
    gcs = Gcs(gcs_port)
    rng = random.Random(1234)
    try:
        assert gcs.heartbeat() is not None
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY,
                           50000).result == mavlink.MAV_RESULT_ACCEPTED
        gcs.drain()
        before = gcs.collect(1.5, "DEBUG_FLOAT_ARRAY")
        assert len(before) >= 5
        rate_before = loop_rate(before)
        assert rate_before == pytest.approx(250.0, rel=0.02)

        data = fuzz_datagrams(rng, 6000)
        fuzzer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        targets = [("127.0.0.1", ap.ports["gcs"]), ("127.0.0.1", ap.ports["plant"])]
        during = []
        for chunk in range(0, len(data), 500):
            for d in data[chunk:chunk + 500]:
                for t in targets:
                    fuzzer.sendto(d, t)
            during += gcs.collect(0.1, "DEBUG_FLOAT_ARRAY")
        during += gcs.collect(1.0, "DEBUG_FLOAT_ARRAY")
        fuzzer.close()
        assert ap.alive() and sitl.alive()
        assert len(during) >= 5
        assert loop_rate(during) == pytest.approx(250.0, rel=0.02)
        assert during[-1].data[BAD_FRAMES] > before[-1].data[BAD_FRAMES]
        # still answering, still in its mode (the flood's valid mode switch to LOITER got through)
        ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2, 0)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        texts = [t for t in gcs.statustexts(1.0)]
        assert all(texts.count(t) <= 1 for t in texts if t.startswith("Input:"))
        # never armed by the foreign-target arm command
        assert not gcs.heartbeat().base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    finally:
        gcs.close()
        ap.stop()
        sitl.stop()


def test_malformed_plant_data_is_rejected_and_still_answered(tmp_path, gcs_port):
    """A fake plant sends NaN and non-unit quaternions: every HIL_SENSOR is still answered once."""
    plant = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    plant.bind(("127.0.0.1", 0))
    plant.settimeout(3.0)
    ap = Autopilot(tmp_path, gcs_port, plant_port=plant.getsockname()[1])
    gcs = Gcs(gcs_port)
    enc = mavlink.MAVLink(None, 1, 25)
    dec = mavlink.MAVLink(None, 0, 0)
    try:
        _, ap_addr = plant.recvfrom(65535)  # the autopilot talks first (HEARTBEAT)
        answers = 0
        for k in range(1, 201):
            t = k * 4000
            q = [math.nan, 0, 0, 0] if k % 3 == 0 else ([2.0, 0, 0, 0] if k % 3 == 1 else [1.2, 0, 0, 0])
            plant.sendto(mavlink.MAVLink_hil_state_quaternion_message(t, q, 0, 0, 0, 473977420, 85455940, 488000,
                                                                      0, 0, 0, 0, 0, 0, 0, -1000).pack(enc), ap_addr)
            acc = [0.0, 0.0, -9.81] if k % 2 else [math.inf, 0.0, 0.0]
            plant.sendto(mavlink.MAVLink_hil_sensor_message(t, *acc, 0, 0, 0, 0.2, 0, 0.4, 1013, 0, 0, 20, 0x1FFF,
                                                            0).pack(enc), ap_addr)
            for _ in range(10):
                data, _ = plant.recvfrom(65535)
                msgs = [m for m in (dec.parse_buffer(data) or []) if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
                if msgs:
                    assert msgs[0].time_usec == t and msgs[0].flags & 1
                    assert list(msgs[0].controls[:4]) == [0.0] * 4  # disarmed
                    answers += 1
                    break
        assert answers == 200
        texts = gcs.statustexts(1.5)
        assert any("plant" in t for t in texts if t.startswith("Input:"))
        assert ap.alive()
    finally:
        gcs.close()
        ap.stop()
        plant.close()
