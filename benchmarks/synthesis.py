"""Synthesis and gain-schedule figures: the reference path and the fast path side by side.

Prints, for the default region on the thesis box (medians of --repeat runs, both paths in the
same run so that their ratio is meaningful on a shared machine):
  * LMI solve time of the reference path (cvxpy + Clarabel) and of the fast path (block-arrow
    IPM) for 16 and 64 vertices (the LMIs posed on the first 16/64 vertices without symmetry, as
    the naive baseline did) and 256 vertices (the product path: exact symmetry reduction to 64
    orbit representatives), with each answer checked: the posed certificate (X_s >= I, every
    LMI <= -margin I) and, at 256 vertices, the independent verification (verify.py);
  * a region change (alpha 1 -> 1.5) solved cold and warm-started from the packaged design;
  * an infeasible region: the fast path giving up plus the reference's certificate, against the
    reference alone;
  * the product's default design (box flight, 512 vertices, 128 orbit representatives, 14 states:
    z and psi integrators, the motor as prefilter) cold with the fast path (and the reference
    path with --reference-512, ~2 min);
  * per-call time of K(rho) and of K(rho) + the feedback law w = K(rho) e (median over 20k calls).

    PYTHONPATH=. .venv/bin/python benchmarks/synthesis.py [--repeat N] [--skip-small] [--skip-infeasible]
        [--reference-512]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.design import PACKAGED_CACHE_DIR, find_warm_start
from autopilot.lpv.lmi import certificate_margins
from autopilot.lpv.model import LpvModel
from autopilot.lpv.options import DesignOptions
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region
from autopilot.lpv.schedule import GainSchedule
from autopilot.lpv.synthesis import Method, SynthesisInfeasible, pose, synthesize
from autopilot.lpv.verify import verify
from quadrotor.airframe import BRESCIANI


def solve_times(model, poly, region, subset, repeat, **kw):
    out, cpu = [], []
    for _ in range(repeat):
        res = synthesize(model, poly, region, vertex_subset=subset, **kw)
        out.append(res.solve_s)
        cpu.append(res.solve_cpu_s)
    return out, statistics.median(cpu), res


def check(model, poly, region, subset, res) -> str:
    """The posed certificate, and the independent verification when every vertex has gains."""
    posed = pose(model, poly, region, res.margin, vertex_subset=subset)
    s = np.diag(res.state_scaling)
    idx = posed.posed
    x_min, lmi = certificate_margins(posed.problem, s @ res.x_lyap @ s, res.vertex_y[idx] @ s)
    text = f"X_s>={x_min:.3g} LMI<=-{lmi:.2g}"
    if subset is None:
        rep = verify(model, poly, region, res.x_lyap, res.vertex_gains, res.state_scaling, loop_hz=250.0,
                     margin=0.5 * res.margin)
        text += f" verified={rep.verified} |K|max={rep.max_gain_norm:.0f} |eig|max={rep.max_abs_eig:.0f}"
    return text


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
    ap.add_argument("--skip-infeasible", action="store_true", help="skip the infeasible-region case")
    ap.add_argument("--reference-512", action="store_true", help="also solve the 512-vertex default with the reference path")
    args = ap.parse_args()
    model, poly, region = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis()), Region()
    print(f"{region.describe()} over box 'thesis', margin 1e-3, medians of {args.repeat}")
    print(f"{'vertices':>8} {'posed':>5} {'reference s':>11} {'fast s':>7} {'ratio':>6} {'iters':>5}  checks (reference | fast)")
    cases = ([(16, np.arange(16)), (64, np.arange(64))] if not args.skip_small else []) + [(256, None)]
    for n_v, subset in cases:
        t_ref, c_ref, r_ref = solve_times(model, poly, region, subset, args.repeat, method=Method.REFERENCE)
        t_fast, c_fast, r_fast = solve_times(model, poly, region, subset, args.repeat)
        m_ref, m_fast = statistics.median(t_ref), statistics.median(t_fast)
        print(f"{n_v:>8} {r_fast.n_lmi_vertices:>5} {m_ref:>11.2f} {m_fast:>7.2f} {m_ref / m_fast:>5.1f}x {r_fast.iterations:>5}  "
              f"{check(model, poly, region, subset, r_ref)} | {check(model, poly, region, subset, r_fast)}"
              + (f"  [fast path fell back: {r_fast.note}]" if r_fast.note else ""))
        print(f"{'':>8} runs: reference {[round(t, 1) for t in t_ref]}, fast {[round(t, 2) for t in t_fast]};"
              f" median CPU s: reference {c_ref:.1f}, fast {c_fast:.2f}")
    res = r_fast

    new_region = Region(alpha=1.5)
    shapes = {"x_lyap": (12, 12), "vertex_gains": (256, 4, 12), "state_scaling": (12,)}
    warm, path = find_warm_start(BRESCIANI, SchedulingBox.thesis(), new_region, 1e-3, (PACKAGED_CACHE_DIR,), shapes,
                                 DesignOptions.thesis())
    t_cold, c_cold, r_cold = solve_times(model, poly, new_region, None, args.repeat)
    t_warm, c_warm, r_warm = solve_times(model, poly, new_region, None, args.repeat, warm_start=warm)
    print(f"region change to {new_region.describe()} (256 vertices, fast path):")
    print(f"  cold {statistics.median(t_cold):.2f} s, CPU {c_cold:.2f} s ({r_cold.iterations} it; {check(model, poly, new_region, None, r_cold)})")
    print(f"  warm {statistics.median(t_warm):.2f} s, CPU {c_warm:.2f} s ({r_warm.iterations} it; {check(model, poly, new_region, None, r_warm)})"
          f"  from {path.rsplit('/', 1)[-1]}")

    if not args.skip_infeasible:
        bad = Region(alpha=20.0, disk_r=60.0, disk_q=80.0, cone_deg=45.0)
        for label, method in (("fast path, then reference", Method.FAST), ("reference alone", Method.REFERENCE)):
            t0 = time.perf_counter()
            try:
                synthesize(model, poly, bad, method=method)
                outcome = "solved?!"
            except SynthesisInfeasible as exc:
                outcome = "infeasible (" + str(exc).rsplit("(", 1)[-1]
            print(f"infeasible {bad.describe()}, {label}: {time.perf_counter() - t0:.1f} s -> {outcome}")

    box512 = SchedulingBox.flight()
    model512, poly512 = LpvModel(BRESCIANI, box512.parameterisation, DesignOptions()), Polytope(box512)
    t512, c512, r512 = solve_times(model512, poly512, region, None, args.repeat)
    print(f"default design (box flight, {poly512.n_vertices} vertices, {r512.n_lmi_vertices} posed, n = {model512.n_aug}),"
          f" fast path cold: {statistics.median(t512):.2f} s, CPU {c512:.2f} s ({r512.iterations} it; "
          f"{check(model512, poly512, region, None, r512)}); runs {[round(t, 2) for t in t512]}")
    if args.reference_512:
        tr, cr, rr = solve_times(model512, poly512, region, None, 1, method=Method.REFERENCE)
        print(f"  reference path: {tr[0]:.1f} s, CPU {cr:.1f} s ({check(model512, poly512, region, None, rr)})")

    for label, p, g in (("256 vertices, 12 states", poly, res.vertex_gains), ("512 vertices, 14 states", poly512,
                                                                             r512.vertex_gains)):
        sched = GainSchedule(p, g)
        rho = 0.5 * (p.lower + p.upper) + 0.1 * (p.upper - p.lower)
        e = np.linspace(-1, 1, g.shape[2])
        k_us = per_call_us(lambda: sched.gain(rho))
        fb_us = per_call_us(lambda: sched.feedback(rho, e))
        print(f"{label}: K(rho) {k_us:.1f} us/call   K(rho) + feedback w = K e: {fb_us:.1f} us/call")


if __name__ == "__main__":
    main()
