"""Flight logs end to end: a lockstep flight of the real processes writes one ULog per arming that
pyulog and its command-line tools read, whose attitude and altitude match the telemetry recorded
in the same flight; the file downloads byte for byte over LOG_REQUEST_* (pymavlink, MAVSDK's
LogFiles, gcs_scripts/logs.py); a vehicle killed with SIGKILL mid-flight leaves a file that parses."""
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from pyulog import ULog

from autopilot.ulog.files import list_logs
from quadrotor.frames import euler_zyx_from_quat
from tests.autopilot.conftest import Autopilot, Gcs, Sitl, VehicleTimeStreamer, free_udp_port
from tests.stack.helpers import run_script

pytestmark = pytest.mark.process
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


class LoggedFlight:
    def __init__(self, tmp_path):
        self.log_dir = tmp_path / "logs"
        self.sitl = Sitl(["--speed", "max"])
        self.gcs_port = free_udp_port()
        try:
            self.ap = Autopilot(tmp_path, self.gcs_port, offboard_port=(off := free_udp_port()),
                                plant_port=self.sitl.port, extra=["--log-dir", str(self.log_dir)],
                                params={"MIS_TAKEOFF_ALT": 2.0})
        except Exception:
            self.sitl.stop()
            raise
        self.off = Gcs(off, sysid=1, compid=191)
        self.vt = VehicleTimeStreamer(self.off)
        self.recorded: list = []

    def _record(self, m) -> bool:
        if m.get_type() in ("ATTITUDE", "LOCAL_POSITION_NED"):
            self.recorded.append(m)
        return False

    def fly(self, seconds: float, until=None):
        return self.vt.run(seconds, None, (lambda m: self._record(m) or (until is not None and until(m))))

    def command(self, cmd, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.off.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = self.fly(2.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
        assert ack is not None
        return ack.result

    def arm_take_off(self):
        for _ in range(50):
            if self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED:
                break
            self.fly(0.2)
        else:
            raise AssertionError("arming refused")
        assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7)) == mavlink.MAV_RESULT_ACCEPTED

    def land(self):
        assert self.command(mavlink.MAV_CMD_NAV_LAND, *([math.nan] * 7)) == mavlink.MAV_RESULT_ACCEPTED
        disarmed = self.fly(60.0, lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1
                            and not m.base_mode & ARMED)
        assert disarmed is not None

    def close(self):
        self.off.close()
        self.ap.stop()
        self.sitl.stop()


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """One flight (takeoff, hover, land) with logging; the vehicle stays up for the downloads."""
    f = LoggedFlight(tmp_path_factory.mktemp("ulog"))
    try:
        f.fly(0.5)
        f.arm_take_off()
        f.fly(6.0)
        f.land()
        f.fly(1.0)  # the writer closes the file after the disarm
        yield f
    finally:
        f.close()


def _one_log(f) -> "os.PathLike":
    logs = list_logs(f.log_dir)
    assert len(logs) == 1, logs  # one file per arming
    return logs[0].path


