"""The horizontal loop through the whole vehicle shell with the real plant (in-memory lockstep,
`tests/autopilot/in_memory.py`): offboard position and velocity, goto, a mission over the mission
protocol, return to launch, a hold on realistic sensors in wind, and a GPS outage's fallback."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from px4.modes import FlightMode
from tests.autopilot.in_memory import InMemoryFlight

HZ = 250
NAN7 = [math.nan] * 7
POS_YAW, VEL_YAW = 2552, 2503  # SET_POSITION_TARGET_LOCAL_NED masks of MAVSDK's set_position_ned / set_velocity_ned


def hb(mode):
    return lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == mode.custom_mode


def airborne(sitl_args=(), **params):
    f = InMemoryFlight(list(sitl_args), params={"MIS_TAKEOFF_ALT": 3.0, **params})
    assert f.wait_ready()
    assert f.arm().result == mavlink.MAV_RESULT_ACCEPTED
    assert f.command(mavlink.MAV_CMD_NAV_TAKEOFF, *NAN7).result == mavlink.MAV_RESULT_ACCEPTED
    assert f.run_until(hb(FlightMode.AUTO_LOITER), HZ * 20) is not None
    f.step(HZ * 2)
    return f


def texts(f):
    return [m.text for m in f.received if m.get_type() == "STATUSTEXT"]


def stream(f, make, seconds, record=None):
    rows = []
    for k in range(int(seconds * HZ)):
        if k % 12 == 0:  # ~20 Hz, as MAVSDK resends
            f.send(make())
        f.step()
        if record is not None:
            rows.append(record(f))
    return np.array(rows)


def test_offboard_position_step_and_velocity_as_mavsdk_sends_them():
    f = airborne(LPV_EST=0)
    p0 = f.estimate_ned_m()
    target = (p0[0] + 2.0, p0[1], -3.0)

    def pos():
        return mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, POS_YAW, *target, 0, 0, 0, 0, 0, 0, 0, 0)

    stream(f, pos, 0.5)
    assert f.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0).result == mavlink.MAV_RESULT_ACCEPTED
    x = stream(f, pos, 8.0, lambda f: f.estimate_ned_m()[0] - p0[0])
    assert abs(x[-1] - 2.0) < 0.05 and (x.max() - 2.0) / 2.0 < 0.10  # reached, overshoot under 10 %
    assert np.argmax(x > 1.5) < 2.5 * HZ  # within 0.5 m in under 2.5 s

    def vel(v):
        return lambda: mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, VEL_YAW, 0, 0, 0, 0, v, 0, 0,
                                                                             0, 0, 0, 0)

    e0 = f.estimate_ned_m()[1]
    stream(f, vel(1.0), 3.0)
    stream(f, vel(0.0), 3.0)
    assert abs(f.estimate_ned_m()[1] - e0 - 3.0) < 0.3  # 1 m/s for 3 s
    assert abs(f.plant.truth().pos_ned_m[2] + 3.0) < 0.1  # the altitude held throughout


def test_goto_a_mission_over_the_protocol_and_return_to_launch():
    f = airborne(LPV_EST=0, RTL_RETURN_ALT=5.0)
    origin = f.vehicle.flight.estimator.origin
    lat, lon, _ = origin.to_geodetic((8.0, -4.0, 0.0))
    f.send(f.gcs.command_int_encode(1, 1, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0,
                                    math.nan, int(lat * 1e7), int(lon * 1e7), origin.alt_amsl_m + 4.0))
    f.step(HZ * 8)
    assert np.linalg.norm(f.estimate_ned_m() - (8.0, -4.0, -4.0)) < 0.1

    def wp(seq, n, e, alt, cmd=mavlink.MAV_CMD_NAV_WAYPOINT):
        la, lo, _ = origin.to_geodetic((n, e, 0.0))
        return f.gcs.mission_item_int_encode(1, 1, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, int(seq == 0),
                                             1, 0.5, 1.0, 0, math.nan, int(round(la * 1e7)), int(round(lo * 1e7)), alt, 0)

    items = [wp(0, 10, 0, 4), wp(1, 10, 10, 5), wp(2, 0, 10, 4), wp(3, 0, 0, 3)]
    assert f.upload_mission(items).type == mavlink.MAV_MISSION_ACCEPTED
    assert f.command(mavlink.MAV_CMD_MISSION_START, 0, 0).result == mavlink.MAV_RESULT_ACCEPTED
    seen, reached = len(f.received), []
    for _ in range(HZ * 40):
        f.step()
        for m in f.received[seen:]:
            if m.get_type() == "MISSION_ITEM_REACHED" and m.seq not in reached:
                reached.append(m.seq)
                point = origin.to_ned(items[m.seq].x * 1e-7, items[m.seq].y * 1e-7, origin.alt_amsl_m)
                assert np.hypot(*(f.estimate_ned_m()[:2] - point[:2])) <= 1.0  # within the acceptance radius
        seen = len(f.received)
        if reached == [0, 1, 2, 3]:
            break
    assert reached == [0, 1, 2, 3]
    f.step(HZ * 2)
    current = [m for m in f.received if m.get_type() == "MISSION_CURRENT"][-1]
    assert current.mission_state == mavlink.MISSION_STATE_COMPLETE and current.total == 4
    assert f.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == mavlink.MAV_RESULT_ACCEPTED
    disarmed = f.run_until(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                           HZ * 60)
    assert disarmed is not None and FlightMode.from_custom_mode(disarmed.custom_mode) is FlightMode.AUTO_RTL
    truth = f.plant.truth().pos_ned_m
    assert np.hypot(truth[0], truth[1]) < 0.3 and abs(truth[2]) < 0.05  # on the ground at home


def test_a_hold_on_realistic_sensors_in_3_m_s_wind():
    """The loop holds its estimate; the truth wanders with the GPS error the EKF follows
    (benchmarks/position_loop.py: 0.29-0.61 m RMS over 30 s for seeds 0-2, 0.07 m without noise)."""
    f = airborne(["--noise", "realistic", "--wind", "3,0,0", "--gust-std", "1"], MIS_TAKEOFF_ALT=5.0)
    f.step(HZ * 3)
    hold = np.array(f.vehicle.commander.navigator.leg.target_ned_m[:2])
    est, truth = [], []
    for k in range(HZ * 20):
        f.step()
        if k % 10 == 0:
            est.append(f.estimate_ned_m()[:2] - hold)
            truth.append(f.plant.truth().pos_ned_m[:2])
    est, truth = np.array(est), np.array(truth)
    est_rms = math.sqrt(np.mean(np.sum(est ** 2, axis=1)))
    truth_rms = math.sqrt(np.mean(np.sum((truth - truth.mean(axis=0)) ** 2, axis=1)))
    assert est_rms < 0.15 and truth_rms < 0.4
    assert f.vehicle.commander.mode is FlightMode.AUTO_LOITER


def test_a_gps_outage_falls_back_to_a_level_altitude_hold_and_back():
    f = airborne(["--noise", "realistic", "--gps-outage", "20,27"], MIS_TAKEOFF_ALT=4.0)
    assert f.vehicle.now_us() < 20e6
    f.step(int(HZ * (22.5 - f.vehicle.now_us() * 1e-6)))  # GPS gone for 2.5 s: the horizontal flags dropped
    assert "Position lost: holding altitude, level" in texts(f)
    sp = f.vehicle.control.setpoint
    assert (sp.phi_rad, sp.theta_rad) == (0.0, 0.0) and sp.altitude_m == pytest.approx(4.0, abs=0.05)
    f.step(HZ * 10)
    assert "Position regained" in texts(f) and f.vehicle.commander.mode is FlightMode.AUTO_LOITER
    assert abs(f.plant.truth().pos_ned_m[2] + 4.0) < 0.3
