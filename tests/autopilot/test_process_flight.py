"""Flights over MAVLink in lockstep with the real plant and controller, compared with the
in-process run (`sitl.simulate.simulate`) of the same setpoints and scheme.

The autopilot logs the setpoint it gave the controller at every armed step (`--flight-log`);
the in-process run replays exactly that setpoint sequence from the same rest state, so the two
runs differ only by what the MAVLink path adds (quantisation of HIL_STATE_QUATERNION:
velocity in cm/s, altitude in mm, lat/lon in 1e-7 deg).
"""
import json
import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

pytest.importorskip("autopilot.lpv.design", reason="gain design (autopilot.lpv.design) not landed yet")

from autopilot.control.interface import AttitudeAltitudeSetpoint  # noqa: E402
from tests.autopilot.conftest import Autopilot, Gcs, Sitl, free_udp_port  # noqa: E402

pytestmark = pytest.mark.process

CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
LOITER = 4 << 16 | 3 << 24
OFFBOARD = 6 << 16


def wait_heartbeat(gcs, cond, timeout_s):
    return gcs.recv("HEARTBEAT", timeout_s, lambda m: m.get_srcSystem() == 1 and cond(m))


def arm(gcs, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED:
            return True
        time.sleep(0.3)
    return False


def replay(log_rows, scheme):
    from autopilot.lpv.design import load_or_synthesize
    from autopilot.lpv.regions import Region
    from autopilot.control.factory import make_controller
    from autopilot.params.store import ParamStore
    from autopilot.vehicle import reference_limits_from_params
    from quadrotor.vehicle import BRESCIANI
    from sitl.cli import build_parser, build_server
    from sitl.simulate import simulate

    p = ParamStore(None)
    design = load_or_synthesize(BRESCIANI, box="thesis", region=Region(alpha=p["LPV_ALPHA"], disk_r=p["LPV_DISK_R"],
                                disk_q=p["LPV_DISK_Q"], cone_deg=p["LPV_CONE_DEG"]), loop_hz=250.0)
    controller = make_controller(scheme, design, BRESCIANI, reference_limits_from_params(p), 250.0)
    server = build_server(build_parser().parse_args(["--port", "0"]))
    plant = server.plant
    server.close()
    sps = []
    for r in log_rows:
        phi, theta, psi, alt, climb, ff = r["sp"]
        sps.append(AttitudeAltitudeSetpoint(phi, theta, psi, alt, climb, tuple(ff) if ff else None))
    return simulate(plant, controller, lambda t: sps[min(int(round(t * 250.0)), len(sps) - 1)],
                    len(sps) / 250.0, 250.0)


def test_takeoff_offboard_manoeuvre_and_landing_match_in_process_run(tmp_path):
    sitl = Sitl(["--speed", "1"])
    gcs_port, off_port = free_udp_port(), free_udp_port()
    log_path = tmp_path / "flight.jsonl"
    ap = Autopilot(tmp_path, gcs_port, offboard_port=off_port, plant_port=sitl.port,
                   extra=["--flight-log", str(log_path)])
    gcs, off = Gcs(gcs_port), Gcs(off_port, sysid=1, compid=191)
    try:
        assert ap.info["flight_ready"], ap.info["error"]
        assert wait_heartbeat(gcs, lambda m: True, 5) is not None
        assert arm(gcs), "arming refused"
        ack = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert wait_heartbeat(gcs, lambda m: m.custom_mode == LOITER, 15) is not None, "takeoff did not complete"
        # offboard: roll 0.15 rad, climb to 3.5 m (z-only position target), streamed at 20 Hz
        q = [math.cos(0.075), math.sin(0.075), 0.0, 0.0]

        def stream(seconds, q, alt):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                off.mav.set_attitude_target_send(0, 1, 1, 7, q, 0, 0, 0, 0.5)
                off.mav.set_position_target_local_ned_send(0, 1, 1, 1, 1531, 0, 0, -alt, 0, 0, 0, 0, 0, 0, 0, 0)
                time.sleep(0.05)

        stream(0.3, [1, 0, 0, 0], 2.5)
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0).result == mavlink.MAV_RESULT_ACCEPTED
        stream(3.0, q, 3.5)
        stream(2.0, [1, 0, 0, 0], 3.5)
        assert gcs.command(mavlink.MAV_CMD_NAV_LAND, *([math.nan] * 7)).result == mavlink.MAV_RESULT_ACCEPTED
        disarmed = wait_heartbeat(gcs, lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 25)
        assert disarmed is not None, "no auto-disarm after landing"
    finally:
        gcs.close()
        off.close()
        ap.stop()
        sitl.stop()
    rows = [json.loads(line) for line in log_path.read_text().splitlines()]
    assert len(rows) > 250 * 8
    modes = [r["mode"] for r in rows]
    for m in ("AUTO_TAKEOFF", "AUTO_LOITER", "OFFBOARD", "AUTO_LAND"):
        assert m in modes
    ap_alt = np.array([-r["pos"][2] for r in rows])
    assert ap_alt.max() > 3.2  # the climb to 3.5 m happened
    sim = replay(rows, 1)
    n = min(len(sim), len(rows))
    alt_err = np.abs(sim.altitude_m[:n] - ap_alt[:n])
    from quadrotor.frames import euler_zyx_from_quat
    ap_euler = np.array([euler_zyx_from_quat(r["q"]) for r in rows[:n]])
    ang_err = np.abs(sim.euler_rad[:n, :2] - ap_euler[:, :2])
    assert alt_err.max() < 0.05, f"altitude differs by {alt_err.max():.3f} m"
    assert np.degrees(ang_err.max()) < 1.0, f"attitude differs by {np.degrees(ang_err.max()):.2f} deg"
