"""Flight logs: list and download them from the vehicle over MAVLink, plot and convert them on disk.

    python gcs_scripts/logs.py [--url udpin:127.0.0.1:14550] list
    python gcs_scripts/logs.py [--url ...] download ID|--latest [--out FILE]
    python gcs_scripts/logs.py plot FILE.ulg [--out FILE.png]
    python gcs_scripts/logs.py to-csv FILE.ulg [--out DIR]

`list` prints one `ID  SIZE  DATE` line per log (UTC) and `N logs`. `download` fetches a log with
LOG_REQUEST_DATA (re-requesting lost 90-byte chunks like MAVProxy), checks its size against the
LOG_ENTRY and writes it (default `log_<id>_<date>.ulg`); exit 1 when incomplete. `plot` draws the
thesis figure from a ULog: reference vs response per channel (phi, theta, psi, altitude) and the
LPV internals (rho, box exit, gain norm), saved as PNG. `to-csv` writes one CSV per topic
(pyulog's ulog2csv). docs/logs.md.
"""
from __future__ import annotations

import argparse
import datetime as dt
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: python gcs_scripts/logs.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs_scripts.common import VehicleError, add_connection_args, connect  # noqa: E402

CHUNK = 90
MAX_REQUESTS_PER_ROUND = 20


