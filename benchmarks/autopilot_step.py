"""The autopilot's lockstep step: the real `Vehicle` with in-memory transports, armed and hovering.

    .venv/bin/python benchmarks/autopilot_step.py [--steps 3000] [--blocks 4] [--noise none|realistic]
                                                  [--no-log] [--no-ground-truth] [--onboard] [--json]

One step is what `lpv-autopilot` does per lockstep sample: `poll_plant` (read and decode the
sample's datagrams, estimator, commander, setpoint, controller, flight-log hand-off,
HIL_ACTUATOR_CONTROLS packed and sent), `poll_gcs` and `service` (telemetry streams, notices),
with the EKF (LPV_EST = 1, the default) and a GCS link with the default 'normal' streams
(`--onboard`: the heavier 'onboard' streams). The plant (`lpv-sitl`'s own plant, sensors, codec
and sampler, no socket) runs between the steps and is not timed. The fast HIL path
(`PlantLink(fast=True)`, `px4.hil_frames`) and the pymavlink reference path (`fast=False`) are
timed in alternating blocks of the same run, so their ratio is fair on a shared machine; a third
block, "every_step", runs the fast path with the commander's pass and the service tick's
housekeeping on every step instead of in 10 ms passes (docs/architecture.md, "Rates"), for the
ratio of their means (the passes make the step's distribution bimodal: the mean is the cost).

Prints median / p90 / p99 / mean of the step [µs] for the three paths, and of its critical path (from the
sample's arrival to the HIL_ACTUATOR_CONTROLS written: what the plant waits for; the rest of the
step runs while the plant flies the commands), the median of each part of the fast
step (estimator, controller, the flight log's `on_step`, the HIL encode + decode, service), and the
flight-log writer thread's CPU time per step (its encoding runs in the background; in lockstep it
scales with simulated time like everything else). Goals: median <= 100 µs, p99 <= 200 µs.
Figures, not assertions.
"""
from __future__ import annotations

import argparse
import collections
import functools
import gc
import json
import math
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from autopilot.gains import DesignManager  # noqa: E402
from autopilot.mavlink.link import Link, LinkMode, Transport  # noqa: E402
from autopilot.params.store import ParamStore  # noqa: E402
from autopilot.vehicle import Vehicle, VehicleConfig  # noqa: E402
from quadrotor.airframe import BRESCIANI  # noqa: E402
from sitl.cli import build_parser, build_server  # noqa: E402

PERIOD_US = 4000


class MemoryTransport(Transport):
    """Datagrams in (`inbox`) and out (`sent`), no socket."""

    def __init__(self) -> None:
        self.inbox: collections.deque[bytes] = collections.deque()
        self.sent: list[bytes] = []
        self.first_write_ns: int | None = None  # perf_counter_ns of the first write since cleared

    def fileno(self) -> int:
        return -1

    def read(self) -> bytes | None:
        return self.inbox.popleft() if self.inbox else None

    def write(self, data: bytes) -> None:
        if self.first_write_ns is None:
            self.first_write_ns = time.perf_counter_ns()
        self.sent.append(data)

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return "memory"


class Bench:
    """The plant's pieces and a Vehicle joined in memory (lockstep on vehicle time)."""

    def __init__(self, sitl_args: list[str], log_dir: Path | None, onboard: bool) -> None:
        server = build_server(build_parser().parse_args(["--port", "0", *sitl_args]))
        server.sock.close()
        self.server, self.plant, self.sampler, self.codec = server, server.plant, server.sampler, server.codec
        self.wall_us = 0
        self.plant_io, self.gcs_io = MemoryTransport(), MemoryTransport()
        params = ParamStore(None)
        params.set("MIS_TAKEOFF_ALT", 2.0)
        mode = LinkMode.ONBOARD if onboard else LinkMode.NORMAL
        self.vehicle = Vehicle(VehicleConfig(lockstep=True, log_dir=log_dir), params,
                               [Link("gcs", mode, self.gcs_io, 1, 1)], Link("plant", LinkMode.PLANT, self.plant_io, 1, 1),
                               DesignManager(BRESCIANI), wall_us=lambda: self.wall_us)
        error = self.vehicle.start()
        if error:
            raise SystemExit(f"the vehicle cannot fly: {error}")
        self.gcs = mavlink.MAVLink(None, 255, 190)
        self._parser = mavlink.MAVLink(None, 0, 0)
        self.plant_io.inbox.extend(self.sampler.messages())

    def step(self, timed: bool = False) -> tuple[int, int]:
        """One lockstep step; returns the vehicle's whole step and its critical path (sample in ->
        HIL_ACTUATOR_CONTROLS written) [ns] (0, 0 if not timed)."""
        self.wall_us += PERIOD_US
        v = self.vehicle
        self.plant_io.first_write_ns = None
        t0 = time.perf_counter_ns()
        v.poll_plant()
        v.poll_gcs()
        v.service()
        t1 = time.perf_counter_ns()
        sent = self.plant_io.first_write_ns
        for data in self.plant_io.sent:
            cmd = self.codec.rotor_command_from_frame(data)
            if cmd is not None:
                self.plant.set_command(cmd.rotor_omega_cmd_rad_s)
                self.plant.step(self.server.substeps)
                self.plant_io.inbox.extend(self.sampler.messages())
        self.plant_io.sent.clear()
        self.gcs_io.sent.clear()
        if not timed:
            return 0, 0
        return t1 - t0, (sent - t0) if sent is not None else t1 - t0

    def command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.gcs_io.inbox.append(self.gcs.command_long_encode(1, 1, command, 0, *p).pack(self.gcs))
        self.step()

    def fly(self) -> None:
        """Align the EKF, arm (retried while it converges), take off to 2 m and settle."""
        for _ in range(250 * 3):
            self.step()
        for _ in range(60):
            self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            for _ in range(50):
                self.step()
            if self.vehicle.commander.armed:
                break
        if not self.vehicle.commander.armed:
            raise SystemExit("the vehicle did not arm")
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
        for _ in range(250 * 6):
            self.step()


