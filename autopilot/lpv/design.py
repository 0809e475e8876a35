"""A verified gain design: synthesis, independent verification and the on-disk cache, in one call.

`load_or_synthesize` is what the autopilot, the thesis study and `lpv-synth` use. It never returns
gains that failed verification: a cached entry is re-verified on load (and rebuilt if it fails),
and a fresh synthesis that fails verification raises `DesignNotVerified`.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from autopilot.lpv import cache
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.model import N_AUG, N_U, LpvModel
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region
from autopilot.lpv.schedule import GainSchedule
from autopilot.lpv.synthesis import SynthesisInfeasible, synthesize
from autopilot.lpv.verify import VerificationReport, verify
from quadrotor.airframe import VehicleParams

DEFAULT_MARGIN = 1e-3


class DesignNotVerified(RuntimeError):
    """A synthesised design failed independent verification; its gains are not used."""


@dataclass(frozen=True)
class VerifiedDesign:
    model: LpvModel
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

    def new_schedule(self) -> GainSchedule:
        """A schedule with its own buffers (one per controller)."""
        return GainSchedule(Polytope(self.box), self.vertex_gains)


PACKAGED_CACHE_DIR = Path(__file__).with_name("data")


def design_spec(vehicle: VehicleParams, box: SchedulingBox, region: Region, margin: float) -> dict:
    """What the solution depends on. The loop rate is not in it: it only enters the verification
    (ZOH check), which runs on every load, so a design solved for 250 Hz is re-verified, not
    re-solved, at 1 kHz."""
    return {
        "vehicle": vehicle.as_dict(),
        "box": {"name": box.name, "lower": box.rho_lower.tolist(), "upper": box.rho_upper.tolist()},
        "region": region.as_dict(),
        "margin": float(margin),
    }


def load_or_synthesize(
    vehicle: VehicleParams,
    box: SchedulingBox | str = "thesis",
    region: Region | None = None,
    loop_hz: float = 250.0,
    *,
    margin: float = DEFAULT_MARGIN,
    use_cache: bool = True,
    cache_dir: Path | str | None = None,
    use_packaged: bool = True,
    progress: Callable[[str], None] | None = None,
) -> VerifiedDesign:
    """Verified vertex gains for (vehicle, box, region, loop rate), from the cache or solved now.

    Raises
    ------
    SynthesisInfeasible : the LMIs have no solution for this region and box
    DesignNotVerified : the solver's answer failed independent verification
    """
    if not loop_hz > 0.0:
        raise ValueError(f"loop_hz must be > 0, got {loop_hz}")
    box = SchedulingBox.by_name(box) if isinstance(box, str) else box
    region = region or Region()
    model = LpvModel(vehicle)
    poly = Polytope(box)
    key = cache.design_key(design_spec(vehicle, box, region, margin))
    cdir = Path(cache_dir) if cache_dir is not None else cache.default_cache_dir()
    shapes = {
        "x_lyap": (N_AUG, N_AUG),
        "vertex_gains": (poly.n_vertices, N_U, N_AUG),
        "state_scaling": (N_AUG,),
    }

    def build(arrays, solve_s, status, note, solver) -> VerifiedDesign:
        report = verify(
            model, poly, region, arrays["x_lyap"], arrays["vertex_gains"], arrays["state_scaling"],
            loop_hz=loop_hz, margin=0.5 * margin,
        )
        if not report.verified:
            raise DesignNotVerified(f"{region.describe()} over {box.describe()}: " + "; ".join(report.failures))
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
    res = synthesize(model, poly, region, margin=margin, progress=progress)
    arrays = {"x_lyap": res.x_lyap, "vertex_gains": res.vertex_gains, "state_scaling": res.state_scaling}
    if progress:
        progress(f"solved in {res.solve_s:.1f} s ({res.solver}); verifying")
    design = build(arrays, res.solve_s, status, note, res.solver)
    if use_cache:
        path = cache.save(cdir, key, arrays, {"solver": res.solver, "solve_s": res.solve_s})
        if progress:
            progress(f"stored {path} ({time.perf_counter() - t0:.1f} s total)")
    return design


__all__ = [
    "DesignNotVerified",
    "SynthesisInfeasible",
    "VerifiedDesign",
    "load_or_synthesize",
]
