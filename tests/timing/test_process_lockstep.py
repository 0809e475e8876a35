"""Lockstep over real UDP: exactly one control step (and one HIL_ACTUATOR_CONTROLS) per HIL_SENSOR.

A real `lpv-autopilot` process; the plant side is this test with the sitl sampler (the same
physics, sensors and HIL packing as `lpv-sitl`) on a loopback socket, so every datagram is
known and counted. The inside count comes from the autopilot's `TIMING` exit summary.
"""
import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl.hil_bridge import HilCodec
from sitl.initial import InitialCondition
from sitl.plant import Plant
from sitl.sampler import SampleRates, Sampler
from sitl.sensors import SensorSuite

pytestmark = pytest.mark.process
ROOT = Path(__file__).resolve().parents[2]
RECV_TIMEOUT_S = 10.0


class FakePlant:
    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(RECV_TIMEOUT_S)
        self.port = self.sock.getsockname()[1]
        self.plant = Plant("rigid", initial=InitialCondition(d_m=-5.0))
        sensors = SensorSuite()
        self.sampler = Sampler(self.plant, sensors, HilCodec(sensors.config.home, 500.0), SampleRates(),
                               imu_every_sample=True)
        self.mav = mavlink.MAVLink(None, 1, 25)
        self.peer = None

    def recv(self, mtype: str):
        for _ in range(1000):  # bounded; each recv bounded by RECV_TIMEOUT_S
            data, addr = self.sock.recvfrom(65535)
            self.peer = addr
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == mtype:
                    return m
        raise AssertionError(f"no {mtype}")

    def sample(self) -> tuple[int, list[bytes]]:
        return self.plant.time_us, self.sampler.messages()

    def send(self, datagrams: list[bytes]) -> None:
        for d in datagrams:
            self.sock.sendto(d, self.peer)


def start_autopilot(tmp_path, plant_port):
    argv = [sys.executable, "-m", "autopilot.main", "--plant", f"127.0.0.1:{plant_port}", "--no-gcs",
            "--no-offboard", "--params-file", str(tmp_path / "params.json"), "--max-wall-s", "300"]
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    line = proc.stdout.readline()
    assert line.startswith("READY "), line
    return proc


def stop_and_read_timing(proc) -> dict:
    os.kill(proc.pid, signal.SIGTERM)
    out, _ = proc.communicate(timeout=30)
    lines = [l for l in out.splitlines() if l.startswith("TIMING ")]
    assert lines, out[-1000:]
    return json.loads(lines[-1][len("TIMING "):])


def test_one_control_step_and_one_answer_per_sensor_message(tmp_path):
    plant = FakePlant()
    proc = start_autopilot(tmp_path, plant.port)
    try:
        plant.recv("HEARTBEAT")  # the autopilot speaks first
        sent = 0
        # one at a time: each HIL_SENSOR answered by one HIL_ACTUATOR_CONTROLS echoing its time
        t, msgs = plant.sample()
        for _ in range(300):
            plant.send(msgs)
            sent += 1
            answer = plant.recv("HIL_ACTUATOR_CONTROLS")
            assert answer.time_usec == t and answer.flags & 1  # lockstep flag
            plant.plant.step(4)
            t, msgs = plant.sample()
        # bursts: three samples back to back are three steps, answered in order
        for _ in range(20):
            times = []
            for _ in range(3):
                t, msgs = plant.sample()
                plant.send(msgs)
                sent += 1
                times.append(t)
                plant.plant.step(4)
            assert [plant.recv("HIL_ACTUATOR_CONTROLS").time_usec for _ in range(3)] == times
        # a sample without its HIL_SENSOR (state, GPS) is no step; the next full sample is one
        plant.plant.step(4)
        _, msgs = plant.sample()
        assert len(msgs) >= 2
        plant.send(msgs[:-1])
        plant.plant.step(4)
        t, msgs = plant.sample()
        plant.send(msgs)
        sent += 1
        assert plant.recv("HIL_ACTUATOR_CONTROLS").time_usec == t  # not an answer to the partial sample
    finally:
        timing = stop_and_read_timing(proc)
        plant.sock.close()
    assert sent == 361
    assert timing["steps"] == sent  # inside: exactly one control step per HIL_SENSOR
    assert timing["period_p50_us"] == pytest.approx(4000.0)  # vehicle time = plant time, 4 ms apart
