"""Every gcs script as a user runs it: a subprocess with a timeout against a live `lpv-fly`
stack (lockstep, as fast as the CPU allows), its output checked."""
import csv
import json
import math

import pytest

from tests.stack.helpers import LiveStack, run_script

pytestmark = pytest.mark.process

REPORT_KEYS = {"scenario", "scheme", "model", "settling_s", "overshoot_pct", "max_abs_err", "rel_err_pct", "rms_err",
               "saturation_frac", "control_effort_rad_s", "rho_outside_frac"}  # lpv-thesis --json
CHANNEL_KEYS = {"phi", "theta", "psi", "z", "worst"}


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    s = LiveStack(tmp_path_factory.mktemp("stack"))
    assert s.info["flight_ready"], s.info["error"]
    yield s
    assert s.stop() == 0, s.output()


def test_telemetry_once_reports_every_field(stack):
    res = run_script("telemetry.py", "--url", stack.gcs_url, "--once", "--json", "--timeout", "30", timeout_s=60)
    assert res.returncode == 0, res.stderr
    v = json.loads(res.stdout.strip().splitlines()[-1])
    assert v["mode"] == "ALTCTL" and v["armed"] is False
    assert abs(v["altitude_m"]) < 0.1 and abs(v["roll_deg"]) < 1 and abs(v["pitch_deg"]) < 1
    assert v["rotor_cmd_rad_s"] == [0.0, 0.0, 0.0, 0.0]  # disarmed
    assert 200 < v["loop_hz"] < 300  # 250 Hz on vehicle time


def test_telemetry_console_lines_for_a_duration(stack):
    res = run_script("telemetry.py", "--url", stack.gcs_url, "--duration", "3", "--interval", "0.5", timeout_s=60)
    assert res.returncode == 0, res.stderr
    lines = [line for line in res.stdout.splitlines() if line.startswith("t=")]
    assert len(lines) >= 3
    assert "ALTCTL" in lines[-1] and "disarmed" in lines[-1] and " Hz" in lines[-1] and "rotors" in lines[-1]


def test_params_list_get_set_save(stack):
    res = run_script("params.py", "--url", stack.gcs_url, "list", timeout_s=60)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    from autopilot.params.table import PARAMS

    assert lines[-1] == f"{len(PARAMS)} parameters"
    assert "LPV_SCHEME = 1" in lines and "MPC_LAND_SPEED = 0.7" in lines
    res = run_script("params.py", "--url", stack.gcs_url, "list", "--prefix", "COM_", timeout_s=60)
    assert all(line.startswith("COM_") for line in res.stdout.splitlines()[:-1]) and "of" in res.stdout

    res = run_script("params.py", "--url", stack.gcs_url, "set", "MIS_TAKEOFF_ALT", "3.5", timeout_s=60)
    assert res.returncode == 0 and res.stdout.strip() == "MIS_TAKEOFF_ALT = 3.5", res.stderr
    res = run_script("params.py", "--url", stack.gcs_url, "get", "MIS_TAKEOFF_ALT", "LPV_RATE_HZ", timeout_s=60)
    assert res.stdout.splitlines() == ["MIS_TAKEOFF_ALT = 3.5", "LPV_RATE_HZ = 250"], res.stderr
    assert json.loads(stack.params_file.read_text())["MIS_TAKEOFF_ALT"] == 3.5  # persisted

    res = run_script("params.py", "--url", stack.gcs_url, "set", "LPV_SCHEME", "9", timeout_s=60)
    assert res.returncode == 1 and "refused" in res.stderr and "LPV_SCHEME is 1" in res.stderr
    res = run_script("params.py", "--url", stack.gcs_url, "save", timeout_s=60)
    assert res.returncode == 0 and "parameters saved" in res.stdout, res.stderr


def test_fly_scenario_short_flight_json_figure_and_csv(stack, tmp_path):
    out = tmp_path / "out"
    res = run_script("fly_scenario.py", "--url", stack.offboard_url, "--scenario", "1", "--duration", "4",
                     "--settle", "2", "--json", "--out", str(out), timeout_s=400)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert set(report) == REPORT_KEYS
    assert report["scenario"] == 1 and report["scheme"] == 1 and report["model"] == "rigid"
    for key in ("settling_s", "overshoot_pct", "max_abs_err", "rel_err_pct", "rms_err"):
        assert set(report[key]) == CHANNEL_KEYS
    # the attitude follows the 45 deg sines over MAVLink: errors of a few degrees, not tens
    assert report["max_abs_err"]["worst"] < 20.0
    assert report["rms_err"]["worst"] < 5.0
    assert report["saturation_frac"] < 0.05
    assert "OFFBOARD" in res.stderr and "landed and disarmed" in res.stderr
    png = out / "scenario1_scheme1_rigid_sitl.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (out / "scenario1_scheme1_rigid_sitl_telemetry.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) > 150  # 4 s at 50 Hz
    t = [float(r["t_s"]) for r in rows]
    assert t[0] >= 0 and t[-1] <= 4.0 and t[-1] > 3.5
    peak = max(abs(float(r["phi_rad"])) for r in rows)
    assert math.radians(35) < peak < math.radians(55)  # flew the 45 deg roll sine
    # the vehicle is back on the ground, disarmed, with the parameters it had before
    res = run_script("telemetry.py", "--url", stack.gcs_url, "--once", "--json", timeout_s=60)
    v = json.loads(res.stdout.strip().splitlines()[-1])
    assert v["armed"] is False and abs(v["altitude_m"]) < 0.3
    res = run_script("params.py", "--url", stack.gcs_url, "get", "LPV_TILT_MAX", "LPV_SCHEME", timeout_s=60)
    assert res.stdout.splitlines() == ["LPV_TILT_MAX = 35", "LPV_SCHEME = 1"]


