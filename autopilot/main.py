"""`lpv-autopilot`: the PX4-like vehicle process (docs/mavlink.md).

    lpv-autopilot [--plant 127.0.0.1:14560] [--gcs 18570:127.0.0.1:14550]
                  [--offboard 14580:127.0.0.1:14540] [--serial serial:/dev/ttyUSB0:57600]
                  [--realtime] [--sysid 1] [--compid 1] [--params-file FILE]
                  [--signing-key-file FILE]

Once the gains are loaded (or synthesised: first run may take seconds) the process prints one
line `READY {json}` on stdout with the bound ports, so scripts and tests can start talking.
"""
from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
from pathlib import Path

from autopilot.gains import DesignManager
from autopilot.mavlink.link import Link, LinkMode, SerialTransport, UdpTransport, parse_hostport, parse_serial_url
from autopilot.mavlink.signing import SigningControl
from autopilot.mavlink.signing_store import CorruptSigningStore, SigningStore, store_path_for
from autopilot.params.store import ParamStore
from autopilot.timing import runner
from autopilot.timing.answer_wait import AnswerWait
from autopilot.timing.meter import LoopMeter
from autopilot.timing.stats import TimingWindow
from autopilot.vehicle import Vehicle, VehicleConfig
from px4.signing import key_file_argument
from quadrotor.airframe import BRESCIANI, parse_param_overrides

log = logging.getLogger("lpv-autopilot")

DEFAULT_PARAMS_FILE = Path.home() / ".lpv-quad" / "autopilot-params.json"


def parse_udp_pair(text: str) -> tuple[tuple[str, int], tuple[str, int]]:
    """`LOCAL_PORT:HOST:REMOTE_PORT` (or `LOCAL_PORT:REMOTE_PORT`) -> ((bind), (remote))."""
    parts = text.split(":")
    if len(parts) == 3:
        local, host, remote = parts
    elif len(parts) == 2:
        local, host, remote = parts[0], "127.0.0.1", parts[1]
    else:
        raise argparse.ArgumentTypeError(f"expected LOCAL_PORT:HOST:REMOTE_PORT, got {text!r}")
    try:
        return ("127.0.0.1", int(local)), (host, int(remote))
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad port in {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lpv-autopilot", description=__doc__.split("\n\n")[0])
    p.add_argument("--plant", default="127.0.0.1:14560", help="plant (lpv-sitl) address, HOST:PORT")
    p.add_argument("--plant-local-port", type=int, default=0, help="local UDP port for the plant link (0: any)")
    p.add_argument("--gcs", type=parse_udp_pair, default="18570:127.0.0.1:14550",
                   help="GCS link LOCAL_PORT:HOST:REMOTE_PORT ('normal' streams)")
    p.add_argument("--offboard", type=parse_udp_pair, default="14580:127.0.0.1:14540",
                   help="offboard API link LOCAL_PORT:HOST:REMOTE_PORT ('onboard' streams)")
    p.add_argument("--no-gcs", action="store_true", help="no GCS UDP link")
    p.add_argument("--no-offboard", action="store_true", help="no offboard UDP link")
    p.add_argument("--serial", default=None, help="extra GCS link on a serial port, serial:/dev/ttyX:BAUD")
    p.add_argument("--realtime", action="store_true", help="run on a wall-clock deadline schedule (default: lockstep)")
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--compid", type=int, default=1)
    p.add_argument("--params-file", type=Path, default=DEFAULT_PARAMS_FILE, help="persisted parameters (JSON)")
    p.add_argument("--signing-key-file", dest="signing_key", type=key_file_argument, default=None, metavar="FILE",
                   help="MAVLink 2 signing: start with this key (64 hex characters); it replaces the stored one")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="autopilot's vehicle model override (model mismatch), e.g. m=1.1")
    p.add_argument("--flight-log", type=Path, default=None, help="write one JSON line per armed control step")
    p.add_argument("--log-dir", type=Path, default=None,
                   help="ULog flight logs go here as YYYY-MM-DD/HH_MM_SS.ulg (default: 'log' beside the parameters "
                        "file; SDLOG_MODE = -1 turns logging off; docs/logs.md)")
    p.add_argument("--max-wall-s", type=float, default=float("inf"), help="exit after this much wall time")
    p.add_argument("-v", "--verbose", action="store_true")
    runner.add_arguments(p)
    return p


