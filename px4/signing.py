"""MAVLink 2 signing conventions the vehicle and its clients share (docs/safety.md).

- The signing timestamp counts 10 µs ticks since 2015-01-01 00:00 UTC (unix time 1420070400 s):
  `timestamp = floor((t_unix_s - 1420070400) * 1e5)`.
- A new stream (SystemID, ComponentID, LinkID) is accepted if its timestamp is at most one minute
  (`ONE_MINUTE_TICKS` = 6 000 000) behind the receiver's.
- A secret key is 32 bytes. Ground stations derive it from a passphrase as SHA-256(passphrase)
  (MAVProxy's `signing setup`, QGroundControl); an all-zero key means "no signing".
- A key file holds the key as 64 hexadecimal characters, optionally followed by one newline.
"""
from __future__ import annotations

import argparse
import hashlib
import math
import string
from pathlib import Path

SECRET_KEY_BYTES = 32
EPOCH_UNIX_S = 1420070400  # 2015-01-01 00:00:00 UTC
TICKS_PER_S = 100_000  # one tick = 10 µs
ONE_MINUTE_TICKS = 60 * TICKS_PER_S
KEY_FILE_HEX_CHARS = 2 * SECRET_KEY_BYTES


class SigningKeyError(ValueError):
    """A key (file) that cannot be used for signing."""


def timestamp_from_unix(t_unix_s: float) -> int:
    """The signing timestamp [10 µs ticks since 2015-01-01 UTC] of unix time `t_unix_s` [s]
    (0 before 2015, or for a non-finite time)."""
    if not math.isfinite(t_unix_s) or t_unix_s <= EPOCH_UNIX_S:
        return 0
    return int((t_unix_s - EPOCH_UNIX_S) * TICKS_PER_S)


def key_from_passphrase(passphrase: str) -> bytes:
    """SHA-256 of the passphrase (ASCII), the ground stations' way of making a key from a phrase."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def is_zero_key(secret_key: bytes) -> bool:
    return not any(secret_key)


def parse_key_text(text: str) -> bytes:
    """The key in a key file's text: 64 hexadecimal characters, optionally one trailing newline.

    Raises `SigningKeyError` (never with the text in the message: it may be a real key)."""
    if text.endswith("\r\n"):
        text = text[:-2]
    elif text.endswith("\n"):
        text = text[:-1]
    if len(text) != KEY_FILE_HEX_CHARS:
        raise SigningKeyError(f"a signing key file holds {KEY_FILE_HEX_CHARS} hexadecimal characters and at most "
                              f"one newline; this one holds {len(text)} characters")
    if any(c not in string.hexdigits for c in text):
        raise SigningKeyError("a signing key file holds hexadecimal characters only (0-9, a-f)")
    key = bytes.fromhex(text)
    if is_zero_key(key):
        raise SigningKeyError("an all-zero key means 'no signing'; leave the option out instead")
    return key


def read_key_file(path: Path | str) -> bytes:
    """The key in the key file at `path` (`parse_key_text`); `SigningKeyError` if unreadable or bad."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"cannot read signing key file {path}: {exc.strerror or exc}") from None
    if len(raw) > KEY_FILE_HEX_CHARS + 2:
        raise SigningKeyError(f"signing key file {path}: {len(raw)} bytes, expected {KEY_FILE_HEX_CHARS} "
                              "hexadecimal characters")
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise SigningKeyError(f"signing key file {path}: not ASCII hexadecimal text") from None
    try:
        return parse_key_text(text)
    except SigningKeyError as exc:
        raise SigningKeyError(f"signing key file {path}: {exc}") from None


def key_file_argument(text: str) -> bytes:
    """argparse `type=` for `--signing-key-file FILE`: the key, or a usage error (exit 2)."""
    try:
        return read_key_file(text)
    except SigningKeyError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
