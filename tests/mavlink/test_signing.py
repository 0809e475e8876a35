"""MAVLink 2 signing without processes: the accept policy, pymavlink's check held against the
signing spec (trailer layout, hash, per-stream timestamps, the one-minute rule), and the hook-up
on real `Link`s with in-memory transports (what is refused, how it is counted, what is signed)."""
import collections
import hashlib
import itertools
import random

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.faults import FaultCounter, InputFault
from autopilot.mavlink.link import Link, LinkMode, Transport
from autopilot.mavlink.signing import (ACCEPTED_UNSIGNED, CHECKPOINT_S, SignatureCheck, SigningControl, SigningParser,
                                      accepts)
from autopilot.mavlink.signing_store import SigningStore
from px4.signing import EPOCH_UNIX_S, ONE_MINUTE_TICKS, timestamp_from_unix

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
NOW_UNIX_S = 1_750_000_000.0
NOW_TICKS = timestamp_from_unix(NOW_UNIX_S)


def signer(key=KEY, timestamp=NOW_TICKS, link_id=0, sysid=255, compid=190) -> mavlink.MAVLink:
    """A ground station's encoder that signs with `key` from `timestamp` on `link_id`."""
    enc = mavlink.MAVLink(None, sysid, compid)
    enc.signing.secret_key, enc.signing.sign_outgoing = key, True
    enc.signing.timestamp, enc.signing.link_id = timestamp, link_id
    return enc


def arm_frame(enc) -> bytes:
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0,
                                                0).pack(enc)


def heartbeat_frame(enc) -> bytes:
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(enc)


def receiver(key=KEY, timestamp=NOW_TICKS) -> SigningParser:
    p = SigningParser()
    p.signing.secret_key, p.signing.timestamp = key, timestamp
    p.signing.allow_unsigned_callback = lambda mav, msg_id: False
    return p


def parse(parser, frame: bytes):
    (m,) = parser.parse_buffer(frame)
    return m


# ---- the policy ------------------------------------------------------------------------------

def test_policy_accepts_everything_while_off_and_only_valid_or_listed_messages_while_on():
    ids = [mavlink.MAVLINK_MSG_ID_COMMAND_LONG, mavlink.MAVLINK_MSG_ID_PARAM_SET, mavlink.MAVLINK_MSG_ID_SETUP_SIGNING,
           mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE]
    for check, msg_id in itertools.product(SignatureCheck, ids):
        assert accepts(False, check, msg_id)
        expected = check is SignatureCheck.VALID or msg_id in (mavlink.MAVLINK_MSG_ID_HEARTBEAT,
                                                               mavlink.MAVLINK_MSG_ID_RADIO_STATUS)
        assert accepts(True, check, msg_id) is expected, (check, msg_id)
    assert ACCEPTED_UNSIGNED == {mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS}


# ---- pymavlink against the spec ------------------------------------------------------------------

def test_trailer_is_link_id_timestamp_and_the_first_six_bytes_of_sha256_over_key_and_frame():
    frame = arm_frame(signer(timestamp=NOW_TICKS, link_id=7))
    unsigned = arm_frame(mavlink.MAVLink(None, 255, 190))
    assert frame[2] & mavlink.MAVLINK_IFLAG_SIGNED and not unsigned[2] & mavlink.MAVLINK_IFLAG_SIGNED
    assert len(frame) == len(unsigned) + 13
    trailer = frame[-13:]
    assert trailer[0] == 7
    assert int.from_bytes(trailer[1:7], "little") == NOW_TICKS
    # secret_key + header + payload + CRC + link_id + timestamp, SHA-256, first 48 bits
    assert trailer[7:] == hashlib.sha256(KEY + frame[:-6]).digest()[:6]
    assert frame[10:-15] == unsigned[10:-2]  # the same payload between header and CRC


def test_timestamps_count_ten_microsecond_ticks_since_2015():
    assert timestamp_from_unix(EPOCH_UNIX_S) == 0
    assert timestamp_from_unix(EPOCH_UNIX_S + 1.0) == 100_000
    assert timestamp_from_unix(EPOCH_UNIX_S + 60.0) == ONE_MINUTE_TICKS == 6_000_000
    assert timestamp_from_unix(0.0) == 0 and timestamp_from_unix(float("nan")) == 0
    enc = signer(timestamp=1000)
    arm_frame(enc)
    arm_frame(enc)
    assert enc.signing.timestamp == 1002  # one more per message sent


def test_valid_frames_pass_and_raise_the_receivers_timestamp():
    p = receiver(timestamp=NOW_TICKS)
    m = parse(p, arm_frame(signer(timestamp=NOW_TICKS + 500)))
    assert m.get_type() == "COMMAND_LONG" and m.get_signed() and p.check is SignatureCheck.VALID
    assert p.signing.timestamp == NOW_TICKS + 500  # a correctly signed message's timestamp if larger
    assert p.signing.stream_timestamps == {(0, 255, 190): NOW_TICKS + 500}


