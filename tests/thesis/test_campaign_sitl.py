"""A campaign run as a SITL stack: lpv-fly on free ports flown by fly_scenario.py, bounded by its
budget and stopped by PID."""
import math
import threading

import psutil
import pytest

from thesis.campaign.runner import RunOptions, execute_run
from thesis.campaign.sitl_run import plant_param_args, stack_argv
from thesis.campaign.spec import Backend, RunSpec

STACK_MODULES = ("stack.cli", "sitl.cli", "autopilot.main", "gcs_scripts.fly_scenario")


class Descendants:
    """Every process started below this one while the block runs, with the module it runs
    (polled on a thread)."""

    def __enter__(self):
        self.seen: dict[int, tuple[psutil.Process, str]] = {}
        # children from before (e.g. the resource tracker an earlier Dask test's workers left) are not ours
        self._before = {p.pid for p in psutil.Process().children(recursive=True)}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)
        self._thread.start()
        return self

    def _poll(self):
        me = psutil.Process()
        while not self._stop.wait(0.05):
            for child in me.children(recursive=True):
                if child.pid in self._before:
                    continue
                try:  # read again each time: between fork and exec a child shows its parent's command line
                    module = next((a for a in child.cmdline() if a in STACK_MODULES), "")
                except psutil.Error:
                    continue
                known = self.seen.get(child.pid)
                self.seen[child.pid] = (known[0] if known else child, module or (known[1] if known else ""))

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def modules(self) -> set[str]:
        return {m for _, m in self.seen.values() if m}

    def alive(self) -> list[int]:
        out = []
        for pid, (p, _) in self.seen.items():
            try:
                if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                    out.append(pid)
            except psutil.NoSuchProcess:
                pass
        return out


def test_the_stack_gets_free_ports_the_plant_mismatch_and_the_world(tmp_path):
    spec = RunSpec(2, 3, backend=Backend.SITL, estimator="ekf", mass_scale=1.3, izz_scale=0.9, wind_ned_m_s=(3, 0, 0),
                   gust_std_m_s=1.0, seed=5, duration_s=4.0)
    argv = stack_argv(spec, tmp_path, 120.0, python="py")
    split = argv.index("--")
    stack, command = argv[:split], argv[split + 1:]
    for port in ("--gcs-port", "--offboard-port", "--gcs-local-port", "--offboard-local-port", "--plant-port"):
        assert stack[stack.index(port) + 1] == "0"
    assert plant_param_args(spec) == ["m=1.3", f"izz={14.2e-3 * 0.9!r}"]
    for item in ("--param", "m=1.3", "--wind", "3.0,0.0,0.0", "--gust-std", "1.0", "--seed", "5", "--noise",
                 "realistic", "--no-ground-truth", "LPV_EST=1", "--scheme", "3"):
        assert item in stack
    assert command[:2] == ["sh", "-c"]
    script = command[2]
    assert "gcs_scripts.fly_scenario" in script and "--scenario 2 --scheme 3" in script and "--param m=1.3" in script
    assert "--duration 4.0" in script and '$LPV_OFFBOARD_PORT' in script and "--wall-timeout 120" in script


@pytest.mark.parametrize("design", ["default", "thesis"])
def test_the_stack_is_told_the_runs_design(design, tmp_path):
    from autopilot.gains import DesignKey
    from autopilot.lpv.design import DESIGN_PRESETS
    from autopilot.params.table import PARAMS

    stack = stack_argv(RunSpec(1, 1, backend=Backend.SITL, design=design), tmp_path, 60.0, python="py")
    stack = stack[:stack.index("--")]
    params = {p.name: p.default for p in PARAMS}  # the vehicle's defaults, then the stack's --set
    sets = [stack[i + 1] for i, a in enumerate(stack) if a == "--set"]
    params.update({k: float(v) for k, v in (s.split("=") for s in sets)})
    assert {"LPV_BOX", "LPV_INT", "LPV_PREFILT"} <= {s.split("=")[0] for s in sets}
    key = DesignKey.from_params(params)  # what the autopilot loads
    assert (key.box, key.options()) == DESIGN_PRESETS[design]


@pytest.mark.process
def test_a_sitl_run_is_a_row_and_its_processes_are_gone():
    spec = RunSpec(1, 1, backend=Backend.SITL, mass_scale=1.2, duration_s=3.0)
    with Descendants() as procs:
        row = execute_run(spec, RunOptions(timeout_s=300.0))
    assert row["status"] == "ok", row["reason"]
    assert row["backend"] == "sitl" and row["plant_mass_kg"] == pytest.approx(1.2)
    assert row["rms_err_worst_deg"] < 2.0 and row["saturation_frac"] == 0.0
    assert 0.0 < row["control_effort_rad_s"] < 100.0 and math.isfinite(row["settling_phi_s"])
    assert procs.modules() == set(STACK_MODULES), procs.seen
    assert procs.alive() == [], procs.seen


@pytest.mark.process
def test_a_sitl_run_over_its_budget_is_stopped_by_pid_and_is_a_timeout_row():
    spec = RunSpec(1, 2, backend=Backend.SITL, duration_s=3.0)
    with Descendants() as procs:
        row = execute_run(spec, RunOptions(timeout_s=10.0))  # takeoff, 5 s settle, 3 s flight, landing: longer
    assert row["status"] == "timeout" and "did not finish in 10 s" in row["reason"]
    assert {"stack.cli", "sitl.cli"} <= procs.modules(), procs.seen
    assert procs.alive() == [], procs.seen
