"""A MAVSDK (v4, native binding, sync API) user session of the horizontal flows, run by
test_mavsdk_position.py as a subprocess: offboard position step, offboard velocity, goto_location,
a four-waypoint mission (every MISSION_ITEM_REACHED recorded through MavlinkDirect), return to
launch. Prints one `STEP name {json}` line per step; exits 0 only if every step completed."""
import json
import math
import sys
import threading
import time

from mavsdk.plugins.action import Action
from mavsdk.plugins.mavlink_direct import MavlinkDirect
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.offboard import Offboard, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, Telemetry

from mavsdk_common import connect, step
from mavsdk_common import wait_for as common_wait_for

M_PER_DEG = 111_194.9  # PX4's sphere (radius 6 371 000 m)


def wait_for(what, predicate, timeout_s):
    return common_wait_for(what, predicate, timeout_s, 0.05)


def offset(lat_deg, lon_deg, north_m, east_m):
    return lat_deg + north_m / M_PER_DEG, lon_deg + east_m / (M_PER_DEG * math.cos(math.radians(lat_deg)))


def distance_m(lat1, lon1, lat2, lon2):
    return math.hypot((lat2 - lat1) * M_PER_DEG, (lon2 - lon1) * M_PER_DEG * math.cos(math.radians(lat1)))


def record(telemetry, seconds, period_s=0.05):
    rows = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        p = telemetry.position_velocity_ned().position
        rows.append((p.north_m, p.east_m, p.down_m))
        time.sleep(period_s)
    return rows


def main(url: str) -> int:
    mavsdk, system = connect(url)
    telemetry, action, param = Telemetry(system), Action(system), Param(system)
    offboard, mission, direct = Offboard(system), Mission(system), MavlinkDirect(system)
    reached: list[int] = []
    local = {}  # the latest LOCAL_POSITION_NED: its vehicle time paces the velocity leg (a loaded
    lock = threading.Lock()  # machine runs the real-time stack slower than the wall clock)

    def on_reached(msg, _):
        with lock:
            reached.append(int(json.loads(msg.fields_json)["seq"]))

    def on_local(msg, _):
        with lock:
            local.update(json.loads(msg.fields_json))

    def vehicle_s():
        with lock:
            return local.get("time_boot_ms", 0) * 1e-3

    def sleep_vehicle(seconds):
        t0 = vehicle_s()
        wait_for("vehicle time", lambda: vehicle_s() - t0 >= seconds, 10 * seconds + 10)

    direct.subscribe_message("MISSION_ITEM_REACHED", on_reached)
    direct.subscribe_message("LOCAL_POSITION_NED", on_local)
    param.set_param_float("RTL_RETURN_ALT", 5.0)
    param.set_param_float("MIS_TAKEOFF_ALT", 3.0)
    wait_for("health_all_ok", telemetry.health_all_ok, 60)
    action.arm()
    action.takeoff()
    wait_for("hold after takeoff", lambda: telemetry.flight_mode() == FlightMode.HOLD and
             telemetry.position().relative_altitude_m > 2.7, 40)
    time.sleep(1.0)
    home = telemetry.home()
    step("takeoff", altitude_m=telemetry.position().relative_altitude_m, mode=telemetry.flight_mode().name)

    # offboard position: a 2 m step north
    p0 = telemetry.position_velocity_ned().position
    target = PositionNedYaw(p0.north_m + 2.0, p0.east_m, -3.0, 0.0)
    offboard.set_position_ned(target)
    offboard.start()
    wait_for("offboard", lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5)
    rows = record(telemetry, 8.0)
    north = [r[0] - p0.north_m for r in rows]
    step("offboard_position", mode=telemetry.flight_mode().name, final_m=north[-1], max_m=max(north),
         error_m=math.hypot(rows[-1][0] - target.north_m, rows[-1][1] - target.east_m))

    # offboard velocity: 1 m/s east for 3 s (of vehicle time), then stop
    e0 = telemetry.position_velocity_ned().position.east_m
    offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 0.0))
    sleep_vehicle(3.0)
    offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    sleep_vehicle(3.0)
    p = telemetry.position_velocity_ned().position
    step("offboard_velocity", moved_east_m=p.east_m - e0, altitude_m=-p.down_m)
    offboard.stop()
    wait_for("hold after offboard", lambda: telemetry.flight_mode() == FlightMode.HOLD, 10)

    # goto_location: 6 m north-west of home, 4 m above it
    lat, lon = offset(home.latitude_deg, home.longitude_deg, 6.0, -6.0)
    action.goto_location(lat, lon, home.absolute_altitude_m + 4.0, 0.0)

    def near_goal():
        pos = telemetry.position()
        return distance_m(pos.latitude_deg, pos.longitude_deg, lat, lon) < 0.3 and abs(pos.relative_altitude_m - 4.0) < 0.3

    wait_for("goto_location", near_goal, 30)
    time.sleep(2.0)
    pos = telemetry.position()
    step("goto", mode=telemetry.flight_mode().name, distance_m=distance_m(pos.latitude_deg, pos.longitude_deg, lat, lon),
         altitude_m=pos.relative_altitude_m)

    # a four-waypoint mission around home
    corners = [(8.0, 0.0, 4.0), (8.0, 8.0, 5.0), (0.0, 8.0, 4.0), (0.0, 0.0, 3.0)]
    items = [MissionItem(*offset(home.latitude_deg, home.longitude_deg, n, e), alt, acceptance_radius_m=1.0)
             for n, e, alt in corners]
    mission.upload_mission(MissionPlan(items))
    progress = []
    mission.subscribe_mission_progress(lambda pr, _: progress.append((pr.current, pr.total)))
    mission.start_mission()
    wait_for("mission finished", mission.is_mission_finished, 90)
    with lock:
        got = list(reached)
    step("mission", reached=sorted(set(got)), order=[s for i, s in enumerate(got) if s not in got[:i]],
         progress=progress[-1] if progress else None, mode=telemetry.flight_mode().name)

    # return to launch: climb to RTL_RETURN_ALT, come home, land, disarm
    action.return_to_launch()
    wait_for("return mode", lambda: telemetry.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 10)
    wait_for("disarm after landing", lambda: not telemetry.armed(), 90)
    pos = telemetry.position()
    step("return_to_launch", armed=telemetry.armed(), in_air=telemetry.in_air(), altitude_m=pos.relative_altitude_m,
         home_distance_m=distance_m(pos.latitude_deg, pos.longitude_deg, home.latitude_deg, home.longitude_deg))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
