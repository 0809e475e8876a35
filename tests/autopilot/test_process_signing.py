"""MAVLink 2 signing over real UDP with the `lpv-autopilot` (and `lpv-sitl`) processes.

1. Started with `--signing-key-file`: unsigned, wrong-key, stale and (after the flight) replayed
   COMMAND_LONG arm and PARAM_SET frames are all refused; a ground station with the key
   (`gcs_scripts.common.connect(..., signing_key=...)`) arms, takes off to MIS_TAKEOFF_ALT and
   lands; SETUP_SIGNING is refused while armed and when unsigned.
2. Started without a key: the first SETUP_SIGNING (unsigned, on the offboard link) turns signing
   on; the key file is 0600; the vehicle restarted on the same parameters folder still requires
   the key and refuses a frame whose timestamp is more than a minute behind the persisted one; an
   all-zero key turns signing off.

Attack frames are built with pymavlink encoders and written through the observing ground
station's own socket, so they arrive from the address the vehicle answers.
"""
import os
import stat
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.signing_store import SigningStore, store_path_for
from gcs_scripts.common import connect, flying
from px4.signing import ONE_MINUTE_TICKS, timestamp_from_unix
from tests.autopilot.conftest import ROOT, Autopilot, Gcs, Sitl, free_udp_port

pytestmark = pytest.mark.process

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def key_file(tmp_path, key=KEY):
    path = tmp_path / "signing.key"
    path.write_text(key.hex() + "\n")
    os.chmod(path, 0o600)
    return path


def encoder(key=None, timestamp=None, link_id=0):
    """A ground station's encoder (255:190): unsigned, or signing with `key` from `timestamp`."""
    enc = mavlink.MAVLink(None, 255, 190)
    if key is not None:
        enc.signing.secret_key, enc.signing.sign_outgoing, enc.signing.link_id = key, True, link_id
        enc.signing.timestamp = timestamp if timestamp is not None else timestamp_from_unix(time.time())
    return enc


def arm_frame(enc) -> bytes:
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, *[0] * 6).pack(enc)


def param_set_frame(enc, name: str, value: float) -> bytes:
    return mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32).pack(enc)


def param_read_frame(enc, name: str) -> bytes:
    return mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1).pack(enc)


def setup_frame(enc, key: bytes, timestamp: int) -> bytes:
    return mavlink.MAVLink_setup_signing_message(1, 1, list(key), timestamp).pack(enc)


def decoded(frame: bytes):
    (msg,) = mavlink.MAVLink(None, 0, 0).parse_buffer(frame)
    return msg


def signed_on_wire(msg) -> bool:
    return bool(msg.get_msgbuf()[2] & mavlink.MAVLINK_IFLAG_SIGNED)


def trailer_timestamp(msg) -> int:
    return int.from_bytes(msg.get_msgbuf()[-12:-6], "little")


def mode_600(path) -> bool:
    return stat.S_IMODE(os.stat(path).st_mode) == 0o600


def stored(params_file):
    return SigningStore(store_path_for(params_file)).load()


# ---- 1 --------------------------------------------------------------------------------------------

