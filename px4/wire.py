"""Small PX4/MAVLink wire conventions that the autopilot and its clients must agree on.

- `FORCE_ARM_MAGIC`: COMPONENT_ARM_DISARM param2 that forces arming/disarming (PX4: 21196).
- `Severity`: MAV_SEVERITY of STATUSTEXT.
- `ParamType` and the parameter encoding: PX4 announces
  MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, so PARAM_VALUE / PARAM_SET carry an INT32's four
  bytes (little endian) in the float `param_value`, not the integer converted to float.
"""
from __future__ import annotations

import enum
import math
import struct

FORCE_ARM_MAGIC = 21196


class Severity(enum.IntEnum):
    """MAV_SEVERITY."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


class ParamType(enum.IntEnum):
    """MAV_PARAM_TYPE values PX4 uses."""

    INT32 = 6
    REAL32 = 9


def encode_param(value: float, ptype: int) -> float:
    """The float to put in `param_value` for `value` of type `ptype` (INT32: bytewise, rounded to
    the nearest integer)."""
    if int(ptype) == ParamType.INT32:
        return struct.unpack("<f", struct.pack("<i", int(round(value))))[0]
    return float(value)


def decode_param(wire: float, wire_type: int, ptype: int | None = None) -> float:
    """The value `wire` stands for.

    `wire_type` is the sender's `param_type`; `ptype` the parameter's own type when known (the
    vehicle side). An INT32 sent as INT32 is decoded bytewise; an INT32 parameter sent as REAL32
    (clients that do not implement bytewise encoding) is read as the float value itself. Returns
    NaN when the bytes do not decode to a usable number.
    """
    own = int(wire_type) if ptype is None else int(ptype)
    if own == ParamType.INT32 and int(wire_type) != ParamType.REAL32:
        try:
            return float(struct.unpack("<i", struct.pack("<f", wire))[0])
        except (struct.error, OverflowError):
            return math.nan
    return float(wire)
