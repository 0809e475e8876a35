"""Median time of one control step per scheme, compiled and plain-float, and of `schedule.feedback` alone.

    .venv/bin/python benchmarks/control_step.py [--steps 4000] [--blocks 4] [--evict-kb 0] [--json]
    .venv/bin/python benchmarks/control_step.py --in-vehicle [--steps 3000] [--json]

The controllers fly thesis scenario 1's reference (trajectory mode) and a fixed setpoint (the
flight's mode) on a frozen hover state (the step's cost does not depend on the plant); the
certified default LMI design (autopilot.lpv.design, cached). Each scheme is timed on both of its
paths, the compiled one (`make_controller(..., fast=True)`, the default) and the plain-float
reference (`fast=False`), in alternating blocks of the same run, so their ratio is fair on a
shared machine. Trajectory mode includes the trajectory's own evaluation (Python, ~8 µs). `--evict-kb N` reads N kB of other memory before every step, as the rest of the
autopilot's step does between two control steps (the 229 kB of vertex gains then come from a
slower cache). Prints median and 90th percentile in µs. Figures, not assertions.

`--in-vehicle`: the control period inside the whole autopilot step instead (`benchmarks.autopilot_step.Bench`,
the real Vehicle with in-memory transports, no ground truth, no noise): medians of `ControlStep.run`
(setpoint composition, horizontal loop, controller, rotor commands), of the controller's `step`
alone, and of `Navigator.update`, `--steps` steps in each of three flights: hovering in AUTO LOITER
after a MAV_CMD_NAV_TAKEOFF (`Bench.fly`), flying a DO_REPOSITION goto (a moving setpoint with a
heading ramp), and the AUTO TAKEOFF climb itself (its first 300 steps). Each timed method carries
a ~0.2 µs wrapper.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from autopilot.control.factory import make_controller
from autopilot.control.interface import AttitudeAltitudeSetpoint
from quadrotor.state import VehicleState
from autopilot.control.limits import ReferenceLimits
from autopilot.lpv.design import load_or_synthesize
from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from thesis.scenario import thesis_scenario


def _state(k: int, dt_s: float) -> VehicleState:
    ph, th, ps = 0.1 * np.sin(0.01 * k), -0.1 * np.cos(0.01 * k), 0.2
    return VehicleState(time_us=int(round(k * dt_s * 1e6)), q_ned_frd=frames.quat_from_euler_zyx(ph, th, ps),
                        omega_frd_rad_s=np.array([0.05, -0.03, 0.02]), pos_ned_m=np.array([0.0, 0.0, -10.0]),
                        vel_ned_m_s=np.array([0.0, 0.0, 0.1]))


def _quantiles_us(samples: list[float]) -> dict:
    s = sorted(samples)
    return {"median_us": 1e6 * statistics.median(s), "p90_us": 1e6 * s[int(0.9 * (len(s) - 1))]}


def _in_vehicle(steps: int) -> dict:
    """Medians [µs] of the control period's parts in the autopilot's step, per flight (docstring)."""
    import collections
    import math
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pymavlink.dialects.v20 import common as mavlink

    from benchmarks.autopilot_step import Bench, timed_method

    out = {}
    for flight in ("hover", "goto", "takeoff"):
        bench = Bench(["--noise", "none", "--no-ground-truth"], None, False)
        v = bench.vehicle
        times: dict[str, list[int]] = collections.defaultdict(list)

        def wrap(obj, name, label):
            if timed_method(obj, name, times[label].append) is None:
                raise AttributeError(f"{type(obj).__name__}.{name} cannot be timed")

        def timers():
            wrap(v.control, "run", "ControlStep.run")
            wrap(v.control.controller, "step", "controller.step")
            wrap(v.commander.navigator, "update", "Navigator.update")

        if flight == "takeoff":
            for _ in range(250 * 3):
                bench.step()
            for _ in range(60):
                bench.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                for _ in range(50):
                    bench.step()
                if v.commander.armed:
                    break
            timers()
            bench.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
            for _ in range(300):
                bench.step()
            for k in times:
                times[k] = times[k][-299:]  # the steps after the command's
        else:
            bench.fly()
            for _ in range(200):
                bench.step()
            if flight == "goto":
                v.commander.reposition((120.0, 70.0, -6.0), None, 0.5)
            timers()
            for _ in range(steps):
                bench.step()
        out[flight] = {k: statistics.median(x) / 1000 for k, x in times.items()}
        out[flight]["mode"] = v.commander.mode.name
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=None, help="steps per block (4000; --in-vehicle: per flight, 3000)")
    p.add_argument("--blocks", type=int, default=4, help="alternating blocks per path")
    p.add_argument("--evict-kb", type=int, default=0, help="kB of other memory read before each step")
    p.add_argument("--in-vehicle", action="store_true",
                   help="ControlStep.run, the controller step and Navigator.update inside the autopilot's step")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    if args.in_vehicle:
        res = _in_vehicle(args.steps or 3000)
        if args.json:
            print(json.dumps(res))
            return 0
        print("control period inside the autopilot step (medians, µs)")
        for flight, parts in res.items():
            print(f"  {flight:8s} ({parts.pop('mode')}): " + ", ".join(f"{k} {t:.1f}" for k, t in parts.items()))
        return 0
    args.steps = args.steps or 4000
    design = load_or_synthesize(BRESCIANI)
    loop_hz = 250.0
    dt = 1.0 / loop_hz
    states = [_state(k, dt) for k in range(args.steps)]
    sp = AttitudeAltitudeSetpoint(altitude_m=10.0, psi_rad=0.2)
    other = np.ones(max(1, args.evict_kb * 128))
    evict = args.evict_kb > 0
    paths = [(scheme, fast) for scheme in (1, 2, 3) for fast in (True, False)]
    samples: dict[str, list[float]] = {}
    names: dict[str, str] = {}
    for _ in range(args.blocks):
        for mode in ("trajectory", "setpoint"):
            for scheme, fast in paths:
                key = f"scheme {scheme} {'compiled' if fast else 'plain'}, {mode}"
                traj = thesis_scenario(1).trajectory() if mode == "trajectory" else None
                c = make_controller(scheme, design, BRESCIANI, ReferenceLimits(), loop_hz, trajectory=traj, fast=fast)
                names[key] = c.name
                c.reset(states[0], sp)
                times = samples.setdefault(key, [])
                clock = time.perf_counter
                for k, st in enumerate(states):
                    if evict:
                        other.sum()
                    t0 = clock()
                    c.step(st, sp)
                    t1 = clock()
                    if k >= 100:
                        times.append(t1 - t0)
    out = {"steps_per_block": args.steps, "blocks": args.blocks, "evict_kb": args.evict_kb,
           "region": design.region.describe(), "paths": {k: _quantiles_us(v) for k, v in samples.items()}}
    ratios = out["plain_over_compiled"] = {}
    for scheme in (1, 2, 3):
        for mode in ("trajectory", "setpoint"):
            plain = out["paths"][f"scheme {scheme} plain, {mode}"]["median_us"]
            ratios[f"scheme {scheme}, {mode}"] = plain / out["paths"][f"scheme {scheme} compiled, {mode}"]["median_us"]
    sched = design.new_schedule()
    rng = np.random.default_rng(0)
    lo, hi = sched.polytope.lower, sched.polytope.upper
    rhos = lo + (hi - lo) * rng.random((args.steps, lo.size))
    e = rng.standard_normal(sched.n_x)
    times = []
    for rho in rhos:
        t0 = time.perf_counter()
        sched.feedback(rho, e)
        times.append(time.perf_counter() - t0)
    out["schedule_feedback_numpy"] = _quantiles_us(times)
    out["vertices"] = sched.polytope.n_vertices
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"control step, {args.blocks} x {args.steps} steps per path, {out['region']}, "
          f"evict {args.evict_kb} kB; median / p90 [µs]")
    for key, q in out["paths"].items():
        print(f"  {key:34s} ({names[key]}): {q['median_us']:7.1f} / {q['p90_us']:7.1f}")
    for key, r in ratios.items():
        print(f"  plain / compiled (medians), {key}: {r:.2f}")
    q = out["schedule_feedback_numpy"]
    print(f"  schedule.feedback alone, numpy ({out['vertices']} vertices): {q['median_us']:7.1f} / {q['p90_us']:7.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
