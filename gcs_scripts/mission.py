"""Upload a mission from a plain waypoint file, fly it, and report every item reached.

    python gcs_scripts/mission.py FILE [--url udpin:127.0.0.1:14540] [--upload-only] [--json]
                                       [--mission-timeout 600]

The waypoint file: one item per line, fields separated by spaces or commas, `#` starts a comment;
altitudes are metres above home, latitudes/longitudes degrees, `ned` offsets metres from home
(north, east):

    takeoff ALT                         take off where the vehicle is, to ALT
    wp LAT LON ALT [HOLD_S [RADIUS_M]]  fly to the point; hold HOLD_S there (default 0); reached
                                        within RADIUS_M (default: the vehicle's NAV_ACC_RAD)
    ned N E ALT [HOLD_S [RADIUS_M]]     the same, N, E metres from home
    speed M_S                           horizontal speed of the following legs (DO_CHANGE_SPEED)
    delay S                             wait S seconds where the vehicle is (NAV_DELAY)
    land [LAT LON]  |  land ned N E     land there (default: where the vehicle is) and disarm
    rtl                                 return to launch, land and disarm

The items go up with the MAVLink mission protocol (MISSION_COUNT, MISSION_REQUEST_INT ->
MISSION_ITEM_INT, MISSION_ACK); a refused item stops the script with the vehicle's reason. Then
MISSION_START and arming (the vehicle takes off by itself from the ground), one line per
MISSION_ITEM_REACHED, and the end: every item reached and, for a mission ending in `land` or
`rtl`, the vehicle disarmed on the ground (else it holds at the last point). Exit code 0 when the
mission completed, 1 when the vehicle refused or failed it (or the time ran out), 2 for a bad file.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

if __package__ in (None, ""):  # run as a file: python gcs_scripts/mission.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_scripts.common import DEFAULT_OFFBOARD_URL, VehicleError, add_connection_args, connect  # noqa: E402
from quadrotor.frames import GeodeticOrigin  # noqa: E402

RELATIVE = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


class WaypointFileError(ValueError):
    """A line of the waypoint file is not one of the forms of the module docstring."""


@dataclass(frozen=True)
class Item:
    """One MISSION_ITEM_INT to be (x, y in 1e-7 deg, or raw)."""

    command: int
    frame: int
    params: tuple[float, float, float, float]
    x: int = 0
    y: int = 0
    z: float = 0.0
    text: str = ""


def _floats(fields: list[str], n_min: int, n_max: int, line_no: int) -> list[float]:
    if not n_min <= len(fields) <= n_max:
        raise WaypointFileError(f"line {line_no}: expected {n_min}..{n_max} numbers, got {len(fields)}")
    try:
        values = [float(f) for f in fields]
    except ValueError:
        raise WaypointFileError(f"line {line_no}: not a number in {fields}") from None
    if not all(math.isfinite(v) for v in values):
        raise WaypointFileError(f"line {line_no}: non-finite number")
    return values


def parse_waypoints(text: str, home: GeodeticOrigin) -> list[Item]:
    """The items of a waypoint file (`ned` lines converted around `home`)."""
    items: list[Item] = []

    def latlon(lat: float, lon: float, line_no: int) -> tuple[int, int]:
        if abs(lat) > 90 or abs(lon) > 180:
            raise WaypointFileError(f"line {line_no}: latitude/longitude out of range")
        return int(round(lat * 1e7)), int(round(lon * 1e7))

    def ned(n: float, e: float) -> tuple[int, int]:
        lat, lon, _ = home.to_geodetic((n, e, 0.0))
        return int(round(lat * 1e7)), int(round(lon * 1e7))

    for line_no, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].replace(",", " ").strip()
        if not line:
            continue
        kind, *fields = line.split()
        kind = kind.lower()
        if kind == "takeoff":
            (alt,) = _floats(fields, 1, 1, line_no)
            items.append(Item(mavlink.MAV_CMD_NAV_TAKEOFF, RELATIVE, (0.0, 0.0, 0.0, math.nan), 0, 0, alt, raw.strip()))
        elif kind in ("wp", "ned"):
            v = _floats(fields, 3, 5, line_no)
            x, y = latlon(v[0], v[1], line_no) if kind == "wp" else ned(v[0], v[1])
            hold = v[3] if len(v) > 3 else 0.0
            radius = v[4] if len(v) > 4 else 0.0
            if hold < 0 or radius < 0:
                raise WaypointFileError(f"line {line_no}: negative hold time or radius")
            items.append(Item(mavlink.MAV_CMD_NAV_WAYPOINT, RELATIVE, (hold, radius, 0.0, math.nan), x, y, v[2], raw.strip()))
        elif kind == "speed":
            (speed,) = _floats(fields, 1, 1, line_no)
            items.append(Item(mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_FRAME_MISSION, (1.0, speed, -1.0, 0.0),
                              text=raw.strip()))
        elif kind == "delay":
            (seconds,) = _floats(fields, 1, 1, line_no)
            items.append(Item(mavlink.MAV_CMD_NAV_DELAY, mavlink.MAV_FRAME_MISSION, (seconds, -1.0, -1.0, -1.0),
                              text=raw.strip()))
        elif kind == "land":
            x = y = 0
            if fields and fields[0].lower() == "ned":
                x, y = ned(*_floats(fields[1:], 2, 2, line_no))
            elif fields:
                x, y = latlon(*_floats(fields, 2, 2, line_no), line_no)
            items.append(Item(mavlink.MAV_CMD_NAV_LAND, RELATIVE, (0.0, 0.0, 0.0, math.nan), x, y, 0.0, raw.strip()))
        elif kind == "rtl":
            _floats(fields, 0, 0, line_no)
            items.append(Item(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_FRAME_MISSION, (0.0, 0.0, 0.0, 0.0),
                              text=raw.strip()))
        else:
            raise WaypointFileError(f"line {line_no}: unknown item {kind!r}")
    if not items:
        raise WaypointFileError("no items in the file")
    return items


def _home(vehicle, timeout_s: float = 30.0) -> GeodeticOrigin:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        vehicle.mav.command_long_send(vehicle.target_system, vehicle.target_component,
                                      mavlink.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
        msg = vehicle.recv("HOME_POSITION", 1.0)
        if msg is not None:
            return GeodeticOrigin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
    raise VehicleError("no HOME_POSITION (the vehicle has no GPS fix yet)")


def upload(vehicle, items: list[Item], timeout_s: float = 30.0) -> None:
    """The mission protocol's upload; VehicleError with the vehicle's reason when it refuses."""
    n = len(vehicle.statustexts)
    vehicle.mav.mission_count_send(vehicle.target_system, vehicle.target_component, len(items), 0)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = vehicle.recv(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), 2.0)
        if msg is None:
            vehicle.mav.mission_count_send(vehicle.target_system, vehicle.target_component, len(items), 0)
            continue
        if msg.get_type() == "MISSION_ACK":
            if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                return
            vehicle.recv("STATUSTEXT", 0.5)
            reason = "; ".join(vehicle.statustexts[n:]) or mavlink.enums["MAV_MISSION_RESULT"][msg.type].name
            raise VehicleError(f"mission refused: {reason}")
        if msg.mission_type != 0 or not 0 <= msg.seq < len(items):
            continue
        it = items[msg.seq]
        vehicle.mav.mission_item_int_send(vehicle.target_system, vehicle.target_component, msg.seq, it.frame,
                                          it.command, int(msg.seq == 0), 1, *it.params, it.x, it.y, it.z, 0)
    raise VehicleError("mission upload timed out")


def fly(vehicle, items: list[Item], timeout_s: float, emit) -> list[int]:
    """MISSION_START, arm, follow until the end; the reached items in order."""
    ends_on_ground = items[-1].command in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    vehicle._accepted(mavlink.MAV_CMD_MISSION_START, 0, 0, what="mission start")
    vehicle.arm()
    reached: list[int] = []
    t0 = vehicle.vehicle_time_s
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = vehicle.recv(("MISSION_ITEM_REACHED", "HEARTBEAT", "STATUSTEXT"), 1.0)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "MISSION_ITEM_REACHED" and msg.seq not in reached:  # PX4 repeats it: once each
            reached.append(msg.seq)
            emit({"reached": msg.seq, "item": items[msg.seq].text if msg.seq < len(items) else "?",
                  "t_s": round(vehicle.vehicle_time_s - t0, 2)})
        elif kind == "STATUSTEXT":
            emit({"statustext": msg.text})
        done = len(reached) == len(items)
        if done and (not ends_on_ground or not vehicle.armed):
            return reached
        if not vehicle.armed and not done and vehicle.vehicle_time_s - t0 > 2.0:
            raise VehicleError(f"the vehicle disarmed after items {reached} of {len(items)}")
    raise VehicleError(f"mission not finished within {timeout_s:g} s (reached {reached})")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="mission.py", description=__doc__.split("\n\n")[0])
    p.add_argument("file", type=Path, help="the waypoint file (format: python gcs_scripts/mission.py --help)")
    add_connection_args(p, DEFAULT_OFFBOARD_URL)
    p.add_argument("--upload-only", action="store_true", help="upload and stop")
    p.add_argument("--mission-timeout", type=float, default=600.0, help="wall seconds for the whole mission")
    p.add_argument("--json", action="store_true", help="one JSON object per event, and a summary")
    args = p.parse_args(argv)

    def emit(event: dict) -> None:
        if args.json:
            print(json.dumps(event), flush=True)
        elif "reached" in event:
            print(f"reached item {event['reached']} ({event['item']}) at t={event['t_s']} s", flush=True)
        else:
            print(f"vehicle: {event['statustext']}", file=sys.stderr, flush=True)

    try:
        text = args.file.read_text(encoding="utf-8")
    except OSError as exc:
        print(f"mission: error: {exc}", file=sys.stderr)
        return 2
    try:
        with connect(args.url, args.timeout) as vehicle:
            items = parse_waypoints(text, _home(vehicle))
            upload(vehicle, items)
            print(f"mission: uploaded {len(items)} items", file=sys.stderr, flush=True)
            reached = [] if args.upload_only else fly(vehicle, items, args.mission_timeout, emit)
    except WaypointFileError as exc:
        print(f"mission: error in {args.file}: {exc}", file=sys.stderr)
        return 2
    except VehicleError as exc:
        print(f"mission: error: {exc}", file=sys.stderr)
        return 1
    summary = {"items": len(items), "reached": reached, "completed": args.upload_only or len(reached) == len(items)}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"mission: {'uploaded' if args.upload_only else 'completed'}: {len(reached)} of {len(items)} items reached")
    return 0


if __name__ == "__main__":
    sys.exit(main())
