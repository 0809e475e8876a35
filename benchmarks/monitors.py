"""The per-step monitors and the commander's observation: each form timed on the same inputs.

    .venv/bin/python benchmarks/monitors.py [--noise realistic|none] [--hover-steps 3000] [--blocks 5]
                                            [--baseline-rev REV | --baseline DIR] [--json]

The inputs are recorded from a real flight: `benchmarks/autopilot_step.Bench` (the real `Vehicle`
and the SITL plant in memory) aligns, arms, takes off to 2 m and hovers for `--hover-steps`; every
call the vehicle makes to the rotor monitor, the IMU monitor and the commander is recorded. Then,
in alternating blocks of the same run (fair on a shared machine), per sample:

- rotor monitor: `RotorMonitorReference.update` (the readable form) against `RotorMonitor.step`
  (the per-step form; what `RotorWatch` calls) and `RotorMonitor.update` (the verdict built too);
- IMU monitor: `ImuMonitorReference.update` against `ImuMonitor.update`;
- commander: the recorded session (observations at every step, the arm and takeoff requests, GCS
  heartbeats) replayed into a fresh `Commander` on the same parameters, and the random sessions of
  tests/commander/random_flight.py (failsafes, landings, parameter changes); with a baseline
  (`--baseline-rev`: that commit of this repository via `git archive`; `--baseline DIR`: a source
  tree), the baseline's commander, rotor and IMU monitors replay the same inputs alongside, and
  their decisions are checked equal to the current ones (`identical`); the commander is also timed
  with the navigator (shared, not part of this comparison) stubbed out, and the `Observation`
  the vehicle builds per step on its own.

Prints the median µs per sample (per observation for the commander) of each form and the ratios.
Figures, not assertions.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from autopilot.commander.commander import Commander  # noqa: E402
from autopilot.commander.types import Observation  # noqa: E402
from autopilot.estimation.imu_health import ImuMonitor, ImuMonitorReference  # noqa: E402
from autopilot.estimation.rotor_health import RotorMonitor, RotorMonitorReference  # noqa: E402
from autopilot.navigation.navigator import Navigator  # noqa: E402
from autopilot.params.store import ParamStore  # noqa: E402
from quadrotor.airframe import BRESCIANI  # noqa: E402
from tests.commander import random_flight  # noqa: E402

# the modules a baseline tree provides, in import order
BASELINE_MODULES = ["autopilot.commander", "autopilot.commander.types", "autopilot.commander.modes",
                    "autopilot.commander.monitors", "autopilot.commander.failsafes",
                    "autopilot.commander.land_detector", "autopilot.commander.commander",
                    "autopilot.estimation.rotor_health", "autopilot.estimation.imu_health"]


def load_baseline(root: Path) -> dict:
    """The baseline tree's versions of BASELINE_MODULES, imported beside the current ones (the
    rest of the autopilot, e.g. the navigator, is shared)."""
    saved = {n: sys.modules.get(n) for n in BASELINE_MODULES}
    loaded = {}
    try:
        for name in BASELINE_MODULES:
            sys.modules.pop(name, None)
        for name in BASELINE_MODULES:
            rel = Path(*name.split("."))
            package = (root / rel / "__init__.py").exists()
            path = root / rel / "__init__.py" if package else (root / rel).with_suffix(".py")
            spec = importlib.util.spec_from_file_location(
                name, path, submodule_search_locations=[str(root / rel)] if package else None)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
            loaded[name] = module
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module
    return loaded


def record(noise: str, hover_steps: int) -> dict:
    """The monitors' and the commander's inputs over a real flight (module docstring)."""
    from benchmarks.autopilot_step import Bench
    bench = Bench(["--noise", noise], None, False)
    v = bench.vehicle
    rec = {"rotor": [], "imu": [], "commander": []}
    now = v.now_us
    commander = v.commander

    def wrap(obj, name, sink, convert=lambda *a, **k: (a, k)):
        fn = getattr(obj, name)

        def recorded(*a, **k):
            sink.append((now(), name, convert(*a, **k)))
            return fn(*a, **k)
        setattr(obj, name, recorded)

    def obs_fields(obs):
        return ({f.name: getattr(obs, f.name) for f in dataclasses.fields(obs)},), {}
    wrap(commander, "observe", rec["commander"], obs_fields)
    for name in ("arm", "disarm", "takeoff", "land", "set_mode", "gcs_heartbeat", "offboard_setpoint_received"):
        wrap(commander, name, rec["commander"])
    imu_monitor = v.plant.imu_monitor
    imu_update = imu_monitor.update

    def imu(accel_ok, accel, gyro_ok, gyro):
        rec["imu"].append((accel_ok, tuple(accel), gyro_ok, tuple(gyro)))
        return imu_update(accel_ok, accel, gyro_ok, gyro)
    imu_monitor.update = imu
    rotors = v.rotors
    rotor_update = rotors.update

    def rotor(armed, period_s, imu_sample, flown_controls):
        if armed and rotors.monitor is not None and imu_sample is not None:
            omega_max = BRESCIANI.omega_max_rad_s
            rec["rotor"].append(([u * omega_max for u in flown_controls], tuple(imu_sample.gyro_frd_rad_s),
                                 tuple(imu_sample.accel_frd_m_s2)))
        return rotor_update(armed, period_s, imu_sample, flown_controls)
    rotors.update = rotor
    bench.fly()
    for _ in range(hover_steps):
        bench.step()
    rec["params"] = {"MIS_TAKEOFF_ALT": 2.0}
    rec["armed"] = commander.armed
    return rec


def _blocks(forms: dict, blocks: int) -> dict:
    """Median µs per sample of each form: `forms` name -> callable(timings list)."""
    times: dict[str, list[float]] = {name: [] for name in forms}
    for _ in range(blocks):
        for name, run in forms.items():
            run(times[name])
    return {name: statistics.median(t) / 1000 for name, t in times.items()}


def rotor_forms(samples, ref_cls, fast_cls, baseline_cls=None) -> dict:
    hover = (BRESCIANI.hover_omega_rad_s,) * 4
    dt_s = 1.0 / 250.0

    def timed(cls, method):
        def run(out):
            m = cls(BRESCIANI, dt_s)
            m.reset(hover)
            f = getattr(m, method)
            clock = time.perf_counter_ns
            for c, g, a in samples:
                t = clock()
                f(c, g, a)
                out.append(clock() - t)
        return run
    forms = {"reference (RotorMonitorReference.update)": timed(ref_cls, "update"),
             "fast (RotorMonitor.step)": timed(fast_cls, "step"),
             "fast, verdict built (RotorMonitor.update)": timed(fast_cls, "update")}
    if baseline_cls is not None:
        forms["baseline (RotorMonitor.update)"] = timed(baseline_cls, "update")
    return forms


def imu_forms(samples, ref_cls, fast_cls, baseline_cls=None) -> dict:
    def timed(cls):
        def run(out):
            m = cls()
            f = m.update
            clock = time.perf_counter_ns
            for s in samples:
                t = clock()
                f(*s)
                out.append(clock() - t)
        return run
    forms = {"reference (ImuMonitorReference)": timed(ref_cls), "fast (ImuMonitor)": timed(fast_cls)}
    if baseline_cls is not None:
        forms["baseline (ImuMonitor)"] = timed(baseline_cls)
    return forms


def replay(session, commander_cls, observation_cls, params: dict, out: list | None = None) -> list:
    """The recorded session into a fresh commander; returns its trace; `out` gets observe's ns."""
    store = ParamStore(None)
    for k, value in params.items():
        store.set(k, value)
    clock = random_flight.Clock()
    c = commander_cls(clock, store)
    trace = []
    perf = time.perf_counter_ns
    for t_us, name, (args, kwargs) in session:
        clock.t_us = t_us
        if name == "observe":
            obs = observation_cls(**args[0])
            t = perf()
            c.observe(obs)
            if out is not None:
                out.append(perf() - t)
        else:
            r = getattr(c, name)(*args, **kwargs)
            trace.append((t_us, name, None if r is None else r.verdict.name))
        trace.append((c.armed, c.mode.name, c.in_air, sorted(f.name for f in c.failsafes),
                      [n.text for n in c.drain_notices()]))
    return trace


