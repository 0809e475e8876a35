"""MAVProxy, headless, as a user types into it: connect, the mode shown, the parameter list
(MAVProxy asks over MAVLink FTP first; the autopilot NAKs and it falls back to
PARAM_REQUEST_LIST), param show/set, arm/disarm, and the flight log of that arming listed and
downloaded with `log list` / `log download` byte for byte; its signing module (`signing setup`,
`signing key`, `signing remove`) with the vehicle's MAVLink 2 signing, and pymavlink's
`setup_signing` through the gcs_scripts' `--signing-key-file`."""
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("MAVProxy", reason="MAVProxy not installed: pip install MAVProxy")

from tests.stack.helpers import LiveStack  # noqa: E402

pytestmark = pytest.mark.process


class MavProxy:
    """mavproxy.py on a pipe: `send` a command line, `expect` a regex in its output (bounded)."""

    def __init__(self, master: str, cwd: Path, modules: str = "param,mode,arm,cmdlong,log"):
        exe = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or "mavproxy.py"
        self.proc = subprocess.Popen([sys.executable, exe, f"--master={master}", "--no-state",
                                      f"--default-modules={modules}"],
                                     cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: list[str] = []
        self._q: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())
            self._q.put(line.rstrip())

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 20.0) -> re.Match:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self._q.get(timeout=0.2)
            except queue.Empty:
                continue
            m = rx.search(line)
            if m:
                return m
        raise AssertionError(f"MAVProxy never printed /{pattern}/; output:\n" + "\n".join(self.lines[-40:]))

    def arm(self, tries: int = 30) -> None:
        """`arm throttle` until MAVProxy prints ARMED (a user retries while the estimator aligns)."""
        for _ in range(tries):
            self.send("arm throttle")
            try:
                self.expect(r"^ARMED", 1.0)
                return
            except AssertionError:
                continue
        raise AssertionError("MAVProxy never saw ARMED:\n" + "\n".join(self.lines[-20:]))

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.send("exit")
                self.proc.wait(timeout=10)
            except (subprocess.TimeoutExpired, BrokenPipeError):
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)


def test_mavproxy_headless_mode_params_arm_disarm(tmp_path):
    from autopilot.params.table import PARAMS

    stack = LiveStack(tmp_path, speed="1")
    mp = MavProxy(f"udpin:127.0.0.1:{stack.info['gcs_port']}", tmp_path)
    try:
        mp.expect(r"Detected vehicle 1:1")
        mp.expect(r"Mode ALTCTL")
        count = int(mp.expect(r"Received (\d+) parameters", 60).group(1))
        assert count == len(PARAMS)
        mp.send("param show LPV_SCHEME")
        mp.expect(r"LPV_SCHEME\s+1\b")
        mp.send("param set MIS_TAKEOFF_ALT 4")
        for _ in range(10):  # `show` prints MAVProxy's cache: it changes when the PARAM_VALUE answer arrives
            mp.send("param show MIS_TAKEOFF_ALT")
            try:
                mp.expect(r"MIS_TAKEOFF_ALT\s+4\.0", 1.0)
                break
            except AssertionError:
                continue
        else:
            raise AssertionError("MIS_TAKEOFF_ALT never became 4.0 in MAVProxy:\n" + "\n".join(mp.lines[-20:]))
        for _ in range(30):  # a user retries while the vehicle says its estimator is still aligning
            mp.send("arm throttle")
            try:
                mp.expect(r"^ARMED", 1.0)
                break
            except AssertionError:
                continue
        else:
            raise AssertionError("MAVProxy never saw ARMED:\n" + "\n".join(mp.lines[-20:]))
        mp.send("disarm")
        mp.expect(r"^DISARMED")
        time.sleep(1.0)  # the logger closes the file of that arming
        mp.send("log list")
        size = int(mp.expect(r"Log 0\s+numLogs 1 lastLog 0 size (\d+)", 20).group(1))
        mp.send(f"log download 0 {tmp_path / 'mavproxy.ulg'}")
        mp.expect(r"Finished downloading", 120)
    finally:
        mp.close()
        stack.stop()
    assert json.loads(stack.params_file.read_text())["MIS_TAKEOFF_ALT"] == 4.0
    (log,) = list((stack.params_file.parent / "log").rglob("*.ulg"))  # lpv-fly's default log directory
    assert (tmp_path / "mavproxy.ulg").read_bytes() == log.read_bytes() and log.stat().st_size == size
    assert not any("FTP" in line and "rror" in line for line in mp.lines)