def test_replays_and_older_timestamps_on_a_stream_are_rejected_other_streams_are_separate():
    p = receiver()
    enc = signer()
    first = arm_frame(enc)
    assert parse(p, first).get_type() == "COMMAND_LONG"
    assert parse(p, first).get_type() == "BAD_DATA" and p.check is SignatureCheck.REPLAYED  # same timestamp
    older = arm_frame(signer(timestamp=NOW_TICKS - 10))  # same stream (link 0, 255, 190), earlier
    assert parse(p, older).get_type() == "BAD_DATA" and p.check is SignatureCheck.REPLAYED
    assert parse(p, arm_frame(enc)).get_type() == "COMMAND_LONG"  # the stream goes on
    # a stream is (system, component, link id): another link id or component is a new stream
    assert parse(p, arm_frame(signer(timestamp=NOW_TICKS - 10, link_id=1))).get_type() == "COMMAND_LONG"
    assert parse(p, arm_frame(signer(timestamp=NOW_TICKS - 10, compid=191))).get_type() == "COMMAND_LONG"


def test_a_new_stream_may_be_one_minute_behind_not_more():
    p = receiver(timestamp=NOW_TICKS)
    at_limit = arm_frame(signer(timestamp=NOW_TICKS - ONE_MINUTE_TICKS, link_id=1))
    assert parse(p, at_limit).get_type() == "COMMAND_LONG"
    p = receiver(timestamp=NOW_TICKS)
    beyond = arm_frame(signer(timestamp=NOW_TICKS - ONE_MINUTE_TICKS - 1, link_id=2))
    assert parse(p, beyond).get_type() == "BAD_DATA" and p.check is SignatureCheck.STALE
    assert p.signing.stream_timestamps == {}


def test_a_wrong_key_is_rejected_and_cannot_shut_the_real_stream_out():
    p = receiver()
    forged = arm_frame(signer(key=OTHER_KEY, timestamp=NOW_TICKS + 10 * ONE_MINUTE_TICKS))
    assert parse(p, forged).get_type() == "BAD_DATA" and p.check is SignatureCheck.BAD_SIGNATURE
    assert p.signing.stream_timestamps == {} and p.signing.timestamp == NOW_TICKS
    assert parse(p, arm_frame(signer())).get_type() == "COMMAND_LONG"  # the real sender is still heard


def test_plain_pymavlink_records_a_forged_timestamp_before_checking_the_hash():
    """Why `SigningParser` restores the stream table: plain pymavlink locks the real stream out.
    If this starts failing, pymavlink follows the spec here and the restore can go."""
    p = mavlink.MAVLink(None, 0, 0)
    p.robust_parsing = True
    p.signing.secret_key, p.signing.timestamp = KEY, NOW_TICKS
    forged = arm_frame(signer(key=OTHER_KEY, timestamp=NOW_TICKS + ONE_MINUTE_TICKS))
    assert parse(p, forged).get_type() == "BAD_DATA"
    assert parse(p, arm_frame(signer())).get_type() == "BAD_DATA"


def test_unsigned_frames_go_to_the_accept_callback_with_the_check_outcome():
    seen = []
    p = receiver()
    p.signing.allow_unsigned_callback = lambda mav, msg_id: seen.append((mav.check, msg_id)) or False
    assert parse(p, arm_frame(mavlink.MAVLink(None, 255, 190))).get_type() == "BAD_DATA"
    assert parse(p, arm_frame(signer(key=OTHER_KEY))).get_type() == "BAD_DATA"
    assert seen == [(SignatureCheck.UNSIGNED, mavlink.MAVLINK_MSG_ID_COMMAND_LONG),
                    (SignatureCheck.BAD_SIGNATURE, mavlink.MAVLINK_MSG_ID_COMMAND_LONG)]


# ---- on the vehicle's links ----------------------------------------------------------------------

class MemoryTransport(Transport):
    def __init__(self) -> None:
        self.inbox: collections.deque[bytes] = collections.deque()
        self.sent: list[bytes] = []
        self.adopted = 0  # times the link let the last sender become its partner

    def adopt_sender(self) -> None:
        self.adopted += 1

    def read(self):
        return self.inbox.popleft() if self.inbox else None

    def write(self, data: bytes) -> None:
        self.sent.append(bytes(data))

    def close(self) -> None:
        pass


