"""gcs_scripts/logs.py as a user runs it (a subprocess with a timeout): list and download over real
UDP from the log service behind a small test-only MAVLink responder, plot and to-csv on real logs."""
import math
import socket
import threading
import time

import numpy as np
import pytest
from pyulog import ULog
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.link import Link, LinkMode, UdpTransport
from autopilot.mavlink.log_transfer import LogDirectory, LogService
from autopilot.ulog import vehicle_topics as vt
from autopilot.ulog.files import list_logs
from autopilot.ulog.logger import Logger
from autopilot.ulog.registry import ALL_PROFILES, TopicId
from quadrotor.frames import quat_from_euler_zyx
from quadrotor.state import VehicleState
from tests.stack.helpers import run_script

pytestmark = pytest.mark.process
UTC = 1_700_000_000_000_000


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Responder:
    """A vehicle reduced to HEARTBEAT + the log service, on a real UDP link (test only)."""

    def __init__(self, root, gcs_port: int):
        self.link = Link("gcs", LinkMode.NORMAL, UdpTransport(("127.0.0.1", 0), ("127.0.0.1", gcs_port)), 1, 1)
        self.service = LogService(LogDirectory(root))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        next_hb = 0.0
        deadline = time.monotonic() + 120.0
        while not self._stop.is_set() and time.monotonic() < deadline:
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 0.2
                self.link.send(mavlink.MAVLink_heartbeat_message(2, 12, 128, 2 << 16, 3, 3))
            for msg in self.link.poll(32):
                self.service.handle(self.link, msg)
            self.service.service()
            time.sleep(0.002)

    def close(self):
        self._stop.set()
        self._thread.join(5)
        self.link.close()


def _flight_log(root, seconds: float = 3.0, lpv: bool = True, utc: int = UTC) -> None:
    """A log like a flight's: sines in attitude and altitude, reference a little ahead."""
    logger = Logger(root, threaded=False)
    box = ([100.0] * 4 + [0.25, -0.5, -0.5, -0.5], [500.0] * 4 + [1.0, 0.5, 0.5, 0.5])
    logger.start(0, utc_us=utc, profile=ALL_PROFILES, reason="armed", box=box)
    for k in range(int(seconds * 250)):
        t = 4000 * k
        s = k * 0.004
        ref = [0.3 * math.sin(s), 0.2 * math.sin(s), 0.5 * math.sin(s), 2 * math.sin(s)]
        resp = [0.3 * math.sin(s - 0.1), 0.2 * math.sin(s - 0.1), 0.5 * math.sin(s - 0.1), 2 * math.sin(s - 0.1)]
        state = VehicleState(t, quat_from_euler_zyx(*resp[:3]), np.zeros(3), np.array([0.0, 0.0, -resp[3]]),
                             np.zeros(3))
        logger.write(TopicId.VEHICLE_ATTITUDE, t, vt.attitude(state))
        logger.write(TopicId.VEHICLE_LOCAL_POSITION, t, vt.local_position(state))
        logger.write(TopicId.VEHICLE_ATTITUDE_SETPOINT, t,
                     vt.attitude_setpoint(*ref[:3], quat_from_euler_zyx(*ref[:3]), 0.0, 0.5))
        if lpv:
            x_ref = [0, ref[3], 0, ref[0], 0, ref[1], 0, ref[2]] + [213.0] * 4
            x = [0, resp[3], 0, resp[0], 0, resp[1], 0, resp[2]] + [213.0] * 4
            logger.write(TopicId.LPV_REFERENCE, t, vt.lpv_reference(1, x_ref, x, np.subtract(x, x_ref), [213.0] * 4))
            rho = [213.0 + 10 * math.sin(s)] * 4 + [0.9, 0.6 * math.sin(s), 0.0, 0.0]
            logger.write(TopicId.LPV_SCHEDULE, t, vt.lpv_schedule(rho, abs(rho[5]) > 0.5, 150.0))
    logger.stop()
    logger.pump()


