"""Gain designs for the active parameters: loaded or synthesised at start-up (blocking, before
the vehicle reports ready) and re-synthesised in a worker process after a region change, so
the control step never waits for a solver. Gains are swapped only when the design is verified.
"""
from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
from dataclasses import dataclass
from typing import Any, Mapping

from autopilot.params.table import BOX_PRESETS
from quadrotor.vehicle import VehicleParams

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DesignKey:
    """The parameters a gain design depends on."""

    box: str
    alpha: float
    disk_r: float
    disk_q: float
    cone_deg: float
    loop_hz: float

    @staticmethod
    def from_params(p: Mapping[str, float]) -> "DesignKey":
        return DesignKey(BOX_PRESETS[int(p["LPV_BOX"])], float(p["LPV_ALPHA"]), float(p["LPV_DISK_R"]),
                         float(p["LPV_DISK_Q"]), float(p["LPV_CONE_DEG"]), float(p["LPV_RATE_HZ"]))

    def describe(self) -> str:
        return (f"box={self.box} alpha={self.alpha:g} disk=({self.disk_q:g},{self.disk_r:g}) "
                f"cone={self.cone_deg:g} rate={self.loop_hz:g}")


def synthesize(vehicle: VehicleParams, key: DesignKey) -> Any:
    """Load from the cache or synthesise (autopilot.lpv.design). Runs in the worker process."""
    from autopilot.lpv.design import load_or_synthesize
    from autopilot.lpv.regions import Region

    region = Region(alpha=key.alpha, disk_r=key.disk_r, disk_q=key.disk_q, cone_deg=key.cone_deg)
    return load_or_synthesize(vehicle, box=key.box, region=region, loop_hz=key.loop_hz)


def is_verified(design: Any) -> bool:
    report = getattr(design, "report", None)
    return bool(getattr(report, "verified", False))


class DesignManager:
    """Holds the active verified design and at most one background job."""

    def __init__(self, vehicle: VehicleParams) -> None:
        self.vehicle = vehicle
        self.active_key: DesignKey | None = None
        self.active_design: Any = None
        self.pending_key: DesignKey | None = None
        self._future: cf.Future | None = None
        self._executor: cf.Executor | None = None
        self.failed: dict[DesignKey, str] = {}

    def load_blocking(self, key: DesignKey) -> str | None:
        """Start-up: make `key` active if its design verifies. Returns an error text or None."""
        try:
            design = synthesize(self.vehicle, key)
        except Exception as exc:  # missing module, infeasible LMI, solver failure
            self.failed[key] = f"{type(exc).__name__}: {exc}"
            return self.failed[key]
        if not is_verified(design):
            self.failed[key] = "design not verified"
            return self.failed[key]
        self.active_key, self.active_design = key, design
        return None

    @property
    def busy(self) -> bool:
        return self._future is not None

    def verified_for(self, key: DesignKey) -> bool:
        return self.active_key == key and self.active_design is not None

    def request(self, key: DesignKey) -> bool:
        """Start a background design for `key` unless it is active or already running."""
        if self.verified_for(key) or self.pending_key == key:
            return False
        if self._future is not None:
            self._future.cancel()
        if self._executor is None:
            try:
                ctx = multiprocessing.get_context("spawn")
                self._executor = cf.ProcessPoolExecutor(max_workers=1, mp_context=ctx)
            except (OSError, ValueError):  # pragma: no cover - no process support
                self._executor = cf.ThreadPoolExecutor(max_workers=1)
        self.pending_key = key
        self._future = self._executor.submit(synthesize, self.vehicle, key)
        return True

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
        except Exception as exc:
            self.failed[key] = f"{type(exc).__name__}: {exc}"
            return key, False, f"Gains for {key.describe()} failed: {exc}"[:200]
        if not is_verified(design):
            self.failed[key] = "design not verified"
            return key, False, "New gains not verified: kept the old ones"
        self.active_key, self.active_design = key, design
        return key, True, "New gains verified and active"

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
