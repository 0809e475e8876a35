"""The horizontal position loop's design figures: the inner loop's response measured from the closed
LPV loop, the outer loop's margins on it, the step response, and position holds on the EKF.

    PYTHONPATH=. python benchmarks/position_loop.py [--json] [--seeds 0 1 2] [--hold-s 30]

1. Inner response G(jw) (thesis.position_study.measure_inner_response: roll-setpoint sines on the
   nonlinear plant, truth state) at 14 frequencies 0.2-10 rad/s against the model (12/(s+12))^4.
2. Margins of the loop (autopilot.navigation.loop_design, (L2)) with the parameter defaults, on the
   measured response (log-interpolated between the measured frequencies) and on the model.
3. The linear step response (model): overshoot, 90 % rise and 2 % settling times.
4. Holds (thesis.position_study.fly_hold): realistic sensors, wind (3, 0, 0) m/s with 1 m/s gusts,
   per seed: the estimate about the hold point (the loop's error), the truth about its mean (what
   the vehicle does, the estimate's drift included), the estimate's drift over the hold; and once
   with noiseless sensors.
Figures, not assertions.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numpy as np

from autopilot.lpv.design import load_or_synthesize
from autopilot.navigation.loop_design import inner_model_response, loop_response, margins, step_response
from autopilot.navigation.types import PositionGains
from quadrotor.airframe import BRESCIANI
from thesis.position_study import fly_hold, measure_inner_response
from thesis.sensor_flight import SensorFlightOptions

FREQS_RAD_S = np.array([0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0])
PERIOD_S = 1.0 / 250.0


def interpolated(w: np.ndarray, w_meas: np.ndarray, g_meas: np.ndarray) -> np.ndarray:
    """The measured response between its frequencies: log-magnitude and unwrapped phase linear in
    log-frequency (the model outside the measured range)."""
    lw, lwm = np.log(w), np.log(w_meas)
    mag = np.exp(np.interp(lw, lwm, np.log(np.abs(g_meas))))
    ph = np.interp(lw, lwm, np.unwrap(np.angle(g_meas)))
    out = mag * np.exp(1j * ph)
    outside = (w < w_meas[0]) | (w > w_meas[-1])
    out[outside] = inner_model_response(w[outside])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--hold-s", type=float, default=30.0)
    args = ap.parse_args()
    design = load_or_synthesize(BRESCIANI)
    gains = PositionGains()
    report: dict = {"gains": dataclasses.asdict(gains)}

    t0 = time.perf_counter()
    g_meas = measure_inner_response(design, FREQS_RAD_S)
    g_model = inner_model_response(FREQS_RAD_S)
    report["inner"] = [{"w_rad_s": float(w), "gain": float(abs(g)), "phase_deg": float(np.degrees(np.angle(g))),
                        "model_gain": float(abs(m)), "model_phase_deg": float(np.degrees(np.angle(m)))}
                       for w, g, m in zip(FREQS_RAD_S, g_meas, g_model)]
    report["inner_wall_s"] = time.perf_counter() - t0
    w = np.logspace(-3, 2.5, 20000)
    for name, inner in (("measured", interpolated(w, FREQS_RAD_S, g_meas)), ("model", inner_model_response(w))):
        report[f"margins_{name}"] = dataclasses.asdict(margins(w, loop_response(w, inner, gains, PERIOD_S)))
    t, y = step_response(gains)
    outside = np.where(np.abs(y - 1.0) > 0.02)[0]
    report["step"] = {"overshoot_pct": float((y.max() - 1.0) * 100.0), "rise90_s": float(t[np.argmax(y >= 0.9)]),
                      "settle2_s": float(t[outside[-1]]) if len(outside) else 0.0}
    holds = []
    for seed in args.seeds:
        opts = SensorFlightOptions(seed=seed, wind_ned_m_s=(3.0, 0.0, 0.0), gust_std_m_s=1.0)
        holds.append({"seed": seed, "noise": "realistic", **dataclasses.asdict(fly_hold(design, opts, duration_s=args.hold_s))})
    opts = SensorFlightOptions(noise="none", wind_ned_m_s=(3.0, 0.0, 0.0), gust_std_m_s=1.0)
    holds.append({"seed": 0, "noise": "none", **dataclasses.asdict(fly_hold(design, opts, duration_s=args.hold_s))})
    report["holds"] = holds
    if args.json:
        print(json.dumps(report))
        return 0
    print("inner response G(jw): measured | model (12/(s+12))^4")
    for r in report["inner"]:
        print(f"  w {r['w_rad_s']:5.2f} rad/s  |G| {r['gain']:.4f} {r['phase_deg']:8.2f} deg | "
              f"{r['model_gain']:.4f} {r['model_phase_deg']:8.2f} deg")
    for name in ("measured", "model"):
        m = report[f"margins_{name}"]
        print(f"margins ({name}): phase {m['phase_margin_deg']:.1f} deg at {m['crossover_rad_s']:.2f} rad/s, "
              f"gain {m['gain_margin_db']:.1f} dB, gain reduction {m['gain_reduction_db']:.1f} dB, "
              f"delay {m['delay_margin_s'] * 1e3:.0f} ms, peak sensitivity {m['peak_sensitivity']:.2f}")
    s = report["step"]
    print(f"step (linear, model): overshoot {s['overshoot_pct']:.1f} %, 90 % at {s['rise90_s']:.2f} s, "
          f"within 2 % after {s['settle2_s']:.2f} s")
    print(f"holds ({args.hold_s:g} s, wind 3 m/s + 1 m/s gusts): estimate about the point | truth about its mean | drift")
    for h in holds:
        print(f"  {h['noise']:9s} seed {h['seed']}: RMS {h['est_rms_m']:.3f} m (max {h['est_max_m']:.3f}) | "
              f"RMS {h['truth_rms_m']:.3f} m (max {h['truth_max_m']:.3f}) | {h['drift_m']:.2f} m, tilt max "
              f"{h['tilt_max_deg']:.1f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