class Rig:
    """Two GCS links under one SigningControl, a wall clock we set."""

    def __init__(self, tmp_path, key: bytes | None = KEY):
        self.unix_s = NOW_UNIX_S
        self.store = SigningStore(tmp_path / "params.signing")
        self.control = SigningControl(self.store, lambda: self.unix_s)
        if key is not None:
            self.control.install_key(key)
        self.links = [Link("gcs", LinkMode.NORMAL, MemoryTransport(), 1, 1),
                      Link("offboard", LinkMode.ONBOARD, MemoryTransport(), 1, 1)]
        self.faults = FaultCounter()
        self.control.attach(self.links, self.faults)

    def deliver(self, frame: bytes, link: int = 0) -> list[str]:
        self.links[link].transport.inbox.append(frame)
        return [m.get_type() for m in self.links[link].poll()]


def test_with_a_key_only_signed_messages_reach_the_handlers_and_rejections_are_counted_by_reason(tmp_path):
    rig = Rig(tmp_path)
    good = signer()
    assert rig.deliver(arm_frame(good)) == ["COMMAND_LONG"]
    replay = arm_frame(good)
    assert rig.deliver(replay) == ["COMMAND_LONG"]
    frames = {
        InputFault.UNSIGNED: arm_frame(mavlink.MAVLink(None, 255, 190)),
        InputFault.BAD_SIGNATURE: arm_frame(signer(key=OTHER_KEY, link_id=3)),
        InputFault.REPLAYED: replay,
        InputFault.STALE_TIMESTAMP: arm_frame(signer(timestamp=NOW_TICKS - 2 * ONE_MINUTE_TICKS, link_id=4)),
    }
    for frame in frames.values():
        assert rig.deliver(frame) == [] and rig.deliver(frame) == []
    assert {f: rig.faults.counts[f] for f in frames} == {f: 2 for f in frames}
    c = rig.links[0].counters
    assert c.unauthenticated == 8 and c.bad_frames == 0
    assert rig.faults.drain_reports() == ["Input: unsigned COMMAND_LONG rejected",
                                          "Input: wrong-key COMMAND_LONG rejected",
                                          "Input: replayed COMMAND_LONG rejected",
                                          "Input: stale COMMAND_LONG rejected"]  # once per kind
    # a ground station without the key is still seen; its heartbeat changes nothing
    assert rig.deliver(heartbeat_frame(mavlink.MAVLink(None, 255, 190))) == ["HEARTBEAT"]


def test_unsigned_setup_signing_is_refused_once_a_key_is_set(tmp_path):
    rig = Rig(tmp_path)
    setup = mavlink.MAVLink_setup_signing_message(1, 1, list(OTHER_KEY), NOW_TICKS).pack(
        mavlink.MAVLink(None, 255, 190))
    assert rig.deliver(setup) == [] and rig.faults.counts[InputFault.UNSIGNED] == 1
    off = Rig(tmp_path / "off", key=None)
    assert off.deliver(setup) == ["SETUP_SIGNING"]  # no key yet: the first one gets through


def test_a_frame_accepted_on_one_link_cannot_be_replayed_on_another(tmp_path):
    rig = Rig(tmp_path)
    frame = arm_frame(signer())
    assert rig.deliver(frame, link=0) == ["COMMAND_LONG"]
    assert rig.deliver(frame, link=1) == [] and rig.faults.counts[InputFault.REPLAYED] == 1


def test_the_vehicle_signs_once_a_key_is_set_and_not_before(tmp_path):
    rig = Rig(tmp_path, key=None)
    hb = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)
    rig.links[0].send(hb)
    assert not rig.links[0].transport.sent[-1][2] & mavlink.MAVLINK_IFLAG_SIGNED
    rig.control.setup(KEY, 0)
    for link_id, link in enumerate(rig.links):
        link.send(hb)
        frame = link.transport.sent[-1]
        client = receiver(timestamp=0)
        assert parse(client, frame).get_type() == "HEARTBEAT" and client.check is SignatureCheck.VALID
        assert frame[-13] == link_id and int.from_bytes(frame[-12:-6], "little") >= NOW_TICKS
    rig.control.setup(bytes(32), 0)  # an all-zero key: off again
    rig.links[0].send(hb)
    assert not rig.links[0].transport.sent[-1][2] & mavlink.MAVLINK_IFLAG_SIGNED
    assert rig.deliver(arm_frame(mavlink.MAVLink(None, 255, 190))) == ["COMMAND_LONG"]


def test_the_vehicle_timestamp_follows_the_wall_clock_and_good_frames_and_never_goes_back(tmp_path):
    rig = Rig(tmp_path)
    assert rig.control.timestamp() == NOW_TICKS
    rig.unix_s += 10.0
    rig.control.service()
    assert rig.control.timestamp() == NOW_TICKS + 1_000_000
    assert all(link.encoder.signing.timestamp == NOW_TICKS + 1_000_000 for link in rig.links)
    ahead = NOW_TICKS + 5 * ONE_MINUTE_TICKS
    assert rig.deliver(arm_frame(signer(timestamp=ahead))) == ["COMMAND_LONG"]
    rig.control.service()
    assert rig.links[1].encoder.signing.timestamp == ahead  # every link, not only the one it came on
    rig.unix_s -= 3600.0  # the wall clock stepped back
    assert rig.control.timestamp() == ahead


