"""Median time of one control step per scheme, and of `schedule.feedback` alone.

    .venv/bin/python benchmarks/control_step.py [--steps 4000]

The controllers fly thesis scenario 1's reference on a frozen hover state (the step's cost does
not depend on the plant); the certified default LMI design (autopilot.lpv.design, cached).
Prints median and 90th percentile in µs. Figures, not assertions.
"""
from __future__ import annotations

import argparse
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


def _median_us(samples: list[float]) -> tuple[float, float]:
    s = sorted(samples)
    return 1e6 * statistics.median(s), 1e6 * s[int(0.9 * (len(s) - 1))]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=4000)
    args = p.parse_args(argv)
    design = load_or_synthesize(BRESCIANI)
    loop_hz = 250.0
    dt = 1.0 / loop_hz
    states = [_state(k, dt) for k in range(args.steps)]
    sp = AttitudeAltitudeSetpoint(altitude_m=10.0)
    print(f"control step, {args.steps} steps, {design.region.describe()}; median / p90 [µs]")
    for scheme in (1, 2, 3):
        c = make_controller(scheme, design, BRESCIANI, ReferenceLimits(), loop_hz,
                            trajectory=thesis_scenario(1).trajectory())
        c.reset(states[0], sp)
        times = []
        clock = time.perf_counter
        for st in states:
            t0 = clock()
            c.step(st, sp)
            times.append(clock() - t0)
        med, p90 = _median_us(times[100:])
        print(f"  scheme {scheme} ({c.name}): {med:7.1f} / {p90:7.1f}")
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
    med, p90 = _median_us(times)
    print(f"  schedule.feedback alone ({sched.polytope.n_vertices} vertices): {med:7.1f} / {p90:7.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
