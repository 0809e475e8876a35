"""`lpv-campaign`: scenarios x schemes x plant mismatches x wind/noise seeds, on Dask (docs/campaign.md).

    lpv-campaign --out DIR [--scenarios 1,2,3] [--schemes 1,2,3] [--mass-scale 0.7,1.0,1.3]
                 [--ixx-scale ...] [--izz-scale ...] [--b-scale ...] [--d-scale ...] [--tau-scale ...]
                 [--wind 'N,E,D;N,E,D'] [--gust-std 0,1] [--noise realistic] [--estimator truth,ekf]
                 [--seeds N | --monte-carlo N [--mc-seed S]] [--duration S] [--design default|thesis] [--sitl]
                 [--scheduler tcp://127.0.0.1:8786 | --workers N] [--timeout S] [--retry-failed]
                 [--dry-run] [--no-figures] [--no-progress] [--json]

Every combination is one run (a Monte Carlo draws the mismatches and the gust level uniformly
from [min, max] of the given values instead). Finished runs are never redone: rerunning the same
command in the same DIR runs only what is missing. Writes DIR/runs.jsonl (appended as runs
finish), DIR/runs.parquet, DIR/runs.csv, DIR/sweep_<parameter>.png, DIR/summary.json.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from sitl.sensors import NOISE_PRESETS
from thesis.campaign.spec import DESIGNS, MISMATCHES, Backend, CampaignAxes, Estimator, SpecError, grid, monte_carlo


def _list(kind, name: str):
    def parse(text: str):
        try:
            values = tuple(kind(v) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected comma-separated values, got {text!r}") from None
        if not values:
            raise argparse.ArgumentTypeError(f"{name}: give at least one value")
        if kind is float and not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"{name}: values must be finite, got {text!r}")
        return values

    return parse


def _winds(text: str) -> tuple[tuple[float, float, float], ...]:
    out = []
    for item in filter(None, (s.strip() for s in text.split(";"))):
        try:
            v = tuple(float(p) for p in item.split(","))
        except ValueError:
            v = ()
        if len(v) != 3 or not all(math.isfinite(x) for x in v):
            raise argparse.ArgumentTypeError(f"--wind: expected N,E,D[;N,E,D...] in m/s, got {text!r}")
        out.append(v)
    if not out:
        raise argparse.ArgumentTypeError("--wind: give at least one N,E,D vector")
    return tuple(out)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lpv-campaign", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="campaign directory (results, table, figures)")
    g = p.add_argument_group("what to fly (each option a comma-separated axis of the grid)")
    g.add_argument("--scenarios", type=_list(int, "--scenarios"), default=(1,), help="thesis scenarios (default 1)")
    g.add_argument("--schemes", type=_list(int, "--schemes"), default=(1,), help="control schemes (default 1)")
    g.add_argument("--estimator", type=_list(Estimator, "--estimator"), default=(Estimator.TRUTH,),
                   help="truth and/or ekf: the controller on the plant's truth or on the EKF (default truth)")
    for name, what in (("mass", "mass"), ("ixx", "roll and pitch inertia Ixx = Iyy"), ("izz", "yaw inertia Izz"),
                       ("b", "thrust coefficient b"), ("d", "drag (yaw torque) coefficient d"),
                       ("tau", "rotor time constant tau")):
        g.add_argument(f"--{name}-scale", type=_list(float, f"--{name}-scale"), default=(1.0,),
                       help=f"plant {what} / nominal (default 1)")
    g.add_argument("--wind", type=_winds, default=((0.0, 0.0, 0.0),), metavar="N,E,D[;N,E,D]",
                   help="steady wind vectors [m/s] (default 0,0,0)")
    g.add_argument("--gust-std", type=_list(float, "--gust-std"), default=(0.0,),
                   help="gust std per axis [m/s] (default 0)")
    g.add_argument("--noise", choices=sorted(NOISE_PRESETS), default="realistic", help="sensor preset for the EKF")
    g.add_argument("--seeds", type=_positive_int, default=1,
                   help="seeds 0..N-1 of sensor noise and gusts (only where something is random; default 1)")
    g.add_argument("--monte-carlo", type=_positive_int, default=None, metavar="N",
                   help="N random draws instead of the grid: each mismatch and the gust level uniform in "
                        "[min, max] of its values, the wind one of the vectors, seed = draw index")
    g.add_argument("--mc-seed", type=int, default=0, help="seed of the Monte Carlo draws (default 0)")
    g.add_argument("--model", choices=("rigid", "thesis"), default="rigid", help="plant model (default rigid)")
    g.add_argument("--duration", type=_positive_float, default=None,
                   help="fly only the first S seconds of each scenario")
    g.add_argument("--ekf-warmup", type=float, default=15.0,
                   help="EKF time on the stand before an in-process flight [s] (default 15)")
    g.add_argument("--design", choices=DESIGNS, default="default",
                   help="named gain design: default (the product's: box flight, z and psi integrators, the motor "
                        "as prefilter) or thesis (box thesis, no integrators, 100 rad/s prefilter); both are "
                        "shipped, so no run solves the LMIs (default: default)")
    g.add_argument("--alpha", type=float, default=None, help="LMI region decay rate [1/s] (default: the design's)")
    g.add_argument("--disk-r", type=float, default=None, help="LMI region disk radius [1/s]")
    g.add_argument("--cone-deg", type=float, default=None, help="LMI region cone half-angle [deg]")
    g.add_argument("--sitl", action="store_true",
                   help="fly every run as a SITL stack (lpv-fly + fly_scenario.py over MAVLink) instead of in process")
    x = p.add_argument_group("how to run")
    x.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: a LocalCluster)")
    x.add_argument("--workers", type=_positive_int, default=None,
                   help="LocalCluster worker processes (default: one per core; half that with --sitl)")
    x.add_argument("--timeout", type=_positive_float, default=None,
                   help="wall-time budget of one run [s] (default 600; 900 with --sitl)")
    x.add_argument("--retry-failed", action="store_true", help="run again the runs whose row is a failure")
    x.add_argument("--dry-run", action="store_true", help="count the runs (total, done, to run) and exit")
    x.add_argument("--no-figures", action="store_true", help="skip the summary PNGs")
    x.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    x.add_argument("--json", action="store_true", help="print one JSON summary object on stdout")
    return p


def build_specs(args) -> list:
    common = dict(backend=Backend.SITL if args.sitl else Backend.INPROCESS, model=args.model, noise=args.noise,
                  duration_s=args.duration, ekf_warmup_s=args.ekf_warmup, design=args.design, alpha=args.alpha,
                  disk_r=args.disk_r, cone_deg=args.cone_deg)
    axes = CampaignAxes(scenarios=args.scenarios, schemes=args.schemes, estimators=args.estimator,
                        **{m: getattr(args, m) for m in MISMATCHES}, winds_ned_m_s=args.wind,
                        gust_std_m_s=args.gust_std, seeds=args.seeds, common=common)
    if args.monte_carlo is not None:
        return monte_carlo(axes, args.monte_carlo, args.mc_seed)
    return grid(axes)


def _print_summary(s: dict) -> None:
    print(f"lpv-campaign: {s['runs']} runs ({s['new']} run now, {s['skipped']} already done), "
          f"{s['ok']} ok, {s['failed']} failed {s['by_status']}, {s['wall_time_s']:.1f} s wall")
    if s["worst_settling_run"]:
        value = "never settled" if s["worst_settling_s"] is None else f"{s['worst_settling_s']:.3g} s"
        print(f"  worst settling: {value} ({s['worst_settling_run']['label']}); {s['unsettled']} run(s) never settled")
        print(f"  worst RMS after settling: {s['worst_rms_deg']:.3g} deg ({s['worst_rms_run']['label']}), "
              f"z {s['worst_rms_z_m']:.3g} m")
    for f in s["failures"][:5]:
        print(f"  failed: {f['label']}: {f['status']}: {f['reason']}")
    print(f"  table: {s['table']} and {s['csv']}")
    for fig in s["figures"]:
        print(f"  figure: {fig}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        specs = build_specs(args)
    except SpecError as exc:
        print(f"lpv-campaign: error: {exc}", file=sys.stderr)
        return 2
    from thesis.campaign.engine import pending, run_campaign
    from thesis.campaign.runner import RunOptions
    from thesis.campaign.table import ResultStore

    if args.dry_run:
        todo = pending(specs, ResultStore(args.out), args.retry_failed)
        obj = {"runs": len(specs), "done": len(specs) - len(todo), "to_run": len(todo)}
        print(json.dumps(obj) if args.json else
              f"lpv-campaign: {obj['runs']} runs, {obj['done']} done, {obj['to_run']} to run")
        return 0
    timeout_s = args.timeout if args.timeout is not None else (900.0 if args.sitl else 600.0)
    try:
        outcome = run_campaign(specs, args.out, options=RunOptions(timeout_s=timeout_s), scheduler=args.scheduler,
                               workers=args.workers, retry_failed=args.retry_failed, progress=not args.no_progress,
                               figures=not args.no_figures)
    except OSError as exc:  # the scheduler cannot be reached, the directory cannot be written
        print(f"lpv-campaign: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"lpv-campaign: interrupted; the finished runs are kept in {args.out / 'runs.jsonl'}: "
              "the same command resumes", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(outcome.summary, allow_nan=False))
    else:
        _print_summary(outcome.summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