def random_sessions(commander_cls, observation_cls, seeds, out: list | None = None) -> list:
    traces = []
    for seed in seeds:
        store = ParamStore(None)
        clock = random_flight.Clock()
        c = commander_cls(clock, store)
        if out is not None:
            observe = c.observe

            def timed_observe(obs, observe=observe):
                t = time.perf_counter_ns()
                observe(obs)
                out.append(time.perf_counter_ns() - t)
            c.observe = timed_observe
        traces.append(random_flight.play(random_flight.events(seed, 30.0), c, clock,
                                         lambda n, v: store.set(n, v), observation_cls))
    return traces


def _baseline_tree(args, tmp: str) -> Path | None:
    if args.baseline:
        return Path(args.baseline)
    if args.baseline_rev:
        root = Path(tmp) / "baseline"
        root.mkdir()
        archive = subprocess.run(["git", "-C", str(REPO), "archive", args.baseline_rev, "autopilot"],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(root)], input=archive, check=True)
        return root
    return None


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--noise", choices=("none", "realistic"), default="realistic")
    p.add_argument("--hover-steps", type=int, default=3000)
    p.add_argument("--blocks", type=int, default=5, help="alternating blocks per form")
    p.add_argument("--baseline-rev", help="a commit of this repository to compare with (git archive)")
    p.add_argument("--baseline", help="a source tree to compare with")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = _baseline_tree(args, tmp)
        base = load_baseline(root) if root is not None else None
        rec = record(args.noise, args.hover_steps)
    out: dict = {"noise": args.noise, "samples": {k: len(rec[k]) for k in ("rotor", "imu", "commander")},
                 "baseline": args.baseline_rev or args.baseline, "armed": rec["armed"],
                 "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared)"}
    b_rotor = base["autopilot.estimation.rotor_health"].RotorMonitor if base else None
    b_imu = base["autopilot.estimation.imu_health"].ImuMonitor if base else None
    out["rotor_monitor_us"] = _blocks(rotor_forms(rec["rotor"], RotorMonitorReference, RotorMonitor, b_rotor),
                                      args.blocks)
    out["imu_monitor_us"] = _blocks(imu_forms(rec["imu"], ImuMonitorReference, ImuMonitor, b_imu), args.blocks)
    session = rec["commander"]
    forms = {"current": lambda t: replay(session, Commander, Observation, rec["params"], t)}
    seeds = range(4)
    rforms = {"current": lambda t: random_sessions(Commander, Observation, seeds, t)}
    if base:
        b_cmd = base["autopilot.commander.commander"].Commander
        b_obs = base["autopilot.commander.types"].Observation
        forms["baseline"] = lambda t: replay(session, b_cmd, b_obs, rec["params"], t)
        rforms["baseline"] = lambda t: random_sessions(b_cmd, b_obs, seeds, t)
        out["identical"] = {
            "commander (recorded)": replay(session, Commander, Observation, rec["params"])
            == replay(session, b_cmd, b_obs, rec["params"]),
            "commander (random sessions)": random_sessions(Commander, Observation, seeds)
            == random_sessions(b_cmd, b_obs, seeds),
            "rotor monitor": _rotor_verdicts(RotorMonitor, rec["rotor"]) == _rotor_verdicts(b_rotor, rec["rotor"]),
            "imu monitor": _imu_verdicts(ImuMonitor, rec["imu"]) == _imu_verdicts(b_imu, rec["imu"]),
        }
    out["commander_observe_us"] = _blocks(forms, args.blocks)
    out["commander_observe_random_sessions_us"] = _blocks(rforms, max(1, args.blocks // 2))
    # the commander's own work: the navigator (autopilot/navigation, shared by both) stubbed out;
    # timing only (without the navigator the session's decisions differ)
    update = Navigator.update
    Navigator.update = lambda self, mode, obs, armed, in_air: []
    try:
        out["commander_observe_without_navigator_us"] = _blocks(forms, args.blocks)
    finally:
        Navigator.update = update
    observations = [args_[0] for _, name, (args_, _) in session if name == "observe"]
    oforms = {"current": _build(Observation, observations)}
    if base:
        oforms["baseline"] = _build(b_obs, observations)
    out["observation_build_us"] = _blocks(oforms, args.blocks)
    r = out["rotor_monitor_us"]
    ratios = {"rotor monitor reference / fast step": r["reference (RotorMonitorReference.update)"]
              / r["fast (RotorMonitor.step)"]}
    i = out["imu_monitor_us"]
    ratios["imu monitor reference / fast"] = i["reference (ImuMonitorReference)"] / i["fast (ImuMonitor)"]
    if base:
        ratios["rotor monitor baseline / fast step"] = (r["baseline (RotorMonitor.update)"]
                                                        / r["fast (RotorMonitor.step)"])
        ratios["imu monitor baseline / fast"] = i["baseline (ImuMonitor)"] / i["fast (ImuMonitor)"]
        c = out["commander_observe_us"]
        ratios["commander observe baseline / current (recorded)"] = c["baseline"] / c["current"]
        c = out["commander_observe_random_sessions_us"]
        ratios["commander observe baseline / current (random sessions)"] = c["baseline"] / c["current"]
        c = out["commander_observe_without_navigator_us"]
        ratios["commander observe without navigator baseline / current"] = c["baseline"] / c["current"]
        o = out["observation_build_us"]
        ratios["Observation build baseline / current"] = o["baseline"] / o["current"]
        per_step_base = (r["baseline (RotorMonitor.update)"] + i["baseline (ImuMonitor)"] + c["baseline"]
                         + o["baseline"])
        per_step = r["fast (RotorMonitor.step)"] + i["fast (ImuMonitor)"] + c["current"] + o["current"]
        out["monitors_per_step_us"] = {"baseline": per_step_base, "current": per_step}
        ratios["monitors per step (rotor + IMU + commander without navigator + Observation) baseline / current"] = (
            per_step_base / per_step)
    out["ratios"] = ratios
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"monitors on a recorded flight (noise {args.noise}; samples {out['samples']}), {args.blocks} blocks; "
          f"{out['machine']}")
    for key in ("rotor_monitor_us", "imu_monitor_us", "commander_observe_us", "commander_observe_random_sessions_us",
                "commander_observe_without_navigator_us", "observation_build_us", "monitors_per_step_us"):
        if key not in out:
            continue
        print(f"  {key} (medians):")
        for name, value in out[key].items():
            print(f"    {name:44s} {value:7.2f}")
    print("  ratios (medians, same run):")
    for name, value in ratios.items():
        print(f"    {name:60s} {value:5.2f}")
    if "identical" in out:
        print(f"  identical decisions: {out['identical']}")
    return 0


def _build(cls, fields: list[dict]):
    def run(out):
        clock = time.perf_counter_ns
        for f in fields:
            t = clock()
            cls(**f)
            out.append(clock() - t)
    return run


def _rotor_verdicts(cls, samples) -> list:
    m = cls(BRESCIANI, 1.0 / 250.0)
    m.reset((BRESCIANI.hover_omega_rad_s,) * 4)
    return [dataclasses.astuple(m.update(c, g, a)) for c, g, a in samples]


def _imu_verdicts(cls, samples) -> list:
    m = cls()
    return [(h.gyro and h.gyro.value, h.accel and h.accel.value) for h in (m.update(*s) for s in samples)]


if __name__ == "__main__":
    raise SystemExit(main())