def test_the_flight_writes_one_log_that_pyulog_and_its_tools_read(flown):
    path = _one_log(flown)
    assert path.parent.name.count("-") == 2 and path.suffix == ".ulg"  # <dir>/YYYY-MM-DD/HH_MM_SS.ulg
    ulog = ULog(str(path))
    names = {d.name for d in ulog.data_list}
    for topic in ("vehicle_attitude", "vehicle_local_position", "vehicle_attitude_setpoint", "actuator_motors",
                  "vehicle_status", "sensor_combined", "estimator_status", "lpv_schedule", "lpv_reference"):
        assert topic in names, topic
    assert ulog.initial_parameters["MAV_TYPE"] == 2 and ulog.initial_parameters["LPV_SCHEME"] == 1
    assert any("Armed" in m.message for m in ulog.logged_messages)
    for d in ulog.data_list:
        t = d.data["timestamp"]
        assert np.all(np.diff(t.astype(np.int64)) > 0), d.name  # monotonic per topic
    for tool in ("ulog_info", "ulog_params"):
        res = subprocess.run([os.path.join(os.path.dirname(sys.executable), tool), str(path)], capture_output=True,
                             text=True, timeout=60)
        assert res.returncode == 0 and res.stdout, res.stderr
    out = path.parent / "csv"
    res = subprocess.run([os.path.join(os.path.dirname(sys.executable), "ulog2csv"), "-o", str(out), str(path)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and any(p.name.endswith("vehicle_attitude_0.csv") for p in out.iterdir()), res.stderr


def test_logged_attitude_and_altitude_match_the_telemetry_of_the_same_flight(flown):
    ulog = ULog(str(_one_log(flown)))
    att = ulog.get_dataset("vehicle_attitude").data
    pos = ulog.get_dataset("vehicle_local_position").data
    t_att, t_pos = att["timestamp"].astype(np.int64), pos["timestamp"].astype(np.int64)

    def at(times, t_ms):
        """The log sample of the control step a telemetry message reports (its time_boot_ms is
        that step's vehicle time truncated to ms; steps are 4 ms apart)."""
        i = int(np.searchsorted(times, t_ms * 1000))
        return i if i < len(times) and times[i] - t_ms * 1000 < 1000 else None

    matched = 0
    for m in flown.recorded:
        if m.get_type() == "ATTITUDE" and (i := at(t_att, m.time_boot_ms)) is not None:
            q = [att[f"q[{k}]"][i] for k in range(4)]
            phi, theta, psi = euler_zyx_from_quat(np.array(q, float))
            assert (phi, theta, psi) == pytest.approx((m.roll, m.pitch, m.yaw), abs=1e-5)
            matched += 1
        elif m.get_type() == "LOCAL_POSITION_NED" and (i := at(t_pos, m.time_boot_ms)) is not None:
            assert float(pos["z"][i]) == pytest.approx(m.z, abs=1e-5)
            matched += 1
    assert matched > 100
    assert float(np.max(-pos["z"])) == pytest.approx(2.0, abs=0.2)  # the takeoff altitude was flown and logged


def test_pymavlink_log_request_downloads_the_file_byte_for_byte(flown):
    on_disk = _one_log(flown).read_bytes()
    gcs = Gcs(flown.gcs_port)
    try:
        assert gcs.heartbeat() is not None  # pymavlink's udpin can answer only once it has heard the vehicle
        gcs.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        entry = gcs.recv("LOG_ENTRY", 5.0)
        assert entry is not None and entry.num_logs == 1 and entry.size == len(on_disk)
        got = bytearray()
        gcs.mav.log_request_data_send(1, 1, entry.id, 0, 0xFFFFFFFF)
        deadline = time.monotonic() + 60
        while len(got) < entry.size and time.monotonic() < deadline:
            m = gcs.recv("LOG_DATA", 2.0)
            if m is None:
                gcs.mav.log_request_data_send(1, 1, entry.id, len(got), 0xFFFFFFFF)
                continue
            if m.ofs == len(got):
                got += bytes(m.data[:m.count])
        gcs.mav.log_request_end_send(1, 1)
        assert bytes(got) == on_disk
    finally:
        gcs.close()


def test_logs_script_lists_and_downloads_the_latest_log(flown, tmp_path):
    on_disk = _one_log(flown).read_bytes()
    url = f"udpin:127.0.0.1:{flown.gcs_port}"
    res = run_script("logs.py", "--url", url, "list", timeout_s=120)
    assert res.returncode == 0 and f"{len(on_disk)}" in res.stdout, res.stderr
    out = tmp_path / "latest.ulg"
    res = run_script("logs.py", "--url", url, "download", "--latest", "--out", str(out), timeout_s=300)
    assert res.returncode == 0, res.stderr
    assert out.read_bytes() == on_disk


def test_mavsdk_log_files_downloads_the_file_byte_for_byte(flown, tmp_path):
    pytest.importorskip("mavsdk.plugins.log_files")
    on_disk = _one_log(flown).read_bytes()
    script = tmp_path / "mavsdk_logs.py"
    script.write_text(
        "import sys, threading\n"
        "from mavsdk import ComponentType, Configuration, Mavsdk\n"
        "from mavsdk.plugins.log_files import LogFiles, LogFilesResult\n"
        "m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))\n"
        "m.add_any_connection(sys.argv[1])\n"
        "system = m.first_autopilot(20.0)\n"
        "lf = LogFiles(system)\n"
        "entries = lf.get_entries()\n"
        "print('ENTRIES', len(entries), entries[-1].size_bytes, flush=True)\n"
        "done, outcome = threading.Event(), []\n"
        "def on_progress(result, progress, user_data):\n"
        "    if result != LogFilesResult.NEXT:\n"
        "        outcome.append(result)\n"
        "        done.set()\n"
        "lf.download_log_file_async(entries[-1], sys.argv[2], on_progress)\n"
        "done.wait(240)\n"
        "print('RESULT', outcome, flush=True)\n"
        "sys.exit(0 if outcome == [LogFilesResult.SUCCESS] else 1)\n")
    out = tmp_path / "mavsdk.ulg"
    res = subprocess.run([sys.executable, str(script), f"udpin://127.0.0.1:{flown.gcs_port}", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    assert f"ENTRIES 1 {len(on_disk)}" in res.stdout
    assert out.read_bytes() == on_disk


def test_a_vehicle_killed_mid_flight_leaves_a_log_that_parses(tmp_path):
    f = LoggedFlight(tmp_path)
    try:
        f.fly(0.5)
        f.arm_take_off()
        f.fly(3.0)
        time.sleep(1.5)  # the writer flushes at least every 0.5 s of wall time
        os.kill(f.ap.pid, signal.SIGKILL)
        f.ap.proc.wait(timeout=10)
        path = _one_log(f)
        ulog = ULog(str(path))  # everything up to the last flush
        att = ulog.get_dataset("vehicle_attitude").data["timestamp"]
        assert len(att) > 250 and np.all(np.diff(att.astype(np.int64)) > 0)
    finally:
        f.close()
