"""Fly a thesis scenario over MAVLink against a running stack (`lpv-fly`) and score it.

    python gcs_scripts/fly_scenario.py [--url udpin:127.0.0.1:14540] --scenario 1 [--scheme 1]
                                       [--scenario-file my.toml] [--duration S] [--settle 5]
                                       [--json] [--out DIR] [--model rigid] [--param m=1.2]

Arms, takes off to the scenario's initial altitude, switches to OFFBOARD, holds the scenario's
initial attitude for `--settle` seconds, streams the scenario's attitude/altitude setpoints (with
Euler-rate feed-forward) for its duration, lands and waits for the disarm. Setpoints are scheduled
on vehicle time from the telemetry timestamps, so the flight is the same at any lockstep speed.
Metrics (thesis.metrics), the table and `--json` (same keys as `lpv-thesis --json`) and, with
`--out`, a PNG (thesis.figures) and the telemetry CSV. Parameters the flight changes
(LPV_SCHEME, LPV_TILT_MAX, LPV_OFB_TRAJ) are restored afterwards. By default the scenario goes out as
trajectory samples stamped with the vehicle time they are for (`--lookahead` ahead; the vehicle
interpolates them, docs/mavlink.md "Offboard trajectories"); `--hold` streams PX4-style setpoints.
`--param` names the plant's parameter overrides (the stack's `--param`), so that the control effort
is measured from that plant's hover speed. Exit status: 0 flown, 3 the flight failed (a crash, a
failsafe, the failure detector), 1 any other error, 2 a bad scenario.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a file: python gcs_scripts/fly_scenario.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs_scripts.common import (DEFAULT_OFFBOARD_URL, FlightMode, VehicleError, add_connection_args,  # noqa: E402
                                connect, flying)
from gcs_scripts.offboard import AttitudeAltitude, SetpointStreamer  # noqa: E402
from gcs_scripts.recording import TelemetryRecorder, merge, write_csv  # noqa: E402

STREAMS_HZ = {"ATTITUDE": 50.0, "LOCAL_POSITION_NED": 50.0, "DEBUG_FLOAT_ARRAY": 50.0}
# streams of the offboard link this script does not read: off during the flight (less to parse,
# so the script keeps up at high speed factors), back to their defaults afterwards
UNUSED_STREAMS = ("HIGHRES_IMU", "ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "TIMESYNC", "SERVO_OUTPUT_RAW",
                  "ACTUATOR_OUTPUT_STATUS", "VFR_HUD", "NAMED_VALUE_FLOAT")
STALL_WARN_S = 0.1  # vehicle time without a setpoint or a telemetry sample worth a warning
CRASH_ALTITUDE_M = 0.5  # below this above home during the scenario: the vehicle hit the ground


EXIT_FLIGHT_FAILED = 3  # exit status when the flight itself failed (1: any other error, 2: bad scenario)


class FlightFailed(VehicleError):
    """The flight itself failed (crash, failsafe, failure detector, disarm in the air)."""
TILT_MAX_PARAM_DEG = 60.0  # LPV_TILT_MAX's upper bound


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fly_scenario.py", description=__doc__.split("\n\n")[0])
    add_connection_args(p, DEFAULT_OFFBOARD_URL)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--scenario", type=int, choices=(1, 2, 3), default=1, help="thesis scenario (default 1)")
    which.add_argument("--scenario-file", type=Path, help="a scenario TOML file (thesis/scenario.py)")
    p.add_argument("--scheme", type=int, choices=(1, 2, 3), default=1, help="control scheme, sets LPV_SCHEME")
    p.add_argument("--duration", type=float, default=None, help="fly only the first S seconds of the scenario")
    p.add_argument("--settle", type=float, default=5.0, help="seconds at the initial attitude before t = 0")
    p.add_argument("--rate-hz", type=float, default=50.0, help="setpoint rate [Hz of vehicle time]")
    p.add_argument("--no-feedforward", action="store_true", help="send attitude only (no body-rate feed-forward)")
    p.add_argument("--hold", action="store_true",
                   help="PX4 semantics: each setpoint holds until the next (default: stream the scenario as "
                        "trajectory samples stamped with their vehicle time, LPV_OFB_TRAJ = 1)")
    p.add_argument("--lookahead", type=float, default=0.1,
                   help="trajectory samples are sent this long before their time [s of vehicle time]")
    p.add_argument("--model", default="rigid", help="plant model the stack runs (label in the report)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="the plant's parameter overrides the stack runs (its --param), for the metrics' hover "
                        "speed and OMEGA_MAX; repeatable")
    p.add_argument("--json", action="store_true", help="print one JSON object (keys of lpv-thesis --json)")
    p.add_argument("--out", type=Path, help="write the figure (PNG) and the telemetry CSV here")
    p.add_argument("--wall-timeout", type=float, default=600.0, help="give up after this many wall seconds")
    return p


def _log(msg: str) -> None:
    print(f"fly_scenario: {msg}", file=sys.stderr, flush=True)


def scenario_setpoints(scenario, t0_s: list[float]):
    """setpoint(t_vehicle): the scenario's initial attitude before t0_s[0], its reference after."""
    ini = scenario.initial

    def setpoint(t_s: float) -> AttitudeAltitude:
        t0 = t0_s[0]
        if t_s < t0:
            return AttitudeAltitude(ini.phi_rad, ini.theta_rad, ini.psi_rad, ini.altitude_m)
        d = scenario.derivatives(t_s - t0)  # rows z (absolute altitude), phi, theta, psi
        return AttitudeAltitude(d[1, 0], d[2, 0], d[3, 0], d[0, 0], (d[1, 1], d[2, 1], d[3, 1]), d[0, 1])

    return setpoint