def _date(time_utc: int) -> str:
    if time_utc <= 0:
        return "unknown date"
    return dt.datetime.fromtimestamp(time_utc, tz=dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")


def list_entries(vehicle, timeout_s: float = 10.0) -> list:
    """LOG_ENTRY of every log (sorted by id); missing entries are asked for again, one by one."""
    m = vehicle.mav
    m.log_request_list_send(vehicle.target_system, vehicle.target_component, 0, 0xFFFF)
    entries: dict[int, object] = {}
    total = None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = vehicle.recv("LOG_ENTRY", 1.0)
        if msg is None:
            if total is None:
                m.log_request_list_send(vehicle.target_system, vehicle.target_component, 0, 0xFFFF)
            else:
                for i in range(total):
                    if i not in entries:
                        m.log_request_list_send(vehicle.target_system, vehicle.target_component, i, i)
            continue
        if msg.num_logs == 0:
            return []
        total = msg.num_logs
        if msg.id < total:
            entries[msg.id] = msg
        if len(entries) == total:
            return [entries[i] for i in sorted(entries)]
    raise VehicleError(f"log list incomplete: {len(entries)} of {total} entries")


def download(vehicle, entry, timeout_s: float = 300.0) -> bytes:
    """The bytes of the log `entry`: one request for the whole file, then the missing chunks."""
    m = vehicle.mav
    size = int(entry.size)
    n_chunks = -(-size // CHUNK)
    data = bytearray(size)
    have: set[int] = set()
    m.log_request_data_send(vehicle.target_system, vehicle.target_component, entry.id, 0, size)
    deadline = time.monotonic() + timeout_s
    while len(have) < n_chunks and time.monotonic() < deadline:
        msg = vehicle.recv("LOG_DATA", 0.5, lambda x: x.id == entry.id)
        if msg is not None:
            if msg.count and msg.ofs % CHUNK == 0 and msg.ofs + msg.count <= size:
                data[msg.ofs:msg.ofs + msg.count] = bytes(msg.data[:msg.count])
                have.add(msg.ofs // CHUNK)
            continue
        missing = sorted(set(range(n_chunks)) - have)  # idle: ask again for what is missing
        requests = 0
        while missing and requests < MAX_REQUESTS_PER_ROUND:
            start = end = missing.pop(0)
            while missing and missing[0] == end + 1:
                end = missing.pop(0)
            m.log_request_data_send(vehicle.target_system, vehicle.target_component, entry.id,
                                    start * CHUNK, (end + 1 - start) * CHUNK)
            requests += 1
    m.log_request_end_send(vehicle.target_system, vehicle.target_component)
    if len(have) < n_chunks:
        raise VehicleError(f"log {entry.id}: {len(have)} of {n_chunks} chunks after {timeout_s:g} s")
    return bytes(data)


# ---- on disk -----------------------------------------------------------------------------------
CHANNELS = (("phi", 3, "deg"), ("theta", 5, "deg"), ("psi", 7, "deg"), ("altitude", 1, "m"))


def _series(ulog, topic: str, fields: list[str]):
    import numpy as np

    try:
        d = ulog.get_dataset(topic).data
    except (KeyError, IndexError, ValueError):
        return None
    return (d["timestamp"] * 1e-6, np.column_stack([d[f] for f in fields]).astype(float))


def reference_and_response(ulog):
    """(t_ref, ref, t_resp, resp, source): ref/resp columns phi, theta, psi [rad], altitude [m].
    From lpv_reference (x_ref and x) when logged, else from the PX4 topics (attitude setpoint vs
    attitude, local position)."""
    import numpy as np

    from quadrotor.frames import euler_zyx_from_quat_wxyz

    lpv = _series(ulog, "lpv_reference", [f"x_ref[{i}]" for _, i, _ in CHANNELS] + [f"x[{i}]" for _, i, _ in CHANNELS])
    if lpv is not None:
        t, v = lpv
        return t, v[:, :4], t, v[:, 4:], "lpv_reference"
    att = _series(ulog, "vehicle_attitude", [f"q[{i}]" for i in range(4)])
    sp = _series(ulog, "vehicle_attitude_setpoint", ["roll_body", "pitch_body", "yaw_body"])
    pos = _series(ulog, "vehicle_local_position", ["z"])
    if att is None or sp is None or pos is None:
        raise ValueError("the log has neither lpv_reference nor vehicle_attitude(_setpoint) and vehicle_local_position")
    t, q = att
    euler = np.array([euler_zyx_from_quat_wxyz(*row) for row in q])
    alt = np.interp(t, pos[0], -pos[1][:, 0])
    ref = np.column_stack([sp[1], np.full(len(sp[0]), np.nan)])
    return sp[0], ref, t, np.column_stack([euler, alt]), "PX4 topics"


def plot(path: Path, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from pyulog import ULog

    ulog = ULog(str(path))
    t_ref, ref, t_resp, resp, source = reference_and_response(ulog)
    t0 = min(t_ref[0], t_resp[0])
    sched = _series(ulog, "lpv_schedule", [f"rho[{i}]" for i in range(8)] + ["outside_box", "gain_norm"])
    rows = len(CHANNELS) + (3 if sched is not None else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.0 * rows), sharex=True, dpi=80)
    for ax, (name, i, unit), k in zip(axes, CHANNELS, range(4)):
        scale = 180.0 / np.pi if unit == "deg" else 1.0
        ax.plot(t_ref - t0, ref[:, k] * scale, "k--", lw=1, label="reference")
        ax.plot(t_resp - t0, resp[:, k] * scale, "C0", lw=1.2, label="response")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    if sched is not None:
        ts, v = sched[0] - t0, sched[1]
        ax = axes[4]
        for j in range(4):
            ax.plot(ts, v[:, j], lw=0.9, label=f"O{j + 1}")
        ax.set_ylabel("rho: rotors [rad/s]")
        ax.legend(ncol=4, fontsize=8)
        ax = axes[5]
        for j, name in zip(range(4, 8), ("cos(phi)cos(theta)", "phi'", "theta'", "psi'")):
            ax.plot(ts, v[:, j], lw=0.9, label=name)
        ax.set_ylabel("rho: attitude")
        ax.legend(ncol=4, fontsize=8)
        ax = axes[6]
        ax.plot(ts, v[:, 9], "C3", lw=1)
        ax.set_ylabel("||K(rho)||_F")
        outside = v[:, 8] > 0.5
        for a in axes[4:]:
            a.fill_between(ts, 0, 1, where=outside, transform=a.get_xaxis_transform(), color="C1", alpha=0.2,
                           lw=0, label="outside box")
            a.grid(alpha=0.3)
        axes[6].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{path.name}: reference vs response ({source})" + (", LPV schedule (box exit shaded)"
                                                                      if sched is not None else ""))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def to_csv(path: Path, out: Path) -> list[Path]:
    from pyulog.ulog2csv import convert_ulog2csv

    out.mkdir(parents=True, exist_ok=True)
    convert_ulog2csv(str(path), None, str(out), ",", None, None)
    return sorted(out.glob(f"{path.stem}_*.csv"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="logs.py", description=__doc__.split("\n\n")[0])
    add_connection_args(p)
    sub = p.add_subparsers(dest="action", required=True)
    sub.add_parser("list", help="the logs on the vehicle")
    dl = sub.add_parser("download", help="fetch one log")
    which = dl.add_mutually_exclusive_group(required=True)
    which.add_argument("id", nargs="?", type=int, help="log id (from list)")
    which.add_argument("--latest", action="store_true", help="the newest log")
    dl.add_argument("--out", type=Path, help="file to write (default log_<id>_<date>.ulg)")
    dl.add_argument("--transfer-timeout", type=float, default=300.0, help="seconds for the whole download")
    pl = sub.add_parser("plot", help="reference vs response and LPV internals as PNG")
    pl.add_argument("file", type=Path)
    pl.add_argument("--out", type=Path, help="PNG to write (default FILE.png)")
    cv = sub.add_parser("to-csv", help="one CSV per topic")
    cv.add_argument("file", type=Path)
    cv.add_argument("--out", type=Path, help="directory (default: beside FILE)")
    args = p.parse_args(argv)
    try:
        if args.action == "plot":
            print(plot(args.file, args.out or args.file.with_suffix(".png")))
            return 0
        if args.action == "to-csv":
            files = to_csv(args.file, args.out or args.file.parent)
            print(f"{len(files)} CSV files in {args.out or args.file.parent}")
            return 0
        with connect(args.url, args.timeout) as vehicle:
            entries = list_entries(vehicle)
            if args.action == "list":
                for e in entries:
                    print(f"{e.id:4d}  {e.size:10d}  {_date(e.time_utc)}")
                print(f"{len(entries)} logs")
                return 0
            if not entries:
                raise VehicleError("the vehicle has no logs")
            by_id = {e.id: e for e in entries}
            log_id = max(by_id) if args.latest else args.id
            if log_id not in by_id:
                raise VehicleError(f"no log {log_id} (ids {min(by_id)}..{max(by_id)})")
            entry = by_id[log_id]
            data = download(vehicle, entry, args.transfer_timeout)
            if len(data) != entry.size:
                raise VehicleError(f"log {log_id}: {len(data)} bytes, the vehicle said {entry.size}")
            stamp = _date(entry.time_utc).replace(" ", "_").replace(":", "-")
            out = args.out or Path(f"log_{log_id}_{stamp}.ulg")
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(data)
            print(f"log {log_id}: {len(data)} bytes -> {out}")
    except (VehicleError, OSError, ValueError) as exc:
        print(f"logs: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
