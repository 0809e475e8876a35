"""Measure the autopilot's control-loop cadence from outside and compare it with its own stats.

    python -m gcs_scripts.rate_loop_timing [--rate 250] [--duration 10] [--lockstep] [--json]
                                           [--rt-priority 50] [--cpu -1] [--no-fly] [--baseline]

Starts the stack itself (`lpv-sitl` + `lpv-autopilot`, two processes on loopback, random ports),
arms and takes off through the GCS link (`gcs_scripts.common`), measures for `--duration`
seconds, stops both by PID and prints a table (or one JSON object with `--json`). The plant sends
ground truth (HIL_STATE_QUATERNION) only when the autopilot flies on it (`--param LPV_EST=0`) or
with `--ground-truth`; `--param NAME=VALUE` sets autopilot parameters for the run.

Real time: the plant link goes through a wire tap in this process (a UDP relay between autopilot
and plant). Every HIL_ACTUATOR_CONTROLS datagram is timestamped by the kernel on arrival
(SO_TIMESTAMPNS), so the tap's own wake-up latency does not enter the figures; period and jitter
come from those arrival times. The inside figures are the autopilot's `TIMING` exit summary
(its stats window is sized to the measured span). Lockstep: no tap (two processes only); the
real-time factor is vehicle time over wall time of the GCS telemetry (ATTITUDE.time_boot_ms
against arrival), and the loop period is exact in vehicle time by construction.

With `--baseline` (real time), a bare deadline loop (`python -m autopilot.timing.baseline`: the same
scheduler sending one datagram per slot, same rate, duration and real-time requests) runs first and
is measured the same way: the machine's floor, reported as baseline_jitter_p99_us,
baseline_jitter_max_us and baseline_overruns beside the autopilot's figures (docs/timing.md).

JSON keys: rate_hz, period_p50_us, jitter_p99_us, jitter_max_us (outside, |period - nominal|),
overruns, compute_p99_us (inside), realtime_factor (lockstep), plus "inside"/"outside" details
(lockstep: CPU time and run-queue wait per control step of each process, from
/proc/PID/task/*/schedstat), and with --baseline the baseline_* keys and "baseline" details.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from gcs_scripts.common import connect  # noqa: E402

SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux value; Python does not export it
MSG_ID_HIL_ACTUATOR_CONTROLS = 93
START_TIMEOUT_S = 180.0
SITL_LINE = re.compile(r"listening on [\d.]+:(\d+)")


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Child:
    """A child process started here and stopped by its PID only."""

    def __init__(self, argv: list[str], ready: re.Pattern | str) -> None:
        self.proc = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.match = None
        self.lines: list[str] = []
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            self.lines.append(line)
            m = ready.search(line) if isinstance(ready, re.Pattern) else (line if line.startswith(ready) else None)
            if m:
                self.match = m
                return
        self.stop()
        raise RuntimeError(f"{argv[2:4]} did not start: {''.join(self.lines)[-500:]}")

    def stop(self) -> list[str]:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)
        rest = self.proc.stdout.read() if self.proc.stdout else ""
        self.lines += rest.splitlines(keepends=True)
        self.proc.stdout.close()
        return self.lines


class WireTap:
    """UDP relay autopilot <-> plant; kernel arrival times of HIL_ACTUATOR_CONTROLS [ns, CLOCK_REALTIME]
    and their `time_usec` (the autopilot's own step time)."""

    def __init__(self, plant_port: int) -> None:
        self.plant = ("127.0.0.1", plant_port)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the autopilot talks to this
        self.front.bind(("127.0.0.1", 0))
        self.kernel_ts = True
        try:
            self.front.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        except OSError:
            self.kernel_ts = False
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # this talks to the plant
        self.back.bind(("127.0.0.1", 0))
        self.port = self.front.getsockname()[1]
        self.autopilot: tuple[str, int] | None = None
        self.arrivals_ns: list[int] = []
        self.sent_us: list[int] = []
        self.recording = False
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        anc = socket.CMSG_SPACE(16)
        end = time.monotonic() + 24 * 3600
        while not self._stop and time.monotonic() < end:
            r, _, _ = select.select([self.front, self.back], [], [], 0.1)
            if self.front in r:
                for _ in range(64):
                    try:
                        data, ancdata, _, addr = self.front.recvmsg(65535, anc, socket.MSG_DONTWAIT)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        continue
                    self.autopilot = addr
                    if self.recording and len(data) > 18 and data[0] == 0xFD and \
                            (data[7] | data[8] << 8 | data[9] << 16) == MSG_ID_HIL_ACTUATOR_CONTROLS:
                        ts = time.time_ns()
                        for level, kind, blob in ancdata:
                            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(blob) >= 16:
                                sec, nsec = struct.unpack("qq", blob[:16])
                                ts = sec * 1_000_000_000 + nsec
                        self.arrivals_ns.append(ts)
                        self.sent_us.append(struct.unpack_from("<Q", data, 10)[0])
                    try:
                        self.back.sendto(data, self.plant)
                    except OSError:
                        pass
            if self.back in r and self.autopilot is not None:
                for _ in range(64):
                    try:
                        data = self.back.recv(65535, socket.MSG_DONTWAIT)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        continue
                    try:
                        self.front.sendto(data, self.autopilot)
                    except OSError:
                        pass

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2)
        self.front.close()
        self.back.close()


