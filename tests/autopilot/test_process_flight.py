"""Flights over MAVLink in lockstep with the real plant process and controller.

1. Takeoff, an offboard attitude/altitude manoeuvre and a landing, compared with the in-process
   run (`sitl.simulate.simulate`) of the same setpoints and scheme. The autopilot logs the setpoint
   it gave the controller at every armed step (`--flight-log`); the in-process run replays exactly
   that sequence from the same rest state, so the two runs differ only by what the MAVLink path
   adds (quantisation of HIL_STATE_QUATERNION: velocity in cm/s, altitude in mm, lat/lon in 1e-7
   deg, rates and quaternion as float32).
2. Each mode in flight: takeoff reaches MIS_TAKEOFF_ALT, LOITER and ALTCTL hold, offboard loss
   holds (COM_OBL_ACT 1) or lands (0), LAND touches down and auto-disarms.

The lockstep plant runs faster than real time; the offboard client paces its setpoints on
vehicle time read from telemetry (`VehicleTimeStreamer`), as the vehicle's timeouts do.
"""
import math
import struct

import numpy as np
import pytest

from autopilot.lpv.regions import Region
from pymavlink.dialects.v20 import common as mavlink

from autopilot.control.interface import AttitudeAltitudeSetpoint
from quadrotor.frames import euler_zyx_from_quat
from tests.autopilot.lockstep_flight import (ALTCTL, CUSTOM, LAND, LEVEL, LOITER, LOOP_HZ, OFFBOARD, ROLL_015,
                                            Flight, disarmed, in_mode, is_heartbeat)

pytestmark = pytest.mark.process


def replay(rows, scheme):
    """The in-process run of the logged setpoints from rest, on the same plant and design."""
    from autopilot.control.factory import make_controller
    from autopilot.lpv.design import load_or_synthesize
    from autopilot.params.store import ParamStore
    from autopilot.gains import DesignKey
    from autopilot.flight_config import reference_limits_from_params
    from quadrotor.airframe import BRESCIANI
    from sitl.cli import build_parser, build_server
    from sitl.simulate import simulate

    p = ParamStore(None)
    key = DesignKey.from_params(p)
    design = load_or_synthesize(BRESCIANI, box=key.box, region=key.region(), loop_hz=key.loop_hz)
    controller = make_controller(scheme, design, BRESCIANI, reference_limits_from_params(p), LOOP_HZ)
    server = build_server(build_parser().parse_args(["--port", "0"]))
    plant = server.plant
    server.close()
    sps = [AttitudeAltitudeSetpoint(phi, theta, psi, alt, climb, tuple(ff) if ff else None)
           for phi, theta, psi, alt, climb, ff in (r["sp"] for r in rows)]
    return simulate(plant, controller, lambda t: sps[min(int(round(t * LOOP_HZ)), len(sps) - 1)],
                    len(sps) / LOOP_HZ, LOOP_HZ)