class FlightMonitor:
    """Watches the flight for the ways it can fail: a failsafe or the failure detector (their
    STATUSTEXT), the vehicle on the ground or disarmed while the scenario flies (a crash)."""

    def __init__(self, vehicle) -> None:
        self.vehicle = vehicle
        self.flying = False  # the scenario phase: the vehicle must stay in the air and armed
        self.failure: str | None = None
        self.reported: str | None = None  # the vehicle's own account (a failsafe's STATUSTEXT)

    def describe(self) -> str:
        if self.reported is None or self.failure is None or self.reported in self.failure:
            return self.failure or ""
        return f"{self.failure}; vehicle reported: {self.reported}"

    def on_message(self, msg) -> None:
        kind = msg.get_type()
        if kind == "STATUSTEXT" and msg.severity <= mavlink.MAV_SEVERITY_CRITICAL and (
                "Failsafe" in msg.text or "Failure" in msg.text):
            self.reported = self.reported or msg.text
            self.failure = self.failure or f"vehicle reported: {msg.text}"
        elif not self.flying:
            return
        elif kind == "LOCAL_POSITION_NED" and -msg.z < CRASH_ALTITUDE_M:
            self.failure = self.failure or f"hit the ground during the scenario (altitude {-msg.z:.2f} m)"
        elif kind == "EXTENDED_SYS_STATE" and msg.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
            self.failure = self.failure or "the vehicle reported itself on the ground during the scenario"
        elif kind == "HEARTBEAT" and msg.get_srcSystem() == self.vehicle.target_system and \
                msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID and not msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            self.failure = self.failure or "disarmed in the air"


def pump(vehicle, until, wall_timeout_s: float, what: str, require: FlightMode | None = None,
         monitor: FlightMonitor | None = None) -> None:
    """Receive (driving the hooks) until `until()`; `VehicleError` after `wall_timeout_s`, when
    the heartbeat shows a mode other than `require`, or when the monitor saw the flight fail."""
    deadline = time.monotonic() + wall_timeout_s
    while not until():
        if time.monotonic() > deadline:
            raise VehicleError(f"timed out ({wall_timeout_s:g} s wall) {what}")
        vehicle.poll(0.05)
        if monitor is not None and monitor.failure:
            # the vehicle's STATUSTEXT may come just after the HEARTBEAT that showed the failure
            explain_by = time.monotonic() + 1.0
            while monitor.reported is None and time.monotonic() < explain_by:
                vehicle.poll(0.05)
            raise FlightFailed(f"flight failed {what}: {monitor.describe()}")
        if require is not None and vehicle.mode is not require:
            raise FlightFailed(f"vehicle left {require.name} for {vehicle.mode_name} {what}: "
                               + "; ".join(vehicle.statustexts[-3:]))