def test_with_a_key_only_a_validly_signed_frame_picks_the_links_partner(tmp_path):
    rig = Rig(tmp_path)
    transport = rig.links[0].transport
    assert rig.deliver(heartbeat_frame(mavlink.MAVLink(None, 255, 190))) == ["HEARTBEAT"]
    assert rig.deliver(heartbeat_frame(signer(key=OTHER_KEY))) == ["HEARTBEAT"]
    assert transport.adopted == 0  # accepted, but an unauthenticated sender does not take the link
    assert rig.deliver(heartbeat_frame(signer())) == ["HEARTBEAT"] and transport.adopted == 1
    off = Rig(tmp_path / "off", key=None)
    assert off.deliver(heartbeat_frame(mavlink.MAVLink(None, 255, 190))) == ["HEARTBEAT"]
    assert off.links[0].transport.adopted == 1


class EagerSigningControl(SigningControl):
    """The service tick as it was before its signing-off shortcut: every tick applies the
    vehicle's timestamp (and key) to every link, whether signing is on or off."""

    def service(self, may_write: bool = True) -> None:
        self._apply()
        if may_write and self.active and self._unix_time_s() - self._saved_at_s >= CHECKPOINT_S:
            self._checkpoint()


def _signing_run(tmp_path, control_class, seed: int) -> list:
    """A random life of one vehicle's signing (wall clock forward and back, ticks armed and not,
    keys set and cleared, signed frames in, messages out); what it leaves on the wire, in the
    store and in `timestamp()`."""
    rng = random.Random(seed)
    unix_s = [NOW_UNIX_S]
    store = SigningStore(tmp_path / "params.signing")
    control = control_class(store, lambda: unix_s[0])
    links = [Link("gcs", LinkMode.NORMAL, MemoryTransport(), 1, 1),
             Link("offboard", LinkMode.ONBOARD, MemoryTransport(), 1, 1)]
    control.attach(links, FaultCounter())
    gcs = signer(timestamp=NOW_TICKS + 3 * ONE_MINUTE_TICKS)
    hb = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)
    seen = []
    for _ in range(3000):
        r = rng.random()
        if r < 0.5:
            unix_s[0] += rng.choice([0.004, 0.004, 0.5, 31.0])
            control.service(may_write=rng.random() < 0.7)
        elif r < 0.55:
            unix_s[0] += rng.choice([-3600.0, -1.0, 7200.0])  # the wall clock stepped
        elif r < 0.58:
            outcome = control.setup(rng.choice([KEY, OTHER_KEY, bytes(32)]), rng.choice([0, NOW_TICKS]))
            seen.append(("setup", outcome.result))
        elif r < 0.65:
            link = links[rng.randrange(2)]
            link.transport.inbox.append(arm_frame(gcs))
            seen.append(("in", [m.get_type() for m in link.poll()]))
        elif r < 0.95:
            links[rng.randrange(2)].send(hb)
        else:
            seen.append(("timestamp", control.timestamp()))
    control.close()
    seen.append(("timestamp", control.timestamp()))
    seen.append(("store", store.load()))
    return seen + [link.transport.sent for link in links]


def test_the_service_tick_with_signing_off_leaves_everything_as_the_eager_tick_did(tmp_path):
    """With signing off `service` only follows the wall clock; the links get the vehicle's
    timestamp when a key is set. Same frames (signed timestamps included), same stored state,
    same `timestamp()` as a tick that applies everything every time, through keys set and cleared
    and wall-clock steps both ways."""
    for seed in range(4):
        fast = _signing_run(tmp_path / f"fast{seed}", SigningControl, seed)
        eager = _signing_run(tmp_path / f"eager{seed}", EagerSigningControl, seed)
        assert sum(1 for s in fast if s[0] == "setup") > 20
        assert fast == eager


def test_a_checkpoint_that_becomes_due_is_written_on_the_ground_not_in_the_air(tmp_path):
    rig = Rig(tmp_path)
    saved = rig.store.load().timestamp
    rig.unix_s += CHECKPOINT_S - 1.0
    rig.control.service()
    assert rig.store.load().timestamp == saved  # not due yet
    rig.unix_s += 2.0
    rig.control.service(may_write=False)  # armed: never
    assert rig.store.load().timestamp == saved
    rig.control.service()
    assert rig.store.load().timestamp == timestamp_from_unix(rig.unix_s) > saved
