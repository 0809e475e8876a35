"""MAVSDK (`mavsdk` v4, the native binding) flies the horizontal flows a PX4 user's script flies:
offboard position and velocity, goto_location, a four-waypoint mission, return to launch. The
stack runs at real time (`lpv-fly` default): MAVSDK's timing is the wall clock."""
from pathlib import Path

import pytest

pytest.importorskip("mavsdk.plugins.mavlink_direct", reason="mavsdk v4 (native binding) not installed: pip install 'mavsdk>=4'")

from tests.clients.sessions import run_session  # noqa: E402

pytestmark = pytest.mark.process
SCRIPT = Path(__file__).with_name("mavsdk_position.py")


def test_mavsdk_offboard_position_velocity_goto_mission_and_return(tmp_path):
    steps = run_session(tmp_path, SCRIPT, timeout_s=300.0)
    assert steps["takeoff"]["mode"] == "HOLD"
    pos = steps["offboard_position"]
    assert pos["mode"] == "OFFBOARD" and pos["error_m"] < 0.5 and (pos["max_m"] - 2.0) / 2.0 <= 0.10
    vel = steps["offboard_velocity"]
    assert abs(vel["moved_east_m"] - 3.0) <= 0.3 and abs(vel["altitude_m"] - 3.0) < 0.3
    assert steps["goto"]["mode"] == "HOLD" and steps["goto"]["distance_m"] < 1.0
    mission = steps["mission"]
    assert mission["reached"] == [0, 1, 2, 3] and mission["order"] == [0, 1, 2, 3] and mission["progress"] == [4, 4]
    rtl = steps["return_to_launch"]
    assert rtl["armed"] is False and rtl["in_air"] is False and rtl["home_distance_m"] < 1.0
    # the EKF's height runs ~0.7 m below the ground for a few seconds after touchdown (the plant's
    # IMU does not see the ground contact); the same happens with AUTO LAND on main
    assert abs(rtl["altitude_m"]) < 1.0