def build_links(args, sysid: int, compid: int) -> tuple[list[Link], Link | None]:
    links: list[Link] = []
    if not args.no_gcs:
        local, remote = args.gcs
        links.append(Link("gcs", LinkMode.NORMAL, UdpTransport(local, remote), sysid, compid))
    if not args.no_offboard:
        local, remote = args.offboard
        links.append(Link("offboard", LinkMode.ONBOARD, UdpTransport(local, remote), sysid, compid))
    if args.serial:
        device, baud = parse_serial_url(args.serial)
        links.append(Link("serial", LinkMode.NORMAL, SerialTransport(device, baud), sysid, compid))
    plant = None
    if args.plant and args.plant != "none":
        remote = parse_hostport(args.plant)
        plant = Link("plant", LinkMode.PLANT, UdpTransport(("127.0.0.1", args.plant_local_port), remote,
                                                           follow_sender=False, only_from_remote=True), sysid, compid)
    return links, plant


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.answer_poll_us >= 0.0:  # also NaN
        parser.error(f"--answer-poll-us must be >= 0, got {args.answer_poll_us}")
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, stream=sys.stderr,
                        format="%(name)s: %(message)s")
    try:
        vehicle_params = BRESCIANI.replace(**parse_param_overrides(args.param))
        links, plant = build_links(args, args.sysid, args.compid)
    except (ValueError, OSError) as exc:
        print(f"lpv-autopilot: {exc}", file=sys.stderr)
        return 2
    params = ParamStore(args.params_file)
    log_dir = args.log_dir if args.log_dir is not None else args.params_file.parent / "log"
    try:
        signing = SigningControl(SigningStore(store_path_for(args.params_file)))
        if args.signing_key is not None:
            signing.install_key(args.signing_key)
    except (CorruptSigningStore, OSError) as exc:
        hint = ("remove it to start without signing" if isinstance(exc, CorruptSigningStore)
                else "the signing store cannot be written")
        print(f"lpv-autopilot: {exc} ({hint})", file=sys.stderr)
        for link in links + ([plant] if plant is not None else []):
            link.close()
        return 2
    config = VehicleConfig(sysid=args.sysid, compid=args.compid, lockstep=not args.realtime,
                           vehicle_params=vehicle_params, flight_log=args.flight_log, log_dir=log_dir)
    period_us = 1e6 / params["LPV_RATE_HZ"]
    # lockstep: the meter also keeps a window of every step for the TIMING line (docs/timing.md)
    meter = LoopMeter(period_us, None if args.realtime else TimingWindow(int(round(period_us * 1000)), 65536))
    vehicle = Vehicle(config, params, links, plant, DesignManager(vehicle_params), meter, signing=signing)
    error = vehicle.start()
    stop = [False]

    def on_signal(signum, frame):
        stop[0] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    ports = {link.name: link.transport.local_port for link in links if isinstance(link.transport, UdpTransport)}
    if plant is not None:
        ports["plant"] = plant.transport.local_port
    info = {"ports": ports, "sysid": args.sysid, "compid": args.compid, "log_dir": str(log_dir),
            "mode": "realtime" if args.realtime else "lockstep", "flight_ready": error is None,
            "error": error or "", "signing": signing.active}
    print("READY " + json.dumps(info), flush=True)
    try:
        if args.realtime:
            runner.run_realtime(vehicle, meter, args, args.max_wall_s, stop)
        else:
            runner.run_lockstep(vehicle, meter, args.max_wall_s, stop, AnswerWait(int(args.answer_poll_us * 1000)))
    finally:
        vehicle.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