def test_fly_scenario_without_a_vehicle_fails_clearly(tmp_path):
    from tests.autopilot.conftest import free_udp_port

    res = run_script("fly_scenario.py", "--url", f"udpin:127.0.0.1:{free_udp_port()}", "--timeout", "2",
                     timeout_s=60)
    assert res.returncode == 1 and "no matching HEARTBEAT" in res.stderr


@pytest.mark.slow
@pytest.mark.parametrize("speed", ["1", "max"])
def test_fly_scenario_flies_the_same_at_real_time_and_full_speed(tmp_path, speed):
    """Vehicle-time scheduling: the metrics of a 6 s segment agree at speed 1 and max."""
    s = LiveStack(tmp_path, speed=speed)
    try:
        res = run_script("fly_scenario.py", "--url", s.offboard_url, "--duration", "6", "--settle", "2", "--json",
                         timeout_s=600)
    finally:
        s.stop()
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["rms_err"]["worst"] < 2.0 and report["max_abs_err"]["worst"] < 15.0


def test_fly_scenario_as_a_trajectory_stream_is_as_accurate_as_the_in_process_run(tmp_path):
    """Scenario 1 streamed as trajectory samples stamped with their vehicle time (the default;
    LPV_OFB_TRAJ = 1): the vehicle reconstructs r(t) and its derivatives between samples, so over
    MAVLink it tracks within 2x of the in-process run with the analytic reference (docs/mavlink.md,
    "Offboard trajectories"). Both on the plant's ground truth (LPV_EST = 0), as the thesis study
    flies. The PX4-style hold stream is ~10x worse on the same flight. At 4x real time: the
    script's 0.1 s lookahead (vehicle time) is 25 ms of wall time there; at --speed max (~14x) it
    is 7 ms, which a client stalled by a busy machine misses (0.107 deg seen in a loaded run,
    against 0.054-0.065 quiet), and this test is of the reconstruction, not of the client."""
    from autopilot.lpv.design import load_or_synthesize
    from quadrotor.airframe import BRESCIANI
    from thesis.run import run_scenario
    from thesis.scenario import thesis_scenario

    stack = LiveStack(tmp_path, "--set", "LPV_EST=0", speed="4")
    try:
        res = run_script("fly_scenario.py", "--url", stack.offboard_url, "--scenario", "1", "--json", timeout_s=600)
    finally:
        stack.stop()
    assert res.returncode == 0, res.stderr[-3000:]
    sitl = json.loads(res.stdout.strip().splitlines()[-1])
    local = run_scenario(thesis_scenario(1), 1, load_or_synthesize(BRESCIANI)).metrics
    angle_local = max(local.channels[c].rms_err for c in ("phi", "theta", "psi"))
    angle_sitl = max(sitl["rms_err"][c] for c in ("phi", "theta", "psi"))
    assert angle_sitl <= 2.0 * math.degrees(angle_local), (angle_sitl, math.degrees(angle_local))
    assert sitl["rms_err"]["z"] <= 2.0 * local.channels["z"].rms_err, (sitl["rms_err"]["z"], local.channels["z"].rms_err)


def test_fly_scenario_on_sensors_alone_without_ground_truth(tmp_path):
    """The plant sends no HIL_STATE_QUATERNION: the vehicle arms, flies and lands on its EKF
    (realistic sensors, wind and gusts), and the script scores it from the vehicle's telemetry."""
    stack = LiveStack(tmp_path, "--no-ground-truth", "--noise", "realistic", "--wind", "3,1,0", "--gust-std", "1")
    try:
        res = run_script("fly_scenario.py", "--url", stack.offboard_url, "--scenario", "1", "--duration", "6",
                         "--settle", "2", "--json", timeout_s=600)
    finally:
        stack.stop()
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["rms_err"]["worst"] < 1.0 and report["rms_err"]["z"] < 0.05
    assert report["saturation_frac"] <= 0.01


def test_fly_scenario_exits_non_zero_and_says_why_when_the_flight_fails(tmp_path):
    """A failure detector set below the scenario's 45 deg roll stops the motors in flight: the
    vehicle falls, and the script reports the failure instead of a landing."""
    stack = LiveStack(tmp_path, "--set", "LPV_EST=0", "--set", "FD_FAIL_R=20")
    try:
        res = run_script("fly_scenario.py", "--url", stack.offboard_url, "--scenario", "1", "--duration", "6",
                         "--settle", "1", "--json", timeout_s=600)
    finally:
        stack.stop()
    assert res.returncode == 3, res.stderr[-3000:]  # EXIT_FLIGHT_FAILED: the flight failed, not the script
    assert "flight failed" in res.stderr and "Failure detector: roll beyond FD_FAIL_R" in res.stderr
    assert not res.stdout.strip()  # no report for a failed flight
