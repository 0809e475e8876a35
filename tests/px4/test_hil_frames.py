"""The pre-built HIL frames against pymavlink: byte-identical frames for random payloads (zero-heavy
ones too, so MAVLink 2 truncation is exercised), pymavlink parses them back to the same values,
`unpack` reads pymavlink's frames, and anything that is not one valid frame of the layout is refused."""
import math
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from px4 import hil_frames

LAYOUTS = {
    "HIL_SENSOR": (hil_frames.HIL_SENSOR, mavlink.MAVLink_hil_sensor_message),
    "HIL_GPS": (hil_frames.HIL_GPS, mavlink.MAVLink_hil_gps_message),
    "HIL_STATE_QUATERNION": (hil_frames.HIL_STATE_QUATERNION, mavlink.MAVLink_hil_state_quaternion_message),
    "HIL_ACTUATOR_CONTROLS": (hil_frames.HIL_ACTUATOR_CONTROLS, mavlink.MAVLink_hil_actuator_controls_message),
}
INT_RANGES = {"B": (0, 255), "H": (0, 65535), "h": (-32768, 32767), "I": (0, 2**32 - 1), "i": (-2**31, 2**31 - 1),
              "Q": (0, 2**64 - 1)}


def _codes(layout):
    """Struct codes of the payload, arrays expanded ('<Q4ff' -> ['Q', 'f', 'f', 'f', 'f', 'f'])."""
    out, count = [], ""
    for ch in layout.payload.format.lstrip("<"):
        if ch.isdigit():
            count += ch
        else:
            out += [ch] * int(count or 1)
            count = ""
    return out


def _random_values(layout, rng, zero_fraction):
    vals = []
    for code in _codes(layout):
        if rng.random() < zero_fraction:
            vals.append(0 if code != "f" else 0.0)
        elif code == "f":
            vals.append(float(np.float32(rng.normal(0.0, 10.0 ** rng.integers(-3, 6)))))
        else:
            lo, hi = INT_RANGES[code]
            vals.append(int(rng.integers(lo, hi, endpoint=True, dtype=np.uint64 if code == "Q" else np.int64)))
    return vals


def _pymavlink_message(cls, wire_values):
    """The pymavlink message with the wire-ordered values (arrays grouped)."""
    by_name, i = {}, 0
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
        if n:
            by_name[name], i = list(wire_values[i:i + n]), i + n
        else:
            by_name[name], i = wire_values[i], i + 1
    return cls(*(by_name[name] for name in cls.fieldnames))


@pytest.mark.parametrize("name", sorted(LAYOUTS))
@pytest.mark.parametrize("zero_fraction", [0.0, 0.5, 1.0])
def test_frames_are_byte_identical_to_pymavlink_and_parse_back(name, zero_fraction):
    layout, cls = LAYOUTS[name]
    rng = np.random.default_rng(len(name) * 100 + int(10 * zero_fraction))
    parser = mavlink.MAVLink(None, 0, 0)
    for _ in range(200):
        vals = _random_values(layout, rng, zero_fraction)
        seq, sysid, compid = (int(v) for v in rng.integers(0, 256, 3))
        mav = mavlink.MAVLink(None, sysid, compid)
        mav.seq = seq
        reference = _pymavlink_message(cls, vals).pack(mav)
        fast = layout.pack(seq, sysid, compid, *vals)
        assert fast == reference
        [msg] = parser.parse_buffer(fast)
        assert msg.get_type() == name and (msg.get_seq(), msg.get_srcSystem(), msg.get_srcComponent()) == (seq, sysid, compid)
        assert layout.unpack(reference) == tuple(vals) == layout.payload.unpack(layout.payload.pack(*vals))


def test_unpack_refuses_what_is_not_one_valid_frame_of_the_layout():
    layout = hil_frames.HIL_SENSOR
    good = layout.pack(7, 1, 25, 123, *([1.5] * 13), 0x3F, 0)
    assert layout.unpack(good) is not None and hil_frames.frame_msg_id(good) == layout.msg_id
    corrupt = bytearray(good)
    corrupt[20] ^= 0x01
    signed = bytearray(good)
    signed[2] = mavlink.MAVLINK_IFLAG_SIGNED
    wrong_extra = struct.pack("<H", 0)  # any CRC but the right one
    bad = [bytes(corrupt), bytes(signed), good[:-1], good + b"\x00", good[:-2] + wrong_extra, b"", good[:5],
           hil_frames.HIL_GPS.pack(0, 1, 25, *([0] * 15)), b"\xfe" + good[1:]]
    for frame in bad:
        assert layout.unpack(frame) is None
    assert hil_frames.frame_msg_id(good[:-1]) == -1 and hil_frames.frame_msg_id(bytes(signed)) == -1
    assert hil_frames.frame_msg_id(b"\xfd\x09garbage") == -1


def test_non_finite_floats_survive_the_round_trip():
    vals = [5, math.nan, math.inf, -math.inf] + [0.0] * 10 + [0x7, 0]
    frame = hil_frames.HIL_SENSOR.pack(0, 1, 25, *vals)
    back = hil_frames.HIL_SENSOR.unpack(frame)
    assert math.isnan(back[1]) and back[2] == math.inf and back[3] == -math.inf and back[14] == 0x7
    [msg] = mavlink.MAVLink(None, 0, 0).parse_buffer(frame)
    assert math.isnan(msg.xacc) and msg.yacc == math.inf
