"""Offboard position control example: fly the corners of a square with position setpoints.

    python gcs_scripts/offboard_position.py [--url udpin:127.0.0.1:14540] [--side 4] [--altitude 3]
                                            [--tolerance 0.2] [--json]

Arms, takes off to `--altitude`, streams SET_POSITION_TARGET_LOCAL_NED (position and yaw, as
MAVSDK's `offboard.set_position_ned`) at the start point, switches to OFFBOARD, then sets each
corner of a square of `--side` metres (north, then east, south, back) and waits until the vehicle
is within `--tolerance` of it; lands and waits for the disarm. One line per corner (time to reach
it, overshoot beyond it), or one JSON object. Exit code 0 when every corner was reached.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a file: python gcs_scripts/offboard_position.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs_scripts.common import (DEFAULT_OFFBOARD_URL, FlightMode, VehicleError, add_connection_args,  # noqa: E402
                                connect, flying)
from gcs_scripts.offboard_ned import NedStreamer  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="offboard_position.py", description=__doc__.split("\n\n")[0])
    add_connection_args(p, DEFAULT_OFFBOARD_URL)
    p.add_argument("--side", type=float, default=4.0, help="side of the square [m]")
    p.add_argument("--altitude", type=float, default=3.0, help="altitude above home [m]")
    p.add_argument("--tolerance", type=float, default=0.2, help="a corner is reached this close [m]")
    p.add_argument("--corner-timeout", type=float, default=20.0, help="seconds of vehicle time per corner")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def overshoot_m(track, start, corner) -> float:
    """How far beyond the corner (along the leg from `start`) the vehicle went."""
    dn, de = corner[0] - start[0], corner[1] - start[1]
    length = math.hypot(dn, de)
    if length == 0.0:
        return 0.0
    along = [((n - start[0]) * dn + (e - start[1]) * de) / length for _, n, e, _ in track]
    return max(0.0, max(along, default=0.0) - length)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    legs = []
    try:
        with connect(args.url, args.timeout) as vehicle:
            print(f"offboard_position: connected, mode {vehicle.mode_name}", file=sys.stderr)
            with flying(vehicle, args.altitude):
                s = NedStreamer(vehicle)
                n0, e0, _ = s.wait_position()
                d = -args.altitude
                s.position((n0, e0, d))
                s.run(0.5)  # PX4 wants setpoints flowing before OFFBOARD is accepted
                vehicle.set_mode(FlightMode.OFFBOARD)
                start = (n0, e0)
                for dn, de in ((args.side, 0.0), (args.side, args.side), (0.0, args.side), (0.0, 0.0)):
                    corner = (n0 + dn, e0 + de, d)
                    s.position(corner)
                    t0, first = vehicle.vehicle_time_s, len(s.track)
                    ok = s.run(args.corner_timeout, until=lambda st: st.distance_to(corner) < args.tolerance)
                    s.run(2.0)  # settle there (the overshoot shows)
                    leg = {"corner": [round(c, 3) for c in corner], "reached": ok,
                           "time_s": round(vehicle.vehicle_time_s - t0 - 2.0, 2) if ok else None,
                           "overshoot_m": round(overshoot_m(s.track[first:], start, corner), 3),
                           "final_error_m": round(s.distance_to(corner), 3)}
                    legs.append(leg)
                    if not args.json:
                        print(f"corner {len(legs)} {leg['corner']}: " + (f"reached in {leg['time_s']} s, "
                              if ok else "NOT reached, ") + f"overshoot {leg['overshoot_m']} m, "
                              f"error after 2 s {leg['final_error_m']} m", flush=True)
                    if not ok:
                        raise VehicleError(f"corner {len(legs)} not reached within {args.corner_timeout:g} s")
                    start = corner[:2]
            print("offboard_position: landed and disarmed", file=sys.stderr)
    except VehicleError as exc:
        print(f"offboard_position: error: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"ok": False, "legs": legs, "error": str(exc)}))
        return 1
    if args.json:
        print(json.dumps({"ok": True, "legs": legs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
