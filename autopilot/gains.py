"""Gain designs for the active parameters (`autopilot.lpv.design.load_or_synthesize`).

Loaded (or synthesised) at start-up, blocking, before the vehicle reports ready; after a design
parameter changes (disarmed only), re-designed in a worker process so the control step never
waits for a solver. A design is made active only when it is verified (`load_or_synthesize`
never returns an unverified one; `report.verified` is checked again here).
"""
from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

from autopilot.lpv.options import DesignOptions
from autopilot.params.table import BOX_PRESETS
from quadrotor.airframe import VehicleParams

if TYPE_CHECKING:
    from autopilot.lpv.design import VerifiedDesign
    from autopilot.lpv.regions import Region

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DesignKey:
    """The parameters a gain design depends on (LPV_BOX, LPV_ALPHA, LPV_DISK_R, LPV_DISK_Q,
    LPV_CONE_DEG, LPV_RATE_HZ, LPV_INT, LPV_PREFILT). The loop rate is part of the key because the
    design is verified (discrete closed loop, ZOH) at that rate, although the cached solution does
    not depend on it."""

    box: str
    alpha: float
    disk_r: float
    disk_q: float
    cone_deg: float
    loop_hz: float
    integrators: int = DesignOptions().integrator_bits
    prefilter: int = int(DesignOptions().prefilter)

    @staticmethod
    def from_params(p: Mapping[str, float]) -> "DesignKey":
        return DesignKey(BOX_PRESETS[int(p["LPV_BOX"])], float(p["LPV_ALPHA"]), float(p["LPV_DISK_R"]),
                         float(p["LPV_DISK_Q"]), float(p["LPV_CONE_DEG"]), float(p["LPV_RATE_HZ"]),
                         int(p["LPV_INT"]), int(p["LPV_PREFILT"]))

    def region(self) -> "Region":
        """The LMI region; raises ValueError for one that is not a region."""
        from autopilot.lpv.regions import Region

        return Region(alpha=self.alpha, disk_r=self.disk_r, disk_q=self.disk_q, cone_deg=self.cone_deg)

    def options(self) -> DesignOptions:
        """The model options (integrators, prefilter); raises ValueError for invalid ones."""
        return DesignOptions.from_bits(self.integrators, self.prefilter)

    def describe(self) -> str:
        return (f"box={self.box} alpha={self.alpha:g} disk=({self.disk_q:g},{self.disk_r:g}) "
                f"cone={self.cone_deg:g} rate={self.loop_hz:g} int={self.integrators} prefilter={self.prefilter}")


def region_problem(p: Mapping[str, float], vehicle: VehicleParams) -> str | None:
    """Why the region and options the parameters `p` describe cannot be designed for with the
    controller's `vehicle` (not a region, options that do not describe a model, a region without
    the prefilter pole), or None."""
    from autopilot.lpv.regions import require_pole

    try:
        key = DesignKey.from_params(p)
        require_pole(key.region(), key.options().prefilter_pole_rad_s(vehicle))
    except ValueError as exc:
        return str(exc)
    return None


def synthesize(vehicle: VehicleParams, key: DesignKey) -> "VerifiedDesign":
    """Load from the cache (re-verified at key.loop_hz) or synthesise. Runs in the worker process
    after start-up. Raises SynthesisInfeasible, DesignNotVerified or ValueError."""
    from autopilot.lpv.design import load_or_synthesize

    return load_or_synthesize(vehicle, box=key.box, region=key.region(), loop_hz=key.loop_hz, options=key.options())


def _verified(design: "VerifiedDesign") -> bool:
    return bool(design.report.verified)


def _failure_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


class DesignManager:
    """Holds the active verified design and at most one background job."""

    def __init__(self, vehicle: VehicleParams) -> None:
        self.vehicle = vehicle
        self.active_key: DesignKey | None = None
        self.active_design: VerifiedDesign | None = None
        self.pending_key: DesignKey | None = None
        self._future: cf.Future | None = None
        self._executor: cf.Executor | None = None
        self.failed: dict[DesignKey, str] = {}

    def load_blocking(self, key: DesignKey) -> str | None:
        """Start-up: make `key` active if its design verifies. Returns an error text or None."""
        try:
            design = synthesize(self.vehicle, key)
        except Exception as exc:  # infeasible LMIs, failed verification, bad region, solver error
            self.failed[key] = _failure_text(exc)
            return self.failed[key]
        if not _verified(design):
            self.failed[key] = "design not verified"
            return self.failed[key]
        self.active_key, self.active_design = key, design
        return None

    def verified_for(self, key: DesignKey) -> bool:
        return self.active_key == key and self.active_design is not None

    def request(self, key: DesignKey) -> bool:
        """Start a background design for `key` unless it is active, already running or has
        failed before (a failed key is not retried until the parameters change)."""
        if self.verified_for(key) or self.pending_key == key or key in self.failed:
            return False
        if self._future is not None:
            self._future.cancel()  # a running job finishes; its result is dropped in poll()
        if self._executor is None:
            try:
                ctx = multiprocessing.get_context("spawn")
                self._executor = cf.ProcessPoolExecutor(max_workers=1, mp_context=ctx)
            except (OSError, ValueError):  # pragma: no cover - no process support
                self._executor = cf.ThreadPoolExecutor(max_workers=1)
        self.pending_key = key
        self._future = self._executor.submit(synthesize, self.vehicle, key)
        return True

    def forget_failures(self) -> None:
        """The parameters changed: a key that failed may be asked for again."""
        self.failed.clear()

    def poll(self) -> tuple[DesignKey, bool, str] | None:
        """When the background job has finished: (key, swapped, message)."""
        fut = self._future
        if fut is None or not fut.done():
            return None
        key = self.pending_key
        self._future, self.pending_key = None, None
        assert key is not None
        try:
            design = fut.result()
        except Exception as exc:  # includes a broken worker process
            self.failed[key] = _failure_text(exc)
            return key, False, f"Gains failed, kept old: {exc}"
        if not _verified(design):
            self.failed[key] = "design not verified"
            return key, False, "New gains not verified: kept the old ones"
        self.active_key, self.active_design = key, design
        return key, True, "New gains verified and active"

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
