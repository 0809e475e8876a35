"""MAVLink 2 signing on the vehicle's ground-station links (docs/safety.md, "Signing").

Three pieces, from pure to shell:

- the policy `accepts(active, check, msg_id)`: with signing active only validly signed messages
  pass, except the few in `ACCEPTED_UNSIGNED`;
- `SigningParser`: pymavlink's parser, which verifies signature and timestamp itself
  (`MAVLink.signing`), plus the outcome of that check for the policy and the fault counts;
- `SigningControl`: the vehicle's key and timestamp applied to every ground-station link,
  SETUP_SIGNING, the timestamp kept and persisted (in `autopilot.mavlink.signing_store`).

The plant link is never signed: it is the simulator's private loopback link.
"""
from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.faults import InputFault
from autopilot.mavlink.signing_store import OFF, SigningState, SigningStore
from px4.signing import timestamp_from_unix
from px4.wire import Severity

if TYPE_CHECKING:
    from autopilot.mavlink.faults import FaultCounter
    from autopilot.mavlink.link import Link

log = logging.getLogger(__name__)

# While signing is on and the vehicle is disarmed, the timestamp is persisted this often (the spec
# asks for about once a minute). A write with its two fsyncs takes ~10 ms, so none is made in the
# air, where it would stall the real-time loop; `close` writes one at exit.
CHECKPOINT_S = 30.0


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
    incoming frame's if larger); it is persisted every `CHECKPOINT_S` on the ground and on `close`.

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
        self._parsers: list[SigningParser] = []  # one per attached link, in link-id order
        self._streams: dict[tuple[int, int, int], int] = {}
        self._faults: FaultCounter | None = None
        self._saved_at_s = unix_time_s()
        self._saved_timestamp = stored.timestamp

    @property
    def active(self) -> bool:
        return self._key is not None

    def timestamp(self) -> int:
        """The vehicle's signing timestamp now [10 µs ticks since 2015] (never decreases)."""
        timestamp = max(self._timestamp, timestamp_from_unix(self._unix_time_s()))
        for parser in self._parsers:
            if parser.signing.timestamp > timestamp:
                timestamp = parser.signing.timestamp
        self._timestamp = timestamp
        return timestamp

    def attach(self, links: list["Link"], faults: "FaultCounter") -> None:
        """Check and sign on `links` (link id = position in the list); rejections go to `faults`."""
        self._faults = faults
        for link_id, link in enumerate(links, start=len(self._parsers)):
            parser = SigningParser()
            parser.signing.link_id = link_id
            parser.signing.stream_timestamps = self._streams
            parser.signing.allow_unsigned_callback = self._accept_unverified
            link.set_parser(parser)
            self._parsers.append(parser)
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

    def service(self, may_write: bool = True) -> None:
        """Keep the links' timestamps at the vehicle's; while signing is on and `may_write`
        (disarmed), persist it every `CHECKPOINT_S`.

        With signing off the links neither sign nor check (pymavlink reads their timestamps only
        with a key), and their timestamps stay where the last `_apply` put them, at or below the
        vehicle's: only the vehicle's timestamp follows the wall clock, as `timestamp()` would
        move it; the links get it when a key is set (`_set`)."""
        if self._key is None:
            now = timestamp_from_unix(self._unix_time_s())
            if now > self._timestamp:
                self._timestamp = now
            return
        self._apply()
        if may_write and self.active and self._unix_time_s() - self._saved_at_s >= CHECKPOINT_S:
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
        for parser in self._parsers:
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
