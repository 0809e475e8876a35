"""`lpv-thesis`: the thesis' chapter 5 study (scenarios x schemes) on the nonlinear plant.

    lpv-thesis --scenario 1 --scheme 1 [--model rigid|thesis] [--param m=1.2] [--json]
    lpv-thesis --scenario-file my.toml --scheme 2
    lpv-thesis --all --out results/ [--model thesis] [--alpha 3 --disk-r 300 --cone-deg 45]
    lpv-thesis --all --out results/ --design thesis --tag _thesis_design   # the thesis' design

The gains: the product's certified integral design (--design default: box flight, integrators on
z and psi, the motor as prefilter) or the thesis' (--design thesis: box thesis, no integrators,
100 rad/s prefilter); --box, --integrators, --prefilter override its parts.

JSON (one object): scenario, scheme, model, and settling_s, overshoot_pct, max_abs_err, rel_err_pct,
rms_err per channel (phi, theta, psi in degrees, z in metres, plus worst; null = never settled),
saturation_frac, control_effort_rad_s, rho_outside_frac.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from autopilot.control.feedforward import FEEDFORWARD_MODELS
from autopilot.lpv.cli import add_design_arguments, design_choice
from quadrotor.airframe import BRESCIANI, parse_param_overrides
from thesis.metrics import CHANNEL_NAMES
from thesis.scenario import ScenarioError, load_scenario, thesis_scenario


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lpv-thesis", description=__doc__.split("\n\n")[0])
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--scenario", type=int, choices=(1, 2, 3), help="thesis scenario (docs/results.md)")
    which.add_argument("--scenario-file", type=Path, help="a scenario TOML file (see thesis/scenario.py)")
    which.add_argument("--all", action="store_true", help="every thesis scenario x scheme; needs --out")
    p.add_argument("--scheme", type=int, choices=(1, 2, 3), default=1, help="control scheme (default 1)")
    p.add_argument("--model", choices=("rigid", "thesis"), default="rigid", help="plant model (default rigid)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="plant parameter override (model mismatch), e.g. m=1.2; repeatable")
    add_design_arguments(p)
    p.add_argument("--alpha", type=float, default=None,
                   help="LMI region decay rate Re z < -alpha [1/s] (default: the design's default region)")
    p.add_argument("--disk-r", type=float, default=None, help="LMI region disk radius |z| < r [1/s]")
    p.add_argument("--cone-deg", type=float, default=None, help="LMI region cone half-angle [deg]")
    p.add_argument("--feedforward", choices=FEEDFORWARD_MODELS, default="rigid",
                   help="model inverted for the feed-forward: rigid (exact Newton-Euler, default) or design "
                        "(the thesis' design model)")
    p.add_argument("--loop-hz", type=float, default=250.0, help="control rate [Hz] (default 250)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", type=Path, help="output directory for --all (tables, CSV, JSON, PNG)")
    p.add_argument("--no-figures", action="store_true", help="with --all: skip the PNGs")
    p.add_argument("--tag", default="", help="with --all: appended to every output file name (e.g. _thesis_design)")
    return p


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def study_region(alpha: float | None = None, disk_r: float | None = None, cone_deg: float | None = None):
    """The LMI region of the study: the design's default `Region()` with the given overrides."""
    from autopilot.lpv.regions import Region

    base = Region()
    return Region(
        alpha=base.alpha if alpha is None else alpha,
        disk_r=base.disk_r if disk_r is None else disk_r,
        disk_q=base.disk_q,
        cone_deg=base.cone_deg if cone_deg is None else cone_deg,
    )


def load_design(box, loop_hz: float, region=None, progress=None, options=None):
    """The verified LMI gain design of the controller's vehicle (autopilot.lpv.design; the two
    named designs are shipped, another region, box or option costs one LMI solve of ~10-20 s)."""
    from autopilot.lpv.design import load_or_synthesize

    return load_or_synthesize(BRESCIANI, box=box, region=region, loop_hz=loop_hz, progress=progress, options=options)


def json_report(result, scenario_label) -> dict:
    rep = result.metrics.as_report()
    return {"scenario": scenario_label, "scheme": result.scheme, "model": result.model, **rep}


def print_report(obj: dict) -> None:
    print(f"scenario {obj['scenario']}, scheme {obj['scheme']}, {obj['model']} plant "
          f"(angles deg, z m; — = never settled)")
    cols = list(CHANNEL_NAMES) + ["worst"]
    print(f"{'':16s}" + "".join(f"{c:>10s}" for c in cols))
    for m in ("settling_s", "overshoot_pct", "max_abs_err", "rel_err_pct", "rms_err"):
        vals = obj[m]
        print(f"{m:16s}" + "".join(f"{'—' if vals[c] is None else format(vals[c], '.4g'):>10s}" for c in cols))
    print(f"saturation_frac {obj['saturation_frac']:.4f}  control_effort {obj['control_effort_rad_s']:.1f} rad/s  "
          f"rho outside box {100 * obj['rho_outside_frac']:.1f} %")


