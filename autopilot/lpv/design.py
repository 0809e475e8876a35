"""A verified gain design: synthesis, independent verification and the on-disk cache, in one call.

`load_or_synthesize` is what the autopilot, the thesis study and `lpv-synth` use. It never returns
gains that failed verification: a cached entry is re-verified on load (and rebuilt if it fails),
and a fresh synthesis that fails verification raises `DesignNotVerified`.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from autopilot.lpv import cache
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.model import LpvModel
from autopilot.lpv.options import DesignOptions
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region, require_pole
from autopilot.lpv.schedule import GainSchedule
from autopilot.lpv.synthesis import Method, SynthesisInfeasible, WarmStart, synthesize
from autopilot.lpv.verify import VerificationReport, verify
from quadrotor.airframe import VehicleParams

DEFAULT_MARGIN = 1e-3


class DesignNotVerified(RuntimeError):
    """A synthesised design failed independent verification; its gains are not used."""


@dataclass(frozen=True)
class VerifiedDesign:
    model: LpvModel  # carries the options (integrators, prefilter) and the parameterisation
    box: SchedulingBox
    polytope: Polytope
    region: Region
    loop_hz: float
    x_lyap: np.ndarray
    vertex_gains: np.ndarray
    state_scaling: np.ndarray
    schedule: GainSchedule
    report: VerificationReport
    solve_s: float  # 0 when loaded from the cache
    cache: str  # "hit", "miss" (solved and stored), "rebuilt" (bad entry replaced), "off"
    cache_note: str
    solver: str
    iterations: int = 0  # fast-path iterations of a fresh solve
    solve_cpu_s: float = 0.0  # process CPU time of a fresh solve
    warm_start: str = ""  # the cached design a fresh solve started from, if any
    solver_note: str = ""  # why the reference path ran, if it did

    def new_schedule(self) -> GainSchedule:
        """A schedule with its own buffers (one per controller)."""
        return GainSchedule(Polytope(self.box), self.vertex_gains)


    @property
    def options(self) -> DesignOptions:
        return self.model.options


PACKAGED_CACHE_DIR = Path(__file__).with_name("data")

# Named designs (box preset, model options), both shipped in PACKAGED_CACHE_DIR for Region():
# "default" is the product's certified integral design, "thesis" the thesis' (no integrators,
# 100 rad/s prefilter, the thesis box).
DESIGN_PRESETS: dict[str, tuple[str, DesignOptions]] = {
    "default": ("flight", DesignOptions()),
    "thesis": ("thesis", DesignOptions.thesis()),
}


def design_spec(vehicle: VehicleParams, box: SchedulingBox, region: Region, margin: float,
                options: DesignOptions) -> dict:
    """What the solution depends on: the vehicle, the box (its parameterisation and bounds), the
    region, the margin and the model options (integrators and their scale, the prefilter and its
    pole). The loop rate is not in it: it only enters the verification (ZOH check), which runs on
    every load, so a design solved for 250 Hz is re-verified, not re-solved, at 1 kHz."""
    return {
        "vehicle": vehicle.as_dict(),
        "box": box.as_dict(),
        "region": region.as_dict(),
        "margin": float(margin),
        "options": options.as_dict(vehicle),
    }


def _region_distance(a: dict, b: dict) -> float:
    """How far apart two regions' parameters are (relative differences; a missing LMI counts 1)."""
    d = 0.0
    for name in ("alpha", "disk_r", "disk_q", "cone_deg"):
        x, y = a.get(name), b.get(name)
        if (x is None) != (y is None):
            d += 1.0
        elif x is not None:
            d += abs(float(x) - float(y)) / max(abs(float(x)), abs(float(y)), 1.0)
    return d


def find_warm_start(
    vehicle: VehicleParams,
    box: SchedulingBox,
    region: Region,
    margin: float,
    dirs: tuple[Path, ...],
    shapes: dict[str, tuple[int, ...]],
    options: DesignOptions,
) -> tuple[WarmStart, str] | None:
    """The cached design of the same vehicle, box, margin and options whose region is nearest to
    `region` (every entry carries its spec in the metadata). Only a starting point: the new solve
    is checked and verified on its own.
    """
    same = {k: design_spec(vehicle, box, region, margin, options)[k] for k in ("vehicle", "box", "margin", "options")}
    same_json = json.dumps(same, sort_keys=True, default=float)
    best = None
    for where in dirs:
        for key, meta in cache.scan(where):
            spec = meta.get("spec")
            if not isinstance(spec, dict):
                continue
            if json.dumps({k: spec.get(k) for k in same}, sort_keys=True, default=float) != same_json:
                continue
            other = spec.get("region")
            if not isinstance(other, dict) or other == region.as_dict():
                continue
            dist = _region_distance(region.as_dict(), other)
            if best is None or dist < best[0]:
                best = (dist, where, key)
    if best is None:
        return None
    try:
        arrays, _ = cache.load(best[1], best[2], shapes)
    except cache.CacheMiss:
        return None
    return WarmStart(arrays["x_lyap"], arrays["vertex_gains"]), str(cache.path_for(best[1], best[2]))


