"""The EKF flying the thesis scenarios: estimate-vs-truth RMS and the estimator's step time.

    python benchmarks/estimation.py [--json] [--seed 0] [--figures DIR] [--no-compile-time]
    python benchmarks/estimation.py --per-sample [--steps 4000] [--rounds 5] [--json]

Per thesis scenario 1-3 (thesis/scenarios), flown in process (lockstep by construction) with the
`realistic` sensor preset, wind 3,1,0 m/s with 1 m/s gusts, scheme 1 with the default gains
flying on the EKF estimate (thesis.sensor_flight.fly_on_ekf, samples through the HIL codec):

- att_rms_deg: roll/pitch error (angle between estimated and true body z axes), RMS
- yaw_rms_deg, alt_rms_m, vz_rms_m_s: RMS of the yaw, height and vertical-velocity errors
- step_us_median: median wall time of one estimator step (`Ekf.on_imu`, output predictor included)
- alt_true_min_m / alt_true_max_m: the flown altitude (the flight stayed stable)

plus scenario 1 again with no GPS from 5 to 15 s (`scenario1_gps_outage_5_15s`),
and, in fresh processes, the numba start-up: `numba_cold_s` (compiling with an empty cache) and
`numba_cached_s` (loading the cache; what a process pays after the first). Figures, not assertions.
`--figures DIR` writes one PNG per scenario of the estimate against the truth.

`--per-sample`: the estimator's cost per lockstep sample as the vehicle pays it. The inputs of
the real `Vehicle` (benchmarks/autopilot_step.py's `Bench`: realistic sensor noise, aligned,
armed, hovering at 2 m, then `--steps` more samples) are recorded once, then replayed `--rounds`
times into fresh filters, timing `Ekf.on_imu` and `Ekf.health()` (the vehicle calls it once per
new sample) per IMU sample over the hover part: medians for the fused one-call path
(`ekf_fast.sample_step`) and, alternating in the same run, the shell on the same kernels
(`_fused = False`, the path before it), with their ratio. The two runs' outputs are checked equal.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from autopilot.lpv.design import load_or_synthesize
from quadrotor import frames
from quadrotor.airframe import BRESCIANI
from thesis.scenario import thesis_scenario
from thesis.sensor_flight import SensorFlightOptions, SensorRunResult, fly_on_ekf

TARGETS = {"att_rms_deg": 0.3, "yaw_rms_deg": 1.0, "alt_rms_m": 0.05, "vz_rms_m_s": 0.05, "step_us_median": 40.0}
_WARM = "import time; t = time.perf_counter(); from autopilot.estimation import ekf_fast; ekf_fast.warm_up(); print(time.perf_counter() - t)"


def _start_up_s(cache_dir: str | None) -> float:
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", _WARM], env=env, capture_output=True, text=True, timeout=300, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def numba_start_up() -> dict[str, float]:
    """Cold compile (empty cache dir) and cached load of the EKF kernels, each in a new process."""
    with tempfile.TemporaryDirectory() as d:
        cold = _start_up_s(d)
        cached = _start_up_s(d)
    return {"numba_cold_s": round(cold, 3), "numba_cached_s": round(cached, 3)}


def plot(result: SensorRunResult, path: Path, note: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e = result.estimate
    t = e.time_s - e.time_s[0]
    eul_t = np.degrees([frames.euler_zyx_from_quat(q) for q in e.q_true])
    eul_e = np.degrees([frames.euler_zyx_from_quat(q) for q in e.q_est])
    err = (eul_e - eul_t + 180.0) % 360.0 - 180.0
    fig, axes = plt.subplots(5, 2, figsize=(11, 11), dpi=80, sharex=True)
    rows = [("roll [deg]", eul_t[:, 0], eul_e[:, 0], err[:, 0]), ("pitch [deg]", eul_t[:, 1], eul_e[:, 1], err[:, 1]),
            ("yaw [deg]", eul_t[:, 2], eul_e[:, 2], err[:, 2]),
            ("altitude [m]", -e.pos_true_ned_m[:, 2], -e.pos_est_ned_m[:, 2], e.pos_true_ned_m[:, 2] - e.pos_est_ned_m[:, 2]),
            ("vz [m/s]", e.vel_true_ned_m_s[:, 2], e.vel_est_ned_m_s[:, 2], e.vel_est_ned_m_s[:, 2] - e.vel_true_ned_m_s[:, 2])]
    for i, (name, truth, est, d) in enumerate(rows):
        axes[i, 0].plot(t, truth, "k", lw=1.0, label="truth")
        axes[i, 0].plot(t, est, "C1--", lw=1.0, label="EKF")
        axes[i, 0].set_ylabel(name)
        axes[i, 1].plot(t, d, "C3", lw=0.8)
        axes[i, 1].set_ylabel("error")
        axes[i, 0].grid(True, alpha=0.3)
        axes[i, 1].grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    m = result.metrics
    fig.suptitle(f"{result.scenario.name}{note}: EKF estimate vs truth (realistic sensors, wind 3,1,0 m/s, gusts 1 m/s); "
                 f"tilt {m.att_rms_deg:.2f}°, yaw {m.yaw_rms_deg:.2f}°, alt {100 * m.alt_rms_m:.1f} cm RMS", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def run(seed: int, figures: Path | None) -> dict:
    design = load_or_synthesize(BRESCIANI)
    options = SensorFlightOptions(noise="realistic", seed=seed, wind_ned_m_s=(3.0, 1.0, 0.0), gust_std_m_s=1.0)
    out = {}
    runs = [(f"scenario{n}", n, options) for n in (1, 2, 3)]
    runs.append(("scenario1_gps_outage_5_15s", 1, dataclasses.replace(options, gps_outages=((5.0, 15.0),))))
    for key, n, opts in runs:
        r = fly_on_ekf(thesis_scenario(n), 1, design, opts)
        m = r.metrics
        alt = r.log.altitude_m
        out[key] = {
            "att_rms_deg": round(m.att_rms_deg, 4), "yaw_rms_deg": round(m.yaw_rms_deg, 4),
            "alt_rms_m": round(m.alt_rms_m, 4), "vz_rms_m_s": round(m.vz_rms_m_s, 4),
            "step_us_median": round(m.step_us_median, 2), "rejected_samples": int(r.estimate.rejected),
            "alt_true_min_m": round(float(alt.min()), 3), "alt_true_max_m": round(float(alt.max()), 3),
        }
        if figures is not None:
            plot(r, figures / f"estimation_{key}.png", ", no GPS 5-15 s" if opts.gps_outages else "")
    return out


def record_vehicle_inputs(steps: int) -> tuple:
    """(EkfConfig, [("imu" | "gps", sample), ...], index of the first hover event) of a `Bench` flight."""
    if str(Path(__file__).resolve().parents[1]) not in sys.path:
        sys.path.append(str(Path(__file__).resolve().parents[1]))  # after PYTHONPATH: that checkout's code wins
    from benchmarks.autopilot_step import Bench

    bench = Bench(["--noise", "realistic", "--no-ground-truth"], None, False)
    est = bench.vehicle.plant.estimator
    events: list = []
    on_imu, on_gps = est.on_imu, est.on_gps
    est.on_imu = lambda s: (events.append(("imu", s)), on_imu(s))[1]
    est.on_gps = lambda s: (events.append(("gps", s)), on_gps(s))[1]
    bench.fly()
    first = len(events)
    for _ in range(steps):
        bench.step()
    return est.config, events, first


def _replay(config, events: list, first: int, fused: bool) -> tuple[list[int], list[int], tuple]:
    from autopilot.estimation.ekf import Ekf

    ekf = Ekf(config)
    if hasattr(ekf, "_fused"):
        ekf._fused = fused
    clock = time.perf_counter_ns
    imu_ns, health_ns = [], []
    for k, (kind, sample) in enumerate(events):
        if kind == "gps":
            ekf.on_gps(sample)
            continue
        t0 = clock()
        ekf.on_imu(sample)
        t1 = clock()
        ekf.health()
        t2 = clock()
        if k >= first:
            imu_ns.append(t1 - t0)
            health_ns.append(t2 - t1)
    s = ekf.state
    return imu_ns, health_ns, (s.q_ned_frd.tobytes(), s.pos_ned_m.tobytes(), repr(ekf.health()))


def per_sample(steps: int, rounds: int) -> dict:
    """Median µs of `on_imu` and `health()` per sample, fused path and shell, alternating rounds."""
    import statistics

    config, events, first = record_vehicle_inputs(steps)
    med = {}
    ratios = []
    for _ in range(rounds):
        got = {}
        for fused in (True, False):
            imu, health, final = _replay(config, events, first, fused)
            got[fused] = (statistics.median(imu) / 1e3, statistics.median(health) / 1e3, final)
            for name, v in (("on_imu_us", got[fused][0]), ("health_us", got[fused][1])):
                med.setdefault(("fused" if fused else "shell", name), []).append(v)
        if got[True][2] != got[False][2]:
            raise SystemExit("the fused path and the shell disagree")
        ratios.append((got[False][0] + got[False][1]) / (got[True][0] + got[True][1]))
    out = {f"{path}_{name}": round(statistics.median(v), 2) for (path, name), v in med.items()}
    out["ratio_shell_over_fused_on_imu_plus_health"] = round(statistics.median(ratios), 2)
    out.update({"samples_timed": sum(1 for kind, _ in events[first:] if kind == "imu"), "rounds": rounds,
                "machine": f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (shared)"})
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--seed", type=int, default=0, help="seed of sensor noise and gusts")
    p.add_argument("--figures", type=Path, default=None, metavar="DIR", help="write estimate-vs-truth PNGs here")
    p.add_argument("--no-compile-time", action="store_true", help="skip the numba start-up measurement")
    p.add_argument("--per-sample", action="store_true", help="only time on_imu + health per vehicle sample")
    p.add_argument("--steps", type=int, default=4000, help="--per-sample: hover samples recorded")
    p.add_argument("--rounds", type=int, default=5, help="--per-sample: replays per path")
    args = p.parse_args(argv)
    if args.per_sample:
        result = per_sample(args.steps, args.rounds)
        if args.json:
            print(json.dumps(result))
        else:
            print(f"EKF per vehicle sample, {result['samples_timed']} hover samples, {args.rounds} rounds; "
                  f"{result['machine']}")
            for path in ("fused", "shell"):
                if f"{path}_on_imu_us" in result:
                    print(f"  {path:5s}: on_imu {result[f'{path}_on_imu_us']:6.2f} µs   "
                          f"health {result[f'{path}_health_us']:6.2f} µs (medians)")
            print(f"  shell / fused (on_imu + health): {result['ratio_shell_over_fused_on_imu_plus_health']:.2f}")
        return 0
    result = {"seed": args.seed, "targets": TARGETS, **run(args.seed, args.figures)}
    if not args.no_compile_time:
        result.update(numba_start_up())
    if args.json:
        print(json.dumps(result))
        return 0
    cols = list(TARGETS)
    print(f"{'':11}" + "".join(f"{c:>16}" for c in cols) + f"{'rejected':>10}{'alt range [m]':>18}")
    print(f"{'target':11}" + "".join(f"{TARGETS[c]:>16g}" for c in cols))
    for key, label in (("scenario1", "scenario 1"), ("scenario2", "scenario 2"), ("scenario3", "scenario 3"),
                       ("scenario1_gps_outage_5_15s", "1, no GPS 5-15 s")):
        s = result[key]
        print(f"{label:11}" + "".join(f"{s[c]:>16.3f}" for c in cols) + f"{s['rejected_samples']:>10d}"
              f"{s['alt_true_min_m']:>9.2f}..{s['alt_true_max_m']:<7.2f}")
    if "numba_cold_s" in result:
        print(f"numba start-up: {result['numba_cold_s']:.2f} s compiling (empty cache), "
              f"{result['numba_cached_s']:.2f} s from the cache")
    return 0 if all(math.isfinite(v) for k, s in result.items() if k.startswith("scenario") for v in s.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
