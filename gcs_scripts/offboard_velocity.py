"""Offboard velocity control example: fly legs at a given velocity for a given time.

    python gcs_scripts/offboard_velocity.py [--url udpin:127.0.0.1:14540] [--speed 1] [--leg-s 3]
                                            [--altitude 3] [--json]

Arms, takes off to `--altitude`, streams SET_POSITION_TARGET_LOCAL_NED (velocity and yaw, as
MAVSDK's `offboard.set_velocity_ned`), switches to OFFBOARD and flies four legs: north, east,
south, west at `--speed` for `--leg-s` seconds of vehicle time each, with 3 s at zero velocity
after each leg (the vehicle stops; the distance covered is measured at rest); lands and waits for
the disarm. One line per leg (distance covered against speed x time), or one JSON object. Exit
code 0 when the flight completed.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a file: python gcs_scripts/offboard_velocity.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs_scripts.common import (DEFAULT_OFFBOARD_URL, FlightMode, VehicleError, add_connection_args,  # noqa: E402
                                connect, flying)
from gcs_scripts.offboard_ned import NedStreamer  # noqa: E402

LEGS = (("north", (1.0, 0.0)), ("east", (0.0, 1.0)), ("south", (-1.0, 0.0)), ("west", (0.0, -1.0)))
STOP_S = 3.0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="offboard_velocity.py", description=__doc__.split("\n\n")[0])
    add_connection_args(p, DEFAULT_OFFBOARD_URL)
    p.add_argument("--speed", type=float, default=1.0, help="leg speed [m/s]")
    p.add_argument("--leg-s", type=float, default=3.0, help="leg duration [s of vehicle time]")
    p.add_argument("--altitude", type=float, default=3.0, help="altitude above home [m]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    legs = []
    try:
        with connect(args.url, args.timeout) as vehicle:
            print(f"offboard_velocity: connected, mode {vehicle.mode_name}", file=sys.stderr)
            with flying(vehicle, args.altitude):
                s = NedStreamer(vehicle)
                s.wait_position()
                s.velocity((0.0, 0.0, 0.0))
                s.run(0.5)
                vehicle.set_mode(FlightMode.OFFBOARD)
                for name, (un, ue) in LEGS:
                    start = s.position_ned_m
                    s.velocity((un * args.speed, ue * args.speed, 0.0))
                    s.run(args.leg_s)
                    s.velocity((0.0, 0.0, 0.0))
                    s.run(STOP_S)
                    end = s.position_ned_m
                    moved = (end[0] - start[0]) * un + (end[1] - start[1]) * ue
                    leg = {"leg": name, "expected_m": round(args.speed * args.leg_s, 3), "moved_m": round(moved, 3),
                           "sideways_m": round(abs((end[0] - start[0]) * ue - (end[1] - start[1]) * un), 3),
                           "altitude_m": round(-end[2], 3)}
                    legs.append(leg)
                    if not args.json:
                        print(f"{name}: {args.speed:g} m/s for {args.leg_s:g} s moved {leg['moved_m']} m "
                              f"(sideways {leg['sideways_m']} m, altitude {leg['altitude_m']} m)", flush=True)
            print("offboard_velocity: landed and disarmed", file=sys.stderr)
    except VehicleError as exc:
        print(f"offboard_velocity: error: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"ok": False, "legs": legs, "error": str(exc)}))
        return 1
    if args.json:
        print(json.dumps({"ok": True, "legs": legs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