def _q(ns: list[int]) -> dict:
    s = sorted(ns)
    return {"median_us": statistics.median(s) / 1000, "mean_us": statistics.fmean(s) / 1000,
            "p90_us": s[int(0.90 * (len(s) - 1))] / 1000,
            "p99_us": s[int(0.99 * (len(s) - 1))] / 1000, "n": len(s)}


def _thread_cpu_ns(thread: threading.Thread | None) -> int:
    if thread is None or thread.ident is None:
        return 0
    try:
        return time.clock_gettime_ns(time.pthread_getcpuclockid(thread.ident))
    except (OSError, AttributeError):
        return 0


def timed_method(obj, name: str, record: Callable[[int], None]):
    """Replace `obj.name` by a wrapper that gives each call's duration [ns] to `record`. Returns
    the original method, or None when `obj` has no such method or it cannot be replaced (a slotted
    object): a part this build does not have, not timed."""
    fn = getattr(obj, name, None) if obj is not None else None
    if fn is None:
        return None

    @functools.wraps(fn)
    def timed(*a, **k):
        t = time.perf_counter_ns()
        try:
            return fn(*a, **k)
        finally:
            record(time.perf_counter_ns() - t)
    try:
        setattr(obj, name, timed)
    except AttributeError:
        return None
    return fn