def run_all(args, design, plant_vehicle) -> int:
    from thesis import tables
    from thesis.run import run_scenario

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    reports: dict[tuple[int, int], dict] = {}
    results = {}
    jobs = [(sc, s) for sc in (1, 2, 3) for s in (1, 2, 3)]
    t0 = time.perf_counter()
    for i, (sc, s) in enumerate(jobs, 1):
        t = time.perf_counter()
        _progress(f"[{i}/{len(jobs)}] scenario {sc}, scheme {s}, {args.model} plant ...")
        res = run_scenario(thesis_scenario(sc), s, design, model=args.model, plant_vehicle=plant_vehicle,
                           loop_hz=args.loop_hz, feedforward=args.feedforward)
        reports[(sc, s)] = json_report(res, sc)
        results[(sc, s)] = res
        if not args.no_figures:
            from thesis.figures import plot_run

            plot_run(res, out / f"scenario{sc}_scheme{s}_{args.model}{args.tag}.png")
        w = reports[(sc, s)]
        _progress(f"      done in {time.perf_counter() - t:.1f} s: worst settling "
                  f"{w['settling_s']['worst']} s, worst RMS {w['rms_err']['worst']} deg")
    cmd = " ".join(["lpv-thesis", "--all", "--out", str(out), "--model", args.model] + _design_args(args)
                   + ["--feedforward", args.feedforward] + _region_args(args) + (["--tag", args.tag] if args.tag else []))
    md = [f"# Thesis chapter 5 on the {args.model} plant\n",
          f"Worst case over phi, theta, psi (z apart); thesis values in brackets where legible. "
          f"Certified LMI gains, {design.region.describe()}, box {design.box.name}, {design.options.describe()}, "
          f"{args.feedforward} feed-forward. Generated by `{cmd}`.\n"]
    for sc in (1, 2, 3):
        per = {s: reports[(sc, s)] for s in (1, 2, 3)}
        md.append(f"\n## Table 5.{sc}: scenario {sc}\n\n" + tables.scenario_table_md(sc, per))
        for m in ("settling_s", "rms_err"):
            md.append(f"\n{tables.HEADERS[m]} per channel (z in m):\n\n" + tables.channel_table_md(per, m))
    (out / f"tables_{args.model}{args.tag}.md").write_text("".join(md), encoding="utf-8")
    (out / f"results_{args.model}{args.tag}.csv").write_text(tables.results_csv(reports), encoding="utf-8")
    (out / f"results_{args.model}{args.tag}.json").write_text(
        json.dumps([reports[k] for k in jobs], indent=1, allow_nan=False), encoding="utf-8")
    _progress(f"all done in {time.perf_counter() - t0:.1f} s -> {out}")
    return 0


def _design_args(args) -> list[str]:
    out = ["--design", args.design]
    for flag, value in (("--box", args.box), ("--integrators", args.integrators), ("--prefilter", args.prefilter)):
        if value is not None:
            out += [flag, value]
    return out


def _region_args(args) -> list[str]:
    out = []
    for flag, value in (("--alpha", args.alpha), ("--disk-r", args.disk_r), ("--cone-deg", args.cone_deg)):
        if value is not None:
            out += [flag, f"{value:g}"]
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        overrides = parse_param_overrides(args.param)
        plant_vehicle = BRESCIANI.replace(**overrides)
        if args.all and args.out is None:
            raise ValueError("--all needs --out DIR")
        if not (math.isfinite(args.loop_hz) and args.loop_hz > 0):
            raise ValueError(f"--loop-hz must be positive, got {args.loop_hz}")
        box, options = design_choice(args)
        scenario = None
        if args.scenario_file is not None:
            scenario = load_scenario(args.scenario_file)
            label = scenario.name
        elif args.scenario is not None:
            scenario = thesis_scenario(args.scenario)
            label = args.scenario
    except (ScenarioError, ValueError, KeyError) as exc:
        print(f"lpv-thesis: error: {exc}", file=sys.stderr)
        return 2
    _progress(f"loading the gain design (box {box.name!r}, {options.describe()}, {args.loop_hz:g} Hz; "
              "synthesised once, then cached) ...")
    try:
        region = study_region(args.alpha, args.disk_r, args.cone_deg)
        design = load_design(box, args.loop_hz, region, progress=_progress, options=options)
    except ValueError as exc:  # bad region or box; SynthesisInfeasible / DesignNotVerified are RuntimeErrors
        print(f"lpv-thesis: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"lpv-thesis: error: no verified LMI design: {exc}", file=sys.stderr)
        return 2
    if args.all:
        return run_all(args, design, plant_vehicle)
    from thesis.run import run_scenario

    t = time.perf_counter()
    res = run_scenario(scenario, args.scheme, design, model=args.model, plant_vehicle=plant_vehicle,
                       loop_hz=args.loop_hz, feedforward=args.feedforward)
    _progress(f"flown {scenario.duration_s:g} s in {time.perf_counter() - t:.1f} s")
    obj = json_report(res, label)
    if args.json:
        print(json.dumps(obj, allow_nan=False))
    else:
        print_report(obj)
    return 0


if __name__ == "__main__":
    sys.exit(main())
