"""`lpv-fly`: start the SITL stack (plant `lpv-sitl` + autopilot `lpv-autopilot`), like PX4's
`make px4_sitl`, print where to connect, and stop both cleanly.

    lpv-fly [--speed 1|N|max] [--realtime] [--model rigid|thesis] [--init alt=10,...]
            [--param m=1.1] [--ap-param m=1.1] [--noise none|realistic] [--wind N,E,D] [--gust-std S]
            [--no-ground-truth]
            [--scheme 1|2|3] [--region alpha=1,disk_r=300,disk_q=0,cone_deg=45] [--set NAME=VALUE]
            [--gcs-port 14550] [--offboard-port 14540] [--gcs-local-port 18570]
            [--offboard-local-port 14580] [--plant-port 14560] [--params-file FILE]
            [--signing-key-file FILE] [-- COMMAND ...]

Lockstep paced at real time by default (`--speed 1`): MAVSDK, MAVProxy and QGroundControl time
out on the wall clock and see a vehicle that behaves like a real one. `--speed N|max` for scripted
runs (every vehicle timeout runs on vehicle time). With `-- COMMAND ...` the command runs once the
stack is ready (env LPV_GCS_PORT, LPV_OFFBOARD_PORT, LPV_PLANT_PORT set), then the stack stops and
lpv-fly exits with the command's status. Otherwise it runs until SIGINT/SIGTERM, or until a child
dies (the other is then stopped; exit 1).

Once both children are ready, one line `lpv-fly: READY {json}` gives the ports and PIDs.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from stack.processes import Child, ChildFailed

DEFAULT_PARAMS_FILE = Path.home() / ".lpv-quad" / "autopilot-params.json"
READY_TIMEOUT_S = 180.0  # a first gain synthesis (no cache) may take a while
SITL_LINE = re.compile(r"listening on (?P<host>[\d.]+):(?P<port>\d+)")
REGION_PARAMS = {"alpha": "LPV_ALPHA", "disk_r": "LPV_DISK_R", "disk_q": "LPV_DISK_Q", "cone_deg": "LPV_CONE_DEG"}


def _speed(text: str) -> str:
    if text.lower() in ("max", "inf"):
        return "max"
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"speed must be a positive number or 'max', got {text!r}")
    return f"{v:g}"


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"not a UDP port: {text!r}")
    return v


def _name_value(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        return name.strip().upper(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=NUMBER, got {text!r}") from None


def _region(text: str) -> list[tuple[str, float]]:
    out = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, _, value = item.partition("=")
        if key not in REGION_PARAMS:
            raise argparse.ArgumentTypeError(f"region keys are {sorted(REGION_PARAMS)}, got {key!r}")
        try:
            out.append((REGION_PARAMS[key], float(value)))
        except ValueError:
            raise argparse.ArgumentTypeError(f"bad number in {item!r}") from None
    return out


def _signing_key_file(text: str) -> Path:
    """A readable key file (checked here so a bad one is a usage error, exit 2), passed on as a path."""
    from px4.signing import key_file_argument

    key_file_argument(text)
    return Path(text).resolve()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lpv-fly", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sim = p.add_argument_group("plant (lpv-sitl)")
    sim.add_argument("--speed", type=_speed, default="1", help="lockstep pacing: 1 = real time (default), N, or max")
    sim.add_argument("--realtime", action="store_true", help="free-running real time instead of lockstep")
    sim.add_argument("--model", choices=("rigid", "thesis"), default="rigid", help="plant model (default rigid)")
    sim.add_argument("--init", default="", help="plant initial state, e.g. alt=10,phi=0.1 (default: on the ground)")
    sim.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                     help="plant parameter override (model mismatch), e.g. m=1.2; repeatable")
    sim.add_argument("--noise", choices=("none", "realistic"), default="none", help="sensor noise preset")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--wind", default=None, metavar="N,E,D", help="steady wind [m/s]")
    sim.add_argument("--gust-std", type=float, default=None, help="gust standard deviation [m/s]")
    sim.add_argument("--no-ground-truth", action="store_true",
                     help="the plant sends no HIL_STATE_QUATERNION: the autopilot can only fly on its sensors")
    ap = p.add_argument_group("autopilot (lpv-autopilot)")
    ap.add_argument("--scheme", type=int, choices=(1, 2, 3), default=None, help="control scheme (sets LPV_SCHEME)")
    ap.add_argument("--region", type=_region, default=[], metavar="alpha=A,disk_r=R,disk_q=Q,cone_deg=T",
                    help="LMI region (sets LPV_ALPHA, LPV_DISK_R, LPV_DISK_Q, LPV_CONE_DEG)")
    ap.add_argument("--set", action="append", type=_name_value, default=[], metavar="NAME=VALUE",
                    help="set an autopilot parameter before start, e.g. COM_OBL_ACT=1; repeatable")
    ap.add_argument("--ap-param", action="append", default=[], metavar="NAME=VALUE",
                    help="the autopilot's vehicle model override (its --param), e.g. m=1.1")
    ap.add_argument("--log-dir", type=Path, default=None,
                    help="ULog flight logs (default: 'log' beside the parameters file; docs/logs.md)")
    ap.add_argument("--params-file", type=Path, default=DEFAULT_PARAMS_FILE,
                    help=f"persisted autopilot parameters (default {DEFAULT_PARAMS_FILE})")
    ap.add_argument("--signing-key-file", type=_signing_key_file, default=None, metavar="FILE",
                    help="MAVLink 2 signing: the autopilot starts with this key (64 hex characters)")
    ports = p.add_argument_group("ports (127.0.0.1; 0 = a free port, reported in the READY line)")
    ports.add_argument("--gcs-port", type=_port, default=14550, help="GCS port the autopilot sends to (QGC, MAVProxy)")
    ports.add_argument("--offboard-port", type=_port, default=14540, help="offboard API port (MAVSDK, fly_scenario)")
    ports.add_argument("--gcs-local-port", type=_port, default=18570, help="autopilot's local GCS port")
    ports.add_argument("--offboard-local-port", type=_port, default=14580, help="autopilot's local offboard port")
    ports.add_argument("--plant-port", type=_port, default=14560, help="plant's UDP port")
    p.add_argument("--ready-timeout", type=float, default=READY_TIMEOUT_S, help="seconds to wait for each child")
    p.add_argument("command", nargs=argparse.REMAINDER,
                   help="after `--`: a command to run against the ready stack; the stack stops when it ends")
    return p


def free_udp_port() -> int:
    """A UDP port free on 127.0.0.1 right now (for a client-side port given as 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def plant_argv(args) -> list[str]:
    argv = [sys.executable, "-m", "sitl.cli", "--port", str(args.plant_port), "--model", args.model,
            "--noise", args.noise, "--seed", str(args.seed)]
    argv += ["--mode", "realtime"] if args.realtime else ["--mode", "lockstep", "--speed", args.speed]
    if args.init:
        argv += ["--init", args.init]
    for item in args.param:
        argv += ["--param", item]
    if args.wind:
        argv += ["--wind", args.wind]
    if args.gust_std is not None:
        argv += ["--gust-std", str(args.gust_std)]
    if args.no_ground_truth:
        argv.append("--no-ground-truth")
    return argv


def autopilot_argv(args, plant_port: int) -> list[str]:
    argv = [sys.executable, "-m", "autopilot.main", "--plant", f"127.0.0.1:{plant_port}",
            "--gcs", f"{args.gcs_local_port}:127.0.0.1:{args.gcs_port}",
            "--offboard", f"{args.offboard_local_port}:127.0.0.1:{args.offboard_port}",
            "--params-file", str(args.params_file)]
    if args.log_dir is not None:
        argv += ["--log-dir", str(args.log_dir.resolve())]
    if args.realtime:
        argv.append("--realtime")
    if args.signing_key_file is not None:
        argv += ["--signing-key-file", str(args.signing_key_file)]
    for item in args.ap_param:
        argv += ["--param", item]
    return argv


def apply_params(path: Path, settings: list[tuple[str, float]]) -> list[str]:
    """Write `settings` into the autopilot's parameter file before it starts; returns errors."""
    if not settings:
        return []
    from autopilot.params.store import ParamStore

    store = ParamStore(path)
    errors = []
    for name, value in settings:
        outcome = store.set(name, value)
        if not outcome.ok:
            errors.append(f"{name}={value:g}: {outcome.reason or outcome.result.name.lower()}")
    return errors


def connect_help(info: dict) -> str:
    gcs, off = info["gcs_port"], info["offboard_port"]
    return "\n".join([
        "lpv-fly: the stack is up. Connect with:",
        f"  QGroundControl   UDP, listening port {gcs} (QGC's default 14550 auto-connects)",
        f"  MAVProxy         mavproxy.py --master=udpin:127.0.0.1:{gcs}",
        f"  MAVSDK           await System().connect(system_address=\"udpin://0.0.0.0:{off}\")",
        f"  gcs_scripts      python gcs_scripts/telemetry.py --url udpin:127.0.0.1:{gcs}",
        f"                   python gcs_scripts/fly_scenario.py --url udpin:127.0.0.1:{off} --scenario 1",
        "  Ctrl-C stops the stack.",
    ])


class Stack:
    """The two children, started in order and stopped in reverse order."""

    def __init__(self) -> None:
        self.children: list[Child] = []

    def start(self, args) -> dict:
        plant = Child("lpv-sitl", plant_argv(args))
        self.children.append(plant)
        line = plant.ready("lpv-sitl: listening on", args.ready_timeout)
        m = SITL_LINE.search(line)
        if m is None:
            raise ChildFailed(f"cannot read the plant's port from {line!r}")
        plant_port = int(m["port"])
        autopilot = Child("lpv-autopilot", autopilot_argv(args, plant_port))
        self.children.append(autopilot)
        ready = json.loads(autopilot.ready("READY ", args.ready_timeout)[len("READY "):])
        ports = ready.get("ports", {})
        return {
            "gcs_port": args.gcs_port, "offboard_port": args.offboard_port,
            "gcs_local_port": ports.get("gcs"), "offboard_local_port": ports.get("offboard"),
            "plant_port": plant_port, "mode": "realtime" if args.realtime else "lockstep",
            "speed": None if args.realtime else args.speed, "model": args.model,
            "flight_ready": ready.get("flight_ready", False), "error": ready.get("error", ""),
            "pids": {"plant": plant.pid, "autopilot": autopilot.pid, "launcher": os.getpid()},
        }

    def dead(self) -> list[Child]:
        return [c for c in self.children if not c.alive()]

    def stop(self) -> None:
        for child in reversed(self.children):
            code = child.stop()
            print(f"lpv-fly: stopped {child.name} (pid {child.pid}, status {code})", flush=True)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    if args.speed != "1" and args.realtime:
        print("lpv-fly: --speed applies to lockstep only; ignored with --realtime", file=sys.stderr)
    # the client-side ports must be known to the client: 0 picks a free one now
    args.gcs_port = args.gcs_port or free_udp_port()
    args.offboard_port = args.offboard_port or free_udp_port()
    settings = ([("LPV_SCHEME", float(args.scheme))] if args.scheme else []) + args.region + args.set
    errors = apply_params(args.params_file, settings)
    if errors:
        print("lpv-fly: parameter(s) refused: " + "; ".join(errors), file=sys.stderr)
        return 2

    stop = [False]

    def on_signal(signum, frame):
        stop[0] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    stack = Stack()
    status = 0
    try:
        try:
            info = stack.start(args)
        except ChildFailed as exc:
            print(f"lpv-fly: {exc}", file=sys.stderr)
            return 1
        if not info["flight_ready"]:
            print(f"lpv-fly: warning: the autopilot is not flight ready: {info['error']}", file=sys.stderr)
        print(connect_help(info), flush=True)
        print("lpv-fly: READY " + json.dumps(info), flush=True)
        status = supervise(stack, command, info, stop)
    finally:
        stack.stop()
    return status


def supervise(stack: Stack, command: list[str], info: dict, stop: list[bool]) -> int:
    """Wait for a signal, a dead child or the end of `command`; return the exit status."""
    user = None
    if command:
        env = {**os.environ, "LPV_GCS_PORT": str(info["gcs_port"]), "LPV_OFFBOARD_PORT": str(info["offboard_port"]),
               "LPV_PLANT_PORT": str(info["plant_port"])}
        user = subprocess.Popen(command, env=env)
    while True:
        if stop[0]:
            if user is not None and user.poll() is None:
                os.kill(user.pid, signal.SIGTERM)
                user.wait(timeout=30)
            return 0 if user is None else 130
        dead = stack.dead()
        if dead:
            for child in dead:
                print(f"lpv-fly: {child.name} (pid {child.pid}) exited with status {child.proc.returncode}; "
                      f"stopping the stack", file=sys.stderr, flush=True)
            if user is not None and user.poll() is None:
                os.kill(user.pid, signal.SIGTERM)
                user.wait(timeout=30)
            return 1
        if user is not None and user.poll() is not None:
            return user.returncode
        time.sleep(0.2)


if __name__ == "__main__":
    sys.exit(main())