def _parts(bench: Bench, steps: int) -> dict:
    """Each part of the fast step per step: its median call times its calls per step (method
    wrappers add ~0.2 µs each; indented parts run inside the ones above them)."""
    v = bench.vehicle
    times: dict[str, list[int]] = collections.defaultdict(list)
    saved = []
    order: list[str] = []

    def wrap(obj, name, label):
        fn = timed_method(obj, name, times[label].append)
        if fn is not None:
            saved.append((obj, name, fn))
            order.append(label)

    # in the step's order; an indented part runs inside the one above it
    wrap(v.plant.estimator, "on_imu", "estimator (on_imu)")
    wrap(v.plant.imu_monitor, "update", "IMU monitor")
    wrap(v, "compute_step", "compute_step (setpoint, position loop, controller)")
    wrap(v.control, "run", "  control step run (setpoint, position loop, controller)")
    wrap(v.control.controller, "step", "    controller (step)")
    wrap(v.plant, "_send_actuator", "HIL_ACTUATOR_CONTROLS pack + send")
    wrap(v, "after_step", "after_step (rotor monitor, observe, meter, flight log hand-off)")
    wrap(v, "watch_rotors", "  rotor monitor (watch_rotors)")
    wrap(v, "observe", "  observe (health, commander)")
    wrap(v.plant.estimator, "health", "    estimator health")
    wrap(v.commander, "observe", "    commander observe")
    wrap(v.commander.navigator, "update", "      navigator update")
    wrap(v.log, "on_step", "  flight log (on_step)")
    wrap(v, "poll_gcs", "poll_gcs")
    wrap(v, "service", "service (streams, notices, flight log)")
    wrap(v.gcs, "flush_notices", "  notices flush (all calls)")
    wrap(v.gcs, "send_streams", "  streams")
    wrap(v.mission_service, "service", "  mission service")
    wrap(v.log, "service", "  flight log encode + write")
    wrap(v.signing, "service", "  signing service")
    for _ in range(steps):
        bench.step()
    for obj, name, fn in saved:
        if name in vars(obj):
            delattr(obj, name)
        else:
            setattr(obj, name, fn)
    # per step: the median call times the calls per step (a part called several times per step, or
    # not every step, is counted as it costs the step)
    return {k: statistics.median(times[k]) / 1000 * len(times[k]) / steps for k in order if times[k]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=3000, help="timed steps per block")
    p.add_argument("--blocks", type=int, default=4, help="alternating blocks per path")
    p.add_argument("--noise", choices=("none", "realistic"), default="none")
    p.add_argument("--no-log", action="store_true", help="no ULog flight log (SDLOG off)")
    p.add_argument("--no-ground-truth", action="store_true",
                   help="the plant sends no HIL_STATE_QUATERNION (as `make flight` and rate_loop_timing.py run it)")
    p.add_argument("--onboard", action="store_true", help="an 'onboard' link's streams instead of 'normal'")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        sitl_args = ["--noise", args.noise] + (["--no-ground-truth"] if args.no_ground_truth else [])
        bench = Bench(sitl_args, None if args.no_log else Path(tmp), args.onboard)
        bench.fly()
        # as the lockstep runner does (autopilot/timing/runner.py): the start-up objects leave the
        # collector's view, so its automatic collections scan only what the flight made
        gc.collect()
        gc.freeze()
        plant = bench.vehicle.plant
        writer = getattr(bench.vehicle.log.logger, "_thread", None)
        v = bench.vehicle
        passes = (v._commander_pass, v._housekeeping_pass)
        intervals = [p.interval_us for p in passes]
        # the paths, timed in alternating blocks: "fast" (as the vehicle runs), "reference" (the
        # pymavlink HIL path), "every_step" (the fast path with the commander's pass and the
        # housekeeping on every step, as before they ran in 10 ms passes)
        paths = {"fast": (True, intervals), "reference": (False, intervals), "every_step": (True, [1, 1])}
        samples: dict[str, list[int]] = {k: [] for k in paths}
        critical: dict[str, list[int]] = {k: [] for k in paths}
        writer_cpu_ns, fast_steps = 0, 0
        for _ in range(args.blocks):
            for name, (fast, block_intervals) in paths.items():
                plant.fast = fast
                for p, interval in zip(passes, block_intervals):
                    p.interval_us = interval
                w0 = _thread_cpu_ns(writer)
                for _ in range(args.steps):
                    whole, answer = bench.step(timed=True)
                    samples[name].append(whole)
                    critical[name].append(answer)
                if name == "fast":
                    writer_cpu_ns += _thread_cpu_ns(writer) - w0
                    fast_steps += args.steps
        plant.fast = True
        for p, interval in zip(passes, intervals):
            p.interval_us = interval
        parts = _parts(bench, args.steps)
        altitude = -float(bench.plant.truth().pos_ned_m[2])
        armed = bench.vehicle.commander.armed
    out = {"fast": _q(samples["fast"]), "reference": _q(samples["reference"]), "every_step": _q(samples["every_step"]),
           "fast_critical": _q(critical["fast"]), "reference_critical": _q(critical["reference"]),
           "parts_median_us": parts,
           "log_writer_cpu_us_per_step": writer_cpu_ns / 1000 / max(fast_steps, 1) if writer is not None else None,
           "armed": armed, "altitude_m": altitude, "noise": args.noise, "log": not args.no_log,
           "ground_truth": not args.no_ground_truth,
           "streams": "onboard" if args.onboard else "normal",
           "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared)"}
    out["ratio_reference_over_fast"] = out["reference"]["median_us"] / out["fast"]["median_us"]
    out["ratio_every_step_over_fast_mean"] = out["every_step"]["mean_us"] / out["fast"]["mean_us"]
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"autopilot lockstep step, {args.blocks} x {args.steps} steps per path, armed={armed}, "
          f"altitude {altitude:.2f} m, noise {args.noise}, log {'on' if not args.no_log else 'off'}, "
          f"{out['streams']} streams; {out['machine']}")
    for name in ("fast", "reference", "every_step", "fast_critical", "reference_critical"):
        q = out[name]
        print(f"  {name:18s}: median {q['median_us']:6.1f}  p90 {q['p90_us']:6.1f}  p99 {q['p99_us']:6.1f}"
              f"  mean {q['mean_us']:6.1f} µs")
    print(f"  reference / fast (medians): {out['ratio_reference_over_fast']:.2f}")
    print(f"  every_step / fast (means: the commander's pass and the housekeeping on every step): "
          f"{out['ratio_every_step_over_fast_mean']:.2f}")
    print("  parts of the fast step (medians, µs):")
    for k, v in parts.items():
        print(f"    {k:58s} {v:6.1f}")
    if out["log_writer_cpu_us_per_step"] is not None:
        print(f"  flight-log writer thread: {out['log_writer_cpu_us_per_step']:.1f} µs CPU per step (background)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
