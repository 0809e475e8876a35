"""Synthesis and gain-schedule figures (issue 2).

Prints, for the default region on the thesis box:
  * LMI solve time for 16, 64 and 256 vertices (the 16/64 cases pose the LMIs on the first
    16/64 vertices without symmetry, as the naive baseline did; 256 is the product path, exact
    symmetry reduction to 64 orbit representatives), median of --repeat runs;
  * per-call time of K(rho) and of K(rho) + the feedback law w = K(rho) e (median over 20k calls).

    .venv/bin/python benchmarks/synthesis.py [--repeat N] [--skip-small]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.model import LpvModel
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region
from autopilot.lpv.schedule import GainSchedule
from autopilot.lpv.synthesis import synthesize
from quadrotor.airframe import BRESCIANI


def solve_times(model, poly, region, subset, repeat, **kw):
    out = []
    for _ in range(repeat):
        res = synthesize(model, poly, region, vertex_subset=subset, **kw)
        out.append(res.solve_s)
    return out, res


def per_call_us(fn, n=20000):
    for _ in range(1000):
        fn()
    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n // 5):
            fn()
        samples.append((time.perf_counter() - t0) / (n // 5) * 1e6)
    return statistics.median(samples)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-small", action="store_true", help="only the 256-vertex product path")
    args = ap.parse_args()
    model, poly, region = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis()), Region()
    print(f"{region.describe()} over box 'thesis'")
    print(f"{'vertices':>9} {'posed':>6} {'median solve s':>15} {'runs':>20}")
    if not args.skip_small:
        for n in (16, 64):
            times, _ = solve_times(model, poly, region, np.arange(n), args.repeat)
            print(f"{n:>9} {n:>6} {statistics.median(times):>15.2f} {str([round(t, 1) for t in times]):>20}")
    times, res = solve_times(model, poly, region, None, args.repeat)
    print(f"{256:>9} {res.n_lmi_vertices:>6} {statistics.median(times):>15.2f} {str([round(t, 1) for t in times]):>20}"
          f"  symmetries={','.join(res.symmetries)}")

    sched = GainSchedule(poly, res.vertex_gains)
    rho = 0.5 * (poly.lower + poly.upper) + 0.1 * (poly.upper - poly.lower)
    e = np.linspace(-1, 1, 12)
    k_us = per_call_us(lambda: sched.gain(rho))
    fb_us = per_call_us(lambda: sched.feedback(rho, e))
    print(f"K(rho): {k_us:.1f} us/call   K(rho) + feedback w = K e: {fb_us:.1f} us/call")


if __name__ == "__main__":
    main()
