"""`gcs_scripts/rate_loop_timing.py` run as a user runs it (subprocess, real stack over loopback).

No timing figures are asserted (they belong to benchmarks/rate_loop.py): only that both sides
measured the same loop and reported every documented field.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.process
ROOT = Path(__file__).resolve().parents[2]
KEYS = {"rate_hz", "period_p50_us", "jitter_p99_us", "jitter_max_us", "overruns", "compute_p99_us"}


def run_script(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "gcs_scripts.rate_loop_timing", "--json", *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_realtime_wire_and_inside_measure_the_same_loop():
    r = run_script("--duration", "2", "--no-fly", "--rate", "250", "--rt-priority", "0")
    assert KEYS <= r.keys()
    inside, outside = r["inside"], r["outside"]
    assert inside["mode"] == "realtime" and inside["nominal_period_us"] == 4000.0
    # every step the autopilot ran sent one HIL_ACTUATOR_CONTROLS; the tap saw those of the window
    assert 0 < outside["samples"] <= inside["steps"]
    assert outside["sender_stamped"]["samples"] == outside["samples"]
    assert r["overruns"] == inside["overruns"] >= 0


def test_lockstep_reports_a_realtime_factor_and_exact_vehicle_time_period():
    r = run_script("--duration", "2", "--lockstep", "--rate", "250")
    assert KEYS | {"realtime_factor"} <= r.keys()
    assert r["armed"] is True  # flown: the measured steps are the armed control path
    assert r["realtime_factor"] > 0
    assert r["period_p50_us"] == pytest.approx(4000.0)  # lockstep: vehicle time is plant time
    assert r["inside"]["steps"] > 0


def test_bad_arguments_are_refused():
    out = subprocess.run([sys.executable, "-m", "gcs_scripts.rate_loop_timing", "--rate", "5"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2


def test_baseline_runs_a_bare_deadline_loop_first_and_reports_it_beside_the_autopilot():
    r = run_script("--duration", "2", "--no-fly", "--rate", "250", "--rt-priority", "0", "--baseline")
    assert {"baseline_jitter_p99_us", "baseline_jitter_max_us", "baseline_overruns"} <= r.keys()
    base = r["baseline"]
    assert base["inside"]["mode"] == "baseline" and base["inside"]["nominal_period_us"] == 4000.0
    # every slot of the 2 s was either served (one datagram each, all seen on the wire) or skipped
    assert base["outside"]["samples"] == base["inside"]["steps"]
    assert abs(base["inside"]["steps"] + base["inside"]["missed_slots"] - 500) <= 3
    assert r["baseline_overruns"] == base["inside"]["overruns"] >= 0
