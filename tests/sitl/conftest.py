"""A real `lpv-sitl` subprocess and a pymavlink peer acting as the autopilot (loopback UDP only)."""
from __future__ import annotations

import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

REPO = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 20.0


class SitlProcess:
    """`python -m sitl.cli --port 0 ...`; the port is read from its first line."""

    def __init__(self, *args: str) -> None:
        self._result: tuple[int, str] | None = None
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sitl.cli", "--port", "0", *args],
            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        line = self._readline(START_TIMEOUT_S)
        m = re.search(r"listening on 127\.0\.0\.1:(\d+)", line or "")
        if not m:
            self.stop()
            raise RuntimeError(f"lpv-sitl did not start: {line!r} {self.proc.stderr.read()!r}")
        self.address = ("127.0.0.1", int(m.group(1)))

    def _readline(self, timeout_s: float) -> str | None:
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        ready = sel.select(timeout_s)
        sel.close()
        return self.proc.stdout.readline() if ready else None

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 10.0) -> tuple[int, str]:
        """Signal the process (by PID), wait, return (exit code, remaining stdout); idempotent."""
        if self._result is not None:
            return self._result
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout_s)
        out = self.proc.stdout.read()
        self.proc.stdout.close()
        self.proc.stderr.close()
        self._result = (self.proc.returncode, out)
        return self._result


class Peer:
    """A minimal autopilot: a UDP socket and one pymavlink MAVLink 2 instance."""

    def __init__(self, plant_address, timeout_s: float = 5.0) -> None:
        self.plant = plant_address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(timeout_s)
        self.timeout_s = timeout_s
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True

    def close(self) -> None:
        self.sock.close()

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.plant)

    def send(self, msg) -> None:
        self.send_raw(msg.pack(self.mav))

    def heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, mavlink.MAV_STATE_ACTIVE))

    def actuators(self, controls4, time_usec: int = 0) -> None:
        controls = list(controls4) + [0.0] * (16 - len(controls4))
        self.send(self.mav.hil_actuator_controls_encode(time_usec, controls, 0, 1))

    def recv(self, timeout_s: float | None = None) -> list:
        """Messages of the next datagram (plant HEARTBEATs included); raises socket.timeout."""
        self.sock.settimeout(timeout_s or self.timeout_s)
        data, _ = self.sock.recvfrom(65535)
        return self.mav.parse_buffer(data) or []

    def sample(self, max_datagrams: int = 20) -> list:
        """Non-heartbeat messages up to and including the next HIL_SENSOR."""
        out = []
        for _ in range(max_datagrams):
            for msg in self.recv():
                if msg.get_type() == "HEARTBEAT":
                    continue
                out.append(msg)
                if msg.get_type() == "HIL_SENSOR":
                    return out
        raise AssertionError(f"no HIL_SENSOR within {max_datagrams} datagrams: {[m.get_type() for m in out]}")

    def quiet(self, wait_s: float) -> list:
        """Non-heartbeat messages that arrive within `wait_s` (expected: none)."""
        out = []
        deadline = time.monotonic() + wait_s
        for _ in range(1000):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                out += [m for m in self.recv(left) if m.get_type() != "HEARTBEAT"]
            except socket.timeout:
                break
        return out


@pytest.fixture
def sitl_process():
    """Factory: `sitl_process(*cli_args)`; every process started is stopped by PID at teardown."""
    started: list[SitlProcess] = []

    def start(*args: str) -> SitlProcess:
        p = SitlProcess(*args)
        started.append(p)
        return p

    yield start
    for p in started:
        p.stop()


@pytest.fixture
def peer_factory():
    peers: list[Peer] = []

    def make(address) -> Peer:
        p = Peer(address)
        peers.append(p)
        return p

    yield make
    for p in peers:
        p.close()
