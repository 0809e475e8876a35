"""Feasibility frontier of the default LPV design (docs/lpv_design.md §9).

The product's design (vehicle BRESCIANI, z and psi integrators at scale 5/s, the motor as
prefilter: `DesignOptions()`) on a thrust-gain box built like `SchedulingBox.flight()` (mean rotor
speed [100, 500] rad/s, differentials ±10/±10/±40 rad/s, cc_mean [60, 360] rad/s) with the
Euler-rate bound and the tilt bound varied, against the decay rate alpha of the default region
(disk |z| < 300, cone 45°; margin 1e-3). For each cell: the fast path (block-arrow IPM) and its
certificate check as `synthesize` does them; when the fast path gives up, the reference path
(cvxpy + Clarabel) only with --reference (it is the only path that declares infeasibility);
for a certificate, the independent verification at 250 Hz (`verify`, margin/2, 200 interior
points) and the largest vertex gain norm.

    PYTHONPATH=. .venv/bin/python benchmarks/lpv_frontier.py [--rates 0.5,1,2,3,4] [--alphas 1,2]
        [--tilts 65] [--reference] [--integrator-scale 5] [--budget-s 1500]

One process, one BLAS thread (the fast path sets it); cells are skipped once --budget-s of wall
time has been used.
"""
from __future__ import annotations

import argparse
import math
import time

from autopilot.lpv import synthesis as syn
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.ipm import IpmFailed
from autopilot.lpv.lmi import certificate_margins
from autopilot.lpv.model import LpvModel
from autopilot.lpv.options import DesignOptions
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region
from autopilot.lpv.synthesis import Method, SynthesisInfeasible, synthesize
from autopilot.lpv.verify import verify
from quadrotor.airframe import BRESCIANI

MARGIN = 1e-3
LOOP_HZ = 250.0


def flight_box(rate: float, tilt_deg: float) -> SchedulingBox:
    """`SchedulingBox.flight()` with the Euler-rate and tilt bounds replaced."""
    return SchedulingBox.thrust_gain(f"flight_r{rate:g}_t{tilt_deg:g}", math.radians(tilt_deg), rate,
                                     (100.0, 500.0), (10.0, 10.0, 40.0), (60.0, 360.0))


def fast_only(model, poly, region):
    """The fast path as `synthesize` runs it, without the reference fallback: (result or None, note, s)."""
    posed = syn.pose(model, poly, region, MARGIN)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        x_s, y_s, iters = syn._solve_fast(posed, None, None)
        x_min, lmi = certificate_margins(posed.problem, x_s, y_s)
        if not (x_min >= 1.0 and lmi >= MARGIN):
            raise IpmFailed(f"certificate check failed (min eig X_s {x_min:.3g}, LMI margin {lmi:.3g})")
    except (IpmFailed, ValueError, ArithmeticError) as exc:  # LinAlgError is a ValueError
        return None, str(exc), time.perf_counter() - t0, time.process_time() - c0
    times = (time.perf_counter() - t0, time.process_time() - c0)
    res = syn._expand(posed, x_s, y_s, poly.n_vertices, "IPM", "optimal", times, iters, "")
    return res, "", times[0], times[1]


def check(model, poly, region, res) -> str:
    rep = verify(model, poly, region, res.x_lyap, res.vertex_gains, res.state_scaling, loop_hz=LOOP_HZ,
                 margin=0.5 * res.margin)
    text = (f"verified={rep.verified} |K|max={rep.max_gain_norm:.3g} |eig|max={rep.max_abs_eig:.0f} "
            f"decay={rep.min_decay_rate:.4g} zoh_radius={rep.max_discrete_radius:.4f}")
    if rep.failures:
        text += " failures: " + "; ".join(rep.failures)
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rates", default="0.5,1,2,3,4", help="Euler-rate bounds [rad/s]")
    ap.add_argument("--alphas", default="1,2", help="decay rates alpha [1/s]")
    ap.add_argument("--tilts", default="65", help="tilt bounds [deg]")
    ap.add_argument("--reference", action="store_true", help="run the reference path when the fast path gives up")
    ap.add_argument("--integrator-scale", type=float, default=DesignOptions().integrator_scale_per_s,
                    help="integrator scale of the LMI coordinates [1/s] (a diagnostic; the product's is 5)")
    ap.add_argument("--budget-s", type=float, default=1500.0, help="skip the remaining cells after this wall time")
    args = ap.parse_args()
    rates = [float(v) for v in args.rates.split(",")]
    alphas = [float(v) for v in args.alphas.split(",")]
    tilts = [float(v) for v in args.tilts.split(",")]
    options = DesignOptions(integrator_scale_per_s=args.integrator_scale)
    start = time.perf_counter()
    print(f"default design ({options.describe()}), region {{alpha, |z| < 300, cone 45}}, margin {MARGIN:g},"
          f" verification at {LOOP_HZ:g} Hz", flush=True)
    for tilt in tilts:
        for alpha in alphas:
            for rate in rates:
                label = f"tilt {tilt:g} deg  rate ±{rate:g} rad/s  alpha {alpha:g}:"
                if time.perf_counter() - start > args.budget_s:
                    print(f"{label} skipped (budget)", flush=True)
                    continue
                box = flight_box(rate, tilt)
                model, poly = LpvModel(BRESCIANI, box.parameterisation, options), Polytope(box)
                region = Region(alpha=alpha)
                res, note, wall, cpu = fast_only(model, poly, region)
                if res is not None:
                    print(f"{label} feasible (fast, {res.n_lmi_vertices}/{poly.n_vertices} vertices posed, {res.iterations} it, "
                          f"{wall:.1f} s, CPU {cpu:.1f} s) "
                          f"{check(model, poly, region, res)}", flush=True)
                    continue
                text = f"{label} fast path gave up ({wall:.1f} s, CPU {cpu:.1f} s: {note})"
                if args.reference:
                    t0 = time.perf_counter()
                    try:
                        ref = synthesize(model, poly, region, margin=MARGIN, method=Method.REFERENCE)
                        text += (f"; reference feasible ({time.perf_counter() - t0:.1f} s) "
                                 f"{check(model, poly, region, ref)}")
                    except SynthesisInfeasible as exc:
                        text += f"; reference: infeasible ({time.perf_counter() - t0:.1f} s: {str(exc)[-120:]})"
                print(text, flush=True)
    print(f"total {time.perf_counter() - start:.0f} s", flush=True)


if __name__ == "__main__":
    main()
