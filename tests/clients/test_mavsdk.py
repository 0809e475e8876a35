"""MAVSDK (`mavsdk` v4, the native binding) flies the stack as a user would: connect, telemetry,
params, arm, takeoff, offboard attitude, hold, land, disarm. The stack runs at real time
(`lpv-fly` default): MAVSDK's timeouts are on the wall clock."""
from pathlib import Path

import pytest

pytest.importorskip("mavsdk.plugins.offboard", reason="mavsdk v4 (native binding) not installed: pip install 'mavsdk>=4'")

from tests.clients.sessions import run_session  # noqa: E402

pytestmark = pytest.mark.process
SCRIPT = Path(__file__).with_name("mavsdk_flight.py")
FAILURE_SCRIPT = Path(__file__).with_name("mavsdk_failure.py")




def test_mavsdk_session_connect_params_arm_takeoff_offboard_hold_land(tmp_path):
    steps = run_session(tmp_path, SCRIPT)
    assert steps["telemetry"]["mode"] == "ALTCTL" and steps["telemetry"]["armed"] is False
    # MAVSDK's health_all_ok (what PX4's examples wait for): false while the estimator converges
    # (at real time that takes seconds), true before arming
    assert steps["connected"]["health_all_ok"] is False
    assert steps["health"] == {"health_all_ok": True, "armable": True, "global_position_ok": True,
                               "local_position_ok": True, "home_position_ok": True, "gyro_ok": True}
    assert steps["param_get"] == {"MPC_LAND_SPEED": pytest.approx(0.7), "LPV_SCHEME": 1}
    assert steps["param_set"] == {"MIS_TAKEOFF_ALT": pytest.approx(3.0), "COM_OBL_ACT": 1}
    assert steps["takeoff"]["mode"] == "HOLD" and steps["takeoff"]["altitude_m"] == pytest.approx(3.0, abs=0.3)
    off = steps["offboard"]
    assert off["mode"] == "OFFBOARD" and off["roll_deg_last"] == pytest.approx(8.0, abs=1.5)
    assert off["altitude_m"] == pytest.approx(3.0, abs=0.5)
    assert steps["hold"]["mode"] == "HOLD" and abs(steps["hold"]["roll_deg"]) < 2.0
    assert steps["disarmed"]["armed"] is False and abs(steps["disarmed"]["altitude_m"]) < 0.3


def test_mavsdk_failure_plugin_turns_the_gps_off_and_on_in_flight(tmp_path):
    steps = run_session(tmp_path, FAILURE_SCRIPT)
    # SYS_FAILURE_EN = 0: refused by MAVSDK's own check once it has read the parameter, by the
    # vehicle (DENIED) before that
    assert steps["disabled"]["result"] in ("DISABLED", "DENIED")
    assert steps["flying"]["global_position_ok"] is True
    off = steps["gps_off"]
    assert off["global_position_ok"] is False and off["armed"] is True  # flies on without GPS
    assert off["altitude_m"] == pytest.approx(3.0, abs=0.5) and abs(off["roll_deg"]) < 3.0
    assert steps["gps_ok"]["global_position_ok"] is True
    assert steps["landed"]["armed"] is False and abs(steps["landed"]["altitude_m"]) < 0.5
