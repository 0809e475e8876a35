"""A MAVSDK (v4, native binding, sync API) session with the Failure plugin, run by test_mavsdk.py as
a subprocess: injection refused while SYS_FAILURE_EN = 0, then the GPS switched off in flight (the
global position is lost, attitude and altitude fly on) and back on, land. Prints one
`STEP name {json}` line per step; exits 0 only if every step succeeded."""
import sys
import time

from mavsdk.plugins.action import Action
from mavsdk.plugins.failure import Failure, FailureError, FailureType, FailureUnit
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, Telemetry

from mavsdk_common import connect, step, wait_for


def main(url: str) -> int:
    mavsdk, system = connect(url)
    telemetry, action, param, failure = Telemetry(system), Action(system), Param(system), Failure(system)
    step("connected", health_all_ok=telemetry.health_all_ok())
    try:
        failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        refused = "none"
    except FailureError as exc:
        refused = exc.result.name
    step("disabled", result=refused)

    param.set_param_int("SYS_FAILURE_EN", 1)
    param.set_param_float("MIS_TAKEOFF_ALT", 3.0)
    failure = Failure(system)  # the plugin reads SYS_FAILURE_EN when it starts
    time.sleep(1.0)
    wait_for("health_all_ok", telemetry.health_all_ok, 60)
    action.arm()
    wait_for("armed", telemetry.armed, 10)
    action.takeoff()
    wait_for("hold after takeoff", lambda: telemetry.flight_mode() == FlightMode.HOLD
             and telemetry.position().relative_altitude_m > 2.7, 40)
    step("flying", global_position_ok=telemetry.health().is_global_position_ok)

    failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    wait_for("global position lost", lambda: not telemetry.health().is_global_position_ok, 15)
    time.sleep(2.0)
    step("gps_off", global_position_ok=telemetry.health().is_global_position_ok, armed=telemetry.armed(),
         altitude_m=telemetry.position().relative_altitude_m, roll_deg=telemetry.attitude_euler().roll_deg)

    failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)
    wait_for("global position back", lambda: telemetry.health().is_global_position_ok, 20)
    step("gps_ok", global_position_ok=telemetry.health().is_global_position_ok,
         altitude_m=telemetry.position().relative_altitude_m)

    action.land()
    wait_for("disarm after touchdown", lambda: not telemetry.armed(), 60)
    step("landed", armed=telemetry.armed(), altitude_m=telemetry.position().relative_altitude_m)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