def fly(args, scenario) -> tuple:
    duration = scenario.duration_s if args.duration is None else min(args.duration, scenario.duration_s)
    rec = TelemetryRecorder(active=False)
    with connect(args.url, args.timeout, signing_key=args.signing_key) as vehicle:
        _log(f"connected to system {vehicle.target_system} ({args.url}), mode {vehicle.mode_name}")
        need_tilt = math.degrees(max(abs(r) for r in scenario.reference(
            [i * 0.01 for i in range(int(scenario.duration_s * 100))])[:, :2].ravel()))
        need_tilt = max(need_tilt, abs(math.degrees(scenario.initial.phi_rad)),
                        abs(math.degrees(scenario.initial.theta_rad)))
        restore = {name: vehicle.get_param(name) for name in ("LPV_SCHEME", "LPV_TILT_MAX", "LPV_OFB_TRAJ")}
        vehicle.set_param("LPV_SCHEME", args.scheme)
        vehicle.set_param("LPV_OFB_TRAJ", 0 if args.hold else 1)
        tilt = min(TILT_MAX_PARAM_DEG, max(restore["LPV_TILT_MAX"], math.ceil(need_tilt + 5.0)))
        vehicle.set_param("LPV_TILT_MAX", tilt)
        for name, hz in STREAMS_HZ.items():
            vehicle.set_message_interval(name, hz)
        for name in UNUSED_STREAMS:
            vehicle.set_message_interval(name, -1)
        try:
            with flying(vehicle, altitude_m=scenario.initial.altitude_m):
                _log(f"took off to {scenario.initial.altitude_m:g} m at vehicle time {vehicle.vehicle_time_s:.2f} s")
                t0 = [math.inf]
                streamer = SetpointStreamer(vehicle, scenario_setpoints(scenario, t0), rate_hz=args.rate_hz,
                                            lookahead_s=0.0 if args.hold else args.lookahead,
                                            feedforward=not args.no_feedforward)

                monitor = FlightMonitor(vehicle)

                def hooks(msg):
                    streamer.on_message(msg)
                    rec.on_message(msg)
                    monitor.on_message(msg)

                vehicle.on_message = hooks
                start = vehicle.vehicle_time_s
                pump(vehicle, lambda: vehicle.vehicle_time_s >= start + 0.3, 30, "pre-streaming setpoints")
                vehicle.set_mode(FlightMode.OFFBOARD)
                t0[0] = vehicle.vehicle_time_s + args.settle
                rec.active = True
                monitor.flying = True
                _log(f"OFFBOARD; scenario {scenario.name} from vehicle time {t0[0]:.2f} s for {duration:g} s")
                pump(vehicle, lambda: vehicle.vehicle_time_s >= t0[0] + duration + 0.1, args.wall_timeout,
                     "flying the scenario", require=FlightMode.OFFBOARD, monitor=monitor)
                rec.active = False
                monitor.flying = False
                vehicle.on_message = None
                _log(f"scenario done ({streamer.sent} setpoints sent, largest gap {streamer.max_gap_s:.3f} s "
                     f"of vehicle time); landing")
                if streamer.max_gap_s > STALL_WARN_S:
                    _log(f"warning: the setpoint stream stalled for {streamer.max_gap_s:.2f} s of vehicle time "
                         f"(CPU busy?); the vehicle held the last setpoint meanwhile. Use a lower lpv-fly --speed.")
        finally:
            vehicle.on_message = None
            for name in (*STREAMS_HZ, *UNUSED_STREAMS):
                try:
                    vehicle.set_message_interval(name, 0)  # 0: the link's default rate
                except VehicleError as exc:
                    _log(f"could not restore the {name} stream: {exc}")
            for name, value in restore.items():
                try:
                    vehicle.set_param(name, value)
                except VehicleError as exc:
                    _log(f"could not restore {name}: {exc}")
        _log(f"landed and disarmed at vehicle time {vehicle.vehicle_time_s:.2f} s")
    return rec, t0[0], duration


def evaluate(args, scenario, rec, t0, duration):
    """Metrics, report dict and figure inputs from the recording, via thesis/."""
    from quadrotor.airframe import BRESCIANI, parse_param_overrides
    from thesis.metrics import run_metrics
    from thesis.run import RunResult
    import numpy as np

    plant = BRESCIANI.replace(**parse_param_overrides(args.param))

    log = merge(rec, t0, t0 + duration)
    gap = float(max(log.time_s[1:] - log.time_s[:-1]))
    if gap > STALL_WARN_S:
        _log(f"warning: telemetry gap of {gap:.2f} s of vehicle time in the recording (datagrams lost "
             f"while the script was descheduled?)")
    t = log.time_s - t0
    reference = scenario.reference(t)
    response = np.column_stack([log.euler_rad, log.altitude_m - scenario.initial.altitude_m])
    metrics = run_metrics(t, reference, response, log.rotor_omega_cmd_rad_s, plant.omega_max_rad_s,
                          plant.hover_omega_rad_s, log.rho_outside_box)
    result = RunResult(scenario, args.scheme, args.model, log, reference, response, metrics)
    return result, log, reference, response


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from thesis.cli import json_report, print_report
    from thesis.scenario import ScenarioError, load_scenario, thesis_scenario

    try:
        scenario = load_scenario(args.scenario_file) if args.scenario_file else thesis_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"fly_scenario: error: {exc}", file=sys.stderr)
        return 2
    label = scenario.name if args.scenario_file else args.scenario
    try:
        rec, t0, duration = fly(args, scenario)
        result, log, reference, response = evaluate(args, scenario, rec, t0, duration)
    except FlightFailed as exc:
        print(f"fly_scenario: error: {exc}", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    except (VehicleError, ValueError, KeyError) as exc:
        print(f"fly_scenario: error: {exc}", file=sys.stderr)
        return 1
    report = json_report(result, label)
    if args.out is not None:
        from thesis.figures import plot_run

        stem = f"scenario{label}_scheme{args.scheme}_{args.model}_sitl"
        png = plot_run(result, args.out / f"{stem}.png")
        csv_path = write_csv(args.out / f"{stem}_telemetry.csv", log, reference, response, t0)
        (args.out / f"{stem}.json").write_text(json.dumps(report, indent=1, allow_nan=False), encoding="utf-8")
        _log(f"wrote {png}, {csv_path} ({len(log)} samples)")
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        print_report(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
