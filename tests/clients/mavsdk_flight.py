"""A MAVSDK (v4, native binding, sync API) user session, run by test_mavsdk.py as a subprocess:
connect, telemetry, params, arm, takeoff, offboard attitude, hold, land, disarm. Prints one
`STEP name {json}` line per step; exits 0 only if every step succeeded."""
import math
import sys
import time

from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Attitude, Offboard
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, Telemetry

from mavsdk_common import connect, step, wait_for


def main(url: str) -> int:
    mavsdk, system = connect(url)
    telemetry, action, param, offboard = Telemetry(system), Action(system), Param(system), Offboard(system)
    step("connected", health_all_ok=telemetry.health_all_ok())

    wait_for("flight mode", lambda: telemetry.flight_mode() != FlightMode.UNKNOWN, 10)
    att = telemetry.attitude_euler()
    step("telemetry", mode=telemetry.flight_mode().name, armed=telemetry.armed(), roll_deg=att.roll_deg,
         altitude_m=telemetry.position().relative_altitude_m)

    step("param_get", MPC_LAND_SPEED=param.get_param_float("MPC_LAND_SPEED"),
         LPV_SCHEME=param.get_param_int("LPV_SCHEME"))
    param.set_param_float("MIS_TAKEOFF_ALT", 3.0)
    param.set_param_int("COM_OBL_ACT", 1)
    step("param_set", MIS_TAKEOFF_ALT=param.get_param_float("MIS_TAKEOFF_ALT"),
         COM_OBL_ACT=param.get_param_int("COM_OBL_ACT"))

    wait_for("health_all_ok", telemetry.health_all_ok, 60)  # as PX4's examples wait before arming
    h = telemetry.health()
    step("health", health_all_ok=telemetry.health_all_ok(), armable=h.is_armable,
         global_position_ok=h.is_global_position_ok, local_position_ok=h.is_local_position_ok,
         home_position_ok=h.is_home_position_ok, gyro_ok=h.is_gyrometer_calibration_ok)
    action.arm()
    wait_for("armed", telemetry.armed, 10)
    step("armed", armed=telemetry.armed())
    action.takeoff()
    wait_for("takeoff altitude", lambda: telemetry.position().relative_altitude_m > 2.8, 30)
    wait_for("hold after takeoff", lambda: telemetry.flight_mode() == FlightMode.HOLD, 30)
    step("takeoff", altitude_m=telemetry.position().relative_altitude_m, mode=telemetry.flight_mode().name)

    offboard.set_attitude(Attitude(8.0, 0.0, 0.0, 0.5))  # roll 8 deg, hold altitude (thrust 0.5)
    offboard.start()
    wait_for("offboard", lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5)
    rolls = []
    deadline = time.monotonic() + 4.0
    while time.monotonic() < deadline:
        offboard.set_attitude(Attitude(8.0, 0.0, 0.0, 0.5))  # a user re-sends at 20 Hz too
        rolls.append(telemetry.attitude_euler().roll_deg)
        time.sleep(0.05)
    step("offboard", mode=telemetry.flight_mode().name, roll_deg_last=rolls[-1], roll_deg_max=max(rolls),
         altitude_m=telemetry.position().relative_altitude_m)

    action.hold()
    wait_for("hold", lambda: telemetry.flight_mode() == FlightMode.HOLD, 10)

    def speed_m_s():
        v = telemetry.velocity_ned()
        return math.hypot(v.north_m_s, v.east_m_s)

    # the hold brakes from the offboard drift (as PX4's does) and then stays where it stopped
    rest_since = []

    def at_rest():  # slower than 0.2 m/s for 1.5 s in a row
        now = time.monotonic()
        if speed_m_s() >= 0.2:
            rest_since.clear()
        elif not rest_since:
            rest_since.append(now)
        return bool(rest_since) and now - rest_since[0] >= 1.5

    wait_for("hold to come to rest", at_rest, 30)
    step("hold", mode=telemetry.flight_mode().name, roll_deg=telemetry.attitude_euler().roll_deg,
         speed_m_s=speed_m_s())

    action.land()
    wait_for("land mode", lambda: telemetry.flight_mode() == FlightMode.LAND, 10)
    step("landing", mode=telemetry.flight_mode().name)
    wait_for("disarm after touchdown", lambda: not telemetry.armed(), 60)
    step("disarmed", armed=telemetry.armed(), altitude_m=telemetry.position().relative_altitude_m)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