def load_or_synthesize(
    vehicle: VehicleParams,
    box: SchedulingBox | str = "flight",
    region: Region | None = None,
    loop_hz: float = 250.0,
    *,
    options: DesignOptions | None = None,
    margin: float = DEFAULT_MARGIN,
    use_cache: bool = True,
    cache_dir: Path | str | None = None,
    use_packaged: bool = True,
    progress: Callable[[str], None] | None = None,
    method: Method = Method.FAST,
    warm_start: bool | None = None,
) -> VerifiedDesign:
    """Verified vertex gains for (vehicle, box, region, options, loop rate), from the cache or
    solved now. The defaults are the product's design (box `flight`, `Region()`,
    `DesignOptions()`); the thesis' is box `thesis` with `DesignOptions.thesis()`.

    On a miss the design is solved with `method`; with `warm_start` (default: whenever the cache
    is used) the fast method starts from the nearest cached design of the same vehicle, box and
    margin (`find_warm_start`). `use_cache=False` with `warm_start=True` reads the cache only for
    that starting point.

    Raises
    ------
    SynthesisInfeasible : the LMIs have no solution for this region and box
    DesignNotVerified : the solver's answer failed independent verification
    ValueError : a loop rate, box, options or region that cannot be designed for (e.g. a region
        without the prefilter pole: `RegionExcludesPole`)
    """
    if not loop_hz > 0.0:
        raise ValueError(f"loop_hz must be > 0, got {loop_hz}")
    box = SchedulingBox.by_name(box) if isinstance(box, str) else box
    region = region or Region()
    options = DesignOptions() if options is None else options
    model = LpvModel(vehicle, box.parameterisation, options)
    require_pole(region, model.prefilter_pole_rad_s)
    poly = Polytope(box)
    spec = design_spec(vehicle, box, region, margin, options)
    key = cache.design_key(spec)
    cdir = Path(cache_dir) if cache_dir is not None else cache.default_cache_dir()
    shapes = {
        "x_lyap": (model.n_aug, model.n_aug),
        "vertex_gains": (poly.n_vertices, model.n_u, model.n_aug),
        "state_scaling": (model.n_aug,),
    }

    def build(arrays, solve_s, status, note, solver) -> VerifiedDesign:
        report = verify(
            model, poly, region, arrays["x_lyap"], arrays["vertex_gains"], arrays["state_scaling"],
            loop_hz=loop_hz, margin=0.5 * margin,
        )
        if not report.verified:
            raise DesignNotVerified(f"{region.describe()} over {box.describe()} ({options.describe()}): "
                                    + "; ".join(report.failures))
        return VerifiedDesign(
            model=model, box=box, polytope=poly, region=region, loop_hz=loop_hz,
            x_lyap=arrays["x_lyap"], vertex_gains=arrays["vertex_gains"], state_scaling=arrays["state_scaling"],
            schedule=GainSchedule(Polytope(box), arrays["vertex_gains"]), report=report,
            solve_s=solve_s, cache=status, cache_note=note, solver=solver,
        )

    note = "cache disabled"
    status = "off"
    if use_cache:
        # the user's cache first, then the designs shipped with the package (read-only)
        for where in (cdir, PACKAGED_CACHE_DIR) if use_packaged else (cdir,):
            try:
                arrays, meta = cache.load(where, key, shapes)
            except cache.CacheMiss as exc:
                if where == cdir:
                    note = str(exc)
                    status = "miss" if note.startswith("no cache entry") else "rebuilt"
                continue
            if progress:
                progress(f"loaded gains from {cache.path_for(where, key)}; re-verifying")
            try:
                design = build(arrays, 0.0, "hit", str(cache.path_for(where, key)), meta.get("solver", ""))
            except (DesignNotVerified, ValueError) as exc:
                note, status = f"cached entry failed verification ({exc}); rebuilt", "rebuilt"
                continue
            if where != cdir:  # refill the user's cache from the verified packaged design
                try:
                    cache.save(cdir, key, arrays, meta)
                except OSError:
                    pass
                if status == "rebuilt":
                    design = dataclasses.replace(design, cache="rebuilt", cache_note=f"{note}; replaced by the packaged design")
            return design
    t0 = time.perf_counter()
    warm, warm_note = None, ""
    if (use_cache if warm_start is None else warm_start) and method is Method.FAST:
        found = find_warm_start(vehicle, box, region, margin, (cdir, PACKAGED_CACHE_DIR) if use_packaged else (cdir,), shapes,
                                options)
        if found is not None:
            warm, warm_note = found
            if progress:
                progress(f"warm start from {warm_note}")
    res = synthesize(model, poly, region, margin=margin, progress=progress, method=method, warm_start=warm)
    arrays = {"x_lyap": res.x_lyap, "vertex_gains": res.vertex_gains, "state_scaling": res.state_scaling}
    if progress:
        progress(f"solved in {res.solve_s:.1f} s ({res.solver}); verifying")
    design = build(arrays, res.solve_s, status, note, res.solver)
    design = dataclasses.replace(design, iterations=res.iterations, warm_start=warm_note, solver_note=res.note,
                                 solve_cpu_s=res.solve_cpu_s)
    if use_cache:
        meta = {"solver": res.solver, "solve_s": res.solve_s, "solve_cpu_s": res.solve_cpu_s,
                "iterations": res.iterations, "spec": spec}
        path = cache.save(cdir, key, arrays, meta)
        if progress:
            progress(f"stored {path} ({time.perf_counter() - t0:.1f} s total)")
    return design


__all__ = [
    "DesignNotVerified",
    "Method",
    "SynthesisInfeasible",
    "VerifiedDesign",
    "find_warm_start",
    "load_or_synthesize",
]
