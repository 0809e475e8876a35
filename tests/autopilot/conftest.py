"""Helpers for the autopilot tests: start `lpv-autopilot` (and `lpv-sitl`) as real processes on
loopback with free ports, and a pymavlink ground station with bounded receive loops."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

ROOT = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 120.0  # a first gain synthesis may take a while


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Process:
    """A child process started by a test, stopped by its PID only."""

    def __init__(self, argv: list[str], ready_prefix: str | None, timeout_s: float = START_TIMEOUT_S):
        self.argv = argv
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.info: dict = {}
        self.output_tail = ""  # what the process printed on stdout after READY (read at stop)
        if ready_prefix is not None:
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                line = self.proc.stdout.readline()
                if not line:
                    break
                if line.startswith(ready_prefix):
                    rest = line[len(ready_prefix):].strip()
                    self.info = json.loads(rest) if rest.startswith("{") else {"line": rest}
                    return
            self.stop()
            raise RuntimeError(f"{argv[:3]} did not get ready: {self.proc.stderr.read()[-2000:]}")

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> int | None:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)
        if self.proc.stdout is not None and not self.proc.stdout.closed:
            try:
                self.output_tail = self.proc.stdout.read()
            except (OSError, ValueError):
                pass
        for f in (self.proc.stdout, self.proc.stderr):
            try:
                f.close()
            except Exception:
                pass
        return self.proc.returncode


class Autopilot(Process):
    """`lpv-autopilot` on free ports; `params` are written to its parameter file before it starts
    (e.g. {"LPV_EST": 0} to fly on the plant's ground truth)."""

    def __init__(self, tmp_path: Path, gcs_port: int, offboard_port: int | None = None, plant_port: int | None = None,
                 extra: list[str] | None = None, params_file: Path | None = None, params: dict | None = None):
        self.params_file = params_file or tmp_path / "params.json"
        if params:
            self.params_file.write_text(json.dumps(params))
        argv = [sys.executable, "-m", "autopilot.main", "--gcs", f"0:127.0.0.1:{gcs_port}",
                "--params-file", str(self.params_file), "--max-wall-s", "600"]
        argv += ["--offboard", f"0:127.0.0.1:{offboard_port}"] if offboard_port else ["--no-offboard"]
        argv += ["--plant", f"127.0.0.1:{plant_port}"] if plant_port else ["--plant", f"127.0.0.1:{free_udp_port()}"]
        super().__init__(argv + (extra or []), "READY ")

    @property
    def ports(self) -> dict:
        return self.info["ports"]


class Gcs:
    """A pymavlink ground station listening on `port` (the autopilot streams to it)."""

    def __init__(self, port: int, sysid: int = 255, compid: int = 190):
        self.port = port
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=sysid,
                                               source_component=compid, dialect="common")
        self.mav = self.conn.mav

    def recv(self, types=None, timeout_s: float = 3.0, condition=None):
        """First message of `types` (str or list) matching `condition` within `timeout_s`, else None."""
        if isinstance(types, str):
            types = [types]
        deadline = time.monotonic() + timeout_s
        for _ in range(200000):
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.conn.recv_match(type=types, blocking=True, timeout=min(left, 0.2))
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if condition is None or condition(msg):
                return msg
        return None

    def collect(self, duration_s: float, types=None) -> list:
        if isinstance(types, str):
            types = [types]
        out = []
        deadline = time.monotonic() + duration_s
        for _ in range(500000):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            msg = self.conn.recv_match(type=types, blocking=True, timeout=min(left, 0.1))
            if msg is not None and msg.get_type() != "BAD_DATA":
                out.append(msg)
        return out

    def drain(self) -> None:
        for _ in range(100000):
            if self.conn.recv_match(blocking=False) is None:
                break

    def command(self, command: int, *params: float, target=(1, 1), confirmation: int = 0, timeout_s: float = 3.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(target[0], target[1], command, confirmation, *p)
        return self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def statustexts(self, duration_s: float) -> list[str]:
        return [m.text for m in self.collect(duration_s, "STATUSTEXT")]

    def heartbeat(self):
        return self.recv("HEARTBEAT", 3.0, lambda m: m.get_srcSystem() == 1)

    def close(self) -> None:
        self.conn.close()


@pytest.fixture
def gcs_port() -> int:
    return free_udp_port()


@pytest.fixture
def autopilot(tmp_path, gcs_port):
    ap = Autopilot(tmp_path, gcs_port)
    yield ap
    ap.stop()


@pytest.fixture
def gcs(autopilot, gcs_port):
    g = Gcs(gcs_port)
    assert g.heartbeat() is not None, "no HEARTBEAT from the autopilot"
    yield g
    g.close()


class Sitl(Process):
    """The plant process `lpv-sitl` on a free port (lockstep unless told otherwise)."""

    def __init__(self, extra: list[str] | None = None):
        super().__init__([sys.executable, "-m", "sitl.cli", "--port", "0", "--max-wall-s", "600"] + (extra or []),
                         "lpv-sitl: listening on ")
        self.port = int(self.info["line"].split()[0].rsplit(":", 1)[1])


class VehicleTimeStreamer:
    """An offboard client that paces itself on *vehicle* time, read from the ATTITUDE stream's
    `time_boot_ms` on its link (100 Hz on an onboard link), not on the wall clock: it sends one
    batch of setpoints per `period_ms` of vehicle time, so the plant may run faster than real
    time (lockstep `--speed N` or `max`) without tripping the offboard timeout, which runs on
    vehicle time too. Every loop is bounded in messages and wall time."""

    def __init__(self, gcs: Gcs, period_ms: int = 50, wall_timeout_s: float = 60.0):
        self.gcs = gcs
        self.period_ms = period_ms
        self.wall_timeout_s = wall_timeout_s
        self.now_ms: int | None = None  # latest vehicle time seen
        self.last: dict[str, object] = {}  # latest message of each type seen

    def _next(self, deadline: float):
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("no telemetry from the vehicle")
        msg = self.gcs.conn.recv_match(blocking=True, timeout=min(left, 0.2))
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        self.last[msg.get_type()] = msg
        if msg.get_type() == "ATTITUDE" and msg.get_srcSystem() == 1:
            self.now_ms = int(msg.time_boot_ms)
        return msg

    def run(self, duration_s: float, send=None, until=None) -> object:
        """For `duration_s` of vehicle time call `send(now_ms)` every `period_ms` (if given);
        stop early when `until(msg)` is true for a received message (returned). Returns None
        when the duration elapsed without `until` matching."""
        deadline = time.monotonic() + self.wall_timeout_s
        start = last_sent = None
        for _ in range(2_000_000):
            msg = self._next(deadline)
            if msg is not None and until is not None and until(msg):
                return msg
            if self.now_ms is None:
                continue
            if start is None:
                start = self.now_ms
            if send is not None and (last_sent is None or self.now_ms - last_sent >= self.period_ms):
                send(self.now_ms)
                last_sent = self.now_ms
            if self.now_ms - start >= duration_s * 1000.0:
                return None
        raise TimeoutError("message budget exhausted")
