"""MAVLink 2 signing on the vehicle's ground-station links (docs/safety.md, "Signing").

Three pieces, from pure to shell:

- the policy `accepts(active, check, msg_id)`: with signing active only validly signed messages
  pass, except the few in `ACCEPTED_UNSIGNED`;
- `SigningParser`: pymavlink's parser, which verifies signature and timestamp itself
  (`MAVLink.signing`), plus the outcome of that check for the policy and the fault counts;
- `SigningStore` (key and timestamp in a 0600 file, written atomically) and `SigningControl`
  (the vehicle's key and timestamp applied to every ground-station link, SETUP_SIGNING, the
  timestamp kept and persisted).

The plant link is never signed: it is the simulator's private loopback link.
"""
from __future__ import annotations

import enum
import logging
import os
import stat
import struct
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.faults import InputFault
from px4.signing import SECRET_KEY_BYTES, is_zero_key, timestamp_from_unix
from px4.wire import Severity

if TYPE_CHECKING:
    from autopilot.mavlink.faults import FaultCounter
    from autopilot.mavlink.link import Link

log = logging.getLogger(__name__)

CHECKPOINT_S = 30.0  # the timestamp is persisted at least this often while signing is on (spec: once a minute)


class SignatureCheck(enum.Enum):
    """What pymavlink's check found for one incoming frame."""

    UNSIGNED = "unsigned"
    VALID = "valid"
    BAD_SIGNATURE = "wrong-key"  # the hash does not match our key
    REPLAYED = "replayed"  # timestamp not newer than the stream's last one
    STALE = "stale"  # a new stream more than a minute behind our timestamp


# Accepted without a valid signature while signing is on: the ground station's presence and the
# telemetry radio's link report; neither changes anything on the vehicle.
ACCEPTED_UNSIGNED: frozenset[int] = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS})

REJECTION_FAULT = {
    SignatureCheck.UNSIGNED: InputFault.UNSIGNED,
    SignatureCheck.BAD_SIGNATURE: InputFault.BAD_SIGNATURE,
    SignatureCheck.REPLAYED: InputFault.REPLAYED,
    SignatureCheck.STALE: InputFault.STALE_TIMESTAMP,
}


def accepts(active: bool, check: SignatureCheck, msg_id: int) -> bool:
    """The accept rule for one incoming message: everything while signing is off; with signing on,
    validly signed messages and the message ids in `ACCEPTED_UNSIGNED` (whatever their signature,
    as the MAVLink libraries' accept-unsigned callbacks do)."""
    return not active or check is SignatureCheck.VALID or msg_id in ACCEPTED_UNSIGNED


class SigningParser(mavlink.MAVLink):
    """pymavlink's parser with the outcome of the signature check of the frame being decoded
    (`check`), for the accept callback and the rejection counts.

    When a signature does not verify, the stream table is left as it was: pymavlink records the
    frame's timestamp before it compares the hash, so a forged frame with a far-future timestamp
    would otherwise shut the real sender's stream out (the spec and the C library record a
    timestamp only after a good signature). The decision itself stays pymavlink's; the outcome is
    read from what its check did to the stream table.
    """

    def __init__(self) -> None:
        super().__init__(None, 0, 0)
        self.robust_parsing = True
        self.check = SignatureCheck.UNSIGNED

    def decode(self, msgbuf):
        self.check = SignatureCheck.UNSIGNED  # stays so unless the frame carries a signature we check
        return super().decode(msgbuf)

    def check_signature(self, msgbuf, srcSystem, srcComponent) -> bool:  # noqa: N803 (pymavlink's names)
        table = self.signing.stream_timestamps
        stream = (msgbuf[-13], srcSystem, srcComponent)  # (link id, system, component)
        before = table.get(stream)
        ok = super().check_signature(msgbuf, srcSystem, srcComponent)
        if ok:
            self.check = SignatureCheck.VALID
        elif table.get(stream) != before:  # the timestamp passed, the hash did not
            self.check = SignatureCheck.BAD_SIGNATURE
            if before is None:
                del table[stream]
            else:
                table[stream] = before
        else:
            self.check = SignatureCheck.REPLAYED if before is not None else SignatureCheck.STALE
        return ok


# ---- persistence --------------------------------------------------------------------------------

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
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=self.path.name + ".", suffix=".tmp", dir=self.path.parent)
        try:
            os.fchmod(fd, 0o600)  # mkstemp's mode already; said again so no umask or platform changes it
            with os.fdopen(fd, "wb") as f:
                f.write(STORE_LAYOUT.pack(state.secret_key, state.timestamp))
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            raise
        dir_fd = os.open(self.path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)  # the rename itself survives a power loss
        finally:
            os.close(dir_fd)


# ---- the vehicle's signing ------------------------------------------------------------------------

class SetupResult(enum.Enum):
    ENABLED = "Signing enabled"
    KEY_CHANGED = "Signing key changed"
    DISABLED = "Signing disabled"
    ALREADY_OFF = "Signing already off"
    STORE_FAILED = "Signing setup failed: key not stored"


@dataclass(frozen=True)
class SetupOutcome:
    result: SetupResult

    @property
    def severity(self) -> Severity:
        return Severity.ERROR if self.result is SetupResult.STORE_FAILED else Severity.NOTICE

    @property
    def text(self) -> str:
        return self.result.value