def test_takeoff_offboard_manoeuvre_and_landing_match_in_process_run(tmp_path):
    f = Flight(tmp_path, params={"LPV_EST": 0})  # the in-process replay flies on the truth too
    try:
        f.arm_and_take_off()
        # offboard: level at 2.5 m, then roll 0.15 rad and climb to 3.5 m (z-only target), level again
        f.fly(0.3, f.setpoints(LEVEL, 2.5))
        assert f.command(mavlink.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0, send=f.setpoints(LEVEL, 2.5)) == \
            mavlink.MAV_RESULT_ACCEPTED
        f.fly(3.0, f.setpoints(ROLL_015, 3.5))
        f.fly(2.0, f.setpoints(LEVEL, 3.5))
        assert f.vt.last["HEARTBEAT"].custom_mode == OFFBOARD, "left offboard while streaming"
        assert f.command(mavlink.MAV_CMD_NAV_LAND, *([math.nan] * 7)) == mavlink.MAV_RESULT_ACCEPTED
        assert f.wait(disarmed, 15.0) is not None, "no auto-disarm after landing"
    finally:
        f.close()
    rows = f.rows()
    modes = [r["mode"] for r in rows]
    for m in ("AUTO_TAKEOFF", "AUTO_LOITER", "OFFBOARD", "AUTO_LAND"):
        assert m in modes
    # every armed step logged exactly once, one control period apart (a dropped or doubled
    # lockstep step would show here)
    t_us = np.array([r["t_us"] for r in rows])
    assert np.all(np.diff(t_us) == int(1e6 / LOOP_HZ)), "control steps not contiguous"
    ap_alt = np.array([-r["pos"][2] for r in rows])
    assert ap_alt.max() > 3.3  # the climb to 3.5 m happened
    ap_euler = np.array([euler_zyx_from_quat(r["q"]) for r in rows])
    assert np.abs(ap_euler[:, 0]).max() > 0.13  # so did the roll
    assert ap_alt[-1] < 0.1
    sim = replay(rows, 1)
    assert len(sim) == len(rows)
    alt_err = np.abs(sim.altitude_m - ap_alt)
    ang_err = np.degrees(np.abs(sim.euler_rad[:, :2] - ap_euler[:, :2]))
    # rotor commands while airborne: after touchdown the commands saturate at 0 against the ground
    # and single steps flip on the quantisation of a resting state (measured: one step of 213 rad/s)
    airborne = (ap_alt > 0.05) & (sim.altitude_m > 0.05)
    cmd_err = np.abs(sim.rotor_omega_cmd_rad_s - np.array([r["omega_cmd"] for r in rows]))[airborne]
    print(f"flight vs in-process: {len(rows)} steps, altitude max {alt_err.max() * 100:.2f} cm, "
          f"roll/pitch max {ang_err.max():.3f} deg, rotor command max {cmd_err.max():.1f} rad/s")
    # Measured: ~0.25 cm, ~0.06 deg, ~10 rad/s (HIL quantisation through ||K|| ~ 575). A controller
    # built for 500 Hz differs by 158 cm / 2.6 deg; the setpoints one step late by 212 rad/s.
    assert alt_err.max() < 0.01, f"altitude differs by {alt_err.max():.3f} m"
    assert ang_err.max() < 0.3, f"attitude differs by {ang_err.max():.2f} deg"
    assert cmd_err.max() < 40.0, f"rotor commands differ by {cmd_err.max():.1f} rad/s"


