"""VehicleConnection parameters over MAVLink: list, get, set, save.

    python gcs_scripts/params.py [--url udpin:127.0.0.1:14550] list [--prefix LPV_]
    python gcs_scripts/params.py get NAME [NAME ...]
    python gcs_scripts/params.py set NAME VALUE
    python gcs_scripts/params.py save

Output: one `NAME = VALUE` line per parameter (`list` ends with `N parameters`). `set` prints the
value in force afterwards and exits 1 if the vehicle refused it (with its reason). `save` sends
PREFLIGHT_STORAGE (the autopilot persists every accepted change anyway).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a file: python gcs_scripts/params.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_scripts.common import PARAM_TYPE_INT32, VehicleError, add_connection_args, connect  # noqa: E402


def fmt(value: float, ptype: int | None = None) -> str:
    return str(int(value)) if ptype == PARAM_TYPE_INT32 else f"{value:g}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="params.py", description=__doc__.split("\n\n")[0])
    add_connection_args(p)
    sub = p.add_subparsers(dest="action", required=True)
    ls = sub.add_parser("list", help="all parameters")
    ls.add_argument("--prefix", default="", help="only names starting with this")
    get = sub.add_parser("get", help="read parameters")
    get.add_argument("names", nargs="+")
    st = sub.add_parser("set", help="write one parameter")
    st.add_argument("name")
    st.add_argument("value", type=float)
    sub.add_parser("save", help="PREFLIGHT_STORAGE: persist the parameters")
    args = p.parse_args(argv)
    try:
        with connect(args.url, args.timeout, signing_key=args.signing_key) as vehicle:
            if args.action == "list":
                params = vehicle.list_params()
                shown = {n: v for n, v in params.items() if n.startswith(args.prefix.upper())}
                for name, (value, ptype) in shown.items():
                    print(f"{name} = {fmt(value, ptype)}")
                print(f"{len(shown)} parameters" + (f" (of {len(params)})" if args.prefix else ""))
            elif args.action == "get":
                for name in args.names:
                    print(f"{name.upper()} = {vehicle.get_param(name.upper()):g}")
            elif args.action == "set":
                now = vehicle.set_param(args.name.upper(), args.value)
                print(f"{args.name.upper()} = {now:g}")
            else:
                ack = vehicle.command(mavlink.MAV_CMD_PREFLIGHT_STORAGE, 1)
                if ack.result != mavlink.MAV_RESULT_ACCEPTED:
                    raise VehicleError(f"save refused ({mavlink.enums['MAV_RESULT'][ack.result].name})")
                print("parameters saved")
    except VehicleError as exc:
        print(f"params: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
