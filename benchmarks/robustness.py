"""The robustness matrix of a gain design on the in-process rigid-body plant: scenarios x schemes x
model-mismatch cases ("each alone", thesis/robustness.py), with the goals judged per run; and the
plant motor time constant swept against the one the design models.

    .venv/bin/python benchmarks/robustness.py [--design default|thesis] [--scenarios 1,2,3]
        [--schemes 1,2,3] [--cases all] [--motor-tau-ms 0,5,10,20,30,40,60] [--markdown]

Each flight takes ~1-2 s (20 s of flight at 250 Hz, 1 kHz plant). Prints one row per run: settling
phi/theta/psi/z [s], RMS after settling [deg, cm], saturation, rho outside the box, and the goals
(ok / MISS / - not judged). Figures, not assertions (tests/thesis/test_robustness.py holds a subset).
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from autopilot.lpv.design import DESIGN_PRESETS, load_or_synthesize
from quadrotor.airframe import BRESCIANI
from thesis.robustness import CASES, check_goals, plant_vehicle
from thesis.run import run_scenario
from thesis.scenario import thesis_scenario


def _fmt(v: float | None, digits: int = 2) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _verdict(flag: bool | None) -> str:
    return "-" if flag is None else "ok" if flag else "MISS"


def row(design, scenario: int, scheme: int, case: str, plant_overrides: dict | None = None) -> tuple[list[str], bool]:
    pv = plant_vehicle(case).replace(**(plant_overrides or {}))
    m = run_scenario(thesis_scenario(scenario), scheme, design, model="rigid", plant_vehicle=pv).metrics
    ch = m.channels
    goals = check_goals(m, scenario, scheme, case)
    settle = "/".join(_fmt(ch[c].settling_s) for c in ("phi", "theta", "psi", "z"))
    rms = "/".join(_fmt(math.degrees(ch[c].rms_err), 3) for c in ("phi", "theta", "psi"))
    cells = [str(scenario), str(scheme), case, settle, rms, _fmt(100 * ch["z"].rms_err), f"{100 * m.saturation_frac:.1f} %",
             f"{100 * m.rho_outside_frac:.1f} %",
             f"{_verdict(goals.settling)} / {_verdict(goals.tracking)} / {_verdict(goals.rho_inside)}"]
    return cells, goals.met or not goals.applies


HEADER = ["sc", "scheme", "plant", "settling phi/theta/psi/z [s]", "RMS phi/theta/psi [deg]", "z RMS [cm]", "sat.",
          "rho outside", "goals settle / track / box"]


def print_table(rows: list[list[str]], markdown: bool) -> None:
    if markdown:
        print("| " + " | ".join(HEADER) + " |")
        print("|" + "---|" * len(HEADER))
        for r in rows:
            print("| " + " | ".join(r) + " |")
        return
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(HEADER)]
    print("  ".join(h.ljust(w) for h, w in zip(HEADER, widths)))
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--design", choices=sorted(DESIGN_PRESETS), default="default")
    p.add_argument("--scenarios", default="1,2,3")
    p.add_argument("--schemes", default="1,2,3")
    p.add_argument("--cases", default="all", help="'all' or names separated by ';' (thesis/robustness.py)")
    p.add_argument("--motor-tau-ms", default="0,5,10,20,30,40,60",
                   help="plant motor time constants for the sweep (scenario 3, scheme 1, nominal); '' to skip")
    p.add_argument("--markdown", action="store_true", help="print markdown tables")
    args = p.parse_args(argv)
    box, options = DESIGN_PRESETS[args.design]
    design = load_or_synthesize(BRESCIANI, box, options=options)
    cases = list(CASES) if args.cases == "all" else args.cases.split(";")
    print(f"design {args.design!r}: box {box}, {options.describe()}, {design.region.describe()}, "
          f"{design.polytope.n_vertices} vertices, verified {design.report.verified}")
    rows, misses, t0 = [], 0, time.perf_counter()
    for sc in (int(v) for v in args.scenarios.split(",")):
        for scheme in (int(v) for v in args.schemes.split(",")):
            for case in cases:
                cells, ok = row(design, sc, scheme, case)
                rows.append(cells)
                misses += not ok
                print(f"  {' '.join(cells[:3])}: {cells[-1]}", file=sys.stderr, flush=True)
    print_table(rows, args.markdown)
    print(f"{len(rows)} flights in {time.perf_counter() - t0:.0f} s; runs missing a goal that applies: {misses}")
    if args.motor_tau_ms.strip():
        print(f"\nplant motor time constant (the design models {1e3 * BRESCIANI.motor_tau_s:g} ms): "
              "scenario 3, scheme 1, nominal otherwise")
        sweep = []
        for tau_ms in (float(v) for v in args.motor_tau_ms.split(",")):
            cells, _ = row(design, 3, 1, "nominal", {"motor_tau_s": tau_ms * 1e-3})
            sweep.append([f"{tau_ms:g} ms"] + cells[3:8])
        hdr = ["motor tau"] + HEADER[3:8]
        if args.markdown:
            print("| " + " | ".join(hdr) + " |\n|" + "---|" * len(hdr))
            for r in sweep:
                print("| " + " | ".join(r) + " |")
        else:
            for r in [hdr] + sweep:
                print("  ".join(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
