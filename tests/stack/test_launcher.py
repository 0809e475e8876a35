"""`lpv-fly`: starts plant + autopilot, reports where to connect, stops both by PID on a signal,
when a child dies, or when its command ends; never leaves an orphan."""
import os
import signal
import sys

import pytest

from stack.cli import autopilot_argv, build_parser, plant_argv
from tests.stack.helpers import LiveStack, pid_running, wait_gone

pytestmark = pytest.mark.process


def test_plant_and_autopilot_argv_pass_the_options_through():
    args = build_parser().parse_args(["--speed", "max", "--model", "thesis", "--init", "alt=10", "--param", "m=1.2",
                                      "--plant-port", "0", "--gcs-port", "15550", "--offboard-port", "15540",
                                      "--gcs-local-port", "0", "--ap-param", "m=1.1"])
    plant = plant_argv(args)
    assert plant[plant.index("--speed") + 1] == "max"
    assert plant[plant.index("--model") + 1] == "thesis"
    assert plant[plant.index("--init") + 1] == "alt=10"
    assert plant[plant.index("--param") + 1] == "m=1.2"
    assert plant[plant.index("--mode") + 1] == "lockstep"
    ap = autopilot_argv(args, 40000)
    assert ap[ap.index("--plant") + 1] == "127.0.0.1:40000"
    assert ap[ap.index("--gcs") + 1] == "0:127.0.0.1:15550"
    assert ap[ap.index("--offboard") + 1] == "14580:127.0.0.1:15540"
    assert ap[ap.index("--param") + 1] == "m=1.1"
    assert "--realtime" not in ap
    default = build_parser().parse_args([])
    assert plant_argv(default)[plant_argv(default).index("--speed") + 1] == "1"  # real time by default
    assert "--signing-key-file" not in autopilot_argv(default, 40000)


def test_a_signing_key_file_is_checked_and_handed_to_the_autopilot_as_an_absolute_path(tmp_path, monkeypatch):
    (tmp_path / "k.hex").write_text(bytes(range(1, 33)).hex() + "\n")
    monkeypatch.chdir(tmp_path)
    ap = autopilot_argv(build_parser().parse_args(["--signing-key-file", "k.hex"]), 40000)
    assert ap[ap.index("--signing-key-file") + 1] == str(tmp_path / "k.hex")  # the children run elsewhere


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_ready_line_heartbeats_and_clean_stop_on_signal(tmp_path, sig):
    from gcs_scripts.common import FlightMode, connect

    stack = LiveStack(tmp_path)
    try:
        info = stack.info
        assert info["flight_ready"], info["error"]
        assert info["mode"] == "lockstep" and info["speed"] == "max"
        assert all(info[k] > 0 for k in ("gcs_port", "offboard_port", "plant_port"))
        assert all(pid_running(p) for p in stack.child_pids)
        text = "\n".join(stack.lines)
        assert f"--master=udpin:127.0.0.1:{info['gcs_port']}" in text  # MAVProxy
        assert f"udpin://0.0.0.0:{info['offboard_port']}" in text  # MAVSDK
        for url in (stack.gcs_url, stack.offboard_url):
            with connect(url, timeout_s=20) as vehicle:
                assert vehicle.mode is FlightMode.ALTCTL and not vehicle.armed
    finally:
        code = stack.stop(sig)
    assert code == 0, stack.output()
    assert wait_gone(stack.child_pids) == []
    out = "\n".join(stack.lines)
    assert "stopped lpv-autopilot" in out and "stopped lpv-sitl" in out


def test_a_dead_child_stops_the_other_and_the_launcher_fails(tmp_path):
    stack = LiveStack(tmp_path)
    try:
        os.kill(stack.info["pids"]["plant"], signal.SIGKILL)
        code = stack.wait(30)
    finally:
        stack.stop()
    assert code == 1, stack.output()
    assert "lpv-sitl (pid" in stack.output() and "stopping the stack" in stack.output()
    assert wait_gone(stack.child_pids) == []


def test_children_do_not_outlive_a_killed_launcher(tmp_path):
    stack = LiveStack(tmp_path)
    os.kill(stack.proc.pid, signal.SIGKILL)
    stack.wait(10)
    left = wait_gone(stack.child_pids)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == [], "children orphaned"


def test_command_runs_against_the_ready_stack_and_its_status_is_returned(tmp_path):
    script = "import os, sys; print('PORTS', os.environ['LPV_GCS_PORT'], os.environ['LPV_OFFBOARD_PORT']); sys.exit(3)"
    stack = LiveStack(tmp_path, command=[sys.executable, "-c", script])
    try:
        code = stack.wait(60)
    finally:
        stack.stop()
    assert code == 3, stack.output()
    assert f"PORTS {stack.info['gcs_port']} {stack.info['offboard_port']}" in stack.output()
    assert wait_gone(stack.child_pids) == []


def test_parameter_options_are_written_before_start_and_refusals_fail_fast(tmp_path):
    import json
    from stack.cli import main

    params = tmp_path / "p.json"
    assert main(["--params-file", str(params), "--set", "LPV_SCHEME=7", "--plant-port", "0"]) == 2
    assert not params.exists() or json.loads(params.read_text())["LPV_SCHEME"] == 1
    from stack.cli import apply_params

    assert apply_params(params, [("LPV_SCHEME", 2.0), ("COM_OBL_ACT", 1.0)]) == []
    values = json.loads(params.read_text())
    assert values["LPV_SCHEME"] == 2 and values["COM_OBL_ACT"] == 1
