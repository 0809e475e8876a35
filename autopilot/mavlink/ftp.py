"""MAVLink FTP: not implemented. Every request gets a NAK at once, so that MAVProxy and QGC fall
back to PARAM_REQUEST_LIST without waiting for their FTP timeouts."""
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink

OP_NAK = 129
OP_OPEN_FILE_RO = 4
ERR_FAIL = 1
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10


def nak_for(request_payload: bytes | list[int], target_system: int, target_component: int) -> mavlink.MAVLink_file_transfer_protocol_message:
    payload = bytes(request_payload)
    if len(payload) < 12:
        seq, session, opcode = 0, 0, 0
    else:
        seq, session, opcode = struct.unpack_from("<HBB", payload, 0)
    error = ERR_FILE_NOT_FOUND if opcode == OP_OPEN_FILE_RO else ERR_UNKNOWN_COMMAND
    header = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, OP_NAK, 1, opcode, 0, 0, 0)
    body = header + bytes([error])
    return mavlink.MAVLink_file_transfer_protocol_message(0, target_system, target_component, list(body.ljust(251, b"\0")))
