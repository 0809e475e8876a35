"""One campaign run as a SITL stack: `lpv-fly` on free loopback ports flown by `fly_scenario.py`.

    python -m stack.cli --speed max --params-file W/ap.json --log-dir W/log
        --gcs-port 0 --offboard-port 0 --gcs-local-port 0 --offboard-local-port 0 --plant-port 0
        --model M --param m=1.3 ... --noise N --seed S [--wind N,E,D] [--gust-std G]
        --scheme K --set LPV_EST=0|1 [--no-ground-truth] --set LPV_BOX=i --set LPV_INT=bits
        --set LPV_PREFILT=p [--region ...]
        -- sh -c 'exec python -m gcs_scripts.fly_scenario --url udpin:127.0.0.1:$LPV_OFFBOARD_PORT
                  --scenario SC --scheme K --param m=1.3 ... --out W/out --wall-timeout T'

W is a fresh temporary directory (own parameter file and logs, removed afterwards), so runs on
the same machine never share a port or a file. The whole stack is bounded by the run's wall-time
budget: when it runs out, the launcher and everything it started (collected by PID before the
signal) get SIGTERM, and SIGKILL after a grace period. The row's metrics are fly_scenario's JSON
report, computed from the vehicle's telemetry (its state estimate: the truth with LPV_EST = 0,
the EKF's estimate with LPV_EST = 1).
"""
from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from quadrotor.airframe import BRESCIANI, PARAM_ALIASES
from thesis.campaign.spec import Estimator, RunSpec, design_preset

ROOT = Path(__file__).resolve().parents[2]
STOP_GRACE_S = 20.0
EXIT_FLIGHT_FAILED = 3  # gcs_scripts.fly_scenario.EXIT_FLIGHT_FAILED
TAIL_LINES = 6


class SitlFlightFailed(RuntimeError):
    """The SITL flight failed (a crash, a failsafe, the failure detector: fly_scenario's exit 3)."""


class SitlTimedOut(TimeoutError):
    """The stack did not finish within the run's wall-time budget."""


class SitlError(RuntimeError):
    """The stack or the script failed for another reason (the message carries their last lines)."""


def plant_param_args(spec: RunSpec) -> list[str]:
    """`NAME=VALUE` overrides (lpv-sitl's short names) for every plant parameter the mismatch changes."""
    short = {field: alias for alias, field in PARAM_ALIASES.items()}
    plant = spec.plant_vehicle()
    return [f"{short[name]}={value!r}" for name, value in plant.as_dict().items() if value != getattr(BRESCIANI, name)]


def stack_argv(spec: RunSpec, workdir: Path, timeout_s: float, python: str = sys.executable) -> list[str]:
    """The `lpv-fly` command line of `spec` (module docstring)."""
    from autopilot.params.table import BOX_PRESETS

    params = plant_param_args(spec)
    ekf = spec.estimator is Estimator.EKF
    argv = [python, "-m", "stack.cli", "--speed", "max", "--params-file", str(workdir / "ap.json"),
            "--log-dir", str(workdir / "log"), "--gcs-port", "0", "--offboard-port", "0", "--gcs-local-port", "0",
            "--offboard-local-port", "0", "--plant-port", "0", "--model", spec.model,
            "--noise", spec.noise if ekf else "none", "--seed", str(spec.seed),
            "--scheme", str(spec.scheme), "--set", f"LPV_EST={1 if ekf else 0}"]
    for p in params:
        argv += ["--param", p]
    if spec.wind_ned_m_s != (0.0, 0.0, 0.0):
        argv += ["--wind", ",".join(repr(w) for w in spec.wind_ned_m_s)]
    if spec.gust_std_m_s > 0.0:
        argv += ["--gust-std", repr(spec.gust_std_m_s)]
    if ekf:
        argv.append("--no-ground-truth")
    # the design's parameters, always (the vehicle's own defaults are the default design)
    box, options = design_preset(spec.design)
    argv += ["--set", f"LPV_BOX={BOX_PRESETS.index(box)}", "--set", f"LPV_INT={options.integrator_bits}",
             "--set", f"LPV_PREFILT={int(options.prefilter)}"]
    region = [f"{k}={getattr(spec, k)!r}" for k in ("alpha", "disk_r", "cone_deg") if getattr(spec, k) is not None]
    if region:
        argv += ["--region", ",".join(region)]
    script = [python, "-m", "gcs_scripts.fly_scenario", "--scenario", str(spec.scenario), "--scheme", str(spec.scheme),
              "--model", spec.model, "--out", str(workdir / "out"), "--wall-timeout", f"{timeout_s:g}"]
    if spec.duration_s is not None:
        script += ["--duration", repr(spec.duration_s)]
    for p in params:
        script += ["--param", p]
    command = "exec " + " ".join(shlex.quote(a) for a in script) + ' --url "udpin:127.0.0.1:$LPV_OFFBOARD_PORT"'
    return argv + ["--", "sh", "-c", command]


def stop_tree(proc: subprocess.Popen, grace_s: float = STOP_GRACE_S) -> None:
    """SIGTERM the launcher (it stops its children in order), SIGKILL whatever of it and its
    descendants (collected by PID first) is left after `grace_s`."""
    import psutil

    try:
        procs = [psutil.Process(proc.pid)]
        procs += procs[0].children(recursive=True)
    except psutil.NoSuchProcess:
        procs = []
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
    _, alive = psutil.wait_procs(procs, timeout=grace_s)
    for p in alive:
        try:
            p.kill()  # psutil checks the PID still names the same process
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(alive, timeout=5.0)
    if proc.poll() is None:
        proc.wait(timeout=5.0)


def _tail(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8", errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    errors = [ln for ln in lines if "error" in ln.lower()]
    return " | ".join((errors or lines)[-TAIL_LINES:])


def fly_sitl(spec: RunSpec, timeout_s: float) -> dict:
    """Fly `spec` on a SITL stack; the metrics report (keys of `lpv-thesis --json`).

    Raises SitlFlightFailed, SitlTimedOut or SitlError.
    """
    workdir = Path(tempfile.mkdtemp(prefix=f"lpv-campaign-{spec.run_id}-"))
    try:
        with open(workdir / "stdout.txt", "wb") as out, open(workdir / "stderr.txt", "wb") as err:
            proc = subprocess.Popen(stack_argv(spec, workdir, timeout_s), cwd=ROOT, stdout=out, stderr=err,
                                    stdin=subprocess.DEVNULL, start_new_session=True,
                                    env={**os.environ, "PYTHONUNBUFFERED": "1"})
            try:
                status = proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                status = None
            finally:
                stop_tree(proc)
        if status is None:
            raise SitlTimedOut(f"the SITL stack did not finish in {timeout_s:g} s: {_tail(workdir / 'stderr.txt')}")
        if status == EXIT_FLIGHT_FAILED:
            raise SitlFlightFailed(_tail(workdir / "stderr.txt"))
        reports = sorted((workdir / "out").glob("*.json"))
        if status != 0 or not reports:
            raise SitlError(f"lpv-fly exited with status {status}: {_tail(workdir / 'stderr.txt')}")
        return json.loads(reports[0].read_text(encoding="utf-8"))
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
