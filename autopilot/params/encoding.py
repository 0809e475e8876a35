"""PX4's parameter wire encoding (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).

PARAM_VALUE / PARAM_SET carry a float `param_value`. For INT32 parameters PX4 puts the four bytes
of the integer in that float field (little endian), not the integer converted to float.
"""
from __future__ import annotations

import math
import struct

from autopilot.params.table import ParamType


def encode(value: float, ptype: ParamType) -> float:
    """The float to put in `param_value` for `value` of type `ptype`."""
    if ptype is ParamType.INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode(wire: float, wire_type: int, ptype: ParamType) -> float:
    """The value a PARAM_SET asks for.

    `wire_type` is the sender's `param_type`. An INT32 sent as INT32 is decoded bytewise; an INT32
    parameter sent as REAL32 (clients that do not implement bytewise encoding) is read as the
    float value itself. Returns NaN when the bytes do not decode to a usable number.
    """
    if ptype is ParamType.INT32 and wire_type != ParamType.REAL32:
        try:
            return float(struct.unpack("<i", struct.pack("<f", wire))[0])
        except (struct.error, OverflowError):
            return math.nan
    return float(wire)
