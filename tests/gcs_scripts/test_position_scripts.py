"""The horizontal-flight scripts as a user runs them: subprocesses with a timeout against a live
`lpv-fly` stack (lockstep, as fast as the CPU allows): a mission from a waypoint file with every
item reported, and the offboard position and velocity examples."""
import json

import pytest

from tests.stack.helpers import LiveStack, run_script

pytestmark = pytest.mark.process

WAYPOINTS = """\
# a square at 4 m, a speed change on the way, a short delay, back home
takeoff 3
ned 6 0 4 0.5 1
speed 3
ned 6 6 4
ned 0 6 5 0 1.5
delay 1
ned 0 0 4
rtl
"""


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = LiveStack(tmp_path_factory.mktemp("stack"))
    assert s.info["flight_ready"], s.info["error"]
    yield s
    assert s.stop() == 0, s.output()


def test_mission_from_a_waypoint_file_reports_every_item_and_ends_on_the_ground(stack, tmp_path):
    plan = tmp_path / "square.txt"
    plan.write_text(WAYPOINTS)
    res = run_script("mission.py", str(plan), "--url", stack.offboard_url, "--json", "--mission-timeout", "240",
                     timeout_s=300)
    assert res.returncode == 0, res.stderr[-3000:]
    events = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    reached = [e["reached"] for e in events if "item" in e]
    assert reached == list(range(8)) and events[-1] == {"items": 8, "reached": list(range(8)), "completed": True}
    times = [e["t_s"] for e in events if "item" in e]
    assert times == sorted(times)
    assert any(e.get("statustext") == "Disarmed after landing" for e in events)


def test_bad_waypoint_files_and_refused_missions_fail_clearly(stack, tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("takeoff 3\nwpt 1 2 3\n")
    res = run_script("mission.py", str(bad), "--url", stack.offboard_url, timeout_s=120)
    assert res.returncode == 2 and "line 2: unknown item 'wpt'" in res.stderr
    high = tmp_path / "high.txt"
    high.write_text("takeoff 3\nned 5 0 80\n")  # above LPV_ALT_MAX
    res = run_script("mission.py", str(high), "--url", stack.offboard_url, timeout_s=120)
    assert res.returncode == 1 and "item 1: altitude above LPV_ALT_MAX" in res.stderr


def test_offboard_position_square(stack):
    res = run_script("offboard_position.py", "--url", stack.offboard_url, "--side", "3", "--json", timeout_s=300)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["ok"] and len(report["legs"]) == 4
    for leg in report["legs"]:
        assert leg["reached"] and leg["overshoot_m"] < 0.3 and leg["final_error_m"] < 0.1
    assert "landed and disarmed" in res.stderr


def test_offboard_velocity_legs(stack):
    res = run_script("offboard_velocity.py", "--url", stack.offboard_url, "--json", timeout_s=300)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["ok"] and [leg["leg"] for leg in report["legs"]] == ["north", "east", "south", "west"]
    for leg in report["legs"]:
        assert abs(leg["moved_m"] - 3.0) < 0.3 and leg["sideways_m"] < 0.2 and abs(leg["altitude_m"] - 3.0) < 0.2