def test_each_mode_in_flight_takeoff_hold_altctl_offboard_loss_hold_and_land(tmp_path):
    f = Flight(tmp_path)
    samples: list[float] = []

    def sample(send=None):
        def record(now_ms):
            if "LOCAL_POSITION_NED" in f.vt.last:
                samples.append(f.altitude_m())
            if send is not None:
                send(now_ms)
        samples.clear()
        return record

    try:
        f.arm_and_take_off()
        # AUTO_TAKEOFF ended at MIS_TAKEOFF_ALT (2.5 m, within MIS_TKO_ACC_RAD); AUTO_LOITER holds it
        f.fly(3.0, sample())
        assert samples and abs(samples[0] - 2.5) < 0.2, samples[:3]
        assert max(abs(a - 2.5) for a in samples[len(samples) // 2:]) < 0.05, "LOITER does not hold"
        # design parameters are refused while armed
        pv = f.set_param("LPV_ALPHA", 3.0)
        assert pv is not None and pv.param_value == pytest.approx(Region().alpha)
        assert f.wait(lambda m: m.get_type() == "STATUSTEXT" and "LPV_ALPHA refused" in m.text, 1.0) is not None
        # ALTCTL (no sticks) holds the altitude it was entered at
        assert f.command(mavlink.MAV_CMD_DO_SET_MODE, CUSTOM, 2, 0) == mavlink.MAV_RESULT_ACCEPTED
        f.fly(2.0, sample())
        assert f.vt.last["HEARTBEAT"].custom_mode == ALTCTL
        assert max(abs(a - 2.5) for a in samples) < 0.05, "ALTCTL does not hold"
        # offboard to 3.0 m; setpoints stop -> COM_OBL_ACT 1: hold where it is
        assert f.set_param("COM_OBL_ACT", 1) is not None  # INT32 (bytewise); its effect is checked below
        up = f.setpoints(LEVEL, 3.0)
        f.fly(0.3, up)
        assert f.command(mavlink.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0, send=up) == mavlink.MAV_RESULT_ACCEPTED
        f.fly(4.0, up)
        assert abs(f.altitude_m() - 3.0) < 0.05
        assert f.wait(in_mode(LOITER), 2.0) is not None, "offboard loss did not switch to hold"
        assert any("offboard lost, holding" in t for t in f.statustexts), f.statustexts
        f.fly(2.0, sample())
        assert max(abs(a - 3.0) for a in samples) < 0.05, "failsafe hold does not hold"
        # offboard again; setpoints stop -> COM_OBL_ACT 0: land, touch down, auto-disarm
        f.set_param("COM_OBL_ACT", 0)
        f.fly(0.3, up)
        assert f.command(mavlink.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0, send=up) == mavlink.MAV_RESULT_ACCEPTED
        f.fly(1.0, up)
        assert f.wait(in_mode(LAND), 2.0) is not None, "offboard loss did not land"
        assert any("offboard lost, landing" in t for t in f.statustexts), f.statustexts
        assert f.wait(disarmed, 15.0) is not None, "no auto-disarm after the failsafe landing"
        assert f.altitude_m() < 0.3  # LNDMC_ALT_MAX
        assert "Landing detected" in f.statustexts and "Disarmed after landing" in f.statustexts, f.statustexts[-6:]
    finally:
        f.close()
    modes = {r["mode"] for r in f.rows()}
    assert modes == {"AUTO_TAKEOFF", "AUTO_LOITER", "ALTCTL", "OFFBOARD", "AUTO_LAND"}


def test_design_change_while_disarmed_swaps_only_verified_gains(tmp_path):
    # the plant already steps at the new rate; on ground truth: the pre-arm check under test is the gains'
    f = Flight(tmp_path, sitl_extra=("--control-hz", "500"), params={"LPV_EST": 0})
    try:
        assert f.ap.info["flight_ready"], f.ap.info["error"]
        assert f.wait(is_heartbeat(lambda m: True), 5.0) is not None
        f.fly(0.5)  # plant samples arrive
        # a region without the prefilter pole cannot be designed for: refused at once
        pv = f.set_param("LPV_DISK_Q", 5000.0)
        assert pv is not None and pv.param_value == 0.0
        assert f.wait(lambda m: m.get_type() == "STATUSTEXT" and "region lacks pole -50" in m.text, 1.0), \
            f.statustexts
        # a new loop rate: the design is re-verified (ZOH at 500 Hz) in the worker process;
        # until it is, the pre-arm check refuses, with the reason
        assert f.set_param("LPV_RATE_HZ", 500) is not None
        assert f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        assert f.wait(lambda m: m.get_type() == "STATUSTEXT" and "no verified gains" in m.text, 1.0), \
            f.statustexts
        f.vt.wall_timeout_s = 90.0
        done = f.wait(lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith(("New gains", "Gains failed")),
                      1e6)
        assert done is not None and done.text == "New gains verified and active", f.statustexts
        result = None
        for _ in range(10):  # the commander sees the swapped controller from the next control step on
            result = f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                break
            f.fly(0.2)
        assert result == mavlink.MAV_RESULT_ACCEPTED, f.statustexts[-4:]
        assert f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mavlink.MAV_RESULT_ACCEPTED
    finally:
        f.close()


def test_arming_refused_when_the_lockstep_plant_steps_at_another_rate(tmp_path):
    """Plant at 500 Hz, LPV_RATE_HZ 250: one step per HIL_SENSOR would run the controller with
    twice its dt, so arming is refused with the reason (and the vehicle stays on the ground)."""
    f = Flight(tmp_path, sitl_extra=("--control-hz", "500"), params={"LPV_EST": 0})  # the check under test: the rate
    try:
        assert f.wait(is_heartbeat(lambda m: True), 5.0) is not None
        f.fly(0.5)  # plant samples arrive
        assert f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        assert f.wait(lambda m: m.get_type() == "STATUSTEXT" and "LPV_RATE_HZ" in m.text, 1.0) is not None
        pv = f.set_param("LPV_RATE_HZ", 500)  # matched: the gains are re-verified at 500 Hz
        assert pv is not None and struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 500  # INT32 bytewise
        f.vt.wall_timeout_s = 90.0
        done = f.wait(lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith(("New gains", "Gains failed")),
                      1e6)
        assert done is not None and done.text == "New gains verified and active", f.statustexts
        result = None
        for _ in range(10):  # the commander sees the swapped controller from the next control step on
            result = f.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                break
            f.fly(0.2)
        assert result == mavlink.MAV_RESULT_ACCEPTED, f.statustexts[-4:]
    finally:
        f.close()
