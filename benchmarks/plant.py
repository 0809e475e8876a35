"""Plant benchmark: physics steps/s for both models, lockstep round trips/s over loopback UDP.

    .venv/bin/python benchmarks/plant.py [--repeats 5] [--steps 20000] [--round-trips 5000]

Round trips: a real `lpv-sitl` subprocess (lockstep, --speed max, default 1 kHz physics and
250 Hz control: 4 RK4 steps per round trip) and a minimal pymavlink peer in this process that
sends HIL_ACTUATOR_CONTROLS and waits for the HIL_SENSOR that closes each sample. Reports the
median over the repeats; goals: >= 20,000 physics steps/s (rigid), >= 5,000 round trips/s.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from quadrotor.airframe import BRESCIANI  # noqa: E402
from sitl.initial import InitialCondition  # noqa: E402
from sitl.plant import Plant  # noqa: E402


def physics_rate(model: str, steps: int) -> float:
    plant = Plant(model, initial=InitialCondition(d_m=-100.0, p_rad_s=0.3, q_rad_s=-0.2, r_rad_s=0.1))
    h = BRESCIANI.hover_omega_rad_s
    plant.set_command([h + 1, h - 1, h + 0.5, h - 0.5])
    t0 = time.perf_counter()
    plant.step(steps)
    return steps / (time.perf_counter() - t0)


def sample_cost_us(n: int = 2000) -> float:
    """Cost of building one lockstep reply in process (truth, sensors, packing), µs."""
    from sitl.hil_bridge import HilCodec
    from sitl.sampler import SampleRates, Sampler
    from sitl.sensors import SensorSuite

    plant = Plant("rigid", initial=InitialCondition(d_m=-10.0))
    sensors = SensorSuite()
    sampler = Sampler(plant, sensors, HilCodec(sensors.config.home, 500.0), SampleRates(), imu_every_sample=True)
    t0 = time.perf_counter()
    for _ in range(n):
        plant.steps += 4
        sampler.messages()
    return (time.perf_counter() - t0) / n * 1e6


def lockstep_round_trips(n: int, *extra_args: str) -> float:
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl.cli", "--port", "0", "--init", "alt=50", *extra_args],
        cwd=REPO, stdout=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    try:
        line = proc.stdout.readline()
        port = int(re.search(r":(\d+)", line).group(1))
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(5.0)
        mav = mavlink.MAVLink(None, 1, 1)
        plant_addr = ("127.0.0.1", port)
        c = BRESCIANI.hover_omega_rad_s / BRESCIANI.omega_max_rad_s
        actuator = mav.hil_actuator_controls_encode(0, [c] * 4 + [0.0] * 12, 0, 1).pack(mav)
        sensor_id = mavlink.MAVLINK_MSG_ID_HIL_SENSOR

        def wait_sensor():
            for _ in range(100):
                data, _ = sock.recvfrom(65535)
                for m in mav.parse_buffer(data) or []:
                    if m.get_msgId() == sensor_id:
                        return m
            raise RuntimeError("no HIL_SENSOR")

        sock.sendto(mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav), plant_addr)
        wait_sensor()
        t0 = time.perf_counter()
        for _ in range(n):
            sock.sendto(actuator, plant_addr)
            wait_sensor()
        rate = n / (time.perf_counter() - t0)
        sock.close()
        return rate
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(10)
        proc.stdout.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--round-trips", type=int, default=5000)
    args = ap.parse_args()
    for model in ("rigid", "thesis"):
        rates = [physics_rate(model, args.steps) for _ in range(args.repeats)]
        print(f"physics {model:6s}: {statistics.median(rates):9.0f} steps/s (median of {args.repeats}, "
              f"min {min(rates):.0f}, max {max(rates):.0f})")
    print(f"lockstep reply build (truth + sensors + 3 packs): {sample_cost_us():.1f} us")
    rts = [lockstep_round_trips(args.round_trips) for _ in range(args.repeats)]
    print(f"lockstep rigid : {statistics.median(rts):9.0f} round trips/s (median of {args.repeats}, "
          f"{args.round_trips} each, 4 physics steps per round trip; min {min(rts):.0f}, max {max(rts):.0f})")
    rts1 = [lockstep_round_trips(args.round_trips, "--physics-hz", "250") for _ in range(args.repeats)]
    print(f"lockstep rigid, 1 physics step per round trip (--physics-hz 250): {statistics.median(rts1):9.0f} round trips/s")


if __name__ == "__main__":
    main()
