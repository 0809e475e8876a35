"""Plant benchmark: physics steps/s, the lockstep period in process (fast vs reference), lockstep
round trips/s and the plant's CPU per round trip over loopback UDP.

    .venv/bin/python benchmarks/plant.py [--repeats 5] [--steps 20000] [--round-trips 5000] [--spin-us 0]

In process: `SitlServer._handle` on one HIL_ACTUATOR_CONTROLS frame (decode, command, 4 RK4 steps,
truth, sensors, battery, HIL_SENSOR packed; `lpv-sitl`'s defaults with `--no-ground-truth`, as
`gcs_scripts/rate_loop_timing.py --lockstep` runs it), the fast path (`Sampler.fast`, the default)
and the reference (`Sampler(fast=False)`) in alternating blocks of the same run: medians and their
ratio. Round trips: a real `lpv-sitl` subprocess (lockstep, --speed max, 1 kHz physics, 250 Hz
control) and a minimal pymavlink peer in this process that sends HIL_ACTUATOR_CONTROLS and waits
for the HIL_SENSOR that closes each sample, optionally busy for `--spin-us` after each (as the
autopilot is: the plant then wakes with cold caches); the plant's CPU per round trip is read from
/proc/PID/schedstat (all threads, kernel time included). Medians over the repeats; goals: >= 20,000
physics steps/s (rigid), >= 5,000 round trips/s. Figures, not assertions.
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


def period_cost_us(blocks: int = 6, n: int = 1500) -> tuple[float, float]:
    """Median [µs] of one lockstep period in process (`SitlServer._handle` of an actuator frame):
    (fast, reference), timed in alternating blocks."""
    from sitl.cli import build_parser, build_server

    server = build_server(build_parser().parse_args(["--port", "0", "--init", "alt=50", "--no-ground-truth"]))
    server.sock.close()
    server._send = lambda datagrams: None
    peer = ("127.0.0.1", 9)
    mav = mavlink.MAVLink(None, 1, 1)
    c = BRESCIANI.hover_omega_rad_s / BRESCIANI.omega_max_rad_s
    frame = mav.hil_actuator_controls_encode(0, [c] * 4 + [0.0] * 12, 0, 1).pack(mav)
    server._start_session(peer, time.monotonic())
    handle, clock = server._handle, time.perf_counter_ns
    times: dict[bool, list[int]] = {True: [], False: []}
    for _ in range(blocks):
        for fast in (True, False):
            server.sampler.fast = fast
            for _ in range(n):
                t0 = clock()
                handle(frame, peer)
                times[fast].append(clock() - t0)
    return statistics.median(times[True]) / 1000, statistics.median(times[False]) / 1000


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


def _cpu_ns(pid: int) -> int:
    """CPU time [ns] of all threads of `pid` so far (Linux schedstat; 0 where unreadable)."""
    total = 0
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/schedstat") as f:
                total += int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0
    return total


_JUNK = list(range(200_000))


def _spin(us: float) -> None:
    """Busy for `us` walking a list of 1.6 MB (as another process's work evicts the plant's caches)."""
    end = time.perf_counter() + us * 1e-6
    i = 0
    while time.perf_counter() < end:
        sum(_JUNK[i:i + 2000])
        i = (i + 2000) % 198_000


def lockstep_round_trips(n: int, *extra_args: str, spin_us: float = 0.0) -> tuple[float, float]:
    """(round trips/s, plant CPU µs per round trip)."""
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
        cpu0, t0 = _cpu_ns(proc.pid), time.perf_counter()
        for _ in range(n):
            sock.sendto(actuator, plant_addr)
            wait_sensor()
            if spin_us:
                _spin(spin_us)
        rate = n / (time.perf_counter() - t0)
        cpu_us = (_cpu_ns(proc.pid) - cpu0) / 1000 / n
        sock.close()
        return rate, cpu_us
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(10)
        proc.stdout.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--round-trips", type=int, default=5000)
    ap.add_argument("--spin-us", type=float, default=0.0, help="peer busy this long after each sample")
    args = ap.parse_args()
    for model in ("rigid", "thesis"):
        rates = [physics_rate(model, args.steps) for _ in range(args.repeats)]
        print(f"physics {model:6s}: {statistics.median(rates):9.0f} steps/s (median of {args.repeats}, "
              f"min {min(rates):.0f}, max {max(rates):.0f})")
    print(f"lockstep reply build (truth + sensors + packs): {sample_cost_us():.1f} us")
    fast_us, ref_us = period_cost_us()
    print(f"lockstep period in process (decode, 4 RK4 steps, sample, pack): fast {fast_us:.1f} us, "
          f"reference {ref_us:.1f} us (medians, alternating blocks; reference / fast {ref_us / fast_us:.2f})")
    runs = [lockstep_round_trips(args.round_trips, "--no-ground-truth", spin_us=args.spin_us) for _ in range(args.repeats)]
    rts, cpus = [r for r, _ in runs], [c for _, c in runs]
    print(f"lockstep rigid : {statistics.median(rts):9.0f} round trips/s, plant CPU {statistics.median(cpus):.1f} us "
          f"per round trip (median of {args.repeats}, {args.round_trips} each, peer busy {args.spin_us:g} us after "
          f"each; 4 physics steps per round trip; min {min(rts):.0f}, max {max(rts):.0f} round trips/s)")
    runs1 = [lockstep_round_trips(args.round_trips, "--physics-hz", "250", "--no-ground-truth", spin_us=args.spin_us)
             for _ in range(args.repeats)]
    print(f"lockstep rigid, 1 physics step per round trip (--physics-hz 250): "
          f"{statistics.median([r for r, _ in runs1]):9.0f} round trips/s")

if __name__ == "__main__":
    main()