def test_mavproxy_signing_setup_key_remove_and_pymavlink_clients(tmp_path):
    import hashlib

    from pymavlink.dialects.v20 import common as mavlink

    from autopilot.mavlink.signing_store import SigningStore, store_path_for
    from tests.autopilot.conftest import Gcs
    from tests.stack.helpers import run_script

    passphrase = "lpv-quad-signing-test"  # one word: MAVProxy reads only the first
    key = hashlib.sha256(passphrase.encode()).digest()  # what `signing setup` sends and `signing key` uses
    key_file = tmp_path / "signing.key"
    key_file.write_text(key.hex() + "\n")
    stack = LiveStack(tmp_path, speed="1")
    store = SigningStore(store_path_for(stack.params_file))
    off_port = stack.info["offboard_port"]
    watcher = Gcs(off_port)  # no key: reads the vehicle's frames, its own are unsigned
    mp = None
    try:
        assert watcher.heartbeat() is not None
        mp = MavProxy(f"udpin:127.0.0.1:{stack.info['gcs_port']}", tmp_path, "mode,arm,cmdlong,signing")
        mp.expect(r"Detected vehicle 1:1")
        mp.send(f"signing setup {passphrase}")
        mp.expect(r"Signing enabled")  # the vehicle's STATUSTEXT, signed, accepted by MAVProxy
        assert store.load().secret_key == key
        mp.arm()
        mp.send("disarm")
        mp.expect(r"^DISARMED")
        # an unsigned client is refused on every GCS link
        assert watcher.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=1.0) is None

        # MAVProxy stops signing (locally): refused; then it knows only the passphrase (`signing key`)
        mp.send("signing disable")
        mp.expect(r"Disabled signing")
        mp.send("arm throttle")
        assert watcher.recv("HEARTBEAT", 2.0, lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) is None
        mp.send(f"signing key {passphrase}")
        mp.expect(r"Setup signing key")
        mp.arm()
        mp.send("disarm")
        mp.expect(r"^DISARMED")

        # pymavlink's setup_signing (gcs_scripts --signing-key-file), on the offboard link
        watcher.close()
        res = run_script("params.py", "--url", f"udpin:127.0.0.1:{off_port}", "--signing-key-file", str(key_file),
                         "--timeout", "20", "set", "MIS_TAKEOFF_ALT", "3", timeout_s=60)
        assert res.returncode == 0 and res.stdout.strip() == "MIS_TAKEOFF_ALT = 3", res.stderr
        watcher = Gcs(off_port)

        mp.send(f"signing remove {passphrase}")  # all-zero key, signed: signing off
        mp.expect(r"Removed signing")
        assert watcher.recv("STATUSTEXT", 5.0, lambda m: m.text == "Signing disabled") is not None
        assert not store.load().active
        ack = watcher.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED  # unsigned works again
        assert watcher.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
    finally:
        if mp is not None:
            mp.close()
        watcher.close()
        stack.stop()
    assert json.loads(stack.params_file.read_text())["MIS_TAKEOFF_ALT"] == 3.0
WAYPOINTS = """QGC WPL 110
0\t1\t3\t22\t0.000000\t0.000000\t0.000000\tnan\t47.3977420\t8.5455940\t3.000000\t1
1\t0\t3\t16\t0.500000\t1.000000\t0.000000\tnan\t47.3978320\t8.5455940\t4.000000\t1
2\t0\t6\t16\t0.000000\t2.000000\t0.000000\tnan\t47.3978320\t8.5457270\t5.000000\t1
3\t0\t2\t20\t0.000000\t0.000000\t0.000000\t0.000000\t0.0000000\t0.0000000\t0.000000\t1
"""


def _waypoint_rows(text: str) -> list[tuple]:
    rows = []
    for line in text.splitlines()[1:]:
        f = line.split("\t")
        rows.append((int(f[3]), int(f[2]), float(f[8]), float(f[9]), float(f[10]), float(f[4]), float(f[5])))
    return rows


def test_mavproxy_wp_load_and_list_round_trip(tmp_path):
    """`wp load` uploads a QGC WPL 110 file (MISSION_COUNT, MISSION_REQUEST_INT, MISSION_ITEM_INT,
    MISSION_ACK); `wp list` downloads it back (MISSION_REQUEST_LIST, ...) and shows every item as
    it was: command, frame, position, altitude and parameters."""
    plan = tmp_path / "plan.txt"
    plan.write_text(WAYPOINTS)
    stack = LiveStack(tmp_path, speed="1")
    mp = MavProxy(f"udpin:127.0.0.1:{stack.info['gcs_port']}", tmp_path, "param,mode,cmdlong,wp")
    try:
        mp.expect(r"Detected vehicle 1:1")
        mp.send(f"wp load {plan}")
        mp.expect(r"Sent all 4 waypoints", 30)
        time.sleep(1.0)
        mp.send("wp list")
        mp.expect(r"Requesting 4 waypoints", 30)
        shown = [mp.expect(r"^(\d+) (\d+) (-?[\d.]+) (-?[\d.]+) (-?[\d.]+) p1=(-?[\d.]+|nan) p2=(-?[\d.]+)", 30)
                 for _ in range(4)]
    finally:
        mp.close()
        stack.stop()
    got = [(int(m[1]), int(m[2]), float(m[3]), float(m[4]), float(m[5]), float(m[6]), float(m[7])) for m in shown]
    for (cmd, frame, lat, lon, alt, p1, p2), want in zip(got, _waypoint_rows(WAYPOINTS)):
        assert (cmd, frame) == want[:2]
        assert lat == pytest.approx(want[2], abs=2e-7) and lon == pytest.approx(want[3], abs=2e-7)
        assert (alt, p1, p2) == pytest.approx(want[4:], abs=1e-6)
    assert not any("rror" in line and "wp" in line.lower() for line in mp.lines)
