"""Rate-loop benchmark: the real-time loop's timing with the plant running, the lockstep stack's
speed, and the timing margin of the verified design (docs/timing.md).

    .venv/bin/python benchmarks/rate_loop.py [--only rt250,rt1k,lockstep,margin] [--repeats 3]
                                             [--rt250-s 60] [--rt1k-s 20] [--lockstep-s 10]
                                             [--json-out FILE]

rt250 / rt1k: `lpv-sitl --mode realtime` (1 kHz physics) + `lpv-autopilot --realtime` at 250 Hz /
1 kHz (SCHED_FIFO 50 where granted), armed and hovering; wire figures from the kernel-timestamped
tap of `gcs_scripts/rate_loop_timing.py`, inside figures from the autopilot's `TIMING` summary.
Goals: 250 Hz |jitter| p99 <= 200 us, max <= 1 ms, zero overruns over 60 s; 1 kHz p99 <= 300 us.
lockstep: plant + autopilot over UDP, 1 kHz physics, 250 Hz control, --speed max, armed;
goal >= 20x real time. Medians over the repeats (rt250 runs once: it is the 60 s measurement).
margin: `min_stable_loop_hz` of the verified gains and in-process flights (`sitl.simulate`) at
rates around it. The machine is shared (2 cores, other engineers' tests): figures vary with load.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from gcs_scripts.rate_loop_timing import build_parser as timing_parser  # noqa: E402
from gcs_scripts.rate_loop_timing import measure  # noqa: E402

KEYS = ("rate_hz", "period_p50_us", "jitter_p99_us", "jitter_max_us", "overruns", "compute_p99_us")


def run_stack(rate: int, duration: float, lockstep: bool, repeats: int) -> dict:
    runs = []
    for _ in range(repeats):
        argv = ["--rate", str(rate), "--duration", str(duration)] + (["--lockstep"] if lockstep else [])
        runs.append(measure(timing_parser().parse_args(argv)))
    keys = KEYS + (("realtime_factor",) if lockstep else ())
    med = {k: statistics.median(float(r[k]) for r in runs) for k in keys}
    inside = {k: statistics.median(float(r["inside"].get(k, 0.0)) for r in runs)
              for k in ("jitter_p50_us", "jitter_p99_us", "jitter_max_us", "lateness_p99_us", "compute_p50_us",
                        "compute_p99_us", "compute_max_us", "missed_slots")}
    return {"median": med, "inside_median": inside, "repeats": repeats, "duration_s": duration,
            "load_avg": [r["machine"] for r in runs], "runs": runs}


# ---- timing margin --------------------------------------------------------------------------
def margin(rates_factor=(None, 2.0, 1.0, 0.7, 0.5, 0.35, 0.25)) -> dict:
    from autopilot.control.factory import make_controller
    from autopilot.control.interface import AttitudeAltitudeSetpoint
    from autopilot.control.limits import ReferenceLimits
    from autopilot.lpv.design import load_or_synthesize
    from autopilot.lpv.verify import min_stable_loop_hz
    from quadrotor.airframe import BRESCIANI
    from sitl.initial import InitialCondition
    from sitl.plant import Plant
    from sitl.simulate import simulate

    design = load_or_synthesize(BRESCIANI)
    f_min = min_stable_loop_hz(design.model, design.polytope, design.vertex_gains)
    a = math.pi / 4

    def scenario1(t):  # thesis scenario 1 around 3 m
        s = a * math.sin(math.pi * t / 5)
        return AttitudeAltitudeSetpoint(s, s, s, 3.0 + 2.0 * math.sin(math.pi * t / 5))

    hover = AttitudeAltitudeSetpoint(0.0, 0.0, 0.0, 3.0)
    cases = {
        "scenario1": (BRESCIANI, InitialCondition(d_m=-3.0), scenario1, 10.0),
        # plant 15 % heavier than the model, starting tilted and rolling (the reference starts at the state)
        "mismatch": (BRESCIANI.replace(mass_kg=1.15), InitialCondition(d_m=-3.0, phi_rad=0.3, theta_rad=-0.2,
                                                                        p_rad_s=0.5), hover, 6.0),
    }
    rows = []
    for factor in rates_factor:
        rate = 250.0 if factor is None else float(max(5, round(factor * f_min)))
        k = max(1, round(1000.0 / rate))
        for name, (plant_params, init, sp, dur) in cases.items():
            plant = Plant("rigid", vehicle=plant_params, initial=init, physics_hz=rate * k)
            ctrl = make_controller(1, design, BRESCIANI, ReferenceLimits(), rate)
            row = {"case": name, "rate_hz": rate, "rate_over_min": rate / f_min}
            try:
                log = simulate(plant, ctrl, sp, dur, rate)
                err = np.abs(log.euler_rad[:, :2] - log.x_ref[:, [3, 5]])
                tail = log.time_s >= log.time_s[0] + dur / 2
                row.update(att_err_max_deg=float(np.degrees(err.max())),
                           att_err_rms_deg=float(np.degrees(np.sqrt((err ** 2).mean()))),
                           att_err_2nd_half_max_deg=float(np.degrees(err[tail].max())),
                           alt_err_max_m=float(np.abs(log.altitude_m - log.x_ref[:, 1]).max()),
                           rotor_saturated=float((log.rotor_omega_cmd_rad_s >= BRESCIANI.omega_max_rad_s - 1e-6).mean()),
                           rho_outside=float(log.rho_outside_box.mean()), diverged=bool(err[tail].max() > 1.0))
            except (ValueError, FloatingPointError) as exc:
                row.update(diverged=True, error=str(exc)[:80])
            rows.append(row)
    return {"min_stable_loop_hz": f_min, "flights": rows}


def print_stack(name: str, r: dict) -> None:
    m, i = r["median"], r["inside_median"]
    extra = f", realtime_factor {m['realtime_factor']:.2f}x" if "realtime_factor" in m else ""
    print(f"{name}: median of {r['repeats']} x {r['duration_s']:g} s: rate {m['rate_hz']:.2f} Hz, period p50 "
          f"{m['period_p50_us']:.1f} us, wire |jitter| p99 {m['jitter_p99_us']:.0f} us max {m['jitter_max_us']:.0f} us; "
          f"inside |jitter| p50/p99/max {i['jitter_p50_us']:.1f}/{i['jitter_p99_us']:.0f}/{i['jitter_max_us']:.0f} us, "
          f"compute p50/p99/max {i['compute_p50_us']:.0f}/{i['compute_p99_us']:.0f}/{i['compute_max_us']:.0f} us, "
          f"overruns {m['overruns']:.0f} (missed slots {i['missed_slots']:.0f}){extra}; {r['load_avg']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="margin,rt1k,lockstep,rt250")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rt250-s", type=float, default=60.0)
    ap.add_argument("--rt1k-s", type=float, default=20.0)
    ap.add_argument("--lockstep-s", type=float, default=10.0)
    ap.add_argument("--json-out", type=Path, default=None)
    args = ap.parse_args()
    only = set(args.only.split(","))
    out: dict = {"cores": os.cpu_count()}
    if "margin" in only:
        out["margin"] = m = margin()
        print(f"timing margin: min_stable_loop_hz (every vertex ZOH closed loop stable) = {m['min_stable_loop_hz']:.1f} Hz")
        for r in m["flights"]:
            print("  " + ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()))
    if "rt1k" in only:
        out["rt1k"] = r = run_stack(1000, args.rt1k_s, False, args.repeats)
        print_stack("realtime 1 kHz", r)
    if "lockstep" in only:
        out["lockstep"] = r = run_stack(250, args.lockstep_s, True, args.repeats)
        print_stack("lockstep 250 Hz control / 1 kHz physics", r)
    if "rt250" in only:
        out["rt250"] = r = run_stack(250, args.rt250_s, False, 1)
        print_stack("realtime 250 Hz", r)
    if args.json_out:
        args.json_out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
