"""Live console view of the vehicle: mode, armed, attitude, altitude, rotor commands, loop rate.

    python gcs_scripts/telemetry.py [--url udpin:127.0.0.1:14550] [--once] [--duration S] [--json]

Without options it refreshes one line twice a second until Ctrl-C. `--once` waits until every
field has arrived, prints it once and exits (1 if something never came); `--duration S` prints a
line per refresh for S wall seconds; `--json` prints the fields as JSON objects instead.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: python gcs_scripts/telemetry.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs_scripts.common import VehicleError, add_connection_args, connect  # noqa: E402
from gcs_scripts.recording import LPV_ARRAY_ID, LPV_ROTOR_CMD  # noqa: E402

LPV_LOOP_HZ = 10  # DEBUG_FLOAT_ARRAY "LPV" index (docs/mavlink.md)
FIELDS = ("mode", "armed", "roll_deg", "pitch_deg", "yaw_deg", "altitude_m", "climb_m_s", "rotor_cmd_rad_s",
          "loop_hz")


class View:
    """The latest value of each field, filled from messages."""

    def __init__(self, vehicle):
        self.vehicle = vehicle
        self.values: dict = {}
        self.count = 0

    def on_message(self, msg) -> None:
        self.count += 1
        kind = msg.get_type()
        v = self.values
        if kind == "HEARTBEAT" and msg is self.vehicle.last_heartbeat:
            v["mode"], v["armed"] = self.vehicle.mode_name, self.vehicle.armed
        elif kind == "ATTITUDE":
            v["roll_deg"], v["pitch_deg"], v["yaw_deg"] = (math.degrees(a) for a in (msg.roll, msg.pitch, msg.yaw))
        elif kind == "LOCAL_POSITION_NED":
            v["altitude_m"], v["climb_m_s"] = -msg.z, -msg.vz
        elif kind == "DEBUG_FLOAT_ARRAY" and msg.array_id == LPV_ARRAY_ID:
            v["rotor_cmd_rad_s"] = [round(float(x), 1) for x in msg.data[LPV_ROTOR_CMD]]
            v["loop_hz"] = float(msg.data[LPV_LOOP_HZ])
        v["vehicle_time_s"] = self.vehicle.vehicle_time_s

    def complete(self) -> bool:
        return all(f in self.values for f in FIELDS)

    def line(self, msgs_per_s: float) -> str:
        v = self.values

        def num(key, fmt):
            return format(v[key], fmt) if key in v else "?"

        rotors = " ".join(f"{x:5.1f}" for x in v["rotor_cmd_rad_s"]) if "rotor_cmd_rad_s" in v else "?"
        return (f"t={num('vehicle_time_s', '8.2f')}s {v.get('mode', '?'):12s} "
                f"{'ARMED   ' if v.get('armed') else 'disarmed'}  "
                f"roll {num('roll_deg', '+6.1f')} pitch {num('pitch_deg', '+6.1f')} yaw {num('yaw_deg', '+6.1f')} deg  "
                f"alt {num('altitude_m', '6.2f')} m  climb {num('climb_m_s', '+5.2f')} m/s  "
                f"rotors {rotors} rad/s  loop {num('loop_hz', '6.1f')} Hz  [{msgs_per_s:.0f} msg/s]")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="telemetry.py", description=__doc__.split("\n\n")[0])
    add_connection_args(p)
    p.add_argument("--once", action="store_true", help="print one complete snapshot and exit")
    p.add_argument("--duration", type=float, default=None, help="run this many wall seconds, then exit")
    p.add_argument("--interval", type=float, default=0.5, help="refresh period [wall s]")
    p.add_argument("--json", action="store_true", help="JSON objects instead of the console line")
    args = p.parse_args(argv)
    try:
        vehicle = connect(args.url, args.timeout, signing_key=args.signing_key)
    except VehicleError as exc:
        print(f"telemetry: error: {exc}", file=sys.stderr)
        return 1
    view = View(vehicle)
    vehicle.on_message = view.on_message
    view.on_message(vehicle.last_heartbeat)
    tty = sys.stdout.isatty() and not args.json and not args.once and args.duration is None
    start = time.monotonic()
    end = start + (args.duration if args.duration is not None else (args.timeout if args.once else math.inf))
    next_print, last_count, last_t = start + args.interval, 0, start
    try:
        while time.monotonic() < end:
            vehicle.poll(0.05)
            now = time.monotonic()
            if args.once:
                if view.complete():
                    break
                continue
            if now >= next_print:
                rate = (view.count - last_count) / max(now - last_t, 1e-6)
                last_count, last_t, next_print = view.count, now, now + args.interval
                text = json.dumps(view.values) if args.json else view.line(rate)
                print(("\r" + text) if tty else text, end="" if tty else "\n", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.close()
    if args.once:
        if not view.complete():
            missing = [f for f in FIELDS if f not in view.values]
            print(f"telemetry: error: no {', '.join(missing)} within {args.timeout:g} s", file=sys.stderr)
            return 1
        rate = view.count / max(time.monotonic() - start, 1e-6)
        print(json.dumps(view.values) if args.json else view.line(rate), flush=True)
    elif tty:
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