class Receiver:
    """A UDP socket that records the kernel arrival time [ns] of every datagram (the baseline's)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.port = self.sock.getsockname()[1]
        self.arrivals_ns: list[int] = []
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        anc = socket.CMSG_SPACE(16)
        end = time.monotonic() + 24 * 3600
        while not self._stop and time.monotonic() < end:
            r, _, _ = select.select([self.sock], [], [], 0.1)
            for _ in range(64 if r else 0):
                try:
                    _, ancdata, _, _ = self.sock.recvmsg(256, anc, socket.MSG_DONTWAIT)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    continue
                for level, kind, blob in ancdata:
                    if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(blob) >= 16:
                        sec, nsec = struct.unpack("qq", blob[:16])
                        self.arrivals_ns.append(sec * 1_000_000_000 + nsec)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2)
        self.sock.close()


def measure_baseline(args) -> dict:
    """The bare deadline loop at the same rate, duration and real-time requests, measured on the wire."""
    nominal_us = 1e6 / args.rate
    rx = Receiver()
    try:
        proc = subprocess.run([sys.executable, "-m", "autopilot.timing.baseline", "--rate", str(args.rate),
                               "--duration", str(args.duration), "--to", f"127.0.0.1:{rx.port}",
                               "--rt-priority", str(args.rt_priority), "--cpu", str(args.cpu)],
                              cwd=REPO, capture_output=True, text=True, timeout=args.duration + 60)
        time.sleep(0.2)
    finally:
        rx.close()
    inside = parse_timing(proc.stdout.splitlines())
    outside = cadence(np.array(rx.arrivals_ns, dtype=np.int64), nominal_us)
    return {"outside": outside, "inside": inside, "jitter_p99_us": outside.get("jitter_p99_us", 0.0),
            "jitter_max_us": outside.get("jitter_max_us", 0.0), "overruns": inside.get("overruns", -1)}


def cadence(times_ns: np.ndarray, nominal_us: float) -> dict:
    if len(times_ns) < 3:
        return {"samples": int(len(times_ns))}
    period = np.diff(times_ns) / 1000.0
    jit = np.abs(period - nominal_us)
    return {"samples": int(len(times_ns)), "rate_hz": float(1e6 / period.mean()),
            "period_p50_us": float(np.percentile(period, 50)), "jitter_p50_us": float(np.percentile(jit, 50)),
            "jitter_p99_us": float(np.percentile(jit, 99)), "jitter_max_us": float(jit.max()),
            "gaps_over_1p5_periods": int((period > 1.5 * nominal_us).sum())}


def schedstat_ns(pid: int) -> tuple[int, int]:
    """(time on a CPU, time runnable but waiting for a CPU) [ns] of all threads of `pid` so far
    (Linux /proc/PID/task/*/schedstat; (0, 0) where it cannot be read)."""
    run = wait = 0
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/schedstat") as f:
                fields = f.read().split()
            run += int(fields[0])
            wait += int(fields[1])
    except (OSError, ValueError, IndexError):
        return 0, 0
    return run, wait


def parse_timing(lines: list[str]) -> dict:
    for line in reversed(lines):
        if line.startswith("TIMING "):
            return json.loads(line[len("TIMING "):])
    return {}


def measure(args) -> dict:
    py = sys.executable
    nominal_us = 1e6 / args.rate
    mode = "lockstep" if args.lockstep else "realtime"
    with tempfile.TemporaryDirectory() as tmp:
        params = Path(tmp) / "params.json"
        params.write_text(json.dumps({**dict(args.param), "LPV_RATE_HZ": args.rate}))
        ground_truth = args.ground_truth if args.ground_truth is not None else dict(args.param).get("LPV_EST") == 0
        plant = Child([py, "-m", "sitl.cli", "--mode", mode, "--port", "0", "--physics-hz", str(args.physics_hz),
                       "--control-hz", str(args.rate), "--speed", "max"] + ([] if ground_truth else ["--no-ground-truth"]),
                      SITL_LINE)
        tap = None
        ap = None
        try:
            plant_port = int(plant.match.group(1))
            if not args.lockstep:
                tap = WireTap(plant_port)
            gcs_port = free_udp_port()
            window = int(args.rate * args.duration) + 16
            argv = [py, "-m", "autopilot.main", "--plant", f"127.0.0.1:{tap.port if tap else plant_port}",
                    "--gcs", f"0:127.0.0.1:{gcs_port}", "--no-offboard", "--params-file", str(params),
                    "--timing-window", str(window)]
            if not args.lockstep:
                argv += ["--realtime", "--rt-priority", str(args.rt_priority), "--cpu", str(args.cpu)]
            elif args.answer_poll_us is not None:
                argv += ["--answer-poll-us", str(args.answer_poll_us)]
            ap = Child(argv, "READY ")
            vehicle = connect(f"udpin:127.0.0.1:{gcs_port}", timeout_s=30)
            try:
                if args.fly:
                    vehicle.arm()
                    vehicle.takeoff(args.altitude)
                if tap:
                    tap.recording = True
                att: list[tuple[int, int]] = []
                cpu0 = {"plant": schedstat_ns(plant.proc.pid), "autopilot": schedstat_ns(ap.proc.pid)}
                end = time.monotonic() + args.duration
                while time.monotonic() < end:
                    msg = vehicle.poll(timeout_s=min(0.2, max(0.0, end - time.monotonic())))
                    if msg is not None and msg.get_type() == "ATTITUDE":
                        att.append((time.monotonic_ns(), int(msg.time_boot_ms)))
                cpu1 = {"plant": schedstat_ns(plant.proc.pid), "autopilot": schedstat_ns(ap.proc.pid)}
                if tap:
                    tap.recording = False
                armed = vehicle.armed
            finally:
                vehicle.close()
            ap_lines = ap.stop()
            ap = None
        finally:
            if ap is not None:
                ap.stop()
            if tap is not None:
                tap.close()
            plant_lines = plant.stop()
    inside = parse_timing(ap_lines)
    out: dict = {"mode": mode, "nominal_rate_hz": args.rate, "duration_s": args.duration, "armed": armed,
                 "ground_truth": ground_truth,
                 "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared)"}
    if tap is not None:
        outside = cadence(np.array(tap.arrivals_ns, dtype=np.int64), nominal_us)
        outside["kernel_timestamps"] = tap.kernel_ts
        outside["sender_stamped"] = cadence(np.array(tap.sent_us, dtype=np.int64) * 1000, nominal_us)
    else:
        outside = {}
        if len(att) >= 2:
            (w0, v0), (w1, v1) = att[0], att[-1]
            outside = {"samples": len(att), "realtime_factor": (v1 - v0) * 1e6 / max(w1 - w0, 1)}
            # CPU time per control step of each process (all threads) over the measured span, and
            # the time it was runnable but waited for a CPU (the machine's other load)
            steps = max((v1 - v0) * 1000.0 / nominal_us, 1.0)
            for name in ("plant", "autopilot"):
                (r0, q0), (r1, q1) = cpu0[name], cpu1[name]
                outside[f"{name}_cpu_us_per_step"] = (r1 - r0) / 1000.0 / steps
                outside[f"{name}_runqueue_wait_us_per_step"] = (q1 - q0) / 1000.0 / steps
            outside["wall_us_per_step"] = (w1 - w0) / 1000.0 / steps
        m = next((re.search(r"rtf=([\d.]+)", l) for l in plant_lines if "rtf=" in l), None)
        outside["plant_reported_rtf_incl_startup"] = float(m.group(1)) if m else None
    out["outside"], out["inside"] = outside, inside
    if args.lockstep:
        out.update(rate_hz=inside.get("rate_hz", 0.0), period_p50_us=inside.get("period_p50_us", 0.0),
                   jitter_p99_us=inside.get("jitter_p99_us", 0.0), jitter_max_us=inside.get("jitter_max_us", 0.0),
                   overruns=0, compute_p99_us=inside.get("compute_p99_us", 0.0),
                   realtime_factor=outside.get("realtime_factor", 0.0))
    else:
        out.update(rate_hz=outside.get("rate_hz", 0.0), period_p50_us=outside.get("period_p50_us", 0.0),
                   jitter_p99_us=outside.get("jitter_p99_us", 0.0), jitter_max_us=outside.get("jitter_max_us", 0.0),
                   overruns=inside.get("overruns", -1), compute_p99_us=inside.get("compute_p99_us", 0.0))
    return out


def table(r: dict) -> str:
    i, o = r["inside"], r["outside"]
    rows = [("", "outside (wire)", "inside (autopilot)")]

    def f(d, k):
        v = d.get(k)
        return "-" if v is None else (f"{v:.1f}" if isinstance(v, float) else str(v))

    for k in ("rate_hz", "period_p50_us", "jitter_p50_us", "jitter_p99_us", "jitter_max_us"):
        rows.append((k, f(o, k), f(i, k)))
    rows += [("compute_p99_us", "-", f(i, "compute_p99_us")), ("overruns", "-", f(i, "overruns")),
             ("missed_slots", "-", f(i, "missed_slots")), ("samples/steps", f(o, "samples"), f(i, "steps"))]
    if r["mode"] == "lockstep":
        rows.append(("realtime_factor", f(o, "realtime_factor"), "-"))
    if "baseline" in r:
        rows += [("baseline_jitter_p99_us", f(r, "baseline_jitter_p99_us"), "-"),
                 ("baseline_jitter_max_us", f(r, "baseline_jitter_max_us"), "-"),
                 ("baseline_overruns", "-", f(r, "baseline_overruns"))]
    w = [max(len(row[c]) for row in rows) for c in range(3)]
    head = f"{r['mode']} {r['nominal_rate_hz']} Hz, {r['duration_s']} s, armed={r['armed']}; {r['machine']}"
    return head + "\n" + "\n".join(f"{a:<{w[0]}}  {b:>{w[1]}}  {c:>{w[2]}}" for a, b, c in rows)


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        return name.strip().upper(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=int, default=250, help="control loop rate LPV_RATE_HZ [Hz] (50..1000)")
    p.add_argument("--duration", type=float, default=10.0, help="measured span [s]")
    p.add_argument("--lockstep", action="store_true", help="lockstep stack (default: real time)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--physics-hz", type=float, default=1000.0)
    p.add_argument("--rt-priority", type=int, default=50, help="autopilot SCHED_FIFO priority if granted (0: off)")
    p.add_argument("--cpu", type=int, default=-1, help="pin the autopilot to this CPU (-1: no)")
    p.add_argument("--answer-poll-us", type=float, default=None,
                   help="lockstep: the autopilot's poll for the plant's sample [us] (0: off; default: the autopilot's)")
    p.add_argument("--altitude", type=float, default=2.0, help="takeoff altitude [m]")
    p.add_argument("--fly", action=argparse.BooleanOptionalAction, default=True, help="arm and hover while measuring")
    p.add_argument("--ground-truth", action=argparse.BooleanOptionalAction, default=None,
                   help="the plant sends HIL_STATE_QUATERNION (default: only with --param LPV_EST=0, the truth "
                        "estimator; the EKF flies on HIL_SENSOR and HIL_GPS)")
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="an autopilot parameter for the run (repeatable), e.g. SDLOG_MODE=-1 or LPV_EST=0")
    p.add_argument("--baseline", action="store_true",
                   help="first measure a bare deadline loop at the same rate and duration (real time only)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not (50 <= args.rate <= 1000) or not (0 < args.duration <= 3600):
        print("rate must be 50..1000 Hz and duration 0..3600 s", file=sys.stderr)
        return 2
    base = measure_baseline(args) if args.baseline and not args.lockstep else None
    r = measure(args)
    if base is not None:
        r.update(baseline=base, baseline_jitter_p99_us=base["jitter_p99_us"], baseline_jitter_max_us=base["jitter_max_us"],
                 baseline_overruns=base["overruns"])
    print(json.dumps(r) if args.json else table(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