class SigningControl:
    """The vehicle's key and signing timestamp, applied to every ground-station link.

    While a key is set, every GCS link checks incoming signatures (`SigningParser`, the policy
    `accepts`), signs what it sends, and all links share one stream table (a frame recorded on one
    link cannot be replayed on another). The timestamp is the largest of the stored one, the wall
    clock's, and those the links reached (pymavlink adds one per frame sent and takes a good
    incoming frame's if larger); it is persisted every `CHECKPOINT_S` and on `close`.

    Parameters
    ----------
    store : where key and timestamp persist (loaded here: `CorruptSigningStore` if unreadable)
    unix_time_s : the wall clock [s since 1970] (tests inject their own)
    """

    def __init__(self, store: SigningStore, unix_time_s: Callable[[], float] = time.time) -> None:
        self._store = store
        self._unix_time_s = unix_time_s
        stored = store.load() or OFF
        self._key: bytes | None = stored.secret_key if stored.active else None
        self._timestamp = max(stored.timestamp, timestamp_from_unix(unix_time_s()))
        self._links: list[tuple[Link, SigningParser]] = []
        self._streams: dict[tuple[int, int, int], int] = {}
        self._faults: FaultCounter | None = None
        self._saved_at_s = unix_time_s()
        self._saved_timestamp = stored.timestamp

    @property
    def active(self) -> bool:
        return self._key is not None

    def timestamp(self) -> int:
        """The vehicle's signing timestamp now [10 µs ticks since 2015] (never decreases)."""
        self._timestamp = max([self._timestamp, timestamp_from_unix(self._unix_time_s())]
                              + [parser.signing.timestamp for _, parser in self._links])
        return self._timestamp

    def attach(self, links: list["Link"], faults: "FaultCounter") -> None:
        """Check and sign on `links` (link id = position in the list); rejections go to `faults`."""
        self._faults = faults
        for link_id, link in enumerate(links, start=len(self._links)):
            parser = SigningParser()
            parser.signing.link_id = link_id
            parser.signing.stream_timestamps = self._streams
            parser.signing.allow_unsigned_callback = self._accept_unverified
            link.set_parser(parser)
            self._links.append((link, parser))
        self._apply()

    def install_key(self, secret_key: bytes) -> None:
        """Start with `secret_key` (`--signing-key-file`); persisted. OSError if it cannot be stored."""
        self._set(SigningState(secret_key, self.timestamp()))

    def setup(self, secret_key: bytes, initial_timestamp: int) -> SetupOutcome:
        """SETUP_SIGNING (the handler has checked that the vehicle is disarmed; the link, that the
        message was signed with the current key if there is one). An all-zero key turns signing off.
        The timestamp never goes back: max(initial_timestamp, ours)."""
        was_active, old_key = self.active, self._key
        state = SigningState(bytes(secret_key), max(min(int(initial_timestamp), (1 << 48) - 1), self.timestamp()))
        try:
            self._set(state)
        except OSError as exc:
            log.error("signing store %s not written: %s", self._store.path, exc.strerror or exc)
            return SetupOutcome(SetupResult.STORE_FAILED)
        if not state.active:
            return SetupOutcome(SetupResult.DISABLED if was_active else SetupResult.ALREADY_OFF)
        if not was_active:
            return SetupOutcome(SetupResult.ENABLED)
        return SetupOutcome(SetupResult.KEY_CHANGED if state.secret_key != old_key else SetupResult.ENABLED)

    def service(self) -> None:
        """Keep the links' timestamps at the vehicle's; persist it every `CHECKPOINT_S` while signing is on."""
        self._apply()
        if self.active and self._unix_time_s() - self._saved_at_s >= CHECKPOINT_S:
            self._checkpoint()

    def close(self) -> None:
        if self.active:
            self._checkpoint()

    # ---- inside ------------------------------------------------------------------------------
    def _set(self, state: SigningState) -> None:
        self._store.save(state)  # first: a key that cannot be stored is not used
        self._key = state.secret_key if state.active else None
        self._timestamp = max(self._timestamp, state.timestamp)
        self._saved_at_s, self._saved_timestamp = self._unix_time_s(), state.timestamp
        self._apply()

    def _apply(self) -> None:
        timestamp = self.timestamp()
        for _, parser in self._links:
            s = parser.signing
            s.secret_key = self._key
            s.sign_outgoing = self._key is not None
            s.timestamp = timestamp

    def _checkpoint(self) -> None:
        timestamp = self.timestamp()
        self._saved_at_s = self._unix_time_s()
        if timestamp == self._saved_timestamp or self._key is None:
            return
        try:
            self._store.save(SigningState(self._key, timestamp))
            self._saved_timestamp = timestamp
        except OSError as exc:
            log.error("signing timestamp not persisted to %s: %s", self._store.path, exc.strerror or exc)

    def _accept_unverified(self, parser: SigningParser, msg_id: int) -> bool:
        """pymavlink's accept callback: called for unsigned frames and failed checks while a key is set."""
        if accepts(self.active, parser.check, msg_id):
            return True
        if self._faults is not None:
            name = mavlink.mavlink_map[msg_id].msgname if msg_id in mavlink.mavlink_map else str(msg_id)
            self._faults.record(REJECTION_FAULT[parser.check], f"{parser.check.value} {name} rejected"[:43])
        return False
