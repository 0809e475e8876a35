"""ULog messages as bytes: the pure encoder of the file format PX4 writes (docs/logs.md, "The file").

Every function returns the complete message (3-byte header + payload); nothing here does I/O or
keeps state. Little endian, no padding between fields:

    file header  = "ULog" 01 12 35 | version 01 | uint64 start timestamp [µs]        (16 bytes)
    message      = uint16 payload size | uint8 type | payload

Message types written here (PX4 `src/modules/logger/messages.h`, the ULog spec):
'B' flag bits (first message, payload exactly 40 bytes), 'F' format, 'I' info, 'P' parameter,
'A' subscription, 'D' data, 'L' logged string, 'S' sync, 'O' dropout.
"""
from __future__ import annotations

import enum
import math
import re
import struct
from typing import Iterable

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
HEADER_SIZE = 16
MAX_PAYLOAD = 0xFFFF
MAX_STRING_BYTES = 255  # logged strings are cut here (PX4 logs at most 127)

_HEADER = struct.Struct("<HB")
_NAME = re.compile(r"^[A-Za-z0-9_\-/]+$")  # message, info and parameter names (ULog spec)
_FIELD_NAME = re.compile(r"^[A-Za-z0-9_]+$")


class MessageType(bytes, enum.Enum):
    """ULog message type bytes."""

    FLAG_BITS = b"B"
    FORMAT = b"F"
    INFO = b"I"
    PARAMETER = b"P"
    ADD_LOGGED = b"A"
    DATA = b"D"
    LOGGING = b"L"
    SYNC = b"S"
    DROPOUT = b"O"


class UlogEncodeError(ValueError):
    """A value or name that a ULog message cannot hold."""


# C type name -> (struct code, size in bytes)
C_TYPES: dict[str, tuple[str, int]] = {
    "int8_t": ("b", 1), "uint8_t": ("B", 1), "int16_t": ("h", 2), "uint16_t": ("H", 2),
    "int32_t": ("i", 4), "uint32_t": ("I", 4), "int64_t": ("q", 8), "uint64_t": ("Q", 8),
    "float": ("f", 4), "double": ("d", 8), "bool": ("?", 1), "char": ("c", 1),
}


def _message(kind: MessageType, payload: bytes) -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise UlogEncodeError(f"ULog '{kind.value.decode()}' payload of {len(payload)} bytes > {MAX_PAYLOAD}")
    return _HEADER.pack(len(payload), kind.value[0]) + payload


def _check_name(name: str, what: str) -> bytes:
    if not _NAME.match(name):
        raise UlogEncodeError(f"{what} {name!r}: only a-z A-Z 0-9 _ - / allowed")
    return name.encode("ascii")


def file_header(start_us: int) -> bytes:
    """The 16-byte file header; `start_us` is the logging start in vehicle time [µs]."""
    return MAGIC + bytes((VERSION,)) + struct.pack("<Q", int(start_us))


def flag_bits() -> bytes:
    """'B': compat[8], incompat[8], appended_offsets[3] (uint64), all zero: no appended data.
    Must be the first message after the header (payload size exactly 40)."""
    return _message(MessageType.FLAG_BITS, bytes(40))


def format_message(name: str, fields: Iterable[tuple[str, int, str]]) -> bytes:
    """'F': `name:type[n] field;type field;...`.

    fields : (C type, array length (0: scalar), field name) in wire order; the first must be
        `uint64_t timestamp` for a format that is subscribed.
    """
    parts = []
    for ctype, count, field in fields:
        if ctype not in C_TYPES:
            raise UlogEncodeError(f"{name}.{field}: unknown type {ctype!r}")
        if not _FIELD_NAME.match(field):
            raise UlogEncodeError(f"{name}.{field}: bad field name")
        parts.append(f"{ctype}[{count}] {field};" if count else f"{ctype} {field};")
    return _message(MessageType.FORMAT, _check_name(name, "format") + b":" + "".join(parts).encode("ascii"))


def _key_value(ctype: str, name: str, value: int | float | str | bytes) -> bytes:
    """The key/value payload shared by 'I' and 'P': uint8 key_len, key "type name", value."""
    _check_name(name, "key")
    if ctype == "char":
        raw = value.encode("utf-8") if isinstance(value, str) else bytes(value)
        key = f"char[{len(raw)}] {name}".encode("ascii")
        body = raw
    else:
        if ctype not in C_TYPES:
            raise UlogEncodeError(f"{name}: unknown type {ctype!r}")
        try:
            body = struct.pack("<" + C_TYPES[ctype][0], value)
        except (struct.error, OverflowError, TypeError) as exc:
            raise UlogEncodeError(f"{name}: {value!r} does not fit {ctype}") from exc
        key = f"{ctype} {name}".encode("ascii")
    if len(key) > 255:
        raise UlogEncodeError(f"{name}: key longer than 255 bytes")
    return bytes((len(key),)) + key + body


def info(name: str, value: int | float | str, ctype: str | None = None) -> bytes:
    """'I': one info key. Strings are `char[len]`; numbers need `ctype` (e.g. "int32_t")."""
    if ctype is None:
        if not isinstance(value, str):
            raise UlogEncodeError(f"info {name}: give ctype for a {type(value).__name__}")
        ctype = "char"
    return _message(MessageType.INFO, _key_value(ctype, name, value))


def parameter(name: str, value: int | float) -> bytes:
    """'P': a parameter, `int32_t` for an int (bool included), `float` otherwise (the only two types
    ULog parameters may have)."""
    if isinstance(value, (bool, int)):
        return _message(MessageType.PARAMETER, _key_value("int32_t", name, int(value)))
    return _message(MessageType.PARAMETER, _key_value("float", name, float(value)))


def add_logged(msg_id: int, name: str, multi_id: int = 0) -> bytes:
    """'A': subscription of format `name` under `msg_id` (instance `multi_id`)."""
    return _message(MessageType.ADD_LOGGED, struct.pack("<BH", multi_id, msg_id) + _check_name(name, "topic"))


def data(msg_id: int, payload: bytes) -> bytes:
    """'D': uint16 msg_id + the fields in format order (a trailing padding field may be left out)."""
    return _message(MessageType.DATA, struct.pack("<H", msg_id) + payload)


def logging(level: int, timestamp_us: int, text: str) -> bytes:
    """'L': logged string; `level` 0..7 is MAV_SEVERITY (= Linux kernel levels), stored as the ASCII
    digit '0'..'7' as PX4 does. Text cut to MAX_STRING_BYTES (UTF-8, on a character boundary)."""
    level = min(7, max(0, int(level)))
    raw = text.encode("utf-8")[:MAX_STRING_BYTES].decode("utf-8", "ignore").encode("utf-8")
    return _message(MessageType.LOGGING, struct.pack("<BQ", ord("0") + level, int(timestamp_us)) + raw)


def sync() -> bytes:
    """'S': the sync magic a reader looks for to resume after a corrupt message."""
    return _SYNC


_SYNC = _message(MessageType.SYNC, SYNC_MAGIC)  # the same bytes every time (written at every flush)


def dropout(duration_ms: float) -> bytes:
    """'O': data lost for `duration_ms` (clipped to 1..65535 ms)."""
    ms = 1 if not math.isfinite(duration_ms) else int(min(0xFFFF, max(1, round(duration_ms))))
    return _message(MessageType.DROPOUT, struct.pack("<H", ms))
