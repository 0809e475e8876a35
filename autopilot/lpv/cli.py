"""`lpv-synth`: synthesise (or load from the cache) and verify the LPV gains; print the figures."""
from __future__ import annotations

import argparse
import json
import math
import sys

from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.design import DesignNotVerified, load_or_synthesize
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


def build_parser() -> argparse.ArgumentParser:
    d = Region()
    p = argparse.ArgumentParser(prog="lpv-synth", description=__doc__)
    p.add_argument("--alpha", type=_optional_float, default=d.alpha, help="half-plane Re z < -alpha [1/s] ('none' to omit)")
    p.add_argument("--disk-r", type=_optional_float, default=d.disk_r, help="disk radius r of |z + q| < r [1/s] ('none' to omit)")
    p.add_argument("--disk-q", type=float, default=d.disk_q, help="disk centre -q [1/s]")
    p.add_argument("--cone-deg", type=_optional_float, default=d.cone_deg, help="cone half-angle [deg] ('none' to omit)")
    p.add_argument("--box", choices=("thesis", "wide"), default="thesis", help="scheduling box preset")
    p.add_argument("--loop-hz", type=float, default=250.0, help="control loop rate for the ZOH check [Hz]")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="controller-model parameter override")
    p.add_argument("--no-cache", action="store_true", help="solve even if a cached design exists (and do not store)")
    p.add_argument("--cache-dir", default=None, help="cache folder (default $LPV_CACHE_DIR or ~/.cache/lpv-quad/gains)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        vehicle = BRESCIANI.replace(**parse_param_overrides(args.param))
        region = Region(alpha=args.alpha, disk_r=args.disk_r, disk_q=args.disk_q, cone_deg=args.cone_deg)
        box = SchedulingBox.by_name(args.box)
        if not (args.loop_hz > 0 and math.isfinite(args.loop_hz)):
            raise ValueError(f"--loop-hz must be a positive number, got {args.loop_hz}")
    except (ValueError, KeyError) as exc:
        print(f"lpv-synth: {exc}", file=sys.stderr)
        return 1
    progress = None if args.quiet else progress_to_stderr
    try:
        design = load_or_synthesize(
            vehicle, box, region, args.loop_hz,
            use_cache=not args.no_cache, cache_dir=args.cache_dir, progress=progress,
        )
    except SynthesisInfeasible as exc:
        print(f"lpv-synth: infeasible: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"verified": False, "error": "infeasible", "message": str(exc), "region": region.as_dict(), "box": box.name}))
        return EXIT_INFEASIBLE
    except DesignNotVerified as exc:
        print(f"lpv-synth: not verified: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"verified": False, "error": "not verified", "message": str(exc), "region": region.as_dict(), "box": box.name}))
        return EXIT_NOT_VERIFIED
    rep = design.report
    figures = {
        "vertices": design.polytope.n_vertices,
        "lmi_vertices": None,
        "verified": rep.verified,
        "solve_s": round(design.solve_s, 3),
        "solver": design.solver,
        "min_lmi_margin": rep.min_lmi_margin,
        "max_real_part": rep.max_real_part,
        "max_abs_eig": rep.max_abs_eig,
        "region": region.as_dict(),
        "box": box.name,
        "loop_hz": args.loop_hz,
        "discrete_ok": rep.discrete_ok,
        "max_discrete_radius": rep.max_discrete_radius,
        "min_stable_loop_hz": min_stable_loop_hz(design.model, design.polytope, design.vertex_gains),
        "max_gain_norm": rep.max_gain_norm,
        "interior_points": rep.interior_points,
        "interior_failures": rep.interior_failures,
        "cache": design.cache,
        "cache_note": design.cache_note,
    }
    figures.pop("lmi_vertices")
    if args.json:
        print(json.dumps(figures))
    else:
        print(f"LPV gain design: {region.describe()} over {box.describe()}")
        width = max(len(k) for k in figures)
        for k, v in figures.items():
            print(f"  {k:<{width}}  {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