def test_only_the_signed_ground_station_commands_the_vehicle(tmp_path):
    sitl = Sitl(["--speed", "max"])
    port = free_udp_port()
    try:
        ap = Autopilot(tmp_path, port, plant_port=sitl.port, extra=["--signing-key-file", str(key_file(tmp_path))])
    except Exception:
        sitl.stop()
        raise
    v = None
    try:
        assert ap.info["signing"] and ap.info["flight_ready"], ap.info
        assert stored(ap.params_file).secret_key == KEY and mode_600(store_path_for(ap.params_file))
        v = connect(f"udpin:127.0.0.1:{port}", 30, signing_key=KEY)
        assert v.last_heartbeat.get_signed()  # pymavlink verified the vehicle's signature
        sent = []  # the signed ground station's frames as they went on the wire (replayed below)
        v.mav.set_send_callback(lambda m: sent.append(bytes(m.get_msgbuf())))

        def refused(frames):
            for frame in frames:
                v.conn.write(frame)
            ack = v.recv("COMMAND_ACK", 1.0, lambda m: m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
            assert ack is None, "an attack frame was answered"
            assert not v.wait_heartbeat().base_mode & ARMED
            assert v.get_param("MIS_TAKEOFF_ALT") == 2.5

        now = timestamp_from_unix(time.time())
        attacks = [encoder(), encoder(OTHER_KEY, now, link_id=60), encoder(KEY, now - 2 * ONE_MINUTE_TICKS, link_id=61)]
        # unsigned, wrong key, stale (a new stream two minutes behind); and another key, unsigned
        frames = [f(enc) for enc in attacks for f in (arm_frame, lambda e: param_set_frame(e, "MIS_TAKEOFF_ALT", 7.0))]
        refused(frames + [setup_frame(encoder(), OTHER_KEY, 0)])
        n_refused = len(frames) + 1

        with flying(v):  # arm, take off to MIS_TAKEOFF_ALT (AUTO LOITER) ... land, disarmed after touchdown
            pos = v.recv("GLOBAL_POSITION_INT", 5.0)
            assert abs(pos.relative_alt * 1e-3 - 2.5) < 0.2
            v.mav.setup_signing_send(1, 1, list(OTHER_KEY), 0)  # signed, but armed
            assert v.recv("STATUSTEXT", 3.0, lambda m: m.text == "Signing setup refused: vehicle armed") is not None
        assert stored(ap.params_file).secret_key == KEY
        v.set_param("MIS_TAKEOFF_ALT", 3.0)
        v.set_param("MIS_TAKEOFF_ALT", 2.5)

        replays = [f for f in sent if (decoded(f).get_type() == "COMMAND_LONG" and decoded(f).command == 400
                                       and decoded(f).param1 == 1)
                   or (decoded(f).get_type() == "PARAM_SET" and decoded(f).param_value == 3.0)]
        assert len(replays) >= 2 and any(decoded(f).get_type() == "PARAM_SET" for f in replays)
        refused(replays)  # the signed ground station's own arm and PARAM_SET frames, sent again
        n_refused += len(replays)

        for kind in ("unsigned", "wrong-key", "stale", "replayed"):
            assert v.statustexts.count(f"Input: {kind} COMMAND_LONG rejected") == 1, v.statustexts
        status = v.recv("SYS_STATUS", 3.0)  # every refused frame counted as a rejected input, nothing else
        assert (status.errors_comm, status.errors_count1) == (0, n_refused)
    finally:
        if v is not None:
            v.close()
        ap.stop()
        sitl.stop()


# ---- 2 --------------------------------------------------------------------------------------------

def test_first_setup_enables_signing_which_survives_a_restart(tmp_path):
    gcs_port, off_port = free_udp_port(), free_udp_port()
    params_file = tmp_path / "params.json"
    ap = Autopilot(tmp_path, gcs_port, offboard_port=off_port, params_file=params_file)
    gcs = off = None
    try:
        assert not ap.info["signing"] and stored(params_file) is None
        off, gcs = Gcs(off_port), Gcs(gcs_port)  # no key: they read signed and unsigned frames alike
        assert off.heartbeat() is not None and gcs.heartbeat() is not None
        t0 = timestamp_from_unix(time.time())
        off.conn.write(setup_frame(encoder(), KEY, t0))  # the first one: unsigned, on any link
        assert off.recv("STATUSTEXT", 3.0, lambda m: m.text == "Signing enabled") is not None
        assert stored(params_file).secret_key == KEY and mode_600(store_path_for(params_file))
        assert gcs.recv("HEARTBEAT", 3.0, signed_on_wire) is not None  # every GCS link signs now

        gcs.conn.write(param_set_frame(encoder(), "MIS_TAKEOFF_ALT", 7.0))
        assert gcs.recv("STATUSTEXT", 3.0, lambda m: m.text == "Input: unsigned PARAM_SET rejected") is not None
        captured = param_set_frame(encoder(KEY, t0 + 1, link_id=11), "MIS_TAKEOFF_ALT", 3.5)
        gcs.conn.write(captured)
        assert gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "MIS_TAKEOFF_ALT").param_value == 3.5
        ahead = t0 + 2 * ONE_MINUTE_TICKS  # a key holder whose clock runs ahead pulls the vehicle's along
        gcs.conn.write(param_set_frame(encoder(KEY, ahead, link_id=12), "MIS_TAKEOFF_ALT", 3.0))
        assert gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "MIS_TAKEOFF_ALT").param_value == 3.0
        assert gcs.recv("HEARTBEAT", 3.0, lambda m: trailer_timestamp(m) >= ahead) is not None
    finally:
        for g in (gcs, off):
            if g is not None:
                g.close()
        ap.stop()
    assert stored(params_file).timestamp >= ahead and mode_600(store_path_for(params_file))

    ap = Autopilot(tmp_path, gcs_port, offboard_port=off_port, params_file=params_file)  # same folder, no key given
    gcs = None
    try:
        assert ap.info["signing"]
        gcs = Gcs(gcs_port)
        assert gcs.heartbeat() is not None
        gcs.conn.write(param_set_frame(encoder(), "MIS_TAKEOFF_ALT", 7.0))  # still requires the key
        # a frame signed with the key at t0, replayed: the wall clock (about t0 + 20 s) would let it
        # pass as a new stream, the persisted timestamp (t0 + 2 min) does not
        gcs.conn.write(captured)
        for text in ("Input: unsigned PARAM_SET rejected", "Input: stale PARAM_SET rejected"):
            assert gcs.recv("STATUSTEXT", 3.0, lambda m: m.text == text) is not None, text
        fresh = encoder(KEY, ahead + 10 * 100_000, link_id=20)
        gcs.conn.write(param_read_frame(fresh, "MIS_TAKEOFF_ALT"))
        assert gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "MIS_TAKEOFF_ALT").param_value == 3.0
        gcs.conn.write(setup_frame(fresh, bytes(32), 0))  # signed, all-zero key: signing off
        assert gcs.recv("STATUSTEXT", 3.0, lambda m: m.text == "Signing disabled") is not None
        gcs.conn.write(param_set_frame(encoder(), "MIS_TAKEOFF_ALT", 4.0))  # unsigned is accepted again
        assert gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "MIS_TAKEOFF_ALT").param_value == 4.0
        assert not stored(params_file).active
    finally:
        if gcs is not None:
            gcs.close()
        ap.stop()


