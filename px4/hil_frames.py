"""MAVLink 2 frames of the four hot HIL messages, packed and unpacked with pre-built structs.

Every lockstep step the plant sends HIL_SENSOR (and HIL_GPS, HIL_STATE_QUATERNION when due) and the
autopilot answers with HIL_ACTUATOR_CONTROLS. pymavlink's generic path builds a message object, a
header object and a byte-at-a-time parser state for each of them (5-12 µs a message); this module
writes and reads the same bytes directly (about 1 µs). docs/timing.md, "Lockstep speed".

Frame (MAVLink 2, unsigned)::

    0xFD | len | incompat 0 | compat 0 | seq | sysid | compid | msgid (3 bytes LE) | payload[len] | crc (2 bytes LE)

- payload: the fields in wire order (by type size, extensions last), little endian; trailing zero
  bytes are cut (MAVLink 2 payload truncation) but at least one byte is kept; a receiver pads a
  short payload with zeros back to its full size.
- crc: CRC-16/MCRF4XX (`fastcrc`) over the bytes after the 0xFD up to the end of the payload,
  then over the message's `crc_extra` byte.

The layouts (`msg_id`, `crc_extra`, struct format) are read from pymavlink's dialect classes, so
the two cannot drift apart; `tests/px4/test_hil_frames.py` holds the frames byte-identical to
pymavlink's and parses them with pymavlink. Anything that is not exactly one valid unsigned frame
of a known layout (`unpack` returns None) goes to the caller's generic pymavlink path, which keeps
its robustness rules (bad data, truncated frames, unknown ids) unchanged.
"""
from __future__ import annotations

import struct

from fastcrc.crc16 import mcrf4xx
from pymavlink.dialects.v20 import common as mavlink

STX_V2 = 0xFD
HEADER_LEN = 10
CRC_LEN = 2
_HEADER = struct.Struct("<BBBBBBBHB")


class FrameLayout:
    """The wire layout of one MAVLink 2 message type.

    Parameters
    ----------
    message_class : a pymavlink `MAVLink_*_message` class (its id, crc_extra and struct format)
    """

    __slots__ = ("name", "msg_id", "crc_extra", "payload", "size", "_extra", "_id_lo", "_id_hi", "_zeros")

    def __init__(self, message_class) -> None:
        self.name: str = message_class.msgname
        self.msg_id: int = int(message_class.id)
        self.crc_extra: int = int(message_class.crc_extra)
        self.payload = struct.Struct(message_class.unpacker.format)
        self.size: int = self.payload.size
        self._extra = bytes([self.crc_extra])
        self._id_lo, self._id_hi = self.msg_id & 0xFFFF, self.msg_id >> 16
        self._zeros = bytes(self.size)

    def pack(self, seq: int, sysid: int, compid: int, *values) -> bytes:
        """One frame with the payload `values` in wire order (`payload.format`)."""
        payload = self.payload.pack(*values).rstrip(b"\x00") or b"\x00"
        body = _HEADER.pack(STX_V2, len(payload), 0, 0, seq & 0xFF, sysid, compid, self._id_lo, self._id_hi) + payload
        crc = mcrf4xx(self._extra, mcrf4xx(body[1:]))
        return body + crc.to_bytes(2, "little")

    def unpack(self, frame: bytes) -> tuple | None:
        """The payload values (wire order) of `frame` if it is exactly one valid unsigned frame of
        this type (right id, length and CRC), else None."""
        n = len(frame)
        if n < HEADER_LEN + CRC_LEN + 1 or frame[0] != STX_V2 or frame[2] != 0:
            return None
        plen = frame[1]
        if n != HEADER_LEN + plen + CRC_LEN or plen > self.size:
            return None
        if frame[7] | frame[8] << 8 | frame[9] << 16 != self.msg_id:
            return None
        if mcrf4xx(self._extra, mcrf4xx(frame[1:n - CRC_LEN])) != frame[n - 2] | frame[n - 1] << 8:
            return None
        if plen == self.size:
            return self.payload.unpack_from(frame, HEADER_LEN)
        return self.payload.unpack(frame[HEADER_LEN:n - CRC_LEN] + self._zeros[plen:])


def frame_msg_id(frame: bytes) -> int:
    """The message id of a datagram that looks like one unsigned MAVLink 2 frame (header and
    length agree), else -1. No CRC check: `FrameLayout.unpack` does that."""
    n = len(frame)
    if n < HEADER_LEN + CRC_LEN + 1 or frame[0] != STX_V2 or frame[2] != 0 or n != HEADER_LEN + frame[1] + CRC_LEN:
        return -1
    return frame[7] | frame[8] << 8 | frame[9] << 16


HIL_SENSOR = FrameLayout(mavlink.MAVLink_hil_sensor_message)
HIL_GPS = FrameLayout(mavlink.MAVLink_hil_gps_message)
HIL_STATE_QUATERNION = FrameLayout(mavlink.MAVLink_hil_state_quaternion_message)
HIL_ACTUATOR_CONTROLS = FrameLayout(mavlink.MAVLink_hil_actuator_controls_message)

# wire order of the payloads (from pymavlink's `ordered_fieldnames`; arrays expanded)
#   HIL_SENSOR:            time_usec, xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag, zmag,
#                          abs_pressure, diff_pressure, pressure_alt, temperature, fields_updated, id
#   HIL_GPS:               time_usec, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, fix_type,
#                          satellites_visible, id, yaw
#   HIL_STATE_QUATERNION:  time_usec, q[4], rollspeed, pitchspeed, yawspeed, lat, lon, alt, vx, vy, vz,
#                          ind_airspeed, true_airspeed, xacc, yacc, zacc
#   HIL_ACTUATOR_CONTROLS: time_usec, flags, controls[16], mode
