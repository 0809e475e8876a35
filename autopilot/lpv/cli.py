"""`lpv-synth`: synthesise (or load from the cache) and verify the LPV gains; print the figures."""
from __future__ import annotations

import argparse
import json
import math
import sys

from autopilot.lpv.box import PRESET_NAMES, SchedulingBox
from autopilot.lpv.design import DEFAULT_MARGIN, DESIGN_PRESETS, DesignNotVerified, load_or_synthesize
from autopilot.lpv.options import DesignOptions, PrefilterMode, parse_integrators
from autopilot.lpv.synthesis import Method
from autopilot.lpv.regions import Region
from autopilot.lpv.synthesis import SynthesisInfeasible, progress_to_stderr
from autopilot.lpv.verify import min_stable_loop_hz
from quadrotor.airframe import BRESCIANI, parse_param_overrides

EXIT_INFEASIBLE = 2
EXIT_NOT_VERIFIED = 3


def _optional_float(text: str) -> float | None:
    if text.lower() in ("none", "off", "no"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (or 'none')") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


def add_design_arguments(p: argparse.ArgumentParser) -> None:
    """--design, --box, --integrators, --prefilter (shared with lpv-thesis)."""
    p.add_argument("--design", choices=sorted(DESIGN_PRESETS), default="default",
                   help="named design: default (box flight, z and psi integrators, the motor as prefilter) or "
                        "thesis (box thesis, no integrators, 100 rad/s prefilter); --box, --integrators and "
                        "--prefilter override its parts")
    p.add_argument("--box", choices=PRESET_NAMES, default=None, help="scheduling box preset")
    p.add_argument("--integrators", default=None, metavar="CHANNELS",
                   help="integrated channels, e.g. z,psi (of z, phi, theta, psi) or none")
    p.add_argument("--prefilter", choices=("filter", "motor"), default=None,
                   help="filter: the thesis' 100 rad/s prefilter; motor: the motor's lag is the prefilter")


def design_choice(args: argparse.Namespace) -> tuple[SchedulingBox, DesignOptions]:
    """The box and options `add_design_arguments` describe (raises ValueError on bad input)."""
    box_name, options = DESIGN_PRESETS[args.design]
    box = SchedulingBox.by_name(args.box or box_name)
    integrators = options.integrators if args.integrators is None else parse_integrators(args.integrators)
    prefilter = options.prefilter if args.prefilter is None else PrefilterMode[args.prefilter.upper()]
    return box, DesignOptions(integrators=integrators, integrator_scale_per_s=options.integrator_scale_per_s,
                              prefilter=prefilter)


def build_parser() -> argparse.ArgumentParser:
    d = Region()
    p = argparse.ArgumentParser(prog="lpv-synth", description=__doc__)
    p.add_argument("--alpha", type=_optional_float, default=d.alpha, help="half-plane Re z < -alpha [1/s] ('none' to omit)")
    p.add_argument("--disk-r", type=_optional_float, default=d.disk_r, help="disk radius r of |z + q| < r [1/s] ('none' to omit)")
    p.add_argument("--disk-q", type=float, default=d.disk_q, help="disk centre -q [1/s]")
    p.add_argument("--cone-deg", type=_optional_float, default=d.cone_deg, help="cone half-angle [deg] ('none' to omit)")
    add_design_arguments(p)
    p.add_argument("--loop-hz", type=float, default=250.0, help="control loop rate for the ZOH check [Hz]")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="controller-model parameter override")
    p.add_argument("--no-cache", action="store_true", help="solve even if a cached design exists (and do not store)")
    p.add_argument("--method", choices=[m.value for m in Method], default=Method.FAST.value,
                   help="fast: block-arrow interior-point method (reference if it finds no certificate); "
                        "reference: cvxpy + Clarabel")
    warm = p.add_mutually_exclusive_group()
    warm.add_argument("--warm-start", dest="warm_start", action="store_true", default=None,
                      help="start from the nearest cached design of the same vehicle and box (default with the cache)")
    warm.add_argument("--no-warm-start", dest="warm_start", action="store_false", help="always solve from a cold start")
    p.add_argument("--cache-dir", default=None, help="cache folder (default $LPV_CACHE_DIR or ~/.cache/lpv-quad/gains)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        vehicle = BRESCIANI.replace(**parse_param_overrides(args.param))
        region = Region(alpha=args.alpha, disk_r=args.disk_r, disk_q=args.disk_q, cone_deg=args.cone_deg)
        box, options = design_choice(args)
        if not (args.loop_hz > 0 and math.isfinite(args.loop_hz)):
            raise ValueError(f"--loop-hz must be a positive number, got {args.loop_hz}")
    except (ValueError, KeyError) as exc:
        print(f"lpv-synth: {exc}", file=sys.stderr)
        return 1
    progress = None if args.quiet else progress_to_stderr
    try:
        design = load_or_synthesize(
            vehicle, box, region, args.loop_hz, options=options,
            use_cache=not args.no_cache, cache_dir=args.cache_dir, progress=progress,
            method=Method(args.method), warm_start=args.warm_start,
        )
    except SynthesisInfeasible as exc:
        print(f"lpv-synth: infeasible: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"verified": False, "error": "infeasible", "message": str(exc), "region": region.as_dict(), "box": box.name}))
        return EXIT_INFEASIBLE
    except ValueError as exc:  # a region without the prefilter pole, options the vehicle cannot have
        print(f"lpv-synth: {exc}", file=sys.stderr)
        return 1
    except DesignNotVerified as exc:
        print(f"lpv-synth: not verified: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"verified": False, "error": "not verified", "message": str(exc), "region": region.as_dict(), "box": box.name}))
        return EXIT_NOT_VERIFIED
    rep = design.report
    figures = {
        "vertices": design.polytope.n_vertices,
        "verified": rep.verified,
        "solve_s": round(design.solve_s, 3),
        "solve_cpu_s": round(design.solve_cpu_s, 3),
        "solver": design.solver,
        "iterations": design.iterations,
        "warm_start": design.warm_start,
        "solver_note": design.solver_note,
        "margin": DEFAULT_MARGIN,
        "min_lmi_margin": rep.min_lmi_margin,
        "max_real_part": rep.max_real_part,
        "max_abs_eig": rep.max_abs_eig,
        "region": region.as_dict(),
        "box": box.name,
        "parameterisation": box.parameterisation.value,
        "integrators": list(options.integrators),
        "prefilter": options.prefilter.name.lower(),
        "prefilter_pole_rad_s": design.model.prefilter_pole_rad_s,
        "n_states": design.model.n_aug,
        "loop_hz": args.loop_hz,
        "discrete_ok": rep.discrete_ok,
        "max_discrete_radius": rep.max_discrete_radius,
        "min_stable_loop_hz": min_stable_loop_hz(design.model, design.polytope, design.vertex_gains),
        "max_gain_norm": rep.max_gain_norm,
        "min_decay_rate": rep.min_decay_rate,
        "interior_points": rep.interior_points,
        "interior_failures": rep.interior_failures,
        "cache": design.cache,
        "cache_note": design.cache_note,
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print(f"LPV gain design: {region.describe()} over {box.describe()}; {options.describe()}")
        width = max(len(k) for k in figures)
        for k, v in figures.items():
            print(f"  {k:<{width}}  {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