# ---- the command lines ----------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["-m", "autopilot.main", "--no-gcs", "--no-offboard", "--plant", "none"],
                                  ["-m", "stack.cli"], ["gcs_scripts/params.py"]],
                         ids=["lpv-autopilot", "lpv-fly", "gcs_scripts"])
def test_a_bad_key_file_is_a_usage_error(tmp_path, argv):
    bad = tmp_path / "bad.key"
    bad.write_text(KEY.hex()[:-2] + "\n")  # 62 hexadecimal characters
    res = subprocess.run([sys.executable, *argv, "--signing-key-file", str(bad)]
                         + (["list"] if argv[0].endswith(".py") else ["--params-file", str(tmp_path / "p.json")]),
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "argument --signing-key-file" in res.stderr, res.stderr
    assert "holds 62 characters" in res.stderr and KEY.hex()[:16] not in res.stderr + res.stdout


def test_a_corrupt_signing_store_stops_the_autopilot(tmp_path):
    params_file = tmp_path / "params.json"
    store_path_for(params_file).write_bytes(KEY)  # 32 bytes: the timestamp is missing
    res = subprocess.run([sys.executable, "-m", "autopilot.main", "--no-gcs", "--no-offboard", "--plant", "none",
                          "--params-file", str(params_file)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "has 32 bytes, expected 40" in res.stderr and "remove it" in res.stderr, res.stderr
    assert "READY" not in res.stdout and KEY.hex()[:16] not in res.stderr