@pytest.fixture
def logs(tmp_path):
    root = tmp_path / "vehicle-logs"
    _flight_log(root, 3.0, utc=UTC)
    _flight_log(root, 1.0, lpv=False, utc=UTC + 3_600_000_000)
    return root


def test_list_and_download_over_udp_are_byte_identical(logs, tmp_path):
    port = _free_port()
    responder = Responder(logs, port)
    url = f"udpin:127.0.0.1:{port}"
    try:
        res = run_script("logs.py", "--url", url, "--timeout", "20", "list", timeout_s=60)
        assert res.returncode == 0, res.stderr
        files = list_logs(logs)
        lines = res.stdout.strip().splitlines()
        assert lines[-1] == "2 logs"
        assert [line.split()[:2] for line in lines[:-1]] == [[str(i), str(f.size_bytes)] for i, f in enumerate(files)]

        out = tmp_path / "dl" / "latest.ulg"
        res = run_script("logs.py", "--url", url, "--timeout", "20", "download", "--latest", "--out", str(out),
                         timeout_s=120)
        assert res.returncode == 0, res.stderr
        assert out.read_bytes() == files[1].path.read_bytes()
        assert f"log 1: {files[1].size_bytes} bytes" in res.stdout

        res = run_script("logs.py", "--url", url, "--timeout", "20", "download", "0", "--out", str(tmp_path / "0.ulg"),
                         timeout_s=120)
        assert res.returncode == 0, res.stderr
        assert (tmp_path / "0.ulg").read_bytes() == files[0].path.read_bytes()

        res = run_script("logs.py", "--url", url, "--timeout", "20", "download", "7", timeout_s=60)
        assert res.returncode == 1 and "no log 7" in res.stderr
    finally:
        responder.close()


def test_list_with_no_logs(tmp_path):
    port = _free_port()
    responder = Responder(tmp_path / "empty", port)
    try:
        res = run_script("logs.py", "--url", f"udpin:127.0.0.1:{port}", "--timeout", "20", "list", timeout_s=60)
        assert res.returncode == 0 and res.stdout.strip() == "0 logs", res.stderr
    finally:
        responder.close()


def test_plot_draws_reference_response_and_lpv_internals(logs, tmp_path):
    files = list_logs(logs)
    for f, png in ((files[0].path, tmp_path / "lpv.png"), (files[1].path, tmp_path / "px4.png")):
        res = run_script("logs.py", "plot", str(f), "--out", str(png), timeout_s=120)
        assert res.returncode == 0, res.stderr
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_the_plot_curves_are_the_logged_signals(logs):
    from gcs_scripts.logs import reference_and_response

    for f in list_logs(logs):
        t_ref, ref, t_resp, resp, _ = reference_and_response(ULog(str(f.path)))
        s_ref = (t_ref - t_ref[0])
        np.testing.assert_allclose(ref[:, 0], 0.3 * np.sin(s_ref), atol=1e-6)  # phi reference
        s = (t_resp - t_resp[0])
        np.testing.assert_allclose(resp[:, 3], 2 * np.sin(s - 0.1), atol=1e-5)  # altitude response


def test_to_csv_writes_one_file_per_topic(logs, tmp_path):
    f = list_logs(logs)[0].path
    out = tmp_path / "csv"
    res = run_script("logs.py", "to-csv", str(f), "--out", str(out), timeout_s=120)
    assert res.returncode == 0, res.stderr
    names = sorted(p.name for p in out.glob("*.csv"))
    topics = sorted(d.name for d in ULog(str(f)).data_list)
    assert names == sorted(f"{f.stem}_{t}_0.csv" for t in topics)
    assert res.stdout.strip().splitlines()[-1] == f"{len(topics)} CSV files in {out}"
    rows = (out / f"{f.stem}_vehicle_attitude_0.csv").read_text().splitlines()
    assert rows[0].split(",")[:2] == ["timestamp", "timestamp_sample"] and len(rows) == 1 + 750
