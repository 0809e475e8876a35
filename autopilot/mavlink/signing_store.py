"""The signing store: the vehicle's MAVLink 2 signing key and timestamp in one file beside the
parameters file, mode 0600, replaced atomically (docs/safety.md, "Signing")."""
from __future__ import annotations

import logging
import os
import stat
import struct
from dataclasses import dataclass, field
from pathlib import Path

from autopilot.atomic_file import replace_file
from px4.signing import SECRET_KEY_BYTES, is_zero_key

log = logging.getLogger(__name__)


class CorruptSigningStore(ValueError):
    """The signing store exists but cannot be read as a key and a timestamp."""


@dataclass(frozen=True)
class SigningState:
    """A secret key (all zero: signing off) and a signing timestamp [10 µs ticks since 2015]."""

    secret_key: bytes = field(repr=False)  # never printed or logged
    timestamp: int

    def __post_init__(self) -> None:
        if len(self.secret_key) != SECRET_KEY_BYTES:
            raise ValueError(f"a signing key has {SECRET_KEY_BYTES} bytes, got {len(self.secret_key)}")
        if not 0 <= self.timestamp < 1 << 48:
            raise ValueError(f"signing timestamp {self.timestamp} outside 48 bits")

    @property
    def active(self) -> bool:
        return not is_zero_key(self.secret_key)


OFF = SigningState(bytes(SECRET_KEY_BYTES), 0)

# PX4's layout: the 32-byte key, then the timestamp as a little-endian uint64.
STORE_LAYOUT = struct.Struct("<32sQ")


def store_path_for(params_file: Path) -> Path:
    """The signing store beside the parameters file: `autopilot-params.json` -> `autopilot-params.signing`."""
    return params_file.with_suffix(".signing")


class SigningStore:
    """Key and timestamp in one file of mode 0600, replaced atomically (temp file, fsync, rename).

    `path` None: nothing is read or written (in-memory vehicles)."""

    def __init__(self, path: Path | None) -> None:
        self.path = path

    def load(self) -> SigningState | None:
        """The stored state; None when there is no file. `CorruptSigningStore` when the file is
        not 40 bytes or holds an impossible timestamp (signing is never silently dropped)."""
        if self.path is None:
            return None
        try:
            raw = self.path.read_bytes()
            mode = stat.S_IMODE(self.path.stat().st_mode)
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise CorruptSigningStore(f"signing store {self.path} unreadable: {exc.strerror or exc}") from None
        if len(raw) != STORE_LAYOUT.size:
            raise CorruptSigningStore(f"signing store {self.path} has {len(raw)} bytes, expected {STORE_LAYOUT.size}")
        key, timestamp = STORE_LAYOUT.unpack(raw)
        try:
            state = SigningState(key, timestamp)
        except ValueError as exc:
            raise CorruptSigningStore(f"signing store {self.path}: {exc}") from None
        if mode & 0o077:
            log.warning("signing store %s was readable by others (mode %o); set to 0600", self.path, mode)
            os.chmod(self.path, 0o600)
        return state

    def save(self, state: SigningState) -> None:
        """Replace the file with `state` (mode 0600); OSError on failure, the old file then stays."""
        if self.path is None:
            return
        # mode 0600 is mkstemp's already; said again so that no umask or platform changes it
        replace_file(self.path, STORE_LAYOUT.pack(state.secret_key, state.timestamp), mode=0o600, sync_dir=True)
